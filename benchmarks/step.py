"""Per-step latency of the shared-autonomy pipeline, in the pouring scene, at each phase.

    python benchmarks/step.py [--quick] [--unpaced | --spin MS] --json

The scripted operator performs the pouring task (pick, pour, place) in shared mode; every
step's stage times are grouped by the activity phase active at that step. ``pipeline`` is the
controller's own work (safety, inference, constraints, IK, skills, KB effects and read-back);
``physics`` (one PyBullet step) is reported apart. Baseline: the same steps in direct mode
(safety + IK only), measured in the same run.

The stages are wall-clock times; ``pipeline_cpu`` is the same pipeline in the thread's CPU
time, which preemption on a shared machine does not inflate (each row carries the load
average). The steps in which an activity completes — three per pour, each paying a validated
KB transaction (PDDL effects, SHACL check, change events) — are the case ``completion``, not
counted in their phase's case; ``all`` has every step. ``over_5ms`` (``over_5ms_cpu``) counts
a case's steps whose pipeline took more than 5 ms of wall clock (of CPU time).

The loop is paced to the wall clock at 100 Hz, as a person's device drives it: the KB's
transactions run beside it (:mod:`care_kb.kb.commits`), in the time the loop sleeps. With
``--unpaced`` it runs as fast as it can, as a study does; then a step whose commit falls due
before the worker has finished waits for it, and those waits are in the figures. ``--spin MS``
polls the clock for the last MS of each period instead of sleeping (``Pacer.spin``): whether a
loop that stays awake gets a faster step than one that sleeps ~8 ms of each 10.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
from collections import defaultdict

from care_kb.cli.options import add_option, progress_from
from care_kb.control.pacing import Pacer
from care_kb.control.run import run
from care_kb.control.session import Session
from care_kb.control.tasks import task
from care_kb.devices.scripted import ScriptedOperator

STAGES = ("inference", "constraints", "safety_ik", "physics", "kb", "pipeline", "pipeline_cpu", "total")


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def measure(mode: str, seconds: float, seed: int, paced: bool = True,
            spin: float = 0.0) -> dict[str, dict[str, list[float]]]:
    the_task = task("pour")
    groups: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    with Session.from_scene("pouring", mode=mode, seed=seed) as session:
        operator = ScriptedOperator(the_task.subgoals(session.world), seed=seed,
                                    dof="xyz" if mode == "shared" else "xyzrpy")

        def record(report: object) -> None:
            r = report  # StepReport
            name = (r.activity or "none").split(" ")[0].lstrip("(")  # type: ignore[attr-defined]
            key = f"{name}:{r.phase}" if mode == "shared" else "direct"  # type: ignore[attr-defined]
            if any(e.get("kind") == "activity_done" for e in r.events):  # type: ignore[attr-defined]
                key = "completion"
            for stage, value in session.controller.timings.items():
                groups[key][stage].append(value * 1000.0)
                groups["all"][stage].append(value * 1000.0)

        run(session, the_task, operator, seconds=seconds, on_step=record, paced=paced,
            pacer=Pacer(100.0, paced, spin=spin))
    return groups


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_option(parser, "--quick", "a 15 s run instead of the whole task")
    add_option(parser, "--json", "one per case (else a Python dict per case)")
    add_option(parser, "--seed", "of the session and the simulated person", type=int, default=0)
    parser.add_argument("--unpaced", action="store_true", help="as fast as possible, not at 100 Hz")
    parser.add_argument("--spin", type=float, default=0.0, metavar="MS",
                        help="paced: poll the clock for the last MS of each period instead of sleeping")
    add_option(parser, "--progress")
    args = parser.parse_args()
    if args.spin < 0 or (args.spin and args.unpaced):
        parser.error(f"--spin must be >= 0 ms and needs a paced run, got {args.spin} with"
                     f"{'' if args.unpaced else 'out'} --unpaced")
    seconds = 15.0 if args.quick else 60.0
    spin = args.spin / 1000.0
    with progress_from(args) as progress:
        progress.start("step", 2)
        shared = measure("shared", seconds, args.seed, paced=not args.unpaced, spin=spin)
        progress.advance(f"shared mode, {len(shared['all']['total'])} steps")
        direct = measure("direct", seconds, args.seed, paced=not args.unpaced, spin=spin)["all"]
        progress.advance(f"direct mode (the baseline), {len(direct['total'])} steps")
    base_median = statistics.median(direct["pipeline"])
    base_cpu = statistics.median(direct["pipeline_cpu"])
    load = [round(x, 2) for x in os.getloadavg()]
    for case, stages in sorted(shared.items()):
        row: dict[str, object] = {"bench": "step", "case": case, "n": len(stages["total"])}
        for stage in STAGES:
            row[f"{stage}_median_ms"] = round(statistics.median(stages[stage]), 4)
            row[f"{stage}_p99_ms"] = round(_percentile(stages[stage], 0.99), 4)
            row[f"{stage}_max_ms"] = round(max(stages[stage]), 4)
        # issue 17's "no step over 5 ms": how many are, by the wall clock and by CPU time
        row["over_5ms"] = sum(v > 5.0 for v in stages["pipeline"])
        row["over_5ms_cpu"] = sum(v > 5.0 for v in stages["pipeline_cpu"])
        row["median_ms"] = row["pipeline_median_ms"]
        row["p99_ms"] = row["pipeline_p99_ms"]
        row["baseline"] = "direct_mode_pipeline"
        row["baseline_median_ms"] = round(base_median, 4)
        row["baseline_cpu_median_ms"] = round(base_cpu, 4)
        row["paced_hz"] = None if args.unpaced else 100
        row["spin_ms"] = args.spin
        row["loadavg"] = load
        print(json.dumps(row) if args.json else row, flush=True)


if __name__ == "__main__":
    main()
