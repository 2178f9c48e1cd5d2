"""The robot's constant description: URDF, Pinocchio models, joint limits, frames, base pose.

One URDF (``sim/robot/iiwa_hand.urdf``) is loaded by Pinocchio here and by PyBullet in the
simulator, so both agree on every frame. :class:`RobotModel` is immutable and shared; per-call
scratch lives in :class:`care_kb.robot.kinematics.Kinematics` and the IK solver, the way
Pinocchio keeps ``Model`` apart from ``Data``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from care_kb.paths import robot_dir

Vector = np.ndarray | Sequence[float]
"""A 1-D array or a sequence of floats (joint values, positions, quaternions)."""

URDF_NAME = "iiwa_hand.urdf"
BASE_LINK = "lbr_iiwa_link_0"
ARM_JOINTS: tuple[str, ...] = tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))
THUMB_JOINT = "finger_thumb_joint"
FOREFINGER_JOINT = "finger_forefinger_joint"
FINGER_JOINTS: tuple[str, str] = (THUMB_JOINT, FOREFINGER_JOINT)
EE_FRAME = "ee"
THUMB_FRAME = "thumb"
FOREFINGER_FRAME = "forefinger"
HAND_FRAMES: tuple[str, str, str] = (EE_FRAME, THUMB_FRAME, FOREFINGER_FRAME)
MAX_OPENING = 0.10
"""Largest distance between the thumb and forefinger frames (each finger travels half)."""

# The arm stands on a pedestal beside the desk; the pedestal itself is the simulator's (a box
# from the floor up to the base). Checked reachable for the scenes' grasp poses (docs/bench_ik.md).
DEFAULT_BASE_POSITION: tuple[float, float, float] = (0.0, 0.0, 0.60)
DEFAULT_BASE_QUATERNION: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


def urdf_path() -> Path:
    """Absolute path of the shipped URDF (works from a checkout and from a wheel)."""
    return (robot_dir() / URDF_NAME).resolve()


def pose_from_pos_quat(position: Vector, quaternion: Vector) -> np.ndarray:
    """4×4 pose from a position and a unit quaternion ``[x, y, z, w]`` (normalised here)."""
    quat = np.asarray(quaternion, dtype=float).reshape(4)
    norm = float(np.linalg.norm(quat))
    if not np.isfinite(norm) or norm < 1e-9:
        raise ValueError(f"quaternion {quat.tolist()} has no direction")
    xyzquat = np.concatenate([np.asarray(position, dtype=float).reshape(3), quat / norm])
    return np.array(pin.XYZQUATToSE3(xyzquat).homogeneous)


def pos_quat_from_pose(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position and quaternion ``[x, y, z, w]`` (w ≥ 0, so the sign is canonical) of a pose."""
    xyzquat = np.asarray(pin.SE3ToXYZQUAT(pin.SE3(np.asarray(pose, dtype=float))))
    quat = xyzquat[3:]
    if quat[3] < 0:
        quat = -quat
    return xyzquat[:3].copy(), quat.copy()


def default_base_pose() -> np.ndarray:
    """The default base pose in the world: (0, 0, 0.60), identity orientation."""
    return pose_from_pos_quat(DEFAULT_BASE_POSITION, DEFAULT_BASE_QUATERNION)


PEDESTAL_HALF_WIDTH = 0.15
"""Half the side of the square pedestal (the iiwa's link_0 footprint is about 0.26 m)."""


