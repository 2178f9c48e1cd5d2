"""The per-step shared-autonomy pipeline (DESIGN.md, "One control step").

    twist u → safety (reject, deadman, velocity, acceleration) → e' = e ⊕ u·dt
      → intention inference (graph query, ranking, command-history posterior, arbitration)
      → activity runner (phases, constraints) → e'' blended with e' by the confidence
      → safety on e'' (velocity, acceleration, workspace) → IK (warm start) → simulator
      → skills (bind / release) → activity done → PDDL effects → KB → graph edges flip

Direct mode (the thesis's comparison baseline) skips inference and constraints: the command
is applied as given, through the same safety layer and IK; the hand closes and opens on the
user's grip command, and the matching PDDL effects keep the KB in step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from care_kb.activity import activity_for
from care_kb.activity.args import bind_parameters
from care_kb.activity.context import ActivityContext
from care_kb.activity.executor import ActivityRunner, StepResult
from care_kb.control.arbitration import Arbiter, ArbitrationParams, blend
from care_kb.control.candidates import CandidateCache
from care_kb.control.direct import direct_grip
from care_kb.control.report import CandidateReport, IntentionReport, StepReport
from care_kb.control.safety import SafetyFilter, SafetyLimits, limit_frame_speed, step_speeds
from care_kb.control.worldview import SimWorldView
from care_kb.geometry import apply_twist, rotation_angle
from care_kb.inference import Belief, Candidate, IntentionEngine, Motion, PosteriorParams
from care_kb.inference.posterior import key_of
from care_kb.kb import CARE, KnowledgeBase
from care_kb.robot import Kinematics
from care_kb.robot.limits import JointLimits, JointStep, brake_step, limit_joint_step
from care_kb.sim.contacts import PRESS_LIMIT, PUSH_LIMIT, PUSH_TILT, ContactMonitor, Contacts, deeper
from care_kb.sim.executor import Executor
from care_kb.symbolic import GroundAction, apply_effects

Array = np.ndarray

READ_BACK_PERIOD = 0.1
"""Seconds of simulated time between writes of the simulator's poses into the KB."""
IK_ACCEPT_POSITION = 2e-3
IK_ACCEPT_ROTATION = 2e-2
"""A warm-started IK that stops short of its 1e-5 tolerance (near a joint limit or a
singularity) is still followed when its best iterate is this close (m, rad): damped least
squares tracks with a small residual, as a Cartesian controller would, instead of freezing."""
STALL_MIN_STEP = 1e-4
STALL_FRACTION = 0.1
"""An approximate IK answer that moves the hand less than this fraction of a requested step
(of at least ``STALL_MIN_STEP`` m) counts as a failure (:meth:`Controller._stalled`)."""
MAX_JOINT_STEP = 0.05
"""The settle loop of :mod:`care_kb.evaluation.reach` moves each joint at most this far (rad)
a step; the controller's own bound is the URDF's joint limits (:mod:`care_kb.robot.limits`)."""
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
TOP_CANDIDATES = 3
"""How many ranked candidates (and posterior entries) a step report carries."""
REENGAGE_DISTANCE = 0.03
"""After an activity completes, the hand moves this far (m) before another one may engage."""
CANDIDATES_TRIED = 4
"""How many of the nearest candidates (with the selected one's focus) may stand in for a
selected one that cannot engage."""


@dataclass
class _Active:
    action: GroundAction
    runner: ActivityRunner
    bindings: dict[str, str] = field(default_factory=dict)


@dataclass
class _Segment:
    """A running autonomous segment: what it is, where the hand was, how far it moved it."""

    key: str
    last: Array
    distance: float = 0.0
    turn: float = 0.0
    exhausted: bool = False


