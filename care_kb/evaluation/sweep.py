"""Sweeps: the study run over a grid of operator, assistance and placement parameters.

    care-kb eval --tasks pour --sweep sweep.toml --trials 10 --seed 3

A sweep file names, per section, the values each parameter takes; the study runs every
combination (the grid's *points*), each with all its trials:

    [operator]        # fields of the simulated person (care_kb.devices.scripted.OperatorParams)
    direction_noise = [0.1, 0.25, 0.5]

    [assistance]      # the posterior's (PosteriorParams) and the arbiter's (ArbitrationParams)
    engage = [0.5, 0.6, 0.7]

    [placements]      # placement conditions by name (care_kb.evaluation.placement_conditions)
    condition = ["far-bowl-front", "near-bowl-behind"]

    [goals]           # with --goals: the plan prior's weight (nats; 0: recognition without it)
    plan_prior_weight = [0.0, 1.0]

An operator value replaces that field of every family's person (drawn per trial as usual); an
assistance value goes to the session's controller; a condition fixes the trial's placement
condition (the trial seed still draws the placement within it). Every trial of a point keeps
the seed it has without the sweep, so points differ only by what they sweep. The report gains
a section: success (with its Wilson 95 % interval) and the median time per point, and a
figure per swept parameter (success and time against its values, the other parameters
pooled).
"""

from __future__ import annotations

import functools
import itertools
import math
import statistics
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

from care_kb.control.arbitration import ArbitrationParams
from care_kb.devices.scripted import OperatorParams
from care_kb.errors import UserError
from care_kb.inference.posterior import PosteriorParams

Point = tuple[tuple[str, Any], ...]
"""One combination: ``(("operator.direction_noise", 0.25), ("assistance.engage", 0.6), …)``."""
SECTIONS = ("operator", "assistance", "placements", "goals")
MAX_POINTS = 200


def _known(section: str) -> set[str]:
    if section == "operator":
        return {f.name for f in fields(OperatorParams)}
    if section == "assistance":
        return {f.name for f in fields(PosteriorParams)} | {f.name for f in fields(ArbitrationParams)}
    if section == "goals":
        return {"plan_prior_weight"}
    return {"condition"}