def pedestal_box(base_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and half extents of the pedestal box the simulator adds under the base: from the
    floor (z = 0) up to the base origin, axis-aligned (a tilted base sits on its top centre)."""
    height = float(base_pose[2, 3])
    if height <= 0.0:
        raise ValueError(f"the base is at z = {height} m: no room for a pedestal")
    centre = np.array([base_pose[0, 3], base_pose[1, 3], height / 2])
    return centre, np.array([PEDESTAL_HALF_WIDTH, PEDESTAL_HALF_WIDTH, height / 2])


def _checked_pose(pose: np.ndarray | None) -> np.ndarray:
    """A copy of ``pose`` as a read-only rigid 4×4 matrix; ValueError if it is not one."""
    out = default_base_pose() if pose is None else np.array(pose, dtype=float)
    if out.shape != (4, 4) or not np.all(np.isfinite(out)):
        raise ValueError(f"base pose must be a finite 4×4 matrix, got shape {out.shape}")
    rot = out[:3, :3]
    if (not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0
            or not np.allclose(out[3], [0, 0, 0, 1])):
        raise ValueError("base pose must be rigid: orthonormal rotation, last row 0 0 0 1")
    out.flags.writeable = False
    return out


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class RobotModel:
    """Everything constant about the robot; build it with :func:`load_robot`.

    ``full`` has all 9 joints (arm + fingers) and is used for the fingertip frames; ``arm`` is
    the same model with the fingers locked, 7 joints, used on the IK hot path (the fingers do
    not move ``ee``). Joint arrays (``lower``, ``upper``, ``velocity``) are for the arm, in
    ``joint_names`` order, which is also the order of every ``q`` in this package.
    """

    urdf: Path
    base_pose: np.ndarray
    full: pin.Model = field(repr=False)
    arm: pin.Model = field(repr=False)
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    finger_lower: np.ndarray
    finger_upper: np.ndarray
    ee_id_arm: int
    frame_ids_full: dict[str, int] = field(repr=False)
    arm_idx_q: np.ndarray = field(repr=False)
    """Where each arm joint sits in the full model's q (Pinocchio orders joints itself)."""
    finger_idx_q: np.ndarray = field(repr=False)
    """Where (thumb, forefinger) sit in the full model's q."""
    _bounds: tuple[tuple[float, float], ...] = field(init=False, repr=False, compare=False)
    """``(lower − 1e-12, upper + 1e-12)`` per joint as floats, for :meth:`check_q`'s fast path."""

    def __post_init__(self) -> None:
        pairs = zip(self.lower.tolist(), self.upper.tolist(), strict=True)
        object.__setattr__(self, "_bounds", tuple((lo - 1e-12, hi + 1e-12) for lo, hi in pairs))

    @property
    def nq(self) -> int:
        return len(self.joint_names)

    @property
    def mid(self) -> np.ndarray:
        """Mid-limit configuration (the iiwa's is all zeros: arm straight up, singular)."""
        return 0.5 * (self.lower + self.upper)

    @property
    def base_inverse(self) -> np.ndarray:
        return np.linalg.inv(self.base_pose)

    def within_limits(self, q: np.ndarray, tol: float = 0.0) -> bool:
        """True when ``q`` has 7 finite entries inside the joint limits (± ``tol``)."""
        q = np.asarray(q, dtype=float)
        return bool(q.shape == (self.nq,) and np.all(np.isfinite(q))
                    and np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def check_q(self, q: Vector, limits: bool = True) -> np.ndarray:
        """``q`` as a float array; ValueError naming the joint when it is the wrong length,
        not finite or (with ``limits``) outside the limits. Kinematics passes
        ``limits=False``: FK is defined everywhere, and a simulator's read-back may overshoot
        a limit slightly."""
        arr = np.asarray(q, dtype=float).reshape(-1)
        if arr.shape != (self.nq,):
            raise ValueError(f"expected {self.nq} joint values, got {arr.size}")
        # The common case first, on plain floats (this runs several times per control step);
        # NaN fails every comparison, so a bad value always reaches the loop that names it.
        values = arr.tolist()
        if limits:
            if all(lo <= v <= hi for v, (lo, hi) in zip(values, self._bounds, strict=True)):
                return arr
        elif all(map(math.isfinite, values)):
            return arr
        for name, v, lo, hi in zip(self.joint_names, arr, self.lower, self.upper, strict=True):
            if not np.isfinite(v):
                raise ValueError(f"joint {name} = {v} is not a finite number")
            if limits and (v < lo - 1e-12 or v > hi + 1e-12):
                raise ValueError(f"joint {name} = {v} is outside its limits [{lo:.4f}, {hi:.4f}]")
        return arr

    def with_base(self, base_pose: np.ndarray) -> RobotModel:
        """The same robot mounted at another base pose (models are shared, not copied)."""
        return replace(self, base_pose=_checked_pose(base_pose))


def load_robot(base_pose: np.ndarray | None = None, urdf: Path | str | None = None) -> RobotModel:
    """Load the URDF into Pinocchio; ``base_pose`` (4×4, world) defaults to
    :func:`default_base_pose`."""
    path = Path(urdf).resolve() if urdf is not None else urdf_path()
    if not path.is_file():
        raise FileNotFoundError(f"robot URDF not found: {path}")
    full = pin.buildModelFromUrdf(str(path))
    for name in (*ARM_JOINTS, *FINGER_JOINTS):
        if not full.existJointName(name):
            raise ValueError(f"{path} has no joint {name!r}")
    finger_ids = [full.getJointId(n) for n in FINGER_JOINTS]
    arm = pin.buildReducedModel(full, finger_ids, pin.neutral(full))
    arm_joint_ids = [arm.getJointId(n) for n in ARM_JOINTS]
    if [arm.idx_qs[j] for j in arm_joint_ids] != list(range(len(ARM_JOINTS))):
        raise ValueError("arm joints are not in chain order in the reduced model")
    frame_ids = {}
    for name in HAND_FRAMES:
        if not full.existFrame(name):
            raise ValueError(f"{path} has no frame {name!r}")
        frame_ids[name] = full.getFrameId(name)
    arm_idx = np.array([full.idx_qs[full.getJointId(n)] for n in ARM_JOINTS])
    finger_idx = np.array([full.idx_qs[j] for j in finger_ids])
    return RobotModel(
        urdf=path,
        base_pose=_checked_pose(base_pose),
        full=full,
        arm=arm,
        joint_names=ARM_JOINTS,
        lower=_readonly(arm.lowerPositionLimit),
        upper=_readonly(arm.upperPositionLimit),
        velocity=_readonly(arm.velocityLimit),
        finger_lower=_readonly(full.lowerPositionLimit[finger_idx]),
        finger_upper=_readonly(full.upperPositionLimit[finger_idx]),
        ee_id_arm=arm.getFrameId(EE_FRAME),
        frame_ids_full=frame_ids,
        arm_idx_q=arm_idx,
        finger_idx_q=finger_idx,
    )
