"""The real-time loop: how well a paced run keeps the wall clock, at each control rate.

    python benchmarks/realtime.py [--quick] --json

The simulated person pours in the ``pouring`` scene with the loop paced to the wall clock
(as with a person's device, or teleop's ``--realtime``) at 100, 250 and 500 Hz, and once at
100 Hz with the browser view publishing (no browser connected: the view's own cost on the
loop; ``view_hz`` is the frames its process drew per wall second). Per case: the step's wall
time (median, p99, max; the pacer's own measure: the step's work, physics included, not the
sleep), the overruns (steps longer than their period) and the real-time factor (simulated
seconds per wall second; 1.0 keeps the clock). Baseline: the same run unpaced at 100 Hz, as
the study runs, measured in the same process.
"""

from __future__ import annotations

import argparse
import json
import os
import socket

from care_kb.cli.options import add_option, progress_from
from care_kb.control.run import run
from care_kb.control.session import Session
from care_kb.control.tasks import task
from care_kb.devices.scripted import ScriptedOperator


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def measure(rate: float, seconds: float, paced: bool, view: bool = False) -> dict[str, float | None]:
    the_task = task("pour")
    with Session.from_scene("pouring", seed=0) as session:
        operator = ScriptedOperator(the_task.subgoals(session.world), seed=0)
        live = None
        if view:
            from care_kb.view import LiveView

            live = LiveView(session, port=_free_port())
        try:
            summary = run(session, the_task, operator, seconds=seconds, dt=1.0 / rate, paced=paced,
                          on_step=live.publish if live is not None else None)
        finally:
            if live is not None:
                live.close()
    timing = summary.timing
    assert timing is not None
    drawn = live.frames_drawn if live is not None else None
    return {"view_hz": round(drawn / timing.wall_seconds, 1) if drawn else None,
            "steps": len(timing.step_ms), "median_ms": round(timing.percentile(50), 3),
            "p99_ms": round(timing.percentile(99), 3), "max_ms": round(max(timing.step_ms), 3),
            "overruns": timing.overruns, "realtime_factor": round(timing.realtime_factor, 3),
            "success": summary.success}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_option(parser, "--quick", "5 simulated seconds a case, not 20")
    add_option(parser, "--json", "one per case (else a line of text per case)")
    add_option(parser, "--progress")
    args = parser.parse_args()
    seconds = 5.0 if args.quick else 20.0
    cases = [("paced_100hz", 100.0, False), ("paced_250hz", 250.0, False), ("paced_500hz", 500.0, False),
             ("paced_100hz_view", 100.0, True)]
    progress = progress_from(args)  # no success rate: a case runs 5 or 20 s of a ~27 s pour
    progress.start("realtime", 1 + len(cases))
    baseline = measure(100.0, seconds, paced=False)
    progress.advance("unpaced_100hz (the baseline)")
    for case, rate, view in cases:
        row = measure(rate, seconds, paced=True, view=view)
        progress.advance(f"{case}: real-time factor {row['realtime_factor']}")
        out = {"bench": "realtime", "case": case, "rate_hz": rate, "seconds": seconds, **row,
               "baseline": "unpaced_100hz", "baseline_median_ms": baseline["median_ms"],
               "baseline_realtime_factor": baseline["realtime_factor"],
               "load": round(os.getloadavg()[0], 2)}
        print(json.dumps(out) if args.json else
              f"{case}: median {row['median_ms']} ms, p99 {row['p99_ms']} ms, {row['overruns']} overruns "
              f"of {row['steps']}, real-time factor {row['realtime_factor']}", flush=True)
    progress.finish()


if __name__ == "__main__":
    main()