def load_sweep(path: Path) -> tuple[Point, ...]:
    """The grid a sweep file asks for; one clear error for a bad file."""
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise UserError(f"--sweep {path}: cannot read it ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"--sweep {path}: not TOML ({exc})") from None
    axes: list[list[tuple[str, Any]]] = []
    for section, table in data.items():
        if section not in SECTIONS or not isinstance(table, dict):
            raise UserError(f"--sweep {path}: unknown section [{section}]; expected {', '.join(SECTIONS)}")
        for key, values in table.items():
            if key not in _known(section):
                raise UserError(f"--sweep {path}: [{section}] has no parameter {key!r}; expected one of: "
                                f"{', '.join(sorted(_known(section)))}")
            if not isinstance(values, list) or not values:
                raise UserError(f"--sweep {path}: [{section}] {key} must be a non-empty list of values")
            bad = [v for v in values if not _valid(section, v)]
            if bad:
                what = "condition names" if section == "placements" else "finite numbers"
                raise UserError(f"--sweep {path}: [{section}] {key}: expected {what}, got {bad[0]!r}")
            axes.append([(f"{section}.{key}", v) for v in dict.fromkeys(values)])
    if not axes:
        raise UserError(f"--sweep {path}: sweeps nothing (give [operator], [assistance], [placements] "
                        "or [goals])")
    points = tuple(tuple(p) for p in itertools.product(*axes))
    if len(points) > MAX_POINTS:
        raise UserError(f"--sweep {path}: {len(points)} combinations; at most {MAX_POINTS}")
    for point in points:
        plan_prior_weight(point)
        assistance(point)  # an impossible threshold combination is refused before a trial runs
    return points


def _valid(section: str, value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if section == "placements":
        return isinstance(value, str)
    return isinstance(value, int | float) and math.isfinite(value)


def label(point: Point) -> str:
    return ", ".join(f"{k.split('.', 1)[1]}={v}" for k, v in point)


def operator_overrides(point: Point) -> dict[str, float]:
    return {k.split(".", 1)[1]: float(v) for k, v in point if k.startswith("operator.")}


def condition(point: Point) -> str | None:
    return next((str(v) for k, v in point if k == "placements.condition"), None)


def plan_prior_weight(point: Point) -> float:
    """The plan prior's weight a point sets (``goals.PLAN_PRIOR_WEIGHT`` when it sets none)."""
    from care_kb.control.goals import PLAN_PRIOR_WEIGHT

    value = next((float(v) for k, v in point if k == "goals.plan_prior_weight"), PLAN_PRIOR_WEIGHT)
    if value < 0:
        raise UserError(f"--sweep: {label(point)}: plan_prior_weight expected a number >= 0")
    return value


def assistance(point: Point) -> tuple[PosteriorParams | None, ArbitrationParams | None]:
    """The controller's parameters a point sets (None: the defaults)."""
    values = {k.split(".", 1)[1]: float(v) for k, v in point if k.startswith("assistance.")}
    posterior = {k: v for k, v in values.items() if k in {f.name for f in fields(PosteriorParams)}}
    arbitration = {k: v for k, v in values.items() if k in {f.name for f in fields(ArbitrationParams)}}
    try:
        return (PosteriorParams(**posterior) if posterior else None,
                ArbitrationParams(**arbitration) if arbitration else None)
    except UserError as exc:
        raise UserError(f"--sweep: {label(point)}: {exc}") from None


# ------------------------------------------------------------------------------- the report
def section(results: Sequence[Any], points: Sequence[Point]) -> tuple[list[dict[str, Any]], str]:
    """Rows (per point, task and mode: success, Wilson interval, median time) and markdown."""
    from .report import wilson

    rows = []
    for point in points:
        name = label(point)
        for task, mode in dict.fromkeys((r.task, r.mode) for r in results):
            group = [r for r in results if r.point == name and r.task == task and r.mode == mode]
            if not group:
                continue
            wins = sum(r.success for r in group)
            lo, hi = wilson(wins, len(group))
            times = [r.seconds for r in group if r.success]
            rows.append({"point": name, **dict(point), "task": task, "mode": mode, "trials": len(group),
                         "successes": wins, "success_low": round(lo, 4), "success_high": round(hi, 4),
                         "median_s": round(statistics.median(times), 2) if times else None})
    lines = ["## Sweep", "", "Success with its Wilson 95 % interval and the median time of the successful "
             "trials, per point of the sweep's grid (every point's trials have the same seeds).", "",
             "| point | task | mode | success | median (s) |", "|---|---|---|---|---|"]
    for r in rows:
        median = "–" if r["median_s"] is None else f"{r['median_s']:.1f}"
        lines.append(f"| {r['point']} | {r['task']} | {r['mode']} | {r['successes']}/{r['trials']} "
                     f"({r['successes'] / r['trials']:.0%}; {r['success_low']:.0%}–{r['success_high']:.0%}) "
                     f"| {median} |")
    return rows, "\n".join(lines) + "\n"


def report_section(results: Sequence[Any], points: Sequence[Point]) -> Any:
    """The report's sweep section (an :class:`~care_kb.evaluation.study.ExtraResult`): the table
    per point, and a figure per swept parameter (``sweep_NAME.png``)."""
    from .study import ExtraResult

    rows, markdown = section(results, points)
    parameters = list(dict.fromkeys(k for point in points for k, _ in point))
    figures: dict[str, Callable[[Any], None]] = {
        f"sweep_{p.split('.', 1)[1]}.png": functools.partial(figure, results, points, p) for p in parameters}
    # its rows stay out of the study's summary (they split its trials, not add to them)
    return ExtraResult("sweep", markdown=markdown, data={"points": rows}, figures=figures)


def figure(results: Sequence[Any], points: Sequence[Point], parameter: str, path: Path) -> None:
    """Success (with intervals) and median time against one swept parameter's values, the
    other parameters pooled, a line per task and mode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .report import wilson

    values = list(dict.fromkeys(v for p in points for k, v in p if k == parameter))
    key = parameter.split(".", 1)[1]
    fig, (ax_s, ax_t) = plt.subplots(1, 2, figsize=(9, 3.4))
    for task, mode in dict.fromkeys((r.task, r.mode) for r in results):
        rates, lows, highs, medians = [], [], [], []
        for value in values:
            group = [r for r in results
                     if r.task == task and r.mode == mode and r.sweep.get(parameter) == value]
            wins = sum(r.success for r in group)
            lo, hi = wilson(wins, len(group)) if group else (math.nan, math.nan)
            rate = wins / len(group) if group else math.nan
            rates.append(rate)
            lows.append(rate - lo)
            highs.append(hi - rate)
            times = [r.seconds for r in group if r.success]
            medians.append(statistics.median(times) if times else math.nan)
        xs = list(range(len(values)))
        ax_s.errorbar(xs, rates, yerr=[lows, highs], marker="o", capsize=3, label=f"{task} {mode}")
        ax_t.plot(xs, medians, marker="o", label=f"{task} {mode}")
    for ax, what in ((ax_s, "success"), (ax_t, "median time of successes (s)")):
        ax.set_xticks(range(len(values)), [str(v) for v in values])
        ax.set_xlabel(key)
        ax.set_ylabel(what)
    ax_s.set_ylim(-0.05, 1.05)
    ax_s.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
