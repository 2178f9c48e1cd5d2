"""Is a placement reachable? Deterministic IK checks of the frames a task needs the hand at.

Two tests, both with the robot's own Pinocchio kinematics and IK (``care_kb.robot``):

* :meth:`ReachChecker.frame` — a cold solve of one key frame (a grasp, a pour, a handle
  pose): tried from mid-limits and then from a fixed list of seeded configurations, each
  attempt without the solver's time-based restarts, so the answer never depends on how
  loaded the machine is (the solver's own restarts stop at a CPU-time deadline);
* :meth:`ReachChecker.path` — the hand tracked through a chain of key frames from the
  session's start configuration, by warm-started IK on straight-line steps of at most
  :data:`PATH_STEP` m / :data:`PATH_STEP_ANGLE` rad, accepting what the controller accepts
  (``IK_ACCEPT_POSITION``/``IK_ACCEPT_ROTATION``) and clamping each joint step as it does:
  a teleoperated arm follows a path continuously, so a frame that cold IK reaches only in a
  far-off configuration (the elbow flipped) does not count.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from care_kb.control.controller import IK_ACCEPT_POSITION, IK_ACCEPT_ROTATION, MAX_JOINT_STEP
from care_kb.control.frame_motion import clamp_joint_step
from care_kb.control.session import start_configuration
from care_kb.geometry import rodrigues, rotation_vector
from care_kb.robot import IKOptions, Kinematics, load_robot

Array = np.ndarray

COLD_ATTEMPTS = 8
"""Cold IK attempts per key frame: mid-limits, then seeded random configurations."""
PATH_STEP = 0.01
PATH_STEP_ANGLE = 0.05
"""Largest step (m, rad) between the waypoints of a tracked path."""
SETTLE_STEPS = 20
"""Controller steps (each joint at most ``MAX_JOINT_STEP``) allowed to settle on one waypoint."""
ATTEMPT_BUDGET = 1.0
"""CPU seconds per attempt: far more than its 40 iterations take, so it never binds."""


def interpolate(a: Array, b: Array, t: float) -> Array:
    """The pose ``t`` of the way from ``a`` to ``b``: straight line, rotation about one axis."""
    out = np.eye(4)
    out[:3, 3] = (1.0 - t) * a[:3, 3] + t * b[:3, 3]
    w = rotation_vector(b[:3, :3] @ a[:3, :3].T)
    angle = float(np.linalg.norm(w))
    out[:3, :3] = a[:3, :3] if angle < 1e-12 else rodrigues(w, t * angle) @ a[:3, :3]
    return out


class ReachChecker:
    """Reachability of world frames for an arm whose base is at ``base_pose``."""

    def __init__(self, base_pose: Array) -> None:
        robot = load_robot(base_pose=np.asarray(base_pose, dtype=float))
        options = IKOptions(time_budget=ATTEMPT_BUDGET)
        self.kinematics = Kinematics(robot, ik_options=options, seed=0)
        self.start_q = start_configuration(Kinematics(robot, seed=0), np.zeros(len(robot.lower)))
        self.start = self.kinematics.fk(self.start_q)
        rng = np.random.default_rng(0)
        lower, upper = np.array(robot.lower), np.array(robot.upper)
        self._seeds: list[Array | None] = [None]
        self._seeds += [rng.uniform(lower, upper) for _ in range(COLD_ATTEMPTS - 1)]

    def frame(self, T: Array) -> bool:
        """True when cold IK puts ``ee`` at ``T`` (within the solver's 1e-5 tolerance)."""
        for q0 in self._seeds:
            result = self.kinematics.ik(T, seed=q0, restarts=False, time_budget=ATTEMPT_BUDGET)
            if result.success:
                return True
        return False

    def path(self, frames: Sequence[Array], q0: Array | None = None) -> bool:
        """True when warm IK tracks the hand from the start pose through ``frames`` in turn."""
        q = self.start_q.copy() if q0 is None else np.asarray(q0, dtype=float).copy()
        here = self.kinematics.fk(q)
        for target in frames:
            target = np.asarray(target, dtype=float)
            distance = float(np.linalg.norm(target[:3, 3] - here[:3, 3]))
            angle = float(np.linalg.norm(rotation_vector(target[:3, :3] @ here[:3, :3].T)))
            n = max(1, math.ceil(max(distance / PATH_STEP, angle / PATH_STEP_ANGLE)))
            start = here
            for i in range(1, n + 1):
                waypoint = interpolate(start, target, i / n)
                for _ in range(SETTLE_STEPS):  # as the controller does, step by step
                    result = self.kinematics.ik(waypoint, seed=q, restarts=False,
                                                time_budget=ATTEMPT_BUDGET)
                    if not result.success and not (result.position_error <= IK_ACCEPT_POSITION
                                                   and result.rotation_error <= IK_ACCEPT_ROTATION):
                        return False
                    stepped = clamp_joint_step(q, result.q, MAX_JOINT_STEP)
                    done = bool(np.allclose(stepped, result.q, atol=1e-12))
                    q = stepped
                    if done:
                        break
            here = self.kinematics.fk(q)
            if (float(np.linalg.norm(here[:3, 3] - target[:3, 3])) > IK_ACCEPT_POSITION
                    or float(np.linalg.norm(rotation_vector(target[:3, :3] @ here[:3, :3].T)))
                    > IK_ACCEPT_ROTATION):
                return False
        return True
