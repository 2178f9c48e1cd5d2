"""Forward kinematics, Jacobians, manipulability and the hand's finger frames (Pinocchio).

:class:`Kinematics` pairs the constant :class:`~care_kb.robot.model.RobotModel` with its own
Pinocchio ``Data`` (scratch), so keep one per thread. Poses are 4×4 arrays in the world frame
unless ``in_base=True``; ``q`` is always the 7 arm joints in ``RobotModel.joint_names`` order.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
import pinocchio as pin

from care_kb.robot.ik import IKOptions, IKResult, IKSolver
from care_kb.robot.model import (
    EE_FRAME,
    FOREFINGER_FRAME,
    HAND_FRAMES,
    MAX_OPENING,
    THUMB_FRAME,
    RobotModel,
    load_robot,
)
from care_kb.robot.reachability import Reachability

Reference = Literal["world", "local"]


def finger_positions(opening: float | Sequence[float]) -> np.ndarray:
    """Finger joint values (thumb, forefinger) for an opening: a width in [0, MAX_OPENING]
    shared equally, or the two joint values as the simulator reads them back."""
    if np.ndim(opening) == 0:
        width = float(opening)  # type: ignore[arg-type]
        if not np.isfinite(width) or width < -1e-6 or width > MAX_OPENING + 1e-6:
            raise ValueError(f"hand opening {width} m is outside [0, {MAX_OPENING}]")
        half = min(max(width, 0.0), MAX_OPENING) / 2
        return np.array([half, half])
    pair = np.asarray(opening, dtype=float).reshape(-1)
    if pair.shape != (2,) or not np.all(np.isfinite(pair)):
        raise ValueError("finger positions must be two finite values (thumb, forefinger)")
    if np.any(pair < -1e-6) or np.any(pair > MAX_OPENING / 2 + 1e-6):
        raise ValueError(f"finger positions {pair.tolist()} are outside [0, {MAX_OPENING / 2}]")
    return np.clip(pair, 0.0, MAX_OPENING / 2)


class Kinematics:
    """FK, Jacobians, manipulability and IK of one robot, with pre-allocated scratch."""

    def __init__(self, robot: RobotModel | None = None, ik_options: IKOptions | None = None,
                 seed: int = 0) -> None:
        self.robot = robot if robot is not None else load_robot()
        self._arm_data = self.robot.arm.createData()
        self._full_data = self.robot.full.createData()
        self._q_full = pin.neutral(self.robot.full)
        self._base_rot6 = np.kron(np.eye(2), self.robot.base_pose[:3, :3])
        self.ik_solver = IKSolver(self.robot, ik_options, seed=seed)
        self._reachability: Reachability | None = None

    # -- forward kinematics -------------------------------------------------------------
    def _to_world(self, pose_in_base: np.ndarray, in_base: bool) -> np.ndarray:
        return pose_in_base if in_base else self.robot.base_pose @ pose_in_base

    def fk(self, q: np.ndarray | Sequence[float], frame: str = EE_FRAME,
           opening: float | Sequence[float] = 0.0, *, in_base: bool = False) -> np.ndarray:
        """Pose of ``frame`` (``ee``, ``thumb``, ``forefinger`` or any URDF link)."""
        qa = self.robot.check_q(q, limits=False)
        if frame == EE_FRAME:
            pin.forwardKinematics(self.robot.arm, self._arm_data, qa)
            pose = pin.updateFramePlacement(self.robot.arm, self._arm_data, self.robot.ee_id_arm)
            return self._to_world(np.array(pose.homogeneous), in_base)
        return self.frames(qa, opening, frames=(frame,), in_base=in_base)[frame]

    def fk_reached(self, q: np.ndarray, result: IKResult) -> np.ndarray:
        """``fk(q)`` (``ee``, world), taken from ``result`` when ``q`` is the configuration it
        reached: its solver computed that forward kinematics last (the same model, the same
        arithmetic), and the control loop asks for it right after every solve."""
        if result.pose is not None and (q is result.q or np.array_equal(q, result.q)):
            return self._to_world(result.pose, False)
        return self.fk(q)

    def frames(self, q: np.ndarray | Sequence[float], opening: float | Sequence[float] = 0.0,
               *, frames: Sequence[str] = HAND_FRAMES, in_base: bool = False
               ) -> dict[str, np.ndarray]:
        """Poses of several frames for one configuration and hand opening."""
        full = self.robot.full
        qa = self.robot.check_q(q, limits=False)
        self._q_full[self.robot.arm_idx_q] = qa
        self._q_full[self.robot.finger_idx_q] = finger_positions(opening)
        pin.forwardKinematics(full, self._full_data, self._q_full)
        out = {}
        for name in frames:
            if not full.existFrame(name):
                raise ValueError(f"unknown frame {name!r}; the hand frames are {HAND_FRAMES}")
            pose = pin.updateFramePlacement(full, self._full_data, full.getFrameId(name))
            out[name] = self._to_world(np.array(pose.homogeneous), in_base)
        return out

    def finger_frames(self, q: np.ndarray | Sequence[float], opening: float | Sequence[float]
                      ) -> tuple[np.ndarray, np.ndarray]:
        """World poses of the (thumb, forefinger) fingertip frames."""
        poses = self.frames(q, opening, frames=(THUMB_FRAME, FOREFINGER_FRAME))
        return poses[THUMB_FRAME], poses[FOREFINGER_FRAME]

    # -- differential kinematics ----------------------------------------------------------
    def jacobian(self, q: np.ndarray | Sequence[float], frame: str = EE_FRAME,
                 reference: Reference = "world", opening: float | Sequence[float] = 0.0
                 ) -> np.ndarray:
        """6×7 Jacobian [linear; angular] of ``frame`` w.r.t. the arm joints: ``world`` = at
        the frame's origin with world-aligned axes, ``local`` = in the frame's own axes."""
        qa = self.robot.check_q(q, limits=False)
        ref = pin.LOCAL if reference == "local" else pin.LOCAL_WORLD_ALIGNED
        if reference not in ("world", "local"):
            raise ValueError(f"reference must be 'world' or 'local', got {reference!r}")
        if frame == EE_FRAME:
            jac = pin.computeFrameJacobian(self.robot.arm, self._arm_data, qa,
                                           self.robot.ee_id_arm, ref)
        else:
            full = self.robot.full
            if not full.existFrame(frame):
                raise ValueError(f"unknown frame {frame!r}")
            self._q_full[self.robot.arm_idx_q] = qa
            self._q_full[self.robot.finger_idx_q] = finger_positions(opening)
            jac_full = pin.computeFrameJacobian(full, self._full_data, self._q_full,
                                                full.getFrameId(frame), ref)
            jac = jac_full[:, self.robot.arm_idx_q]
        return self._base_rot6 @ jac if reference == "world" else np.array(jac)

    def manipulability(self, q: np.ndarray | Sequence[float]) -> float:
        """Yoshikawa's measure sqrt(det(J Jᵀ)) of the ``ee`` Jacobian: 0 at a singularity
        (it does not depend on the frame the Jacobian is expressed in)."""
        jac = self.jacobian(q, EE_FRAME, "local")
        return float(np.sqrt(max(np.linalg.det(jac @ jac.T), 0.0)))

    # -- inverse kinematics ----------------------------------------------------------------
    def ik(self, target: np.ndarray, seed: np.ndarray | Sequence[float] | None = None, *,
           in_base: bool = False, restarts: bool | None = None,
           time_budget: float | None = None) -> IKResult:
        """Joint angles putting ``ee`` at ``target`` (see :meth:`IKSolver.solve`)."""
        q0 = None if seed is None else np.asarray(seed, dtype=float)
        return self.ik_solver.solve(target, q0, in_base=in_base, restarts=restarts,
                                    time_budget=time_budget)

    def is_reachable(self, frame: np.ndarray) -> bool:
        """Whether ``ee`` can be put at the world pose ``frame`` (see :mod:`.reachability`)."""
        if self._reachability is None:
            self._reachability = Reachability(self.robot)
        return self._reachability(frame)
