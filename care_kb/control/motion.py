"""The motion half of the control step: from the frame the step wants to what the arm executes.

:class:`MotionControl` is the part of :class:`~care_kb.control.controller.Controller` that moves
the arm (docs/decisions.md, "Motion safety"): the constraint's frame limited along its screw to
the hand's speed limits, the IK, the joint step within the URDF's limits and the iiwa's
accelerations (:mod:`care_kb.robot.limits`), the executed hand speed, the contact check
(:mod:`care_kb.sim.contacts`), the stop under a zero command, and the announced, bounded
autonomous segments. The controller mixes it in; it reads the controller's ``kb``, ``sim``,
``kin``, ``mode``, ``limits``, ``command_filter``, ``q``, ``ee``, ``t`` and ``active``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from care_kb.activity.executor import StepResult
from care_kb.control.frame_motion import limit_frame_speed, screw_fraction, step_speeds
from care_kb.control.safety import SafetyFilter, SafetyLimits
from care_kb.geometry import rotation_angle
from care_kb.kb import CARE, KnowledgeBase
from care_kb.robot import Kinematics
from care_kb.robot.limits import JointLimits, JointStep, brake_step, limit_joint_step
from care_kb.sim.contacts import (
    PRESS_LIMIT,
    PUSH_LIMIT,
    PUSH_TILT,
    ContactMonitor,
    Contacts,
    deeper,
    deepest,
)
from care_kb.sim.executor import Executor

Array = np.ndarray

IK_ACCEPT_POSITION = 2e-3
IK_ACCEPT_ROTATION = 2e-2
"""A warm-started IK that stops short of its 1e-5 tolerance (near a joint limit or a
singularity) is still followed when its best iterate is this close (m, rad): damped least
squares tracks with a small residual, as a Cartesian controller would, instead of freezing."""
STALL_MIN_STEP = 1e-4
STALL_FRACTION = 0.1
"""An approximate IK answer that moves the hand less than this fraction of a requested step
(of at least ``STALL_MIN_STEP`` m) counts as a failure (:meth:`Controller._stalled`)."""
JOINT_LIMITS = ("joint_velocity", "joint_acceleration", "joint_braking", "hand_speed", "joint_position")
"""The limits of an executed joint step that are reported (``motion_limited`` events)."""
TOUCH_MEMORY = 1.0
"""Seconds out of contact after which a touched object's pose at the touch is forgotten: a
bottle rocking against the hand is one touch, not a new one each time it leaves it."""
LINK_REACH = 0.25
"""m: how far the fingertips and a held object reach from the hand's frame (a turn moves them)."""
NEAR_MARGIN = 2e-3
"""m added to a step's reach in the broad test of the contact check (rounding, the thresholds)."""
END_SPEED_PROBE = 1e-4
"""Seconds ahead at which the hand's speed at the end of a step is probed (by FK): a curved
path's end outruns its chord, and a 0.1 s step ending fast could not be braked by a 1 ms one."""
FRAME_MARGIN = 0.99
"""A constraint's frame is limited to this fraction of the hand's speed limits, so that the
IK's residual does not put the executed step over them (and the step test, two FKs a try,
need not shrink it)."""
SPEED_TOLERANCE = 1e-9
"""Relative slack of the executed hand-speed test (rounding of FK and of the screw)."""
AUTONOMOUS_MAX_DISTANCE = 0.30
AUTONOMOUS_MAX_TURN = math.pi
"""Bounds (m, rad) on how far one autonomous segment (lift, return upright) may move the hand
under a zero command; past them the arm stops (an ``autonomous_bound`` event). The ODB's
segments end well before: the lift at the place clearance, the return at upright."""
REACH_FRACTIONS = (0.5, 0.25)
"""When the IK cannot reach an activity's frame, these fractions of the way to it (along the
screw from the hand) are tried, in turn, before the step counts as out of reach: at the edge of
the arm's reach a pour's tilt goes on as far as the arm can take it, slower, instead of
stopping dead and yielding (a ``reach_limited`` event, not an ``ik_failure``)."""
ESCAPE_RANGE = 0.01
"""m: arm links this near an object they may not touch are swung clear when the arm presses
into something (:meth:`MotionControl._escape`)."""
ESCAPE_STEP = 0.002
"""m per step the fastest of those links is moved outward by the swing (0.2 m/s at 100 Hz:
the hand's own speed limit)."""
ESCAPE_PROGRESS = 0.5
"""The fraction of the step's hand motion a swing must keep to be taken instead of a hold."""
ESCAPE_DAMPING = 1e-4
"""λ² of the hand Jacobian's damped pseudo-inverse in the null-space projector."""


