"""Two arms of a sweep compared trial by trial: the goal prior's study (issue 20, item 4).

    python -m care_kb.evaluation.paired DIR/results.json [--parameter goals.plan_prior_weight] [--json]

A sweep runs every trial at every point with the same trial seed (the same placement, the same
person), so two points of one parameter are **paired**: per (operator family, task, mode) and
trial seed, the trial at the lower value (the baseline) against the one at the higher. For each
cell and over all of them:

* **action-inference accuracy** (``TrialResult.inference``, ``goal_trials.ActionAccuracy``):
  the mean per trial in each arm and the mean paired difference (higher − lower) with its
  95 % t-interval;
* **completion time**: over the pairs that succeeded in both arms, the median in each arm and
  the mean paired difference with its 95 % t-interval;
* **success**: the count in each arm.

An interval is the mean ± t(0.975, n−1)·s/√n of the paired differences (None under two pairs).
"""

from __future__ import annotations

import json
import math
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from care_kb.errors import UserError

PARAMETER = "goals.plan_prior_weight"
T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042)
"""Student's t 97.5 % quantiles for 1–30 degrees of freedom (beyond: 1.96, the normal's)."""


def t_interval(diffs: Sequence[float]) -> tuple[float, float] | None:
    """The 95 % t-interval of the mean of ``diffs`` (None for fewer than two)."""
    n = len(diffs)
    if n < 2:
        return None
    mean = statistics.fmean(diffs)
    quantile = T975[n - 2] if n - 1 <= len(T975) else 1.96
    half = quantile * statistics.stdev(diffs) / math.sqrt(n)
    return mean - half, mean + half


def pairs(trials: Sequence[dict[str, Any]], parameter: str = PARAMETER
          ) -> dict[tuple[str, str, str], list[tuple[dict[str, Any], dict[str, Any]]]]:
    """Per (family, task, mode): the (lower-value, higher-value) trials of each trial seed."""
    values = sorted({t["sweep"][parameter] for t in trials if parameter in (t.get("sweep") or {})})
    if len(values) != 2:
        raise UserError(f"{parameter}: expected a sweep of two values, found {values}")
    low, high = values
    by: dict[tuple[str, str, str, int], dict[Any, dict[str, Any]]] = {}
    for t in trials:
        if parameter in (t.get("sweep") or {}):
            by.setdefault((t.get("operator") or "careful", t["task"], t["mode"], t["seed"]), {})[
                t["sweep"][parameter]] = t
    out: dict[tuple[str, str, str], list[tuple[dict[str, Any], dict[str, Any]]]] = {}
    for (family, task, mode, _), arms in by.items():
        if low in arms and high in arms:
            out.setdefault((family, task, mode), []).append((arms[low], arms[high]))
    return out


def compare(matched: Sequence[tuple[dict[str, Any], dict[str, Any]]]) -> dict[str, Any]:
    """The figures of one group of pairs (see the module doc)."""
    acc = [(a["inference"]["accuracy"], b["inference"]["accuracy"]) for a, b in matched
           if (a.get("inference") or {}).get("accuracy") is not None
           and (b.get("inference") or {}).get("accuracy") is not None]
    both = [(a["seconds"], b["seconds"]) for a, b in matched if a["success"] and b["success"]]

    def rounded(x: tuple[float, float] | None, digits: int) -> list[float] | None:
        return None if x is None else [round(x[0], digits), round(x[1], digits)]

    acc_diff = [b - a for a, b in acc]
    time_diff = [b - a for a, b in both]
    return {
        "pairs": len(matched),
        "accuracy_pairs": len(acc),
        "accuracy_low": round(statistics.fmean(a for a, _ in acc), 4) if acc else None,
        "accuracy_high": round(statistics.fmean(b for _, b in acc), 4) if acc else None,
        "accuracy_diff": round(statistics.fmean(acc_diff), 4) if acc else None,
        "accuracy_diff_ci": rounded(t_interval(acc_diff), 4),
        "successes_low": sum(a["success"] for a, _ in matched),
        "successes_high": sum(b["success"] for _, b in matched),
        "time_pairs": len(both),
        "median_s_low": round(statistics.median(a for a, _ in both), 2) if both else None,
        "median_s_high": round(statistics.median(b for _, b in both), 2) if both else None,
        "time_diff_s": round(statistics.fmean(time_diff), 2) if both else None,
        "time_diff_ci": rounded(t_interval(time_diff), 2),
    }


def rows(trials: Sequence[dict[str, Any]], parameter: str = PARAMETER) -> list[dict[str, Any]]:
    """One row per (family, task, mode), then one over every pair (``family`` "all")."""
    groups = pairs(trials, parameter)
    out = [{"family": f, "task": t, "mode": m, **compare(group)} for (f, t, m), group in groups.items()]
    everything = [p for group in groups.values() for p in group]
    out.append({"family": "all", "task": "all", "mode": "all", **compare(everything)})
    return out


def line(row: dict[str, Any]) -> str:
    def ci(x: list[float] | None) -> str:
        return "–" if x is None else f"[{x[0]:+g}, {x[1]:+g}]"

    return (f"{row['family']:8s} {row['task']:40s} n={row['pairs']:2d}  accuracy {row['accuracy_low']} → "
            f"{row['accuracy_high']} (Δ {row['accuracy_diff']}, 95 % {ci(row['accuracy_diff_ci'])})  "
            f"success {row['successes_low']} → {row['successes_high']}  time median {row['median_s_low']} → "
            f"{row['median_s_high']} s (Δ {row['time_diff_s']} s, 95 % {ci(row['time_diff_ci'])}, "
            f"{row['time_pairs']} pairs)")


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    as_json = "--json" in args
    args = [a for a in args if a != "--json"]
    parameter = PARAMETER
    if "--parameter" in args:
        i = args.index("--parameter")
        parameter = args[i + 1] if i + 1 < len(args) else ""
        del args[i:i + 2]
    if len(args) != 1 or not parameter:
        print("usage: python -m care_kb.evaluation.paired DIR/results.json [--parameter NAME] [--json]",
              file=sys.stderr)
        return 2
    try:
        data = json.loads(Path(args[0]).read_text(encoding="utf-8"))
        table = rows(data["trials"], parameter)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        print(f"error: {args[0]}: not a study's results.json with a sweep ({exc})", file=sys.stderr)
        return 2
    except UserError as exc:
        print(f"error: {args[0]}: {exc}", file=sys.stderr)
        return 2
    for row in table:
        print(json.dumps({"bench": "goal_prior", "case": f"{row['family']}/{row['task']}", **row})
              if as_json else line(row))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
