"""95 % intervals for the inference study's per-cell accuracies: a bootstrap over trials.

A cell's accuracy (:mod:`care_kb.evaluation.inference`) is a mean over its trials of a
per-step fraction, not a count of successes, so the Wilson interval of the other studies
does not apply. The percentile bootstrap does: resample the cell's trials with replacement
(:data:`RESAMPLES` times, from a fixed seed: the same data, the same interval), take each
resample's mean, and report the 2.5th and 97.5th percentiles of those means.

The difference posterior − closest rule is **paired**: both rules are scored on the same
steps of the same trials, so one resample of trial indices serves both, and the interval is
the bootstrap of the per-trial differences (narrower than two independent intervals would
suggest, because what makes a trial hard for one rule often makes it hard for the other).

The resampling unit is the trial, across the cell's intentions (not within each): the
intentions are fixed by design, so this over-covers a little — the conservative side. With
a handful of trials per cell (3 per intention on the held-out read) the interval is itself
rough; it says how far the figure could move, not to the digit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

RESAMPLES = 2000
LEVEL = 0.95
SEED = 0
"""The bootstrap's own seed (fixed: an interval is a function of the trials alone)."""


@dataclass(frozen=True)
class Interval:
    """A mean and its percentile-bootstrap interval."""

    mean: float
    low: float
    high: float

    def rounded(self, digits: int = 4) -> dict[str, float]:
        return {"mean": round(self.mean, digits), "low": round(self.low, digits),
                "high": round(self.high, digits)}


def _values(values: Sequence[float], what: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"bootstrap: {what} expected a non-empty sequence of numbers, "
                         f"got {array.size} values")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"bootstrap: {what} expected finite numbers, got {array.tolist()}")
    return array


def _check(resamples: int, level: float) -> None:
    if not (isinstance(resamples, int) and resamples >= 1):
        raise ValueError(f"bootstrap: resamples expected an integer >= 1, got {resamples!r}")
    if not (math.isfinite(level) and 0.0 < level < 1.0):
        raise ValueError(f"bootstrap: level expected a number in (0, 1), got {level!r}")


def bootstrap_mean(values: Sequence[float], *, resamples: int = RESAMPLES, level: float = LEVEL,
                   seed: int = SEED) -> Interval:
    """The mean of ``values`` and its percentile-bootstrap interval (resampling the values)."""
    _check(resamples, level)
    array = _values(values, "values")
    if np.all(array == array[0]):  # every resample is the sample: no float noise around it
        return Interval(float(array[0]), float(array[0]), float(array[0]))
    rng = np.random.default_rng(seed)
    index = rng.integers(0, array.size, size=(resamples, array.size))
    means = array[index].mean(axis=1)
    tail = 100.0 * (1.0 - level) / 2.0
    low, high = np.percentile(means, [tail, 100.0 - tail])
    return Interval(float(array.mean()), float(low), float(high))


def paired_difference(a: Sequence[float], b: Sequence[float], *, resamples: int = RESAMPLES,
                      level: float = LEVEL, seed: int = SEED) -> Interval:
    """``mean(a − b)`` and its interval, ``a[i]`` and ``b[i]`` from the same trial (one
    resample of trial indices for both)."""
    first, second = _values(a, "a"), _values(b, "b")
    if first.size != second.size:
        raise ValueError(f"bootstrap: paired samples expected the same length, "
                         f"got {first.size} and {second.size}")
    return bootstrap_mean((first - second).tolist(), resamples=resamples, level=level, seed=seed)


def percent(interval: Interval | dict[str, float], signed: bool = False) -> str:
    """``"93.3% [86.7, 98.7]"`` (``signed``: ``"+41.0 [30.1, 52.3]"`` percentage points)."""
    d = interval.rounded(6) if isinstance(interval, Interval) else interval
    if signed:
        return f"{100 * d['mean']:+.1f} [{100 * d['low']:+.1f}, {100 * d['high']:+.1f}]"
    return f"{d['mean']:.1%} [{100 * d['low']:.1f}, {100 * d['high']:.1f}]"


def cell_intervals(posterior: Sequence[float], closest: Sequence[float], seeded: Sequence[float],
                   seed: int = SEED) -> dict[str, object]:
    """A cell's intervals, one value a trial in each sequence (the same trials, in the same
    order): each rule's accuracy and the paired difference posterior − the fair closest rule
    (ties seeded), for a summary row."""
    def pair(i: Interval) -> list[float]:
        return [round(i.low, 4), round(i.high, 4)]

    return {
        "posterior_ci": pair(bootstrap_mean(posterior, seed=seed)),
        "closest_ci": pair(bootstrap_mean(closest, seed=seed)),
        "closest_seeded_ci": pair(bootstrap_mean(seeded, seed=seed)),
        "posterior_minus_seeded": paired_difference(posterior, seeded, seed=seed).rounded(),
    }