def skew(v: Array) -> Array:
    """``[v]×``: the matrix of the cross product with ``v``."""
    x, y, z = (float(c) for c in v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


@dataclass
class _Segment:
    """A running autonomous segment: what it is, where the hand was, how far it moved it."""

    key: str
    last: Array
    distance: float = 0.0
    turn: float = 0.0
    exhausted: bool = False


class MotionControl:
    """Moving the arm safely toward a wanted frame (see the module docstring)."""

    kb: KnowledgeBase
    sim: Executor
    kin: Kinematics
    mode: str
    limits: SafetyLimits
    command_filter: SafetyFilter
    q: Array
    ee: Array
    t: float
    active: Any

    def _init_motion(self, kb: KnowledgeBase, sim: Executor, kinematics: Kinematics) -> None:
        """The motion state: limits, the last joint velocity, contacts, the running segment."""
        # What the constraints make of the command is limited, never rejected: a constraint
        # may ask for a large turn (the grasp orientation), which the limits spread over steps.
        self.frame_filter = SafetyFilter(self.limits)
        lim = self.limits
        self.frame_limits = replace(lim, max_linear_velocity=FRAME_MARGIN * lim.max_linear_velocity,
                                    max_angular_velocity=FRAME_MARGIN * lim.max_angular_velocity)
        robot = kinematics.robot
        self.joint_limits = JointLimits.of(robot.lower, robot.upper, robot.velocity)
        self.qd: list[float] = [0.0] * robot.nq
        """The joint velocity of the last executed step (rad/s): the acceleration limits' reference."""
        self.contacts = ContactMonitor(sim.scene)
        self.reach_limited = False
        """The last :meth:`_move_to` went only part of the way (:data:`REACH_FRACTIONS`): the
        frame was not reached, though the hand moved toward it (the reach watch runs on)."""
        self._contacts = Contacts({}, {})
        self._touch_started: dict[str, tuple[Array, float]] = {}
        self._graspable = frozenset(n for n in sim.objects if kb.is_a(n, CARE.Graspable))
        self._movable = frozenset(n for n, o in sim.scene.objects.items() if o.dynamic)
        self._segment: _Segment | None = None
        self._fk_memo: tuple[list[float], Array] | None = None

    @property
    def autonomous(self) -> str | None:
        """The autonomous segment moving the hand now (its announced key), None when none is."""
        segment = self._segment
        return segment.key if segment is not None and not segment.exhausted else None

    def _limit_frame(self, target: Array, dt: float, events: list[dict[str, Any]]) -> Array:
        """The frame to move to this step: ``target`` moved back along its screw motion from the
        hand until the hand's speed limits hold (:func:`~care_kb.control.frame_motion.limit_frame_speed`:
        a turn about the bottle's frame stays one, slower), then into the workspace box."""
        frame, fraction = limit_frame_speed(self.ee, target, dt, self.frame_limits)
        bound = ("frame_speed",) if fraction < 1.0 else ()
        events += [e.to_dict() for e in self.frame_filter.report_limits(self.t, bound, ("frame_speed",))]
        frame, clamp_events = self.frame_filter.clamp_to_workspace(frame, self.t)
        events += [e.to_dict() for e in clamp_events]
        return frame

    def _yield_to_user(self, commanded: Array, dt: float, events: list[dict[str, Any]]) -> None:
        """The activity's frame is out of the arm's reach (IK failed): the user's own
        translation, at the hand's current orientation, instead — else hold.

        An arm pinned at a joint limit by a constraint's orientation (a wrist at 2.97 rad,
        turned toward a side grasp) could not even back away while the constraint kept asking
        for the same turn: holding made it stuck for good. Moving as the user commands, without
        the turn, lets them back off and come in again."""
        frame = np.array(self.ee, dtype=float)
        frame[:3, 3] = commanded[:3, 3]
        frame = self._limit_frame(frame, dt, events)
        if self._move_to(frame, dt, events, hold=True):
            events.append({"kind": "assistance_yielded", "t": self.t})

    def _stalled(self, target: Array, ee_new: Array) -> bool:
        """Whether an approximate IK answer leaves the hand where it is: a joint at its limit
        takes none of the requested motion, yet the residual stays within the 2 mm that an
        approximate answer may have — followed, it would hold the hand there for good."""
        wanted = target[:3, 3] - self.ee[:3, 3]
        n = float(np.linalg.norm(wanted))
        if n < STALL_MIN_STEP:
            return False
        got = ee_new[:3, 3] - self.ee[:3, 3]
        return float(got @ wanted) < STALL_FRACTION * n * n

    def _fk(self, q: Array) -> Array:
        """``fk(q)``, remembered for the last configuration asked: the hand-speed test and the
        step after it ask for the same one (and the IK's own answer is known already). Kept
        as a list of floats: comparing two lists of 7 is what ``np.array_equal`` does, at a
        tenth of its cost."""
        key = q.tolist()
        memo = self._fk_memo
        if memo is not None and memo[0] == key:
            return memo[1]
        ee = self.kin.fk(q)
        self._fk_memo = (key, ee)
        return ee

    def _hand_speed_ok(self, dt: float) -> Any:
        """The executed-motion test of :func:`limit_joint_step`: the hand's speeds at ``q``."""
        vmax = self.limits.max_linear_velocity * (1.0 + SPEED_TOLERANCE)
        wmax = self.limits.max_angular_velocity * (1.0 + SPEED_TOLERANCE)

        def ok(q: Array) -> bool:
            ee = self._fk(q)
            v, w = step_speeds(self.ee, ee, dt)
            if v > vmax or w > wmax:
                return False
            # and the speed it ends at (the next step starts from it: braking at the joints'
            # acceleration limits cannot slow the hand faster than they allow)
            ahead = q + (q - self.q) * (END_SPEED_PROBE / dt)
            v, w = step_speeds(ee, self.kin.fk(ahead), END_SPEED_PROBE)
            return v <= vmax and w <= wmax
        return ok

    def _move_to(self, target: Array, dt: float, events: list[dict[str, Any]], hold: bool = True) -> bool:
        """Move the arm toward ``target`` by IK, within the joint limits (position, velocity,
        acceleration: :func:`~care_kb.robot.limits.limit_joint_step`), the hand's speed limits
        and the contact check; False when the IK failed (an ``ik_failure`` event; with ``hold``
        the arm brakes to a stop and the safety layer holds). Without ``hold`` (an activity's
        frame) a failed target is tried again at :data:`REACH_FRACTIONS` of the way to it."""
        if bool((np.abs(target - self.ee) <= 1e-12 + 1e-5 * np.abs(self.ee)).all()):
            self._stop(dt, events, reason="")  # already there: whatever still moves brakes
            return True
        self.reach_limited = False
        result, step, ee_new, ok = self._solve(target, dt)
        if ok and not result.success:
            events.append({"kind": "ik_approximate", "t": self.t,
                           "position_error": float(result.position_error)})
        elif not ok:
            partial = None if hold else self._within_reach(target, dt)
            if partial is None:
                if hold:
                    self.command_filter.hold(self.t, "ik_failure")
                    self._stop(dt, events, reason="")
                events.append({"kind": "ik_failure", "t": self.t, "message": result.message,
                               "position_error": float(result.position_error)})
                return False
            fraction, step, ee_new = partial
            self.reach_limited = True
            events.append({"kind": "reach_limited", "t": self.t, "fraction": fraction,
                           "position_error": float(result.position_error)})
        self._execute(step, ee_new, dt, events)
        return True

    def _solve(self, target: Array, dt: float) -> tuple[Any, JointStep, Array, bool]:
        """The warm-started IK toward ``target`` and the joint step it gives within the limits:
        ``(result, step, hand frame after it, followed)`` — followed when the IK succeeded or
        its approximate answer is close and does not stall (:meth:`_stalled`)."""
        result = self.kin.ik(target, seed=self.q, restarts=False)
        close_enough = (result.position_error <= IK_ACCEPT_POSITION
                        and result.rotation_error <= IK_ACCEPT_ROTATION)
        self._fk_memo = (result.q.tolist(), self.kin.fk_reached(result.q, result))
        step = limit_joint_step(self.q, self.qd, result.q, dt, self.joint_limits,
                                accept=self._hand_speed_ok(dt))
        ee_new = self._fk(step.q)
        ok = bool(result.success or (close_enough and not self._stalled(target, ee_new)))
        return result, step, ee_new, ok

    def _within_reach(self, target: Array, dt: float) -> tuple[float, JointStep, Array] | None:
        """The first of :data:`REACH_FRACTIONS` of the way to ``target`` that the arm reaches:
        ``(fraction, step, hand frame after it)``; None when none is."""
        for fraction in REACH_FRACTIONS:
            partial = screw_fraction(self.ee, target, fraction)
            _result, step, ee_new, ok = self._solve(partial, dt)
            # moving, however little (the stall test spares steps under STALL_MIN_STEP)
            wanted = partial[:3, 3] - self.ee[:3, 3]
            got = float((ee_new[:3, 3] - self.ee[:3, 3]) @ wanted)
            if ok and got >= STALL_FRACTION * float(wanted @ wanted) > 0.0:
                return fraction, step, ee_new
        return None

    def _stop(self, dt: float, events: list[dict[str, Any]], reason: str = "") -> None:
        """Brake every joint to rest at the acceleration limits (nothing else moves)."""
        if not any(self.qd):
            return
        step = brake_step(self.q, self.qd, dt, self.joint_limits)
        self._execute(step, self.kin.fk(step.q), dt, events, braking=True)

    def _execute(self, step: JointStep, ee_new: Array, dt: float, events: list[dict[str, Any]],
                 braking: bool = False) -> None:
        """Command ``step`` to the simulator unless it presses further into something the hand
        is not meant to touch: then brake instead (a ``contact_hold``) and hold the command."""
        self.sim.set_joint_targets(step.q)
        contacts = self._contacts_now(step, ee_new, dt)
        pressed = [] if braking else self._pressing(contacts, ee_new)
        escape = self._escape(step, ee_new, dt) if pressed else None
        if escape is not None:  # the elbow swung clear, the hand where it was going
            step, ee_new, contacts = escape
            events.append({"kind": "contact_escape", "t": self.t, "objects": pressed})
            pressed = []
        if pressed:
            events.append({"kind": "contact_hold", "t": self.t, "objects": pressed,
                           "depth": round(max(contacts.pressed.get(n, 0.0) + contacts.touched.get(n, 0.0)
                                              for n in pressed), 6)})
            self.command_filter.hold(self.t, "contact")
            step = brake_step(self.q, self.qd, dt, self.joint_limits)
            ee_new = self.kin.fk(step.q)
            self.sim.set_joint_targets(step.q)
            contacts = self._contacts_now(step, ee_new, dt)
        self._contacts = contacts
        for name in [*contacts.touched, *(n for n in contacts.pressed if n in self._movable)]:
            # where each touched (or pressed, movable) object was when the touch began
            start = self._touch_started.get(name)
            self._touch_started[name] = (start[0] if start else self.sim.object_pose(name), self.t)
        self._touch_started = {n: v for n, v in self._touch_started.items()
                               if self.t - v[1] <= TOUCH_MEMORY}
        events += [e.to_dict() for e in self.frame_filter.report_limits(self.t, step.bound, JOINT_LIMITS)]
        self.q = step.q
        self.qd = step.velocity
        self.ee = ee_new

    def _escape(self, step: JointStep, wanted: Array, dt: float) -> tuple[JointStep, Array, Contacts] | None:
        """``step`` with the arm's links swung clear of what they press into, in the null space
        of the hand's Jacobian (a 7-DoF arm's elbow swivel: Maciejewski & Klein's obstacle
        avoidance, 1985) — the hand goes on to where it was going. None when no arm link is
        in the way (the hand itself, or the held object, pressed), when the swing would still
        press deeper, or when it would not take the hand at least :data:`ESCAPE_PROGRESS` of
        the way ``step`` takes it to ``wanted`` (a swing that only creeps on is no way past):
        then the caller holds.

        Each link contact's point ``p`` on link ``l`` moves with ``J_p = J_v − [p − o_l]× J_ω``;
        the joint motion ``N·Σ w·J_pᵀ·n`` (``N = I − J⁺J``, ``n`` away from the object, ``w``
        the depth plus :data:`ESCAPE_RANGE`) moves every point outward to first order, scaled
        so that the fastest moves :data:`ESCAPE_STEP` a step, then limited as any joint step."""
        q = np.asarray(step.q, dtype=float)
        links = self.contacts.link_contacts(ESCAPE_RANGE, self._may_touch())
        if not links:
            return None
        jac = self.kin.jacobian(q)
        null = np.eye(q.size) - jac.T @ np.linalg.solve(jac @ jac.T + ESCAPE_DAMPING * np.eye(6), jac)
        pushes = []
        for c in links:
            jl = self.kin.jacobian(q, frame=c.link)
            r = np.asarray(c.point) - self.kin.fk(q, frame=c.link)[:3, 3]
            jp = jl[:3] - skew(r) @ jl[3:]
            pushes.append((jp, np.asarray(c.normal), max(c.depth + ESCAPE_RANGE, 0.0)))
        dq = null @ sum((w * (jp.T @ n) for jp, n, w in pushes), np.zeros(q.size))
        rate = max(float(n @ (jp @ dq)) for jp, n, _ in pushes)
        if rate <= 1e-12:
            return None
        target = q + dq * (ESCAPE_STEP / rate)
        swung = limit_joint_step(self.q, self.qd, np.clip(target, self.kin.robot.lower, self.kin.robot.upper),
                                 dt, self.joint_limits, accept=self._hand_speed_ok(dt))
        ee_new = self._fk(swung.q)
        asked = wanted[:3, 3] - self.ee[:3, 3]
        if float((ee_new[:3, 3] - self.ee[:3, 3]) @ asked) < ESCAPE_PROGRESS * float(asked @ asked):
            return None
        self.sim.set_joint_targets(swung.q)
        contacts = self._contacts_now(swung, ee_new, dt)
        if self._pressing(contacts, ee_new):
            self.sim.set_joint_targets(step.q)
            return None
        return swung, ee_new, contacts

    def _contacts_now(self, step: JointStep, ee_new: Array, dt: float) -> Contacts:
        """The deeper of the contacts at ``step`` (where the arm is put when this is called)
        and where the arm would come to rest if it braked from it (put there for the check,
        then back): what it would press into it must not start moving to, and a long step
        can swing a finger through a bottle to a pose clear of it. The rest pose is one step
        further at the same joint velocity, or half the stopping time ahead when braking takes
        longer than a step (the whole joint velocity brakes at once, so every joint travels
        ``v · t_stop / 2``: at 1 kHz the stop from 0.2 m/s is millimetres, not one step's 0.2).
        Only when something is that near at all (the hand's chord and its turn over the
        fingers' reach bound how far any link moves), and once when the arm is at rest (the
        rest pose is the step's: a contact hold's brake, repeated while the hold lasts)."""
        t_stop = max(abs(float(v)) / a for v, a in zip(step.velocity, self.joint_limits.acceleration,
                                                          strict=True))
        ahead_t = max(dt, 0.5 * t_stop)
        v, w = step_speeds(self.ee, ee_new, 1.0)
        reach = (v + w * LINK_REACH) * ahead_t / dt
        if not self.contacts.near(self.sim.bound, reach + NEAR_MARGIN):
            return Contacts({}, {})
        velocity = np.asarray(step.velocity)
        may_touch = self._may_touch()
        here = self.contacts.depths(may_touch, self.sim.bound, self._graspable)
        ahead = np.clip(step.q + velocity * ahead_t, self.kin.robot.lower, self.kin.robot.upper)
        if np.array_equal(ahead, step.q):  # at rest (a held brake): the same pose, measured
            return here
        self.sim.set_joint_targets(ahead)
        there = self.contacts.depths(may_touch, self.sim.bound, self._graspable)
        self.sim.set_joint_targets(step.q)
        return deepest(here, there)

    def _pressing(self, contacts: Contacts, ee_new: Array) -> list[str]:
        """What this step presses into further than the step before did: a link into what the
        hand may not touch, the held object into a support, or the hand pushing a graspable
        object on when it has already moved it :data:`PUSH_LIMIT` (or tipped it
        :data:`PUSH_TILT`) from where the touch began. Pushing on is deepening the touch or
        moving the hand toward the object while touching it: a bottle tipping away ahead of
        the hand keeps the touch's depth, and is still being pushed over."""
        if not contacts.pressed and not contacts.touched:
            return []  # nothing touched: nothing deeper (most steps, and the cheap way)
        before = self._contacts
        pressed = deeper(before.pressed, contacts.pressed)
        hand, heading = self.ee[:3, 3], ee_new[:3, 3] - self.ee[:3, 3]
        for name, depth in contacts.touched.items():
            now = self.sim.object_pose(name)
            toward = float(heading @ (now[:3, 3] - hand)) > 0.0
            if depth <= before.touched.get(name, 0.0) and not toward:
                continue  # not pushing on (backing off, or at rest while it leans on the hand)
            if depth > PRESS_LIMIT or self._pushed(name):
                pressed.append(name)
        for name, depth in contacts.pressed.items():  # an arm link on a movable object
            if name in self._movable and depth >= before.pressed.get(name, 0.0) and self._pushed(name):
                pressed.append(name)  # not backing off, and it has moved or tipped since the touch
        return sorted(set(pressed))

    def _pushed(self, name: str) -> bool:
        """Whether ``name`` has moved :data:`PUSH_LIMIT` or tipped :data:`PUSH_TILT` since the
        arm began to touch it."""
        began = self._touch_started.get(name)
        if began is None:
            return False
        now, start = self.sim.object_pose(name), began[0]
        return (float(np.linalg.norm(now[:3, 3] - start[:3, 3])) > PUSH_LIMIT
                or rotation_angle(now, start) > PUSH_TILT)

    def _may_touch(self) -> list[str]:
        """What the hand is meant to touch now: the held object and the active activity's
        objects (the one it grasps, the surface it wipes or sets down on)."""
        names = list(self.active.bindings.values()) if self.active is not None else []
        if self.sim.bound is not None:
            names.append(self.sim.bound)
        return names

    def _autonomous_segment(self, result: StepResult | None, events: list[dict[str, Any]]) -> bool:
        """Whether an autonomous segment of the active activity may move the hand this step;
        its start is announced (``autonomous_segment``, with its bounds), its end too
        (``autonomous_segment_end``, with the distance and turn it made)."""
        running = result.autonomous if result is not None and self.active is not None else ()
        key = f"{self.active.action} {','.join(running)}" if running and self.active else ""
        segment = self._segment
        if segment is not None and segment.key != key:
            events.append({"kind": "autonomous_segment_end", "t": self.t, "segment": segment.key,
                           "distance": round(segment.distance, 6), "turn": round(segment.turn, 6)})
            self._segment = segment = None
        if key and segment is None:
            events.append({"kind": "autonomous_segment", "t": self.t, "segment": key,
                           "max_distance": AUTONOMOUS_MAX_DISTANCE, "max_turn": AUTONOMOUS_MAX_TURN,
                           "max_linear_velocity": self.limits.max_linear_velocity,
                           "max_angular_velocity": self.limits.max_angular_velocity})
            self._segment = segment = _Segment(key, self.ee.copy())
        return segment is not None and not segment.exhausted

    def _bound_autonomous(self, events: list[dict[str, Any]]) -> None:
        """Add this step's hand motion to the running segment; past its bounds, stop it."""
        segment = self._segment
        if segment is None:
            return
        v, w = step_speeds(segment.last, self.ee, 1.0)
        segment.distance += v
        segment.turn += w
        segment.last = self.ee.copy()
        if segment.distance > AUTONOMOUS_MAX_DISTANCE or segment.turn > AUTONOMOUS_MAX_TURN:
            segment.exhausted = True
            events.append({"kind": "autonomous_bound", "t": self.t, "segment": segment.key})
