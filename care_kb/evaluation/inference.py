"""The inference-accuracy study (issue 8): does the command-history posterior name the action
the person means, and sooner than the thesis's closest-object rule?

    care-kb eval --tasks inference [--quick] --json
    result = run(StudyConfig(tasks=("inference",), trials=3))     # an ExtraResult

**Trials.** Per scene a few *intentions* — an action the simulated person means and the
sub-goals that a person meaning it would go through (pick a cup: straight for its grasp; pour
into a cup: the bottle's mouth over it and on; put the sponge down: straight down; wipe the
table: glide down onto it and along). The operator model is
:class:`care_kb.devices.scripted.ScriptedOperator` with each operator family's parameters
(``--operator careful,bci,tremor``: every trial once per family, its person drawn from the
trial seed), its direction noise set to each **noise level** in turn; it is told only its
target and sees only poses. The session runs in shared mode, so the posterior-driven
assistance acts as it would for a person. A trial that starts with the bottle in hand gets it there by
:func:`care_kb.kb.holding.put_in_hand` (15 cm above its spot; the session starts at its grasp).

**The approach** runs from the start until the intended action is done (the object grasped,
the sponge let go; for a pour: until it pours, its second phase — the bottle's mouth over the
cup — after which nothing is left to infer), or any other action completes (a wrong one), or
the operator has finished its sub-goals (the wiping stroke), or the time limit. At every
step both rules name a candidate, from the same :class:`~care_kb.control.report.StepReport`:
the **posterior**'s top (``report.posterior``) and the **closest** feasible candidate
(``report.candidates``, the thesis's ranking, ties by action name), and beside it the fair
baseline, the same rule with ties broken by a random order drawn from the trial's seed
(``closest_seeded``, :mod:`.closest_rule`). Besides the three scenes built to be ambiguous
(:data:`AMBIGUOUS`) the study scores the task scenes ``pouring`` and ``breakfast``, which are
not (:data:`UNAMBIGUOUS`).

**Figures** per operator family, scene and noise level, each a mean over its trials (all
intentions):

* ``posterior_accuracy`` / ``closest_accuracy`` — the fraction of the steps after the first
  25 % of the approach at which the rule names the intended action;
* ``posterior_settling_s`` / ``closest_settling_s`` — the median time from the start until
  the rule names the intended action for good (to the end of the approach); a trial in which
  it never settles counts as the whole approach; ``*_settled`` — the fraction that settled.
  The start includes the operator's reaction delay (0.25 s by default: nothing is commanded
  before it);
* ``assisted_accuracy`` — the stricter figure: the fraction of the same steps at which the
  assistance itself serves the intended action (the arbiter selected it, with hysteresis at
  probability 0.6, or it is engaged), i.e. what the person feels.

**How many.** ``--trials N`` (``StudyConfig.trials``) trials per intention and noise level —
the main study's default, 20, unless given; ``--quick``: one, at noise 0.25. So the default
study is 16 intentions × 3 noise levels × 20 = 960 trials (100 per scene and noise level for
the cups, 40 for the sponge, the pouring scene and breakfast).

Trials are seeded — ``seed·100000 + 1000·k + index`` for the ``k``-th intention (``index`` <
1000, the study's ``MAX_TRIALS``: no two trials share a seed), the same at every noise level
(the same person, noisier) — and run in worker processes like the main study.
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from care_kb.control.report import StepReport
from care_kb.control.session import Session, observe
from care_kb.devices.scripted import OperatorParams, ScriptedOperator
from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.kb.holding import put_in_hand
from care_kb.progress import Progress

from .backends import run_local, run_ray
from .closest_rule import SeededTieBreak
from .inference_intentions import (
    AMBIGUOUS,
    DT,
    INTENTIONS,
    LIFT,
    NOISE_LEVELS,
    QUICK_INTENTIONS,
    QUICK_NOISE_LEVELS,
    SEED_STRIDE,
    SKIP_FRACTION,
    UNAMBIGUOUS,
    Intention,
)
from .inference_summary import markdown, per_intention, summarize
from .study import ExtraResult, StudyConfig

__all__ = ["AMBIGUOUS", "INTENTIONS", "NOISE_LEVELS", "UNAMBIGUOUS", "markdown", "per_intention", "run",
           "specs", "summarize"]

# ------------------------------------------------------------------------------------ trials
@dataclass(frozen=True)
class InferenceSpec:
    scene: str
    intention: str
    noise: float
    index: int
    seed: int
    operator: OperatorParams = field(default_factory=OperatorParams)
    family: str = "careful"
    """The operator family's name (``--operator``): its person, drawn from the trial seed."""

    @property
    def key(self) -> tuple[str, str, str, float, int]:
        return self.family, self.scene, self.intention, self.noise, self.index


