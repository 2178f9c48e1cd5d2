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
from collections.abc import Callable
from typing import Any

import numpy as np

from care_kb.activity.context import ActivityContext
from care_kb.activity.executor import StepResult
from care_kb.control.arbitration import ArbitrationParams, blend
from care_kb.control.candidates import CandidateCache
from care_kb.control.direct import direct_grip
from care_kb.control.engagement import PROBE_PERIOD, Active, Engagement
from care_kb.control.motion import IK_ACCEPT_POSITION as IK_ACCEPT_POSITION  # re-exported
from care_kb.control.motion import IK_ACCEPT_ROTATION as IK_ACCEPT_ROTATION  # (evaluation.reach)
from care_kb.control.motion import MotionControl
from care_kb.control.report import CandidateReport, IntentionReport, StepReport
from care_kb.control.safety import SafetyFilter, SafetyLimits
from care_kb.control.worldview import SimWorldView
from care_kb.geometry import apply_twist
from care_kb.inference import Belief, Candidate, IntentionEngine, Motion, PosteriorParams
from care_kb.inference.posterior import IntentionPosterior
from care_kb.kb import KnowledgeBase
from care_kb.kb.commits import BackgroundCommits, Outcome, Prepared, describe
from care_kb.robot import Kinematics
from care_kb.sim.executor import Executor
from care_kb.symbolic import GroundAction, apply_effects

Array = np.ndarray

