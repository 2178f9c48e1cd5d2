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

from care_kb.evaluation.study import StudyConfig, run_study

VOLATILE = ("wall_seconds", "cpu_seconds")


def same(a: list, b: list) -> bool:  # type: ignore[type-arg]
    strip = [{k: v for k, v in r.to_dict().items() if k not in VOLATILE} for r in a]
    return strip == [{k: v for k, v in r.to_dict().items() if k not in VOLATILE} for r in b]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 trials per task and mode instead of 6")
    parser.add_argument("--trials", type=int, default=None)
    parser.add_argument("--json", action="store_true", help="one JSON object per line (the default too)")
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
        results = run_study(config)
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