@dataclass
class InferenceTrial:
    """One approach: both rules' choice at every step, and the figures derived from them."""

    scene: str
    intention: str
    action: str
    noise: float
    index: int
    seed: int
    seconds: float
    steps: int
    ended: str  # "engaged", "operator", "time"
    posterior_accuracy: float
    closest_accuracy: float
    assisted_accuracy: float
    posterior_settling: float | None
    closest_settling: float | None
    completed: list[str]
    wall_seconds: float
    closest_seeded_accuracy: float = 0.0
    """The closest-object rule with seeded random tie-breaking (:mod:`.closest_rule`)."""
    closest_seeded_settling: float | None = None
    operator: str = "careful"
    """The operator family that ran it."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _intention(scene: str, label: str) -> Intention:
    return next(i for i in INTENTIONS[scene] if i.label == label)


def _session(intention: Intention, seed: int) -> Session:
    kb = KnowledgeBase.from_scene(intention.scene)
    if intention.hold is not None:
        pose = kb.pose(intention.hold)
        pose[2, 3] += LIFT
        put_in_hand(kb, intention.hold, pose)
    return Session(kb, mode="shared", seed=seed, name=intention.scene)


def _approach_over(report: StepReport, intention: Intention) -> bool:
    """The intended activity reached its ``until_phase``, or an action completed, this step."""
    phase = intention.until_phase
    if phase is not None and report.activity == intention.action and report.phase >= phase:
        return True
    return any(e.get("kind") == "activity_done" for e in report.events)


def accuracy(names: Sequence[str], intended: str, skip: float = SKIP_FRACTION) -> float:
    """The fraction of ``names`` (one a step) after the first ``skip`` of them equal to ``intended``."""
    start = math.floor(skip * len(names))
    scored = names[start:]
    return sum(n == intended for n in scored) / len(scored) if scored else 0.0


def settling(names: Sequence[str], times: Sequence[float], intended: str) -> float | None:
    """The time from which ``names`` is ``intended`` to the end (None: not at the end)."""
    if not names or names[-1] != intended:
        return None
    i = len(names) - 1
    while i > 0 and names[i - 1] == intended:
        i -= 1
    return times[i] - DT if i > 0 else 0.0


def run_inference_trial(spec: InferenceSpec) -> InferenceTrial:
    """One approach of one intention at one noise level (a pure function of ``spec``)."""
    wall = time.perf_counter()
    intention = _intention(spec.scene, spec.intention)
    session = _session(intention, spec.seed)
    try:
        params = replace(spec.operator, direction_noise=spec.noise)
        operator = ScriptedOperator(intention.goals(session.world), seed=spec.seed, params=params, dof="xyz")
        posterior: list[str] = []
        closest: list[str] = []
        seeded: list[str] = []
        tiebreak = SeededTieBreak(spec.seed)
        assisted: list[str] = []
        times: list[float] = []
        ended = "time"
        completed: list[str] = []
        while session.t < intention.seconds:
            now = session.t
            operator.observe(observe(session), now)
            report = session.step(operator.read(now), DT)
            times.append(report.t)
            posterior.append(report.posterior[0].action if report.posterior else "")
            closest.append(report.candidates[0].action if report.candidates else "")
            seeded.append(tiebreak.choose(report.candidates))
            assisted.append(report.activity or "")
            completed += [str(e["action"]) for e in report.events if e.get("kind") == "activity_done"]
            if _approach_over(report, intention):
                ended = "engaged"
                break
            if operator.finished:
                ended = "operator"
                break
        seconds = times[-1] if times else 0.0
    finally:
        session.close()
    return InferenceTrial(
        spec.scene, spec.intention, intention.action, spec.noise, spec.index, spec.seed,
        round(seconds, 4), len(times), ended,
        accuracy(posterior, intention.action), accuracy(closest, intention.action),
        accuracy(assisted, intention.action),
        settling(posterior, times, intention.action), settling(closest, times, intention.action),
        completed, round(time.perf_counter() - wall, 3),
        closest_seeded_accuracy=accuracy(seeded, intention.action),
        closest_seeded_settling=settling(seeded, times, intention.action),
        operator=spec.family,
    )


def specs(config: StudyConfig) -> list[InferenceSpec]:
    """Every trial of the study: operator family × scene × intention × noise level × trial;
    each family's trials have the same seeds (the same scenes and noise draws), its person drawn
    from the seed (:meth:`~care_kb.evaluation.operator.OperatorModel.draw`)."""
    trials = 1 if config.quick else config.trials
    if not 1 <= trials <= SEED_STRIDE:
        raise UserError(f"--trials: expected 1..{SEED_STRIDE} for the inference study, got {trials}")
    noises = QUICK_NOISE_LEVELS if config.quick else NOISE_LEVELS
    out = []
    for op in config.operators:
        k = 0  # the intention's number across scenes: trial seeds differ between intentions and
        for scene, intentions in INTENTIONS.items():  # trials, and repeat across noise levels
            for intention in intentions:
                k += 1
                if config.quick and intention.label not in QUICK_INTENTIONS.get(scene, ()):
                    continue
                for noise in noises:
                    for i in range(trials):
                        seed = config.seed * 100 * SEED_STRIDE + SEED_STRIDE * k + i
                        out.append(InferenceSpec(scene, intention.label, noise, i, seed, op.draw(seed),
                                                 family=op.name))
    return out


def _safely(spec: InferenceSpec) -> InferenceTrial | tuple[InferenceSpec, str]:
    try:
        return run_inference_trial(spec)
    except Exception:  # reported with the study, not swallowed
        return spec, traceback.format_exc()


def run_trials(config: StudyConfig, progress: Progress | None = None) -> list[InferenceTrial]:
    """Every trial of the study; ``progress`` counts as a success a trial whose posterior
    settled on the intended action, per noise level."""
    todo = specs(config)
    order = {s.key: i for i, s in enumerate(todo)}
    results: list[InferenceTrial] = []
    errors: list[str] = []
    outs: list[InferenceTrial | tuple[InferenceSpec, str]] = []
    if progress is not None:
        progress.start("inference", len(todo))

    def collect(out: InferenceTrial | tuple[InferenceSpec, str]) -> None:
        outs.append(out)
        if progress is not None and isinstance(out, InferenceTrial):
            named = out.posterior_settling is not None
            progress.advance(f"{out.operator} {out.scene} / {out.intention} noise {out.noise:.2f} "
                             f"#{out.index}: posterior {out.posterior_accuracy:.0%} "
                             f"({'named it' if named else 'did not settle'})",
                             named, f"noise {out.noise:.2f}")
        elif progress is not None and isinstance(out, tuple):  # raised: counted, reported with the study
            spec = out[0]
            progress.advance(f"{spec.scene} / {spec.intention} #{spec.index}: raised")

    if config.backend == "ray":
        run_ray(todo, _safely, collect, key=lambda s: s.key, lost=lambda s, why: (s, why),
                address=config.address, cpus=config.workers)
    else:
        run_local(todo, _safely, collect, max(1, min(config.workers, len(todo))))
    for out in outs:
        if isinstance(out, InferenceTrial):
            results.append(out)
        else:
            spec, tb = out
            errors.append(f"inference {spec.family} {spec.scene} / {spec.intention} noise {spec.noise} "
                          f"trial {spec.index} (seed {spec.seed}):\n{tb}")
    if errors:
        raise RuntimeError(f"{len(errors)} inference trial(s) raised:\n" + "\n".join(errors))
    results.sort(key=lambda r: order[(r.operator, r.scene, r.intention, r.noise, r.index)])
    return results


def run(config: StudyConfig, progress: Progress | None = None) -> ExtraResult:
    """The study's entry point for ``care-kb eval --tasks inference`` (``study.EXTRA_STUDIES``)."""
    wall = time.perf_counter()
    trials = run_trials(config, progress)
    rows = summarize(trials)
    by_intention = per_intention(trials)
    data = {
        "noise_levels": list(QUICK_NOISE_LEVELS if config.quick else NOISE_LEVELS),
        "skip_fraction": SKIP_FRACTION,
        "summary": rows,
        "per_intention": by_intention,
        "trials": [t.to_dict() for t in trials],
        "wall_seconds": round(time.perf_counter() - wall, 2),
    }
    return ExtraResult("inference", rows=rows, markdown=markdown(rows, by_intention), data=data)
