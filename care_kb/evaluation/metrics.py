"""Per operator family, task and mode: success rate and the spread of each figure over the trials.

Issue 7's metrics, as ``care_kb.control.run`` counts them per trial: completion time
(simulated seconds), end-effector path length (m), command effort (∫‖v‖dt, m), corrections
(reversals of the command's direction), IK failures and safety holds. Each is summarised by
n, mean, median, sample standard deviation, quartiles (IQR) and range.

Which trials enter which figure: completion time, path length, effort and corrections over
the **successful** trials only (a failed trial ran into its time limit: its time is the
limit, not a completion time — thesis Table 1 averages completed tasks); IK failures and
safety holds over **all** trials (failures are where they matter).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .trial import TrialResult

SUCCESS_ONLY = ("seconds", "path_length", "effort", "corrections")
ALL_TRIALS = ("ik_failures", "safety_holds")
METRICS = SUCCESS_ONLY + ALL_TRIALS
LABELS = {"seconds": "completion time (s)", "path_length": "path length (m)", "effort": "effort (m)",
          "corrections": "corrections", "ik_failures": "IK failures", "safety_holds": "safety holds"}


@dataclass(frozen=True)
class Spread:
    n: int
    mean: float | None
    median: float | None
    std: float | None
    q1: float | None
    q3: float | None
    min: float | None
    max: float | None

    @property
    def iqr(self) -> float | None:
        return None if self.q1 is None or self.q3 is None else self.q3 - self.q1

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["iqr"] = None if self.iqr is None else round(self.iqr, 4)
        return out


def describe(values: Sequence[float]) -> Spread:
    """n, mean, median, sample std (0 for one value), quartiles and range; Nones when empty."""
    a = np.asarray([float(v) for v in values], dtype=float)
    if a.size == 0:
        return Spread(0, None, None, None, None, None, None, None)

    def r(x: float) -> float:
        return round(float(x), 4)

    q1, med, q3 = np.percentile(a, [25.0, 50.0, 75.0])
    std = float(np.std(a, ddof=1)) if a.size > 1 else 0.0
    return Spread(int(a.size), r(a.mean()), r(med), r(std), r(q1), r(q3), r(a.min()), r(a.max()))


def summarize_group(results: Sequence[TrialResult]) -> dict[str, Any]:
    """The summary of one operator family, task and mode (``results`` all of those)."""
    ok = [r for r in results if r.success]
    row: dict[str, Any] = {
        "operator": results[0].operator, "task": results[0].task, "mode": results[0].mode,
        "trials": len(results), "successes": len(ok),
        "success_rate": round(len(ok) / len(results), 4),
        "kb_success_rate": round(sum(r.kb_success for r in results) / len(results), 4),
    }
    for metric in METRICS:
        pool = ok if metric in SUCCESS_ONLY else results
        row[metric] = describe([getattr(r, metric) for r in pool]).to_dict()
    variants: dict[str, dict[str, int]] = {}
    for r in results:
        v = variants.setdefault(r.variant, {"trials": 0, "successes": 0})
        v["trials"] += 1
        v["successes"] += int(r.success)
    row["variants"] = variants
    return row


def summarize(results: Iterable[TrialResult]) -> list[dict[str, Any]]:
    """One summary row per operator family, task and mode, in the order they first appear."""
    groups: dict[tuple[str, str, str], list[TrialResult]] = {}
    for r in results:
        groups.setdefault((r.operator, r.task, r.mode), []).append(r)
    return [summarize_group(group) for group in groups.values()]
