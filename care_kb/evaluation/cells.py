"""One line per study cell (family, task, mode) from a study's ``results.json``: what README and
BENCHMARKS quote.

    python -m care_kb.evaluation.cells DIR/results.json

Per cell: successes with the Wilson 95 % interval, the median completion time of the successes
(simulated s), the mean over its trials of the fraction of control steps with an IK failure
(issue 18's "≤ 1 % of a trial's steps"), how many trials knocked an object off its support or
tipped it (issue 18's "no object knocked off its support in any trial": the judge's
``knocked_off``; "–" for a study from before it was measured), and every failing trial seed (the
seed reproduces it).
"""

from __future__ import annotations

import json
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from care_kb.errors import UserError

from .report import wilson
from .trial import DT


def cells(trials: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The cells in the order their first trial appears."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for t in trials:
        groups.setdefault((t.get("operator") or "careful", t["task"], t["mode"]), []).append(t)
    out = []
    for (operator, task, mode), group in groups.items():
        wins = [t for t in group if t["success"]]
        low, high = wilson(len(wins), len(group))
        out.append({
            "operator": operator, "task": task, "mode": mode,
            "successes": len(wins), "trials": len(group), "wilson": (low, high),
            "median_seconds": statistics.median(t["seconds"] for t in wins) if wins else None,
            "ik_failure_fraction": statistics.fmean(
                t["ik_failures"] / max(1.0, t["seconds"] / DT) for t in group),
            "knocked_off_trials": knocked_off_trials(group),
            "failed_seeds": [t["seed"] for t in group if not t["success"]],
        })
    return out


def knocked_off_trials(group: Sequence[dict[str, Any]]) -> int | None:
    """The trials whose judge saw an object knocked off (None: no trial's judge watched)."""
    watched = [t for t in group if "knocked_off" in (t.get("judge") or {})]
    if not watched:
        return None
    return sum(1 for t in watched if t["judge"]["knocked_off"])


def line(cell: dict[str, Any]) -> str:
    low, high = cell["wilson"]
    median = "–" if cell["median_seconds"] is None else f"{cell['median_seconds']:.1f} s"
    knocked = cell.get("knocked_off_trials")
    return (f"{cell['operator']:8s} {cell['task']:10s} {cell['mode']:6s} "
            f"{cell['successes']}/{cell['trials']} ({100 * cell['successes'] / cell['trials']:.0f} %, "
            f"{100 * low:.0f}–{100 * high:.0f} %) med {median}  "
            f"ik/step {100 * cell['ik_failure_fraction']:.2f} %  "
            f"knocked {'–' if knocked is None else knocked}  "
            f"fails {' '.join(str(s) for s in cell['failed_seeds'])}").rstrip()


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1:
        print("usage: python -m care_kb.evaluation.cells DIR/results.json", file=sys.stderr)
        return 2
    try:
        data = json.loads(Path(args[0]).read_text(encoding="utf-8"))
        trials = data["trials"]
        rows = cells(trials)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        error = UserError(f"{args[0]}: not a study's results.json ({exc})")
        print(f"error: {error}", file=sys.stderr)
        return 2
    for row in rows:
        print(line(row))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
