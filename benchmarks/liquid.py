"""What the physical world adds to a control step: the liquid and the observed facts.

    python benchmarks/liquid.py [--quick] --json

The scripted operator performs the pouring task in shared mode (pick, pour a glass, place).
Every call of the liquid model (``Liquids.step``, once a control step, in the executor's
``advance``) and of the read-back's fact derivation (``observed_changes``, ten times a
second) is timed. Cases:

* ``liquid_step`` — the liquid's cost per control step, over the whole task, and
  ``liquid_step_pouring`` over the steps in which the bottle pours (streams, landing, rays);
* ``observed_facts`` — one read-back's fact derivation (``FactObserver.changes``);
* ``added_per_step`` — the two per control step (the facts amortised over the read-back
  period), against the step's whole pipeline (``baseline_median_ms``: the controller's own
  work, measured in the same run; ``speedup`` is then the pipeline's multiple of the added).

All in CPU time of the loop's thread.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

from care_kb.cli.options import add_option, progress_from
from care_kb.control.controller import READ_BACK_PERIOD
from care_kb.control.run import run
from care_kb.control.session import Session
from care_kb.control.tasks import task
from care_kb.devices.scripted import ScriptedOperator
from care_kb.progress import Progress
from care_kb.sim.world_facts import FactObserver

DT = 0.01


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


CLOCK = time.thread_time
"""CPU time of this thread: preemption on the shared 2-vCPU machine does not inflate it (the
pipeline's ``pipeline_cpu`` is the same clock)."""


def _timed(fn: Callable[..., Any], into: list[float]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = CLOCK()
        try:
            return fn(*args, **kwargs)
        finally:
            into.append((CLOCK() - t0) * 1000.0)
    return wrapper


def measure(seconds: float, seed: int, progress: Progress | None = None) -> dict[str, list[float]]:
    liquid: list[float] = []
    pouring: list[float] = []
    facts: list[float] = []
    pipeline: list[float] = []
    original = FactObserver.changes
    FactObserver.changes = _timed(original, facts)  # type: ignore[method-assign]
    try:
        the_task = task("pour")
        with Session.from_scene("pouring", mode="shared", seed=seed) as session:
            liquids = session.sim.liquids
            step = liquids.step

            def timed_step(*args: Any, **kwargs: Any) -> Any:
                t0 = CLOCK()
                out = step(*args, **kwargs)
                ms = (CLOCK() - t0) * 1000.0
                liquid.append(ms)
                if liquids.streams:
                    pouring.append(ms)
                return out

            liquids.step = timed_step  # type: ignore[method-assign]
            operator = ScriptedOperator(the_task.subgoals(session.world), seed=seed)

            def record(report: object) -> None:
                pipeline.append(session.controller.timings["pipeline_cpu"] * 1000.0)
                if progress is not None:
                    progress.advance()

            run(session, the_task, operator, seconds=seconds, dt=DT, on_step=record)
    finally:
        FactObserver.changes = original  # type: ignore[method-assign]
    return {"liquid_step": liquid, "liquid_step_pouring": pouring, "observed_facts": facts,
            "pipeline": pipeline}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_option(parser, "--quick", "a 40 s time limit instead of 60 s")
    add_option(parser, "--json", "one per case (else a Python dict per case)")
    add_option(parser, "--seed", "of the session and the simulated person", type=int, default=0)
    add_option(parser, "--progress")
    args = parser.parse_args()
    seconds = 40.0 if args.quick else 60.0
    with progress_from(args) as progress:  # in control steps, up to the time limit's
        progress.start("liquid", round(seconds / DT))
        groups = measure(seconds, args.seed, progress)
    load = round(os.getloadavg()[0], 2)
    rows = []
    for case in ("liquid_step", "liquid_step_pouring", "observed_facts"):
        values = groups[case]
        if values:
            rows.append({"bench": "liquid", "case": case, "n": len(values),
                         "median_ms": round(statistics.median(values), 4),
                         "p99_ms": round(_percentile(values, 0.99), 4), "load": load})
    per_step = statistics.median(groups["liquid_step"]) + statistics.median(groups["observed_facts"]) * (
        DT / READ_BACK_PERIOD)
    base = statistics.median(groups["pipeline"])
    rows.append({"bench": "liquid", "case": "added_per_step", "n": len(groups["pipeline"]),
                 "median_ms": round(per_step, 4), "baseline": "pipeline_cpu",
                 "baseline_median_ms": round(base, 4), "speedup": round(base / per_step, 1), "load": load})
    for row in rows:
        print(json.dumps(row) if args.json else row, flush=True)


if __name__ == "__main__":
    main()
