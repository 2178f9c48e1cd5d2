"""Study throughput: trials per second on one and two local workers and on Ray's local mode with
two CPUs, the same trials, measured in one run (issue 21, item 6).

    python benchmarks/study_throughput.py [--quick] --json

The study: drawer and pick-place, both modes, ``--trials`` each (default 6; ``--quick`` 2), the
careful family, standard placements, development seed 0 — short tasks, so the backends' own
overhead (spawning, Ray's start-up and scheduling) shows. Baseline: one local worker. Each row
also checks that the backend's results are the baseline's, trial for trial.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace

from care_kb.cli.options import add_option
from care_kb.evaluation.study import StudyConfig, run_study
from care_kb.progress import Progress

VOLATILE = ("wall_seconds", "cpu_seconds")


def same(a: list, b: list) -> bool:  # type: ignore[type-arg]
    strip = [{k: v for k, v in r.to_dict().items() if k not in VOLATILE} for r in a]
    return strip == [{k: v for k, v in r.to_dict().items() if k not in VOLATILE} for r in b]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_option(parser, "--quick", "2 trials a cell instead of 6")
    add_option(parser, "--trials", "task × mode (drawer, pick-place × shared, direct; default 6)",
               type=int, default=None, metavar="N")
    add_option(parser, "--json", "one per backend (the output without it too)")
    add_option(parser, "--progress")
    args = parser.parse_args()
    trials = args.trials or (2 if args.quick else 6)
    base = StudyConfig(tasks=("drawer", "pick-place"), modes=("shared", "direct"), trials=trials, seed=0,
                       workers=1)
    runs = [("local, 1 worker", base), ("local, 2 workers", replace(base, workers=2)),
            ("ray local mode, 2 CPUs", replace(base, backend="ray", workers=2))]
    baseline = None
    baseline_rate = None
    for case, config in runs:
        started = time.perf_counter()
        with Progress(mode=args.progress, prefix=case) as progress:
            results = run_study(config, progress=progress)
        wall = time.perf_counter() - started
        rate = len(results) / wall
        if baseline is None:
            baseline, baseline_rate = results, rate
        print(json.dumps({
            "bench": "study_throughput", "case": case, "trials": len(results), "wall_s": round(wall, 1),
            "trials_per_s": round(rate, 3), "baseline": "local, 1 worker",
            "speedup": round(rate / baseline_rate, 2) if baseline_rate else None,
            "same_results_as_baseline": same(results, baseline),
            "loadavg": [round(x, 2) for x in os.getloadavg()],
        }), flush=True)


if __name__ == "__main__":
    main()