READ_BACK_PERIOD = 0.1
"""Seconds of simulated time between writes of the simulator's poses into the KB."""
COMMIT_LATENCY = 0.05
"""Simulated seconds from handing a KB transaction to the writer beside the loop to its commit
(:mod:`care_kb.kb.commits`): at 100–500 Hz, 5–25 periods for a ~10 ms validation, so a
real-time loop never waits for it; a person does not see 50 ms of the KB's lag."""
MAX_JOINT_STEP = 0.05
"""The settle loop of :mod:`care_kb.evaluation.reach` moves each joint at most this far (rad)
a step; the controller's own bound is the URDF's joint limits (:mod:`care_kb.robot.limits`)."""
TOP_CANDIDATES = 3
"""How many ranked candidates (and posterior entries) a step report carries."""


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
        self.commits = BackgroundCommits(kb, latency=COMMIT_LATENCY)
        self.view = SimWorldView(sim)
        self.ranking = CandidateCache(engine)
        self.context = ActivityContext(self.view, kb)
        self.q = sim.joint_positions()
        self.ee = self.kin.fk(self.q)
        self.t = 0.0
        self.engagement = Engagement(kb, self.context, engine, lambda: sim.bound,
                                     posterior=posterior, arbitration=arbitration)
        if mode == "shared":  # what an activity's first step would compute, paid now
            self.engagement.prepare(sorted(engine.graph.paths, key=str))
        self.assistance = 0.0
        self._last_probe = 0.0
        self._last_read_back = 0.0
        self.completed: list[str] = []
        self.timings: dict[str, float] = {}
        """Seconds spent in each stage of the last step (benchmarks/step.py reports them), wall
        clock; ``pipeline_cpu`` is the pipeline's CPU time in this thread, which time spent
        preempted on a shared machine does not inflate."""

    @property
    def active(self) -> Active | None:
        """The candidate the assistance serves now (engaged once its runner's phase is > 0)."""
        return self.engagement.active

    @property
    def posterior(self) -> IntentionPosterior:
        return self.engagement.posterior

    @property
    def belief(self) -> Belief:
        return self.engagement.belief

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
                        commanded, self.ee,
                        lambda index: self.engagement.may_enter(active.action, index, candidates), now=self.t)
                    target = self._blend(commanded, result)
        else:
            target = commanded
        t3 = clock()
        suspended = result is not None and not self._resumes(target, events)
        autonomous = self._autonomous_segment(None if suspended else result, events)
        if self.command_filter.idle and not autonomous:
            self._stop(dt, events)  # a zero command moves nothing: the arm brakes to rest
        elif suspended:
            self._yield_to_user(commanded, dt, events)
        else:
            target = self._limit_frame(target, dt, events)
            if not self._move_to(target, dt, events, hold=result is None) and result is not None:
                self._yield_to_user(commanded, dt, events)
                if result.phase > 0 and self._out_of_reach(target, events) and self.active is None:
                    result = None  # yielded and cancelled: nothing of it runs this step
            elif result is not None and result.phase > 0 and not self.reach_limited:
                self.engagement.reach.clear()  # reached (part of the way: the watch runs on)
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
        self._write_kb(events)
        t6, c6 = clock(), cpu()
        self.timings = {"inference": t2 - t1, "constraints": t3 - t2, "safety_ik": t4 - t3,
                        "physics": t5 - t4, "kb": t6 - t5, "pipeline": (t4 - t0) + (t6 - t5),
                        "total": t6 - t0, "pipeline_cpu": (c4 - c0) + (c6 - c5)}
        return self._report(u, commanded, candidates, result, events)

    def _choose(self, events: list[dict[str, Any]], commanded: Array, dt: float) -> list[Candidate]:
        """The feasible candidates, ranked by the distance to their focus (a
        :class:`~care_kb.control.candidates.CandidateCache`: recomputed only when the KB or the
        reference point changed), and the one the assistance serves
        (:meth:`~care_kb.control.engagement.Engagement.choose`)."""
        candidates = self.ranking.candidates(self.ee[:3, 3])
        if self.commits.pending("effects"):
            return candidates  # a completion's facts are not in the KB yet: engage nothing
        held = self.sim.bound
        motion = Motion(self.ee, commanded, held, self.view.pose(held) if held is not None else None)
        self.engagement.choose(candidates, motion, self.ee, self.t, dt, events)
        return candidates

    def _blend(self, commanded: Array, result: StepResult) -> Array:
        """The activity's frame blended into the user's by the confidence (arbitration)."""
        if result.phase == 0:
            return result.frame
        alpha = self.assistance = self.engagement.strength(result)
        return blend(commanded, result.frame, alpha) if alpha < 1.0 else result.frame

    # -------------------------------------------------------------------- reach
    def _out_of_reach(self, target: Array, events: list[dict[str, Any]]) -> bool:
        """The activity's frame was not reached this step; once that has lasted
        :data:`~care_kb.control.engagement.OUT_OF_REACH_AFTER`, say so once and yield (True)."""
        if self.active is None or not self.engagement.reach.failed(self.t):
            return False
        frame = self.engagement.out_of_reach(self.ee, self.t)
        events.append({"kind": "out_of_reach", "t": self.t, "frame": frame,
                       "position": [round(float(v), 4) for v in target[:3, 3]],
                       "suspended": self.engagement.suspended is not None})
        self._last_probe = self.t
        return True

    def _resumes(self, target: Array, events: list[dict[str, Any]]) -> bool:
        """Whether the active activity's constraints move the hand this step: always, unless
        it is suspended for reach — then its frame is tried (one silent IK solve) every
        :data:`~care_kb.control.engagement.PROBE_PERIOD`, and it resumes once reachable."""
        if self.engagement.suspended is None:
            return True
        if self.t - self._last_probe < PROBE_PERIOD:
            return False
        self._last_probe = self.t
        if not self.kin.ik(target, seed=self.q, restarts=False).success:
            return False
        events.append({"kind": "reach_regained", "t": self.t, "frame": self.engagement.suspended})
        self.engagement.resumed()
        return True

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
            self.commits.submit("effects", self._world_job(action))
            self.completed.append(str(action))
            events.append({"kind": "activity_done", "t": self.t, "action": str(action)})
            self.engagement.completed(self.ee)
        elif result.cancelled:
            events.append({"kind": "activity_cancelled", "t": self.t, "action": str(action)})
            self.engagement.cancelled(action, self.t)

    # ----------------------------------------------------------------------- KB
    def _write_kb(self, events: list[dict[str, Any]]) -> None:
        """Hand the read-back to the writer beside the loop every :data:`READ_BACK_PERIOD`, and
        take in what it committed: the simulator learns which observed facts are in the KB; a
        refused transaction is a ``kb_rejected`` event."""
        if self.t - self._last_read_back >= READ_BACK_PERIOD and not self.commits.pending("read_back"):
            self.commits.submit("read_back", self._world_job(None))
            self._last_read_back = self.t
        for outcome in self.commits.pump(self.t):
            self._take_in(outcome, events)

    def _take_in(self, outcome: Outcome, events: list[dict[str, Any]]) -> None:
        if outcome.committed:
            self.sim.committed(outcome.tag)
        else:
            events.append({"t": self.t, **describe(outcome)})

    def _world_job(self, action: GroundAction | None) -> Callable[[], Prepared]:
        """What the world shows when the job is dispatched (observed on the loop), with the
        action's PDDL effects: the effects the world shows (on, filled, empty) come from the
        observation, so a pour that poured nothing leaves the bowl empty."""
        def prepare() -> Prepared:
            update = self.sim.observe()

            def job(kb: KnowledgeBase) -> None:
                if action is not None:
                    apply_effects(kb, action, skip_observed=True)
                update.write(kb)
            return job, action is not None or update.shapes, update
        return prepare

    def flush(self, events: list[dict[str, Any]] | None = None) -> None:
        """Commit every pending KB transaction now (a caller about to read the KB, closing)."""
        self.commits.flush()
        for outcome in self.commits.pump(self.t):
            self._take_in(outcome, [] if events is None else events)

    def close(self) -> None:
        self.flush()
        self.commits.close()

    # -------------------------------------------------------------- direct mode
    def _direct_grip(self, grip: bool, events: list[dict[str, Any]]) -> None:
        """The baseline's grasp button (:mod:`care_kb.control.direct`); while the last grip's
        facts are not in the KB yet it waits for them (the button is read again next step)."""
        if self.commits.pending("effects"):
            return
        ground = direct_grip(self.kb, self.sim, self.engine, self.ee, grip)
        if ground is not None:
            self.commits.submit("effects", self._world_job(ground))
            action = str(ground)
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
            out_of_reach=self.engagement.yielded if self.mode == "shared" else "",
        )


def events_action(events: list[dict[str, Any]]) -> str | None:
    """The action an activity_done event of this step names (the report still shows it)."""
    for event in events:
        if event.get("kind") == "activity_done":
            return str(event["action"])
    return None
