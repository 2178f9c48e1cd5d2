"""Pacing the control loop against the wall clock, and the figures that say how well it kept up.

A person's device (keyboard, SpaceMouse, LSL) needs simulated time to follow the wall clock:
step ``k`` is due at ``start + k / rate`` seconds of wall time, and the loop sleeps until then.
A step that takes longer than its period (``1 / rate``) is an **overrun**; a paced loop
that finds the next step already due goes on at once, and when it has fallen more than
:data:`MAX_LAG_PERIODS` periods behind it re-anchors the schedule rather than racing to
catch up (simulated time then lags the wall clock, which the real-time factor shows).
Scripted and replay runs are not paced: they run as fast as the machine can (the study's
trials), unless ``--realtime`` asks for the wall clock.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

MAX_LAG_PERIODS = 5
"""A paced loop further behind than this many periods drops its lag instead of catching up."""
MAX_RATE = 1000.0
"""The highest control rate accepted (Hz); this machine keeps 500 Hz in the pour (BENCHMARKS.md)."""


@dataclass
class LoopTiming:
    """Wall-clock figures of a run: each step's duration, overruns and the real-time factor."""

    rate: float
    paced: bool
    step_ms: list[float] = field(default_factory=list)
    overruns: int = 0
    wall_seconds: float = 0.0
    sim_seconds: float = 0.0

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall second (1.0: the wall clock; above 1: faster)."""
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else 0.0

    def percentile(self, q: float) -> float:
        return float(np.percentile(self.step_ms, q)) if self.step_ms else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "rate_hz": self.rate, "paced": self.paced, "steps": len(self.step_ms),
            "wall_seconds": round(self.wall_seconds, 3), "realtime_factor": round(self.realtime_factor, 3),
            "step_ms_p50": round(self.percentile(50), 3), "step_ms_p99": round(self.percentile(99), 3),
            "step_ms_max": round(max(self.step_ms, default=0.0), 3), "overruns": self.overruns,
        }

    def describe(self) -> str:
        """One line for the teleop summary."""
        clock = "paced to the wall clock" if self.paced else "as fast as possible"
        return (f"{self.rate:g} Hz {clock}: real-time factor {self.realtime_factor:.2f}, "
                f"step {self.percentile(50):.2f} ms median, {self.percentile(99):.2f} ms p99, "
                f"{self.overruns} overruns of {len(self.step_ms)} steps")


class Pacer:
    """Marks each step's start and end; sleeps until the next is due when ``paced``."""

    def __init__(self, rate: float, paced: bool, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep, spin: float = 0.0) -> None:
        self.period = 1.0 / rate
        self.spin = spin
        """Seconds before each step is due from which the loop polls the clock instead of
        sleeping (0: it sleeps to the deadline). A loop that sleeps ~8 ms of each 10 ms period
        may wake with cold caches; ``benchmarks/step.py --spin MS`` measures whether polling
        the last part of the period makes the paced step faster (docs/decisions.md, "Paced
        steps"). It costs that much of a core each period."""
        self.timing = LoopTiming(rate, paced)
        self._clock = clock
        self._sleep = sleep
        self._start = clock()
        self._due = self._start
        self._began = self._start

    def begin(self) -> None:
        self._began = self._clock()

    def end(self, sim_seconds: float) -> None:
        now = self._clock()
        timing = self.timing
        timing.step_ms.append((now - self._began) * 1000.0)
        timing.sim_seconds = sim_seconds
        if now - self._began > self.period:
            timing.overruns += 1
        if timing.paced:
            self._due += self.period
            if now < self._due:
                if self._due - now > self.spin:
                    self._sleep(self._due - now - self.spin)
                now = self._clock()
                while now < self._due:  # the last ``spin`` seconds, polled
                    now = self._clock()
            elif now - self._due > MAX_LAG_PERIODS * self.period:
                self._due = now
        timing.wall_seconds = now - self._start
