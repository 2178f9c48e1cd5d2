"""One trial of the study: placement → KB → Session → the operator runs the task → metrics.

A trial is a pure function of its :class:`TrialSpec` (task, mode, trial seed, time limit,
operator parameters): the same spec gives the same result in any process, so a study's
results do not depend on how many workers ran it.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from care_kb.control.report import StepReport
from care_kb.control.run import run
from care_kb.control.session import Session
from care_kb.control.tasks import Task, task
from care_kb.devices.scripted import OperatorParams, ScriptedOperator
from care_kb.kb import KnowledgeBase

from .goal_trials import ActionAccuracy, goal_trial
from .operator import OperatorModel, make_operator
from .outcomes import Judge, judge_for
from .placements import apply, placement_for
from .sweep import Point, assistance, condition, label, plan_prior_weight

TrialKey = tuple[str, str, str, int, str]
"""A trial's identity in a study: operator family, task, mode, index, sweep point."""
DT = 0.01
"""Control period (s): the step of ``care_kb.control.run`` and of teleop."""
PATH_EVERY = 10
"""Keep every this many steps of the executed path and the commands (for the figures)."""


@dataclass(frozen=True)
class TrialSpec:
    task: str
    mode: str
    index: int
    seed: int
    time_limit: float
    operator: OperatorParams = field(default_factory=OperatorParams)
    record_path: bool = False
    family: str = "careful"
    """The operator family's name (``operators/NAME.toml``): the report's ``operator`` column."""
    placements: str = "standard"
    """The placement set the trial's condition comes from (``placement_conditions``)."""
    point: Point = ()
    """The sweep's point this trial runs at (:mod:`.sweep`; empty: no sweep)."""
    goal: str = ""
    """A goal trial's PDDL goal (``--goal``; :mod:`.goal_trials`); ``task`` is then its label."""
    world: str = ""
    """A goal trial's world: a built-in scene or a world file."""
    hypotheses: tuple[str, ...] = ()
    """Goal hypotheses the session recognizes (``--goals``; empty: no goal recognition)."""

    @property
    def key(self) -> TrialKey:
        return self.family, self.task, self.mode, self.index, label(self.point)


@dataclass
class TrialResult:
    """Every figure of one trial (``results.json`` keeps one of these per trial)."""

    task: str
    mode: str
    index: int
    seed: int
    variant: str
    placement: dict[str, Any]
    success: bool
    kb_success: bool
    seconds: float
    time_limit: float
    path_length: float
    effort: float
    corrections: int
    ik_failures: int
    safety_holds: int
    completed: list[str]
    subgoals: list[dict[str, Any]]
    judge: dict[str, Any]
    events: dict[str, int]
    wall_seconds: float
    cpu_seconds: float = 0.0
    placements: str = "standard"
    path: dict[str, list[list[float]]] | None = None
    operator: str = "careful"
    """The operator family that ran it."""
    point: str = ""
    """The sweep's point (:func:`.sweep.label`; empty: no sweep) …"""
    sweep: dict[str, Any] = field(default_factory=dict)
    """… and its values by parameter (``operator.direction_noise``: 0.25, …)."""
    inference: dict[str, Any] = field(default_factory=dict)
    """A shared-mode goal trial's action-inference accuracy (``goal_trials.ActionAccuracy``)."""

    @property
    def key(self) -> TrialKey:
        return self.operator, self.task, self.mode, self.index, self.point

    def to_dict(self, with_path: bool = True) -> dict[str, Any]:
        out = asdict(self)
        if not with_path:
            out.pop("path")
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrialResult:
        return cls(**{k: data[k] for k in cls.__dataclass_fields__ if k in data})


def _world(the_task: Task, spec: TrialSpec) -> tuple[KnowledgeBase, dict[str, Any], str]:
    placement = placement_for(spec.task, spec.seed, condition(spec.point), placement_set=spec.placements)
    kb = KnowledgeBase.from_scene(the_task.scene)
    apply(kb, placement)
    return kb, placement.to_dict(), placement.variant


