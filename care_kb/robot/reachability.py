"""Geometric reachability: can ``ee`` be put at a world pose?

The intention-inference layer evaluates geometric preconditions ("a pouring frame of the cup
is reachable", thesis 4.4.3) lazily, possibly for many candidate frames per query, so the check
is layered: a closed-form workspace test rejects far-off frames in microseconds, a cache
answers repeated frames, and only then does IK run (warm from the last success, then cold
restarts within a small time budget). The layer above registers :func:`ik_reachability`.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from care_kb.robot.ik import IKOptions, IKResult, IKSolver
from care_kb.robot.model import ARM_JOINTS, RobotModel

if TYPE_CHECKING:
    from care_kb.robot.kinematics import Kinematics

REACH_TOLERANCE = 1e-4
"""Position (m) and rotation (rad) tolerance of a reachability answer: 0.1 mm / 0.1 mrad."""
REACH_BUDGET = 0.010
"""Seconds of IK per uncached frame."""


def approach_frame(position: Sequence[float] | np.ndarray, approach: Sequence[float] | np.ndarray,
                   closing: Sequence[float] | np.ndarray) -> np.ndarray:
    """A hand pose at ``position`` whose z axis is ``approach`` and y axis ``closing`` (made
    orthogonal to the approach): the way grasp frames are written (thumb on −y)."""
    z = np.asarray(approach, dtype=float)
    z = z / np.linalg.norm(z)
    y = np.asarray(closing, dtype=float)
    y = y - (y @ z) * z
    n = np.linalg.norm(y)
    if n < 1e-9:
        raise ValueError("closing direction must not be parallel to the approach")
    y = y / n
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = np.cross(y, z), y, z, position
    return pose


class Workspace:
    """Closed-form necessary condition for reachability of the iiwa's ``ee``.

    The iiwa has a spherical wrist: its centre (joint 6) lies ``wrist_offset`` behind ``ee``
    along ``ee`` z, and its distance to the shoulder (joint 2) is fixed by the elbow angle
    alone, between ``min_reach`` (elbow at its limit) and ``max_reach`` (arm straight).
    """

    def __init__(self, robot: RobotModel, slack: float = 2e-3) -> None:
        model = robot.arm
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        pin.updateFramePlacements(model, data)
        joint = [data.oMi[model.getJointId(n)].translation.copy() for n in ARM_JOINTS]
        ee = data.oMf[robot.ee_id_arm].translation
        self.shoulder = joint[1]
        upper_arm = float(np.linalg.norm(joint[3] - joint[1]))
        forearm = float(np.linalg.norm(joint[5] - joint[3]))
        self.wrist_offset = float(np.linalg.norm(ee - joint[5]))
        elbow = float(max(abs(robot.lower[3]), abs(robot.upper[3])))
        self.max_reach = upper_arm + forearm + slack
        self.min_reach = float(np.sqrt(upper_arm**2 + forearm**2
                                       + 2 * upper_arm * forearm * np.cos(elbow))) - slack
        self._base_inv = np.linalg.inv(robot.base_pose)

    def wrist_centre(self, frame_in_base: np.ndarray) -> np.ndarray:
        return frame_in_base[:3, 3] - self.wrist_offset * frame_in_base[:3, 2]

    def contains(self, frame: np.ndarray) -> bool:
        """False only when ``frame`` (world) is certainly out of reach."""
        local = self._base_inv @ frame
        reach = float(np.linalg.norm(self.wrist_centre(local) - self.shoulder))
        return self.min_reach <= reach <= self.max_reach


class Reachability:
    """``checker(frame) -> bool``: is the world pose ``frame`` reachable by ``ee``?

    Results are cached by the pose rounded to ``resolution`` (m, and the same on the rotation
    matrix entries), in a bounded LRU. The robot's base is fixed, so cached answers never go
    stale. Not thread-safe (it owns an IK solver's scratch).
    """

    def __init__(self, robot: RobotModel, *, tolerance: float = REACH_TOLERANCE,
                 time_budget: float = REACH_BUDGET, cache_size: int = 4096,
                 resolution: float = 1e-4, seed: int = 0) -> None:
        self.robot = robot
        self.workspace = Workspace(robot)
        self.solver = IKSolver(robot, IKOptions(tol_position=tolerance, tol_rotation=tolerance,
                                                time_budget=time_budget), seed=seed)
        self.time_budget = time_budget
        self._cache: OrderedDict[bytes, bool] = OrderedDict()
        self._cache_size = cache_size
        self._resolution = resolution
        self._last_q: np.ndarray | None = None

    def _key(self, frame: np.ndarray) -> bytes:
        return np.round(frame[:3, :] / self._resolution).astype(np.int64).tobytes()

    def solve(self, frame: np.ndarray) -> IKResult | None:
        """The IK behind the answer (None when the workspace test already said no)."""
        frame = np.asarray(frame, dtype=float)
        if frame.shape != (4, 4) or not np.all(np.isfinite(frame)):
            raise ValueError("a reachability query needs a finite 4×4 pose")
        if not self.workspace.contains(frame):
            return None
        result = None
        if self._last_q is not None:  # neighbouring queries: a warm try first, then cold
            result = self.solver.solve(frame, self._last_q, restarts=False,
                                       time_budget=self.time_budget / 4)
        if result is None or not result.success:
            result = self.solver.solve(frame, None, time_budget=self.time_budget)
        if result.success:
            self._last_q = result.q
        return result

    def __call__(self, frame: np.ndarray) -> bool:
        frame = np.asarray(frame, dtype=float)
        key = self._key(frame) if frame.shape == (4, 4) else b""
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        result = self.solve(frame)
        answer = bool(result is not None and result.success)
        self._cache[key] = answer
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return answer


def ik_reachability(kinematics: Kinematics, *, tolerance: float = REACH_TOLERANCE,
                    time_budget: float = REACH_BUDGET) -> Callable[[np.ndarray], bool]:
    """Factory of the geometric-reachability function the intention-inference layer registers:
    given a 4×4 world frame, is it reachable by the hand's ``ee``? (A :class:`Reachability`
    of its own, so it shares no scratch with the caller's IK.)"""
    return Reachability(kinematics.robot, tolerance=tolerance, time_budget=time_budget)
