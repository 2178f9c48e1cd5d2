"""The per-step shared-autonomy pipeline (docs/architecture.md, "One control step").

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

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from care_kb.activity import activity_for
from care_kb.activity.args import bind_parameters
from care_kb.activity.context import ActivityContext
from care_kb.activity.executor import ActivityRunner, StepResult
from care_kb.control.arbitration import Arbiter, ArbitrationParams, blend
from care_kb.control.candidates import CandidateCache
from care_kb.control.direct import direct_grip
from care_kb.control.motion import IK_ACCEPT_POSITION as IK_ACCEPT_POSITION  # re-exported
from care_kb.control.motion import IK_ACCEPT_ROTATION as IK_ACCEPT_ROTATION  # (evaluation.reach)
from care_kb.control.motion import MotionControl
from care_kb.control.report import CandidateReport, IntentionReport, StepReport
from care_kb.control.safety import SafetyFilter, SafetyLimits
from care_kb.control.worldview import SimWorldView
from care_kb.geometry import apply_twist
from care_kb.inference import Belief, Candidate, IntentionEngine, Motion, PosteriorParams
from care_kb.inference.posterior import key_of
from care_kb.kb import KnowledgeBase
from care_kb.robot import Kinematics
from care_kb.sim.executor import Executor
from care_kb.symbolic import GroundAction, apply_effects

Array = np.ndarray

READ_BACK_PERIOD = 0.1
"""Seconds of simulated time between writes of the simulator's poses into the KB."""
MAX_JOINT_STEP = 0.05
"""The settle loop of :mod:`care_kb.evaluation.reach` moves each joint at most this far (rad)
a step; the controller's own bound is the URDF's joint limits (:mod:`care_kb.robot.limits`)."""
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


class Controller(MotionControl):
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
        self._init_motion(kb, sim, kinematics)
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
        self.sim.advance(dt)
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
            # the effects the world shows (on, filled, empty) come from the read-back, in the
            # same transaction: a pour that poured nothing leaves the bowl empty
            with self.kb.transaction():
                apply_effects(self.kb, action, skip_observed=True)
                self.sim.read_back()
            self._last_read_back = self.t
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
