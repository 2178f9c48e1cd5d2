"""The inference study's summary: a row per operator family, scene and noise level, a row per
intention, and the report's tables — each accuracy with its 95 % interval
(:mod:`.inference_intervals`). The trials are :mod:`.inference`'s."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from .inference_intentions import AMBIGUOUS, INTENTIONS
from .inference_intervals import RESAMPLES, cell_intervals, percent

if TYPE_CHECKING:
    from .inference import InferenceTrial


def _median_settling(values: Sequence[float | None], durations: Sequence[float]) -> float:
    """Median settling time; a trial that never settled counts as its whole approach."""
    times = [v if v is not None else d for v, d in zip(values, durations, strict=True)]
    return round(statistics.median(times), 3)


def summarize(trials: Sequence[InferenceTrial]) -> list[dict[str, Any]]:
    """One row per operator family, scene and noise level (``task`` = ``"inference"``)."""
    rows = []
    families = list(dict.fromkeys(t.operator for t in trials))
    keys = sorted({(t.operator, t.scene, t.noise) for t in trials},
                  key=lambda k: (families.index(k[0]), list(INTENTIONS).index(k[1]), k[2]))
    for family, scene, noise in keys:
        group = [t for t in trials if t.operator == family and t.scene == scene and t.noise == noise]
        durations = [t.seconds for t in group]
        rows.append({
            "task": "inference",
            "operator": family,
            "scene": scene,
            "noise": noise,
            "trials": len(group),
            "intentions": sorted({t.intention for t in group}),
            "posterior_accuracy": round(statistics.fmean(t.posterior_accuracy for t in group), 4),
            "closest_accuracy": round(statistics.fmean(t.closest_accuracy for t in group), 4),
            "closest_seeded_accuracy": round(statistics.fmean(t.closest_seeded_accuracy for t in group), 4),
            "assisted_accuracy": round(statistics.fmean(t.assisted_accuracy for t in group), 4),
            "posterior_settling_s": _median_settling([t.posterior_settling for t in group],
                                                     durations),
            "closest_settling_s": _median_settling([t.closest_settling for t in group], durations),
            "closest_seeded_settling_s": _median_settling([t.closest_seeded_settling for t in group],
                                                          durations),
            "posterior_settled": round(sum(t.posterior_settling is not None for t in group) / len(group), 4),
            "closest_settled": round(sum(t.closest_settling is not None for t in group) / len(group), 4),
            "approach_s": round(statistics.median(durations), 3),
            "ambiguous": scene in AMBIGUOUS,
            **_intervals(group),
        })
    return rows


def _intervals(group: Sequence[InferenceTrial]) -> dict[str, Any]:
    """Each rule's 95 % interval and the paired difference posterior − seeded closest rule
    (:mod:`.inference_intervals`: a percentile bootstrap over the trials)."""
    return cell_intervals([t.posterior_accuracy for t in group], [t.closest_accuracy for t in group],
                          [t.closest_seeded_accuracy for t in group])


def per_intention(trials: Sequence[InferenceTrial]) -> list[dict[str, Any]]:
    """The same figures per family and intention (all noise levels together): where each rule
    goes wrong."""
    out = []
    for family in dict.fromkeys(t.operator for t in trials):
        for scene, intentions in INTENTIONS.items():
            for intention in intentions:
                group = [t for t in trials if t.operator == family and t.scene == scene
                         and t.intention == intention.label]
                if group:
                    out.append(_intention_row(family, scene, intention.label, group))
    return out


def _intention_row(family: str, scene: str, intention: str, group: Sequence[InferenceTrial]
                   ) -> dict[str, Any]:
    durations = [t.seconds for t in group]
    return {
        "operator": family, "scene": scene, "intention": intention, "trials": len(group),
        "posterior_accuracy": round(statistics.fmean(t.posterior_accuracy for t in group), 4),
        "closest_accuracy": round(statistics.fmean(t.closest_accuracy for t in group), 4),
        "closest_seeded_accuracy": round(statistics.fmean(t.closest_seeded_accuracy for t in group), 4),
        "assisted_accuracy": round(statistics.fmean(t.assisted_accuracy for t in group), 4),
        "posterior_settling_s": _median_settling([t.posterior_settling for t in group], durations),
        "closest_settling_s": _median_settling([t.closest_settling for t in group], durations),
        "ended": {e: sum(t.ended == e for t in group) for e in ("engaged", "operator", "time")},
        **_intervals(group),
    }


def _ci(row: dict[str, Any], name: str) -> str:
    low, high = row[f"{name}_ci"]
    return percent({"mean": row[f"{name}_accuracy"], "low": low, "high": high})


def markdown(rows: Sequence[dict[str, Any]], by_intention: Sequence[dict[str, Any]]) -> str:
    lines = [
        "## Inference accuracy (issue 8)",
        "",
        "Fraction of the steps after the first 25 % of the approach at which each rule names the "
        "action the simulated person means; median time until it names it for good (a trial that "
        "never settles counts as its whole approach). Posterior: the command-history posterior; "
        "closest: the thesis's closest-object rule, on the same steps, ties by action name; "
        "seeded: the same rule, ties broken by a random order drawn from the trial's seed. "
        "Scenes marked * are built to be ambiguous. In brackets the 95 % interval (percentile "
        f"bootstrap over the cell's trials, {RESAMPLES} resamples, seeded); posterior − seeded: "
        "the paired difference in percentage points, with its interval.",
        "",
        "| operator | scene | noise | trials | posterior | closest | seeded | posterior − seeded (pp) "
        "| assisted | settling posterior (s) | settling closest (s) | settling seeded (s) | approach (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        star = " *" if r["ambiguous"] else ""
        lines.append(f"| {r['operator']} | {r['scene']}{star} | {r['noise']:.2f} | {r['trials']} | "
                     f"{_ci(r, 'posterior')} | {_ci(r, 'closest')} | {_ci(r, 'closest_seeded')} | "
                     f"{percent(r['posterior_minus_seeded'], signed=True)} | "
                     f"{r['assisted_accuracy']:.1%} | {r['posterior_settling_s']:.2f} | "
                     f"{r['closest_settling_s']:.2f} | {r['closest_seeded_settling_s']:.2f} | "
                     f"{r['approach_s']:.2f} |")
    lines += ["", "| operator | scene | intention | trials | posterior | closest | seeded | "
              "posterior − seeded (pp) | assisted | settling posterior (s) | settling closest (s) |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in by_intention:
        lines.append(f"| {r['operator']} | {r['scene']} | {r['intention']} | {r['trials']} | "
                     f"{_ci(r, 'posterior')} | {_ci(r, 'closest')} | {_ci(r, 'closest_seeded')} | "
                     f"{percent(r['posterior_minus_seeded'], signed=True)} | "
                     f"{r['assisted_accuracy']:.1%} | {r['posterior_settling_s']:.2f} | "
                     f"{r['closest_settling_s']:.2f} |")
    return "\n".join(lines) + "\n"