class Controller:
    """One robot, one simulated world, one KB: ``step(twist, dt)`` moves them together."""

    def __init__(
        self,
        kb: KnowledgeBase,
        sim: Executor,
        kinematics: Kinematics,
        engine: IntentionEngine,
        *,
        mode: str = "shared",
        limits: SafetyLimits | None = None,
        posterior: PosteriorParams | None = None,
        arbitration: ArbitrationParams | None = None,
    ) -> None:
        if mode not in ("shared", "direct"):
            raise ValueError(f"mode must be 'shared' or 'direct', got {mode!r}")
        self.kb = kb
        self.sim = sim
        self.kin = kinematics
        self.engine = engine
        self.mode = mode
        self.limits = limits or SafetyLimits()
        self.command_filter = SafetyFilter(self.limits)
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
        self._contacts = Contacts({}, {})
        self._touch_started: dict[str, tuple[Array, float]] = {}
        self._graspable = frozenset(n for n in sim.objects if kb.is_a(n, CARE.Graspable))
        self._segment: _Segment | None = None
        self._fk_memo: tuple[Array, Array] | None = None
        kb.prepare_validation()  # a completed activity's KB transaction is checked mid-run
        self.view = SimWorldView(sim)
        self.ranking = CandidateCache(engine)
        self.context = ActivityContext(self.view, kb)
        self.q = sim.joint_positions()
        self.ee = self.kin.fk(self.q)
        self.t = 0.0
        self.active: _Active | None = None
        self.posterior = engine.posterior(posterior)
        self.arbiter = Arbiter(arbitration)
        self.belief = Belief()
        self.assistance = 0.0
        self._runners: dict[GroundAction, _Active] = {}
        self._rest_point: Array | None = None
        self._last_read_back = 0.0
        self.completed: list[str] = []
        self.timings: dict[str, float] = {}
        """Seconds spent in each stage of the last step (benchmarks/step.py reports them), wall
        clock; ``pipeline_cpu`` is the pipeline's CPU time in this thread, which time spent
        preempted on a shared machine does not inflate."""

    # ------------------------------------------------------------------- stepping
    def step(self, twist: Any, dt: float, grip: bool | None = None) -> StepReport:
        clock, cpu = time.perf_counter, time.thread_time
        t0, c0 = clock(), cpu()
        self.t += dt
        events: list[dict[str, Any]] = []
        u, safety_events = self.command_filter.filter(twist, dt, self.t)
        events += [e.to_dict() for e in safety_events]
        commanded = apply_twist(self.ee, u, dt)
        candidates: list[Candidate] = []
        result: StepResult | None = None
        self.assistance = 0.0
        t1 = t2 = clock()
        if self.command_filter.holding:
            target = self.ee  # deadman or rejected command: hold everything
        elif self.mode == "shared":
            with self.view.step_cache(ee=self.ee):  # nothing moves the simulator until the IK below
                candidates = self._choose(events, commanded, dt)
                t2 = clock()
                target = commanded
                if self.active is not None:
                    active = self.active
                    result = active.runner.step(
                        commanded, self.ee, lambda: self._may_let_go(active.action, candidates))
                    target = self._blend(commanded, result)
        else:
            target = commanded
        t3 = clock()
        autonomous = self._autonomous_segment(result, events)
        if self.command_filter.idle and not autonomous:
            self._stop(dt, events)  # a zero command moves nothing: the arm brakes to rest
        else:
            target = self._limit_frame(target, dt, events)
            if not self._move_to(target, dt, events, hold=result is None) and result is not None:
                self._yield_to_user(commanded, dt, events)
            if autonomous:
                self._bound_autonomous(events)
        t4, c4 = clock(), cpu()
        if result is not None:
            self._run_skills(result, events)
        if self.mode == "direct" and grip is not None:
            self._direct_grip(grip, events)
        self.sim.step(1)
        t5, c5 = clock(), cpu()
        if result is not None:
            self._finish(result, events)
        if self.t - self._last_read_back >= READ_BACK_PERIOD:
            self.sim.read_back()
            self._last_read_back = self.t
        t6, c6 = clock(), cpu()
        self.timings = {"inference": t2 - t1, "constraints": t3 - t2, "safety_ik": t4 - t3,
                        "physics": t5 - t4, "kb": t6 - t5, "pipeline": (t4 - t0) + (t6 - t5),
                        "total": t6 - t0, "pipeline_cpu": (c4 - c0) + (c6 - c5)}
        return self._report(u, commanded, candidates, result, events)

    @property
    def autonomous(self) -> str | None:
        """The autonomous segment moving the hand now (its announced key), None when none is."""
        segment = self._segment
        return segment.key if segment is not None and not segment.exhausted else None

    def _choose(self, events: list[dict[str, Any]], commanded: Array, dt: float) -> list[Candidate]:
        """Infer the activity (thesis 4.1, 4.3, 6.2.2): which candidate the assistance serves.

        The feasible candidates come from the graph, ranked by the distance to their focus
        (a :class:`~care_kb.control.candidates.CandidateCache`: recomputed only when the KB or
        the reference point changed). The posterior over them is updated with this step's
        commanded motion (:mod:`care_kb.inference.posterior`), and the arbiter selects its top
        candidate with hysteresis (:mod:`care_kb.control.arbitration`); the selected activity
        becomes active and engages when its own first phase test passes — so a bottle carried
        over the desk toward the bowl is not taken for "place it", and the inference does not
        flicker between two cups.

        An engaged activity stays until it completes or cancels — by its own phase shifts (the
        user moved away), or, while still in its first phase and unlatched, when the arbiter's
        selection moves off it (the posterior turned to another candidate or away from it). Past
        its first phase it stays even
        if its candidate drops out of the feasible set meanwhile (a geometric precondition
        evaluated for the hand's current pose). Right after an activity that leaves the hand
        empty completes, none engages until the hand has moved :data:`REENGAGE_DISTANCE` away:
        the hand that just let go of the bottle, still at its grasp, must not take it again.
        """
        candidates = self.ranking.candidates(self.ee[:3, 3])
        held = self.sim.bound
        motion = Motion(self.ee, commanded, held, self.view.pose(held) if held is not None else None)
        belief = self.belief = self.posterior.update(candidates, motion, dt)
        selected = self.arbiter.update(belief)
        active = self.active
        if active is not None and active.runner.phase > 0:
            runner = active.runner
            elsewhere = selected is not None and key_of(selected) != key_of(active.action)
            free = not runner.latched and not runner.pending
            turned_away = free and (
                # first phase: the selection moved off it (to another activity that can engage
                # now, or to none) — the user cancels by heading elsewhere;
                (runner.phase == 1
                 and any(key_of(c.action) == key_of(active.action) for c in candidates)
                 and (selected is None or (elsewhere and self._can_engage(selected))))
                # later phases, nothing done yet: only a confident switch (the posterior at
                # the arbiter's ``full``) to an activity that can engage — the hand passed over
                # the bowl's rim on its way to the bottle. Not at ``engage``: with the bowl
                # right behind the bottle the posterior crosses 0.6 to and fro on the way in,
                # and each cancelled fixture turned the hand (it knocked the bottle over).
                or (runner.phase > 1 and elsewhere and selected is not None
                    and belief.probability(selected) >= self.arbiter.params.full
                    and self._can_engage(selected)))
            if not turned_away:
                self.arbiter.keep(active.action)
                return candidates
            events.append({"kind": "activity_cancelled", "t": self.t, "action": str(active.action),
                           "reason": "posterior"})
            self._runners.pop(active.action, None)
            self.active = None
        if self._rest_point is not None:
            if float(np.linalg.norm(self.ee[:3, 3] - self._rest_point)) < REENGAGE_DISTANCE:
                self.active = None
                return candidates
            self._rest_point = None
        chosen = self._runner_for(self._engageable(selected, belief, candidates)) \
            if selected is not None else None
        if chosen is not None and (self.active is None or chosen.action != self.active.action):
            events.append({"kind": "candidate", "t": self.t, "action": str(chosen.action),
                           "p": round(belief.probability(chosen.action), 4)})
        self.active = chosen
        return candidates

    def _can_engage(self, action: GroundAction | None) -> bool:
        return action is not None and self._runner_for(action).runner.ready()

    def _puts_down(self, action: GroundAction, held: str | None) -> bool:
        """Whether ``action`` puts down what the hand holds (its activity's subject is the held
        object and it ends in a release): lowering a held wiper onto the table may be taken
        for wiping the window next to it by the command history, but a put-down that can
        engage — the object 8 cm above a support — is what the hand is doing."""
        return self._uses(action, held) and self._runner_for(action).runner.releases()

    def _may_let_go(self, action: GroundAction, candidates: list[Candidate]) -> bool:
        """Whether the active put-down may let go of the held object now: at full confidence
        (the arbiter's ``full``, where the blend reaches full strength), or when no other use of
        the held object could engage here — a release is a discrete step, not to be taken at
        half strength, and undoing it is a new pick.

        Thesis 6.2.2's ambiguity ends at the table: the sponge comes down to it whether the user
        means to wipe it or put the sponge down, and the history tells them apart only once the
        sponge is on it (pressing on, or moving along it). Another activity of the held object
        that could engage right here (wiping this table) is such a rival; one that could not
        (wiping the window the hand is not at) is not, and does not hold the release.
        """
        if self.belief.probability(action) >= self.arbiter.params.full:
            return True
        held = self.sim.bound
        key = key_of(action)
        return not any(key_of(c.action) != key and self._uses(c.action, held) and self._can_engage(c.action)
                       for c in candidates[:CANDIDATES_TRIED])

    def _uses(self, action: GroundAction, held: str | None) -> bool:
        """Whether ``action``'s activity has the held object as its subject."""
        if held is None:
            return False
        runner = self._runner_for(action).runner
        return runner.activity is not None and runner.bindings.get(runner.activity.subject) == held

    def _engageable(self, selected: GroundAction, belief: Belief,
                    candidates: list[Candidate]) -> GroundAction:
        """The selected action, or — when it cannot engage now and another plausible one
        (probability at least the arbiter's ``release``) *with the same focus* can — the most
        probable of those.

        Thesis 6.2.2's ambiguity: a wiper lowered onto the table may mean "wipe the table" or
        "put it down", and the command history cannot tell them apart on the way down (both
        head for the table). Place engages 8 cm above the surface, wipe only in contact: the
        activity that can act now is served, as the thesis's closest-feasible rule would, and
        it lets go of nothing until the posterior is sure (:meth:`_may_let_go`). Only
        for the same focus: another object's activity that can engage is not what the user is
        heading for (the bottle within reach while they head for the cup behind it) — serving
        it would bring back the closest-object rule's mistake the posterior is there to avoid —
        and for putting the held object down (:meth:`_puts_down`).
        """
        if self._can_engage(selected):
            return selected
        key = key_of(selected)
        focus = next((c.focus for c in candidates if key_of(c.action) == key), None)
        floor = self.arbiter.params.release
        held = self.sim.bound
        plausible = sorted((c for c in candidates[:CANDIDATES_TRIED]
                            if (c.focus == focus or self._puts_down(c.action, held))
                            and belief.probability(c.action) >= floor),
                           key=lambda c: -belief.probability(c.action))
        for candidate in plausible:
            if self._can_engage(candidate.action):
                self.arbiter.keep(candidate.action)
                return candidate.action
        return selected

    def _blend(self, commanded: Array, result: StepResult) -> Array:
        """The activity's frame blended into the user's by the confidence (arbitration): only in
        an unlatched first phase that holds no motion for a skill; full strength otherwise."""
        assert self.active is not None
        runner = self.active.runner
        if result.phase == 0:
            return result.frame
        alpha = 1.0
        if result.phase == 1 and not runner.latched and not result.skills and not runner.pending:
            p = self.belief.probability(self.active.action)
            if p > 0.0:  # an engaged candidate gone from the feasible set keeps full strength
                alpha = self.arbiter.strength(p)
        self.assistance = alpha
        return blend(commanded, result.frame, alpha) if alpha < 1.0 else result.frame

    def _runner_for(self, action: GroundAction) -> _Active:
        active = self._runners.get(action)
        if active is None or active.runner.cancelled or active.runner.done:
            activity = activity_for(self.kb, action.name, action.args)
            bindings = bind_parameters(action)
            active = _Active(action, ActivityRunner(activity, bindings, self.context), bindings)
            self._runners[action] = active
        return active

    def _limit_frame(self, target: Array, dt: float, events: list[dict[str, Any]]) -> Array:
        """The frame to move to this step: ``target`` moved back along its screw motion from the
        hand until the hand's speed limits hold (:func:`~care_kb.control.safety.limit_frame_speed`:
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
        step after it ask for the same one (and the IK's own answer is known already)."""
        memo = self._fk_memo
        if memo is not None and np.array_equal(memo[0], q):
            return memo[1]
        ee = self.kin.fk(q)
        self._fk_memo = (q, ee)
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
        the arm brakes to a stop and the safety layer holds)."""
        if bool((np.abs(target - self.ee) <= 1e-12 + 1e-5 * np.abs(self.ee)).all()):
            self._stop(dt, events, reason="")  # already there: whatever still moves brakes
            return True
        result = self.kin.ik(target, seed=self.q, restarts=False)
        close_enough = (result.position_error <= IK_ACCEPT_POSITION
                        and result.rotation_error <= IK_ACCEPT_ROTATION)
        self._fk_memo = (result.q, self.kin.fk_reached(result.q, result))
        step = limit_joint_step(self.q, self.qd, result.q, dt, self.joint_limits,
                                accept=self._hand_speed_ok(dt))
        ee_new = self._fk(step.q)
        if not result.success and close_enough and not self._stalled(target, ee_new):
            events.append({"kind": "ik_approximate", "t": self.t,
                           "position_error": float(result.position_error)})
        elif not result.success:
            if hold:
                self.command_filter.hold(self.t, "ik_failure")
                self._stop(dt, events, reason="")
            events.append({"kind": "ik_failure", "t": self.t, "message": result.message,
                           "position_error": float(result.position_error)})
            return False
        self._execute(step, ee_new, dt, events)
        return True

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
        pressed = [] if braking else self._pressing(contacts)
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
        for name in contacts.touched:  # where each touched object was when the touch began
            start = self._touch_started.get(name)
            self._touch_started[name] = (start[0] if start else self.sim.object_pose(name), self.t)
        self._touch_started = {n: v for n, v in self._touch_started.items()
                               if self.t - v[1] <= TOUCH_MEMORY}
        events += [e.to_dict() for e in self.frame_filter.report_limits(self.t, step.bound, JOINT_LIMITS)]
        self.q = step.q
        self.qd = step.velocity
        self.ee = ee_new

    def _contacts_now(self, step: JointStep, ee_new: Array, dt: float) -> Contacts:
        """The contacts one step further at the same joint velocity (the arm is put there for
        the check, then back at ``step``): a stop from here brakes within about that much, so
        what it would press into it must not start moving to — a 10 Hz loop moves the hand
        2 cm a step. Only when something is that near at all (the hand's chord and its turn
        over the fingers' reach bound how far any link moves in a step)."""
        v, w = step_speeds(self.ee, ee_new, 1.0)
        if not self.contacts.near(self.sim.bound, v + w * LINK_REACH + NEAR_MARGIN):
            return Contacts({}, {})
        ahead = np.clip(step.q + np.asarray(step.velocity) * dt, self.kin.robot.lower, self.kin.robot.upper)
        self.sim.set_joint_targets(ahead)
        contacts = self.contacts.depths(self._may_touch(), self.sim.bound, self._graspable)
        self.sim.set_joint_targets(step.q)
        return contacts

    def _pressing(self, contacts: Contacts) -> list[str]:
        """What this step presses into further than the step before did: a link into what the
        hand may not touch, the held object into a support, or the hand pushing a graspable
        object on when it has already moved it :data:`PUSH_LIMIT` from where the touch began."""
        before = self._contacts
        pressed = deeper(before.pressed, contacts.pressed)
        for name, depth in contacts.touched.items():
            if depth <= before.touched.get(name, 0.0):
                continue  # not pushing on (at most sliding along it, or backing off)
            began = self._touch_started.get(name)
            start = began[0] if began is not None else None
            now = self.sim.object_pose(name)
            if contacts.touched[name] > PRESS_LIMIT or (start is not None and (
                    float(np.linalg.norm(now[:3, 3] - start[:3, 3])) > PUSH_LIMIT
                    or rotation_angle(now, start) > PUSH_TILT)):
                pressed.append(name)
        return sorted(set(pressed))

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

    # ------------------------------------------------------------------- skills
    def _run_skills(self, result: StepResult, events: list[dict[str, Any]]) -> None:
        assert self.active is not None
        for skill in result.skills:
            if skill.kind == "bind" and skill.object is not None:
                self.sim.bind(skill.object)
            elif skill.kind == "release":
                self.sim.release()
            events.append({"kind": "skill", "t": self.t, "skill": str(skill)})
            self.active.runner.skill_done(skill)

    def _finish(self, result: StepResult, events: list[dict[str, Any]]) -> None:
        assert self.active is not None
        action = self.active.action
        if result.done:
            self.sim.read_back()
            self._last_read_back = self.t
            apply_effects(self.kb, action)
            self.completed.append(str(action))
            events.append({"kind": "activity_done", "t": self.t, "action": str(action)})
            self.active = None
            self._runners.clear()  # the world changed: the candidates are new
            self.arbiter.reset()
            if self.sim.bound is None:  # the hand just let go: do not take it again at once
                self._rest_point = self.ee[:3, 3].copy()
        elif result.cancelled:
            events.append({"kind": "activity_cancelled", "t": self.t, "action": str(action)})
            self._runners.pop(action, None)
            self.active = None

    # -------------------------------------------------------------- direct mode
    def _direct_grip(self, grip: bool, events: list[dict[str, Any]]) -> None:
        """The baseline's grasp button (:mod:`care_kb.control.direct`)."""
        action = direct_grip(self.kb, self.sim, self.engine, self.ee, grip)
        if action is not None:
            self.completed.append(action)
            events.append({"kind": "activity_done", "t": self.t, "action": action})

    # ------------------------------------------------------------------- report
    def _report(self, u: Array, commanded: Array, candidates: list[Candidate],
                result: StepResult | None, events: list[dict[str, Any]]) -> StepReport:
        active = self.active
        return StepReport(
            t=self.t,
            mode=self.mode,
            command=np.asarray(u, dtype=float),
            commanded=commanded,
            ee_pose=self.ee.copy(),
            q=self.q.copy(),
            activity=str(active.action) if active else (events_action(events)),
            bindings=dict(active.bindings) if active else {},
            phase=result.phase if result is not None else 0,
            phase_label=result.label if result is not None else "",
            candidates=tuple(CandidateReport(str(c.action), float(c.distance))
                             for c in candidates[:TOP_CANDIDATES]),
            events=tuple(events),
            held=self.sim.bound,
            posterior=tuple(IntentionReport(str(a), p) for a, p in self.belief.items(TOP_CANDIDATES))
            if self.mode == "shared" else (),
            assistance=self.assistance,
        )


def events_action(events: list[dict[str, Any]]) -> str | None:
    """The action an activity_done event of this step names (the report still shows it)."""
    for event in events:
        if event.get("kind") == "activity_done":
            return str(event["action"])
    return None