def run_trial(spec: TrialSpec) -> TrialResult:
    """Run one trial to success or its time limit (or until the operator has nothing left)."""
    started, cpu_started = time.perf_counter(), time.process_time()
    accuracy: ActionAccuracy | None = None
    judge: Judge
    if spec.goal:
        built = goal_trial(spec.world, spec.goal, spec.mode, spec.seed, spec.operator, spec.placements)
        kb, placement, variant = built.kb, built.placement, built.variant
        device, judge = built.device, built.judge
        the_task = Task(spec.task, built.scene, f"reach {spec.goal}", lambda _: [], judge)
        person = device
        if isinstance(person, ScriptedOperator) and spec.mode == "shared":
            accuracy = ActionAccuracy(built.truth, lambda: person.current_index)
    else:
        the_task = task(spec.task)
        kb, placement, variant = _world(the_task, spec)
        # The operator and the judge are built from the world before the session exists: they
        # cannot see the controller, only the KB's scene and, during the trial, observations.
        device = make_operator(the_task, spec.mode, kb, OperatorModel(spec.operator), spec.seed)
        judge = judge_for(spec.task, kb)
    judged = Task(the_task.name, the_task.scene, the_task.description, the_task.subgoals, judge)
    command: list[list[float]] = []
    executed: list[list[float]] = []
    steps = 0

    def record(report: StepReport) -> None:
        nonlocal steps
        if steps % PATH_EVERY == 0:
            command.append([round(float(v), 4) for v in report.command[:3]])
            executed.append([round(float(v), 4) for v in report.ee_pose[:3, 3]])
        steps += 1
        if accuracy is not None:
            accuracy(report)

    posterior, arbitration = assistance(spec.point)
    session = Session(kb, mode=spec.mode, seed=spec.seed, name=the_task.scene, posterior=posterior,
                      arbitration=arbitration, goals=spec.hypotheses or None,
                      plan_prior_weight=plan_prior_weight(spec.point))
    try:
        summary = run(session, judged, device, seconds=spec.time_limit, dt=DT,
                      on_step=record if spec.record_path or accuracy is not None else None)
        # a goal trial's own check is its judge (the KB's facts are not written in direct mode)
        kb_success = summary.success if spec.goal else bool(the_task.success(session.world, session.sim))
    finally:
        session.close()
    history = device.history if isinstance(device, ScriptedOperator) else []
    return TrialResult(
        task=spec.task, mode=spec.mode, index=spec.index, seed=spec.seed, variant=variant,
        placement=placement, success=summary.success, kb_success=kb_success,
        seconds=round(judge.done_at if summary.success and judge.done_at is not None else summary.seconds, 3),
        time_limit=spec.time_limit,
        path_length=round(summary.path_length, 4), effort=round(summary.effort, 4),
        corrections=summary.corrections, ik_failures=summary.ik_failures, safety_holds=summary.safety_holds,
        completed=list(summary.completed),
        subgoals=[{"label": h.label, "status": h.status, "ended": round(h.ended, 2)} for h in history],
        judge=judge.details(),
        events=dict(sorted(summary.events.items())),
        wall_seconds=round(time.perf_counter() - started, 2),
        cpu_seconds=round(time.process_time() - cpu_started, 2),
        placements=spec.placements,
        path={"executed": executed, "command": command} if spec.record_path else None,
        operator=spec.family,
        point=label(spec.point),
        sweep=dict(spec.point),
        inference=accuracy.to_dict() if accuracy is not None else {},
    )


def path_arrays(result: TrialResult) -> tuple[np.ndarray, np.ndarray]:
    """A trial's recorded hand positions and the operator's commands there (m/s, after the
    safety filter): N×3 each, every :data:`PATH_EVERY` steps."""
    if not result.path:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.asarray(result.path["executed"], dtype=float), np.asarray(result.path["command"], dtype=float)
