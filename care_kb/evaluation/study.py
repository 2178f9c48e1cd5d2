"""The study: every task × mode × trial, in worker processes, reproducible for a seed.

    config = StudyConfig(tasks=("pour", "wipe"), modes=("shared", "direct"), trials=20, seed=0)
    results = run_study(config)            # list of TrialResult, in (task, mode, index) order
    rows = summarize(results)              # care_kb.evaluation.metrics

Trial ``i`` of a study with seed ``s`` has trial seed ``s·1000 + i`` for every task and mode:
the placement (``placements.placement_for``), the operator's noise and the session's seed
all come from it, so shared and direct mode are compared on the very same scenes with the
very same person, and any one trial can be re-run alone (``run_trial``). Trials run in
``workers`` processes (``spawn``: each builds its own simulator); results are collected and
put back in order, so they do not depend on the number of workers.

Besides the simulated tasks, :data:`EXTRA_STUDIES` names studies of another kind run by
their own module (``--tasks inference``: the inference-accuracy study of issue 8 lives in
``care_kb/evaluation/inference.py``); see :class:`ExtraStudy`.
"""

from __future__ import annotations

import importlib
import os
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

from care_kb.errors import UserError
from care_kb.progress import Progress

from .backends import run_local, run_ray
from .operator import OperatorModel, default_operator
from .placement_conditions import DEFAULT_SET
from .placements import placement_for, placement_set_named
from .protocol import seed_set
from .sweep import Point, condition, operator_overrides
from .trial import TrialKey, TrialResult, TrialSpec, run_trial

TASKS: tuple[str, ...] = ("pour", "wipe", "drawer", "pick-place")
"""The simulated tasks, in report order (the thesis's three, then pick-and-place)."""
MODES: tuple[str, ...] = ("shared", "direct")
TIME_LIMITS: dict[str, float] = {"pour": 90.0, "wipe": 120.0, "drawer": 40.0, "pick-place": 40.0}
"""Simulated seconds a trial may take before it counts as failed: about twice the longest
successful direct-mode trial of the default operator (the slower mode) in a 20-trial study."""
DEFAULT_TRIALS = 20
MAX_TRIALS = 1000
"""Trials per task and mode: trial seeds are ``seed·1000 + index``."""
EXTRA_STUDIES: dict[str, str] = {"inference": "care_kb.evaluation.inference"}
"""Studies that are not simulated task trials, by ``--tasks`` name → the module that runs
them (it exposes ``run(config) -> ExtraResult``)."""
QUICK_TASKS: tuple[str, ...] = ("drawer", "pick-place")
QUICK_TIME_LIMIT = 45.0
GOAL_WORLD = "pouring"
"""The world of ``--goal`` trials when ``--world`` names none."""
GOAL_SECONDS_PER_ACTION = 30.0
"""A goal trial's time limit: this many simulated seconds per action of the person's plan
(and one more for the hand's retreat), at least :data:`GOAL_MIN_SECONDS`: about twice what a
careful person's shared-mode pick or pour takes."""
GOAL_MIN_SECONDS = 60.0
EXPECTED_WALL: dict[str, float] = {"wipe": 4.0, "pour": 3.0, "pick-place": 1.5, "drawer": 1.0}
"""Relative cost of a trial, to start the longest first (it only balances the workers)."""


@dataclass(frozen=True)
class StudyConfig:
    tasks: tuple[str, ...] = TASKS
    modes: tuple[str, ...] = MODES
    trials: int = DEFAULT_TRIALS
    seed: int = 0
    operators: tuple[OperatorModel, ...] = field(default_factory=lambda: (default_operator(),))
    time_limits: dict[str, float] = field(default_factory=lambda: dict(TIME_LIMITS))
    workers: int = 2
    quick: bool = False
    placements: str = DEFAULT_SET
    """The placement set (``placement_conditions``: standard, wide, all)."""
    backend: str = "local"
    """Where the trials run (:mod:`.backends`: ``local`` processes or ``ray``)."""
    address: str | None = None
    """A Ray cluster to join (None: Ray on this machine)."""
    sweep: tuple[Point, ...] = ()
    """The grid of a ``--sweep`` file (:mod:`.sweep`): every trial at every point."""
    goals: tuple[str, ...] = ()
    """``--goal`` trials (:mod:`.goal_trials`): PDDL goals, each also a name in ``tasks``."""
    world: str = GOAL_WORLD
    """The world of the goal trials: a built-in scene or a world file (``--world``)."""
    hypotheses: tuple[str, ...] = ()
    """Goal hypotheses every trial's session recognizes (``--goals FILE``; empty: none)."""

    @property
    def operator(self) -> OperatorModel:
        """The first operator family (the only one, unless several were asked for)."""
        return self.operators[0]

    @property
    def simulated_tasks(self) -> tuple[str, ...]:
        return tuple(t for t in self.tasks if t not in EXTRA_STUDIES)

    @property
    def extra_studies(self) -> tuple[str, ...]:
        return tuple(t for t in self.tasks if t in EXTRA_STUDIES)

    def to_dict(self) -> dict[str, Any]:
        return {
            "tasks": list(self.tasks),
            "modes": list(self.modes),
            "trials": self.trials,
            "seed": self.seed,
            "seed_set": seed_set(self.seed),
            "placements": self.placements,
            "operator": self.operator.to_dict(),
            "operators": [op.to_dict() for op in self.operators],
            "time_limits": dict(self.time_limits),
            "workers": self.workers,
            "backend": self.backend,
            "quick": self.quick,
            "trial_seeds": f"{self.seed}*1000 + index",
            "sweep": [[list(kv) for kv in point] for point in self.sweep],
            "goals": list(self.goals),
            "world": self.world,
            "hypotheses": list(self.hypotheses),
        }


