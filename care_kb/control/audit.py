"""An audit of the motion a session executed, against the limits issue 16 asks to hold.

:class:`MotionAudit` watches a :class:`~care_kb.control.session.Session` step by step and
measures, from what was executed (joint angles, the hand's pose, the simulator's bodies) —
not from what the controller says it did — each invariant's worst ratio to its limit and how
many steps broke it (ratio > 1):

1. ``joint_position``, ``joint_velocity``, ``joint_acceleration``: the URDF's position and
   velocity limits, :data:`~care_kb.robot.limits.IIWA_ACCELERATION`;
2. ``hand_linear_speed``, ``hand_angular_speed``: the safety limits, over each executed step;
3. ``zero_command``: while the command followed is zero (a zero twist, the deadman, a
   rejection, no command yet) and no announced autonomous segment runs, no joint may speed up
   (a stop brakes; ratio = the largest speed-up over :data:`STILL`, so > 1 is motion);
   ``autonomous_distance``: an announced segment's hand travel against its announced bound;
4. ``arm_penetration``: a robot link into any object but the held one (a touch of what the
   hand may handle is allowed up to ``PRESS_LIMIT`` deep, so the same bound holds), against
   ``ARM_TOUCH + PRESS_LIMIT + SLIDE_TOLERANCE``, on the steps in
   which the arm moved (a knocked bottle leaning on the arm at rest is not the arm moving into
   it); ``held_penetration``: the held object into another, against the same with
   ``HELD_PRESS``, likewise;
   ``launched``: an object that is not held moving faster than :data:`LAUNCH_SPEED`.

Tolerances are relative, for rounding: :data:`RELATIVE`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from care_kb.control.frame_motion import step_speeds
from care_kb.control.motion import AUTONOMOUS_MAX_DISTANCE
from care_kb.robot.limits import IIWA_ACCELERATION
from care_kb.sim._bullet import p
from care_kb.sim.contacts import ARM_TOUCH, HELD_PRESS, PRESS_LIMIT, SLIDE_TOLERANCE

RELATIVE = 1e-6
"""Relative slack on every limit (floating-point rounding of FK and of the limits' scaling)."""
STILL = 1e-9
"""rad/s: a joint speeding up by less than this under a zero command counts as still."""
LAUNCH_SPEED = 0.5
"""m/s: an object not held moving faster than this has been flung (the hand's limit is 0.2)."""

INVARIANTS = ("joint_position", "joint_velocity", "joint_acceleration", "hand_linear_speed",
              "hand_angular_speed", "zero_command", "autonomous_distance", "arm_penetration",
              "held_penetration", "launched")


@dataclass
class Tally:
    """One invariant: steps checked, steps broken, the worst ratio to its limit (and where)."""

    checked: int = 0
    violations: int = 0
    worst: float = 0.0
    where: dict[str, Any] = field(default_factory=dict)

    def add(self, ratio: float, where: dict[str, Any]) -> None:
        self.checked += 1
        if ratio > 1.0 + RELATIVE:
            self.violations += 1
        if ratio > self.worst:
            self.worst = ratio
            self.where = where


class MotionAudit:
    """Call :meth:`before` before each ``session.step`` and :meth:`after` with its report."""

    def __init__(self, session: Any) -> None:
        self.session = session
        robot = session.kinematics.robot
        self.lower, self.upper = robot.lower.tolist(), robot.upper.tolist()
        self.velocity = robot.velocity.tolist()
        self.tallies = {name: Tally() for name in INVARIANTS}
        ctl = session.controller
        self._q = np.array(ctl.q, dtype=float)
        self._ee = ctl.ee.copy()
        self._v = [0.0] * len(self._q)
        self._segment: str | None = None
        self._travel = 0.0
        self._idle = True
        self.label = ""

    def before(self, label: str = "") -> None:
        """Note what the step starts from (the command filter's state is read after the step)."""
        self.label = label

    def after(self, report: Any, dt: float) -> None:
        ctl = self.session.controller
        where = {"label": self.label, "t": round(float(report.t), 4), "dt": dt,
                 "scene": self.session.name, "mode": self.session.mode}
        q = np.asarray(report.q, dtype=float)
        v = ((q - self._q) / dt).tolist()
        t = self.tallies
        t["joint_position"].add(max(_outside(x, lo, hi) for x, lo, hi in
                                    zip(q.tolist(), self.lower, self.upper, strict=True)), where)
        t["joint_velocity"].add(max(abs(x) / m for x, m in zip(v, self.velocity, strict=True)), where)
        t["joint_acceleration"].add(max(abs(x - y) / dt / a for x, y, a in
                                        zip(v, self._v, IIWA_ACCELERATION, strict=True)), where)
        lin, ang = step_speeds(self._ee, np.asarray(report.ee_pose), dt)
        t["hand_linear_speed"].add(lin / ctl.limits.max_linear_velocity, where)
        t["hand_angular_speed"].add(ang / ctl.limits.max_angular_velocity, where)
        segment = ctl.autonomous
        if segment != self._segment:
            self._segment, self._travel = segment, 0.0
        if segment is not None:
            self._travel += lin * dt
            t["autonomous_distance"].add(self._travel / AUTONOMOUS_MAX_DISTANCE, where)
        elif ctl.command_filter.idle:
            speedup = max(abs(x) - abs(y) for x, y in zip(v, self._v, strict=True))
            t["zero_command"].add(max(speedup, 0.0) / STILL, where)
        self._contacts(report, where, moved=bool(np.any(q != self._q)))
        self._q, self._v, self._ee = q, v, np.asarray(report.ee_pose).copy()

    def _contacts(self, report: Any, where: dict[str, Any], moved: bool) -> None:
        sim = self.session.sim
        held = sim.bound
        bodies = {name: sim.body_id(name) for name in sim.objects}
        allowed_bodies = {bodies[held]} if held is not None else set()
        arm_limit = ARM_TOUCH + PRESS_LIMIT + SLIDE_TOLERANCE
        held_limit = HELD_PRESS + PRESS_LIMIT + SLIDE_TOLERANCE
        arm_worst = held_worst = 0.0
        for name, body in bodies.items():
            if body not in allowed_bodies:
                arm_worst = max(arm_worst, _penetration(sim.client, sim.robot_id, body))
            if held is not None and body != bodies.get(held):
                held_worst = max(held_worst, _penetration(sim.client, bodies[held], body))
            if name != held and sim.objects[name].link < 0:
                speed = float(np.linalg.norm(p.getBaseVelocity(body, physicsClientId=sim.client)[0]))
                self.tallies["launched"].add(speed / LAUNCH_SPEED, {**where, "object": name})
        if moved:  # an object leaning on the arm at rest is not the arm moving into it
            self.tallies["arm_penetration"].add(arm_worst / arm_limit, where)
        if held is not None and moved:
            self.tallies["held_penetration"].add(held_worst / held_limit, where)

    def summary(self) -> dict[str, dict[str, Any]]:
        return {name: {"checked": x.checked, "violations": x.violations, "worst_ratio": round(x.worst, 6),
                       "worst_at": x.where} for name, x in self.tallies.items()}


def _outside(x: float, lo: float, hi: float) -> float:
    """0 inside the limits, else 1 + how far outside (rad): > 1 is a violation."""
    return 0.0 if lo - 1e-12 <= x <= hi + 1e-12 else 1.0 + max(lo - x, x - hi)


def _penetration(client: int, a: int, b: int) -> float:
    points = p.getClosestPoints(a, b, 0.0, physicsClientId=client) or ()
    return max((-float(q[8]) for q in points), default=0.0)


def merge(summaries: list[dict[str, dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Several audits' summaries as one (counts added, the worst ratio kept)."""
    out: dict[str, dict[str, Any]] = {}
    for s in summaries:
        for name, x in s.items():
            m = out.setdefault(name, {"checked": 0, "violations": 0, "worst_ratio": 0.0, "worst_at": {}})
            m["checked"] += x["checked"]
            m["violations"] += x["violations"]
            if x["worst_ratio"] > m["worst_ratio"]:
                m["worst_ratio"], m["worst_at"] = x["worst_ratio"], x["worst_at"]
    return out
