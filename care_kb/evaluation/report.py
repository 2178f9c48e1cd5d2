"""The study's report in ``--out DIR``: report.md, figures as PNG, results.json.

* ``report.md`` — thesis Table 1 with both modes side by side (success and completion time
  per task), every metric's spread, success per placement condition, and the figures;
* ``times.png`` — box plots of completion times per task and mode (thesis Fig. 34), a panel
  per operator family on one time scale, each trial a point where a box has few;
* ``paths_<task>.png`` — for one trial per task and mode (the first that succeeded, else the
  first), the executed hand path and the operator's commands along it, thesis Figs. 35–38
  (both built in :mod:`.figures`);
* ``results.json`` — the study's configuration, the summary rows and every trial (its
  placement, seed, metrics, sub-goals, what the judge saw; the plotted trials' paths).

The files are written to a temporary name and renamed, so a reader never sees half a file.
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .figures import TASK_TITLES, paths_figure, plotted_trial, times_figure
from .metrics import ALL_TRIALS, LABELS, METRICS, SUCCESS_ONLY
from .protocol import seed_set
from .study import ExtraResult, StudyConfig
from .trial import TrialResult

THESIS_SHARED_SECONDS = {"pour": 51.5, "drawer": 26.5, "wipe": 86.6}
"""Thesis Table 1: average execution times (s) of people with shared autonomy (5.4)."""
def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _fmt(x: float | None, digits: int = 1) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _row(summary: Sequence[dict[str, Any]], task: str, mode: str,
         operator: str | None = None) -> dict[str, Any] | None:
    return next((r for r in summary if r["task"] == task and r["mode"] == mode
                 and operator in (None, r.get("operator"))), None)


def operator_names(results: Sequence[TrialResult]) -> list[str]:
    """The operator families of ``results``, in the order they first appear."""
    return list(dict.fromkeys(r.operator for r in results))


# ------------------------------------------------------------------------- markdown
def table1(summary: Sequence[dict[str, Any]], tasks: Sequence[str], modes: Sequence[str],
           operator: str | None = None) -> str:
    """Thesis Table 1, both modes side by side: success and completion time (mean ± std, median),
    of one operator family (``operator``; None: the first row of each task and mode)."""
    head = ["Activity"]
    for mode in modes:
        head += [f"{mode}: success", f"{mode}: average time (s)", f"{mode}: median (s)"]
    head.append("thesis, people, shared (s)")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for task in tasks:
        cells = [TASK_TITLES.get(task, task)]
        for mode in modes:
            row = _row(summary, task, mode, operator)
            if row is None:
                cells += ["–", "–", "–"]
                continue
            t = row["seconds"]
            cells += [
                success_cell(row["successes"], row["trials"]),
                f"{_fmt(t['mean'])} ± {_fmt(t['std'])}" if t["n"] else "–",
                _fmt(t["median"]),
            ]
        cells.append(_fmt(THESIS_SHARED_SECONDS.get(task)))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def metrics_table(summary: Sequence[dict[str, Any]]) -> str:
    head = ["operator", "task", "mode", "metric", "n", "mean", "median", "std", "IQR", "min", "max"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in summary:
        for metric in METRICS:
            s = row[metric]
            digits = 0 if metric in ("corrections", "ik_failures", "safety_holds") else 2
            lines.append(
                "| "
                + " | ".join(
                    [
                        row.get("operator", ""),
                        row["task"],
                        row["mode"],
                        LABELS[metric],
                        str(s["n"]),
                        _fmt(s["mean"], 2),
                        _fmt(s["median"], digits),
                        _fmt(s["std"], 2),
                        _fmt(s["iqr"], 2),
                        _fmt(s["min"], digits),
                        _fmt(s["max"], digits),
                    ]
                )
                + " |"
            )
    return "\n".join(lines)


def variants_table(summary: Sequence[dict[str, Any]]) -> str:
    lines = ["| operator | task | mode | condition | success (95 % interval) |", "|---|---|---|---|---|"]
    for row in summary:
        for name, v in row["variants"].items():
            lines.append(f"| {row.get('operator', '')} | {row['task']} | {row['mode']} | {name} | "
                         f"{success_cell(v['successes'], v['trials'])} |")
    return "\n".join(lines)


def failures_table(results: Sequence[TrialResult]) -> str:
    """Every failed trial with the seed that reproduces it (``run_trial`` on its spec)."""
    failed = [r for r in results if not r.success]
    if not failed:
        return "No trial failed."
    lines = ["| task | mode | trial seed | placements | condition | ran (s) | IK failures | completed |",
             "|---|---|---|---|---|---|---|---|"]
    for r in failed:
        lines.append(f"| {r.task} | {r.mode} | {r.seed} | {r.placements} | {r.variant} | {r.seconds:.0f} "
                     f"| {r.ik_failures} | {', '.join(r.completed) or '–'} |")
    return "\n".join(lines)


def knocked_table(results: Sequence[TrialResult]) -> str:
    """Per operator, task and mode: the trials in which an object the task does not move was
    knocked off its support or tipped (the judge's ``knocked_off``), with their seeds."""
    lines = ["| operator | task | mode | trials with an object knocked off | seeds (objects) |",
             "|---|---|---|---|---|"]
    cells: dict[tuple[str, str, str], list[TrialResult]] = {}
    for r in results:
        cells.setdefault((r.operator, r.task, r.mode), []).append(r)
    for (operator, task, mode), group in cells.items():
        watched = [r for r in group if "knocked_off" in r.judge]
        hit = [r for r in watched if r.judge["knocked_off"]]
        count = f"{len(hit)}/{len(watched)}" if watched else "–"
        seeds = ", ".join(f"{r.seed} ({', '.join(r.judge['knocked_off'])})" for r in hit) or "–"
        lines.append(f"| {operator} | {task} | {mode} | {count} | {seeds} |")
    return "\n".join(lines)


def success_cell(successes: int, n: int) -> str:
    """``18/20 (90 %; 70–97 %)``: the count, the rate and its Wilson 95 % interval."""
    if n == 0:
        return "–"
    lo, hi = wilson(successes, n)
    return f"{successes}/{n} ({100 * successes / n:.0f} %; {100 * lo:.0f}–{100 * hi:.0f} %)"


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval (95 % by default) of a success rate ``successes / n``."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _spread(rows: Sequence[TrialResult], key: str, scale: float = 1.0) -> str:
    """The median (range) of a judge figure over ``rows``."""
    values = [float(r.judge[key]) * scale for r in rows]
    return f"{statistics.median(values):.1f} ({min(values):.1f}–{max(values):.1f})"


def pour_table(results: Sequence[TrialResult], modes: Sequence[str]) -> str:
    """The pours as the liquid shows them, per mode: success (Wilson 95 %), and the medians
    (range) of what went into the bowl, what was spilled, and how long it poured."""
    lines = ["| operator | mode | trials | success (95 % interval) | in the bowl, mL | spilled, mL "
             "| spilled, % of poured | pouring, s | largest tilt, ° |", "|" + "---|" * 9]
    for operator, mode in ((o, m) for o in operator_names(results) for m in modes):
        rows = [r for r in results if r.task == "pour" and r.mode == mode and r.operator == operator
                and "poured_ml" in r.judge]
        if not rows:
            continue
        wins = sum(r.success for r in rows)
        lo, hi = wilson(wins, len(rows))
        lines.append(f"| {operator} | {mode} | {len(rows)} | {wins / len(rows):.0%} ({lo:.0%}–{hi:.0%}) "
                     f"| {_spread(rows, 'poured_ml')} | {_spread(rows, 'spilled_ml')} "
                     f"| {_spread(rows, 'spill_fraction', 100.0)} | {_spread(rows, 'pour_seconds')} "
                     f"| {_spread(rows, 'max_tilt_deg')} |")
    return "\n".join(lines)


def goal_pour_table(results: Sequence[TrialResult], modes: Sequence[str]) -> str:
    """The pours of the goal trials (``--goal``), per goal, pour, operator and mode: the goal's
    success (Wilson 95 %) and the medians (range) of what went into the pour's target and what
    was spilled — the judge's figures for each pour of the plan (``goal_judge``). Empty when no
    goal trial poured."""
    cells: dict[tuple[str, str, str, str], list[TrialResult]] = {}
    for r in results:
        for pour in r.judge.get("pours") or {}:
            cells.setdefault((r.task, pour, r.operator, r.mode), []).append(r)
    if not cells:
        return ""
    lines = ["| goal | pour | operator | mode | trials | goal reached (95 % interval) | into the target, mL "
             "| spilled, mL | left the source, mL |", "|" + "---|" * 9]
    order = {m: i for i, m in enumerate(modes)}
    keys = ("poured_ml", "spilled_ml", "left_source_ml")
    for (goal, pour, operator, mode), rows in sorted(cells.items(),
                                                     key=lambda c: (*c[0][:3], order.get(c[0][3], 99))):
        wins = sum(r.success for r in rows)
        lo, hi = wilson(wins, len(rows))
        values = [[float(r.judge["pours"][pour][k]) for r in rows] for k in keys]
        spread = [f"{statistics.median(v):.1f} ({min(v):.1f}–{max(v):.1f})" for v in values]
        lines.append(f"| {goal} | {pour} | {operator} | {mode} | {len(rows)} | {wins}/{len(rows)} "
                     f"({lo:.0%}–{hi:.0%}) | {' | '.join(spread)} |")
    return "\n".join(lines)


def markdown(
    config: StudyConfig,
    results: Sequence[TrialResult],
    summary: Sequence[dict[str, Any]],
    figures: Sequence[str],
    wall_seconds: float,
    extras: Sequence[ExtraResult] = (),
) -> str:
    tasks = [t for t in config.simulated_tasks if any(r["task"] == t for r in summary)]
    summary = [r for r in summary if r["task"] in tasks]  # other studies' rows: their own section
    names = [op.name for op in config.operators]
    if not results:  # only studies of another kind (--tasks inference): no empty Table 1
        head = [f"# The {' and '.join(e.name for e in extras) or 'empty'} study", "",
                f"Study seed {config.seed} (**seed set: {seed_set(config.seed)}**; docs/evaluation.md), "
                f"operator famil{'y' if len(names) == 1 else 'ies'} {', '.join(names)}, {config.trials} "
                f"trial(s) per cell; wall time {wall_seconds:.0f} s on {config.workers} worker(s)"
                + (" (quick study)." if config.quick else "."), ""]
        return "\n".join(head + _extras_and_operators(config, extras))
    parts = [
        "# Shared autonomy against direct control: a simulated-operator study",
        "",
        f"{len(results)} trials: tasks {', '.join(tasks) or '–'}, modes {', '.join(config.modes)}, "
        f"{config.trials} trial(s) each, seed {config.seed} (trial seeds {config.seed}·1000 + index), "
        f"{config.placements} placements, "
        f"operator famil{'y' if len(names) == 1 else 'ies'} {', '.join(names)}, time limits "
        + ", ".join(f"{t} {config.time_limits[t]:.0f} s" for t in tasks)
        + f". Wall time {wall_seconds:.0f} s on {config.workers} worker(s), the trials' CPU time "
        f"{sum(r.cpu_seconds for r in results):.0f} s"
        + (" (quick study)." if config.quick else "."),
        "",
        f"**Seed set: {seed_set(config.seed)}** (study seed {config.seed}; study seeds 0–99 are the "
        "development set, ≥ 1000 the held-out one: docs/evaluation.md). "
        f"**Placements: {config.placements}** (the condition of every trial is in results.json and "
        "below).",
        "",
        "## Table 1: success and completion time",
        "",
    ]
    for name in names:
        if len(names) > 1:
            parts += [f"### Operator: {name}", ""]
        parts += [table1(summary, tasks, config.modes, name), ""]
    parts += [
        f"Success: trials that succeeded, the rate and its Wilson 95 % interval ({seed_set(config.seed)} "
        "seeds).",
        "",
        "Completion time is simulated seconds from the start to the moment the task's outcome "
        "held (successful trials only). The thesis column is Table 1 of the thesis: people with "
        "a SpaceMouse and shared autonomy, in OpenRAVE — a reference, not a like-for-like figure.",
        "",
        "A trial succeeds when an experimenter watching the simulation would score it done "
        "(`care_kb.evaluation.outcomes`, the same test in both modes); the task's own check on "
        "the KB's facts is reported as `kb_success` in results.json (direct control writes no "
        "`clean` facts).",
        "",
    ]
    if "pour" in tasks:
        parts += [
            "## Pouring: the liquid",
            "",
            "Each mode pours a glass (200 mL) as the simulated person sees the level "
            "(docs/liquid.md); a pour succeeds with at least 80 % of it in the bowl, at most 5 % "
            "of what left the bottle spilled, the bottle upright on the desk, let go.",
            "",
            pour_table(results, config.modes),
            "",
        ]
    goal_pours = goal_pour_table(results, config.modes)
    if goal_pours:
        parts += [
            "## Goals: the pours",
            "",
            "Every pour of the goal trials' plans as the liquid shows it (docs/evaluation.md, "
            "\"Goals as tasks\"): how often the goal was reached, and the medians (range) of what "
            "went into the pour's target, was spilled and left the source.",
            "",
            goal_pours,
            "",
        ]
    parts += [
        "## Every metric",
        "",
        f"{', '.join(LABELS[m] for m in SUCCESS_ONLY)}: successful trials; "
        f"{', '.join(LABELS[m] for m in ALL_TRIALS)}: all trials.",
        "",
        metrics_table(summary),
        "",
        "## Success per placement condition",
        "",
        f"Conditions of the {config.placements} set (care_kb/evaluation/placement_conditions.py); "
        "the interval is Wilson's, 95 %.",
        "",
        variants_table(summary),
        "",
        "## Failed trials",
        "",
        failures_table(results),
        "",
        "## Objects knocked off their supports",
        "",
        "An object the task does not move (the bowl, the window, the night stand) that ended the "
        "trial off the support it stood on, or was tipped past 30° at any step "
        "(`care_kb.evaluation.outcomes.KnockWatch`).",
        "",
        knocked_table(results),
        "",
    ]
    if figures:
        parts += ["## Figures", ""]
        if len(names) > 1:
            parts += [f"Completion times: a panel per operator family, one time scale; paths: "
                      f"the first family, {names[0]}.", ""]
        for name in figures:
            parts += [f"![{name}]({name})", ""]
    return "\n".join(parts + _extras_and_operators(config, extras))


def _extras_and_operators(config: StudyConfig, extras: Sequence[ExtraResult]) -> list[str]:
    """The other studies' sections, then the operator families' parameters."""
    parts: list[str] = []
    for extra in extras:
        if extra.markdown:
            parts += [extra.markdown.rstrip(), ""]
    parts += ["## Operator model", ""]
    for op in config.operators:
        model = op.to_dict()
        parts += [f"{op.name} ({op.source}); ranges drawn per trial from the trial seed: "
                  + (", ".join(f"{k} {lo:g}–{hi:g}" for k, (lo, hi) in model["ranges"].items()) or "none"),
                  "", "```", json.dumps(model["params"], indent=1), "```", ""]
    return parts


# --------------------------------------------------------------------------- writing
def results_document(
    config: StudyConfig,
    results: Sequence[TrialResult],
    summary: Sequence[dict[str, Any]],
    wall_seconds: float,
    extras: Sequence[ExtraResult] = (),
) -> dict[str, Any]:
    plotted = {id(plotted_trial(results, t, m)) for t in config.simulated_tasks for m in config.modes}
    return {
        "study": {
            **config.to_dict(),
            "wall_seconds": round(wall_seconds, 1),
            "cpu_seconds": round(sum(r.cpu_seconds for r in results), 1),
            "python": platform.python_version(),
            "machine": platform.machine(),
        },
        "summary": list(summary),
        "trials": [r.to_dict(with_path=id(r) in plotted) for r in results],
        "extras": {e.name: e.data for e in extras},
    }


def write_report(
    out: Path,
    config: StudyConfig,
    results: Sequence[TrialResult],
    summary: Sequence[dict[str, Any]],
    wall_seconds: float,
    extras: Sequence[ExtraResult] = (),
) -> list[Path]:
    """Write every file of the report into ``out`` (created if needed); the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    figures: list[str] = []
    tasks = [t for t in config.simulated_tasks if any(r.task == t for r in results)]
    drawn = [r for r in results if r.operator == config.operator.name] or list(results)  # paths: family 1
    if results:
        times_figure(results, tasks, config.modes, out / "times.png")
        figures.append("times.png")
        for task in tasks:
            name = f"paths_{task}.png"
            if paths_figure(drawn, task, config.modes, out / name):
                figures.append(name)
    for extra in extras:
        for name, draw in extra.figures.items():
            draw(out / name)
            figures.append(name)
    written += [out / f for f in figures]
    document = results_document(config, results, summary, wall_seconds, extras)
    _atomic_write(out / "results.json", (json.dumps(document, indent=1) + "\n").encode())
    _atomic_write(
        out / "report.md", markdown(config, results, summary, figures, wall_seconds, extras).encode()
    )
    return [*written, out / "results.json", out / "report.md"]