def quick_config(config: StudyConfig, tasks_given: bool = False) -> StudyConfig:
    """``--quick``: one trial each and a short time limit, of two short tasks unless the
    tasks were named (``tasks_given``) — the test suite's study."""
    tasks = config.tasks if tasks_given else QUICK_TASKS
    limits = {t: min(QUICK_TIME_LIMIT, limit) for t, limit in config.time_limits.items()}
    return replace(config, tasks=tasks, trials=1, quick=True, time_limits=limits)


def parse_list(text: str, valid: Sequence[str], what: str) -> tuple[str, ...]:
    """``a,b`` → ``("a", "b")``, each checked against ``valid``; duplicates dropped."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise UserError(f"--{what}: expected a comma-separated list of: {', '.join(valid)}")
    bad = [t for t in items if t not in valid]
    if bad:
        raise UserError(
            f"--{what}: unknown {', '.join(repr(b) for b in bad)}; expected among: {', '.join(valid)}"
        )
    return tuple(dict.fromkeys(items))


def goal_time_limit(world: str, goal: str) -> float:
    """The time limit of ``goal``'s trials (:data:`GOAL_SECONDS_PER_ACTION`), planning it in
    ``world`` now: a goal with no plan, or that the judge cannot read, fails before any trial."""
    from care_kb.control.goal_task import goal_plan

    from .goal_judge import goal_judge
    from .goal_trials import open_world

    kb, _ = open_world(world)
    literals, steps = goal_plan(kb, goal)
    goal_judge(kb, literals, steps)
    return max(GOAL_MIN_SECONDS, GOAL_SECONDS_PER_ACTION * (len(steps) + 1))


def trial_seed(seed: int, index: int) -> int:
    return seed * MAX_TRIALS + index


def trial_specs(config: StudyConfig) -> list[TrialSpec]:
    """Every trial of the study, in report order: per operator family, the same trial seeds
    (the same placements), each family's person drawn from the trial seed."""
    if not 1 <= config.trials <= MAX_TRIALS:
        raise UserError(f"--trials: expected 1..{MAX_TRIALS}, got {config.trials}")
    seed_set(config.seed)  # refuses a seed of neither set
    placement_set_named(config.placements)
    for point in config.sweep:
        wanted = condition(point)
        for task in config.simulated_tasks:
            if wanted is not None:
                placement_for(task, 0, wanted)  # a condition the task has no such placement for: refused
    return [
        TrialSpec(
            task,
            mode,
            i,
            trial_seed(config.seed, i),
            config.time_limits[task],
            replace(op.draw(trial_seed(config.seed, i)), **operator_overrides(point)),
            record_path=True,
            family=op.name,
            placements=config.placements,
            point=point,
            goal=task if task in config.goals else "",
            world=config.world if task in config.goals else "",
            hypotheses=config.hypotheses,
        )
        for point in (config.sweep or ((),))
        for op in config.operators
        for task in config.simulated_tasks
        for mode in config.modes
        for i in range(config.trials)
    ]


def _run_safely(spec: TrialSpec) -> TrialResult | tuple[TrialSpec, str]:
    """A trial, or its spec and the error's traceback (one broken trial must not sink a study)."""
    try:
        return run_trial(spec)
    except Exception:
        return spec, traceback.format_exc()


class TrialError(RuntimeError):
    """A trial raised: a bug, not a failed task (failed tasks are results)."""


class Record(Protocol):
    """Where each finished trial goes the moment it ends (:class:`~care_kb.evaluation.journal.Journal`)."""

    def pending(self, key: TrialKey) -> bool: ...
    def append(self, result: TrialResult) -> None: ...
    @property
    def done(self) -> dict[TrialKey, TrialResult]: ...


def expected_cost(spec: TrialSpec) -> float:
    """A trial's expected wall time, in relative units: to start the longest first and to
    weigh the progress's time to go."""
    return EXPECTED_WALL.get(spec.task, 1.0) * spec.time_limit


def _cell(config: StudyConfig, r: TrialResult) -> str:
    """The group a trial's success counts in, in the progress: its task and mode (and family)."""
    return f"{r.operator} {r.task} {r.mode}" if len(config.operators) > 1 else f"{r.task} {r.mode}"


def _progress_label(r: TrialResult) -> str:
    verdict = f"success {r.seconds:.1f} s" if r.success else f"failed ({r.seconds:.0f} s)"
    return (f"{r.operator} {r.task} {r.mode} #{r.index} seed {r.seed} ({r.variant}): {verdict}, "
            f"wall {r.wall_seconds:.1f} s")


def _start_progress(progress: Progress, config: StudyConfig, cost: dict[TrialKey, float],
                    done: Sequence[TrialResult]) -> None:
    groups: dict[str, tuple[int, int]] = {}
    for r in done:
        wins, n = groups.get(_cell(config, r), (0, 0))
        groups[_cell(config, r)] = (wins + r.success, n + 1)
    progress.start("eval", len(cost), done=len(done), succeeded=sum(r.success for r in done),
                   work=sum(cost.values()), done_work=sum(cost[r.key] for r in done), groups=groups)


def run_study(config: StudyConfig, progress: Progress | None = None,
              record: Record | None = None) -> list[TrialResult]:
    """Run every simulated trial of ``config``; results in (task, mode, index) order. With a
    ``record`` (a study's journal), each result goes into it as it ends, and the trials it
    already holds are not run again (``--resume``); ``progress`` is told of each as it ends."""
    specs = trial_specs(config)
    order = {spec.key: i for i, spec in enumerate(specs)}
    todo = [s for s in specs if record is None or record.pending(s.key)]
    # the longest first; then by trial index, so that a sweep's points (and the families and
    # modes) of one trial seed run together: an interrupted sweep leaves whole pairs
    queue = sorted(todo, key=lambda s: (-expected_cost(s), s.index))
    results: list[TrialResult] = [] if record is None else [r for k, r in record.done.items() if k in order]
    errors: list[str] = []
    cost = {s.key: expected_cost(s) for s in specs}
    if progress is not None and specs:
        _start_progress(progress, config, cost, results)

    def collect(out: TrialResult | tuple[TrialSpec, str]) -> None:
        if isinstance(out, TrialResult):
            results.append(out)
            if record is not None:
                record.append(out)
            if progress is not None:
                progress.advance(_progress_label(out), out.success, _cell(config, out), cost[out.key])
        else:
            spec, tb = out
            errors.append(f"{spec.task} {spec.mode} trial {spec.index} (seed {spec.seed}):\n{tb}")
            if progress is not None:  # counted, so that the count and the time to go stay true
                progress.advance(f"{spec.task} {spec.mode} #{spec.index} seed {spec.seed}: raised",
                                 work=cost[spec.key])

    workers = max(1, min(config.workers, len(queue)))
    if queue and config.backend == "ray":
        run_ray(queue, _run_safely, collect, key=lambda s: s.key, lost=lambda s, why: (s, why),
                address=config.address, cpus=config.workers)
    elif queue:
        run_local(queue, _run_safely, collect, workers)
    if errors:
        raise TrialError(f"{len(errors)} trial(s) raised:\n" + "\n".join(errors))
    results.sort(key=lambda r: order[r.key])
    return results


def default_workers() -> int:
    """Two, or fewer if the machine has fewer cores."""
    return max(1, min(2, os.cpu_count() or 1))


# ------------------------------------------------------------------ other studies
@dataclass
class ExtraResult:
    """What a study of another kind gives back: ``rows`` join the summary (each a dict with at
    least ``task``), ``markdown`` is its section of report.md, ``data`` goes into
    results.json under the study's name, ``figures`` maps PNG file names to functions that
    write them (``fn(path)``)."""

    name: str
    rows: list[dict[str, Any]] = field(default_factory=list)
    markdown: str = ""
    data: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, Callable[[Any], None]] = field(default_factory=dict)


class ExtraStudy(Protocol):
    def __call__(self, config: StudyConfig, progress: Progress | None = None) -> ExtraResult: ...


def extra_runner(name: str) -> ExtraStudy:
    """The ``run`` function of the module behind ``--tasks NAME``; a clear error if it is not
    there yet."""
    module_name = EXTRA_STUDIES[name]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name == module_name:
            raise UserError(f"--tasks {name}: the {name} study is not built yet ({module_name})") from None
        raise
    runner: ExtraStudy = module.run
    return runner


def run_extras(config: StudyConfig, progress: Progress | None = None) -> list[ExtraResult]:
    return [extra_runner(name)(config, progress) for name in config.extra_studies]
