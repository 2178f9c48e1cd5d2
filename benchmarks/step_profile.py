"""Where a control step's CPU time goes: each stage's thread CPU time per step of the pour.

    python benchmarks/step_profile.py [--quick] [--mode shared|direct] [--seed N] --json

The scripted pour of ``benchmarks/step.py`` runs unpaced; each function of :data:`STAGES` is
wrapped in an inclusive timer of the loop thread's CPU time (``time.thread_time``: what
preemption on a shared machine does not inflate; the KB's worker thread is not counted), and
each stage's median and mean per step are reported with its calls per step. The stages nest
(``motion`` holds ``ik``), so they do not add up; ``pipeline`` is the controller's own
``pipeline_cpu``. cProfile's per-call cost distorts a loop of many small calls several times
over; these timers cost ~1 µs a call, so a stage's figure is high by about that per call. The
five slowest steps are listed with their largest stages (case ``slowest``): where to look
with a cProfile of exactly those steps. A tool for finding the cost, not a figure to quote:
the figures are ``benchmarks/step.py``'s (docs/decisions.md, "The step's own work trimmed").
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from care_kb.activity.executor import ActivityRunner
from care_kb.cli.options import add_option, progress_from
from care_kb.control import motion
from care_kb.control.controller import Controller
from care_kb.control.engagement import Engagement
from care_kb.control.pacing import Pacer
from care_kb.control.run import run
from care_kb.control.safety import SafetyFilter
from care_kb.control.session import Session
from care_kb.control.tasks import task
from care_kb.devices.scripted import ScriptedOperator
from care_kb.kb.commits import BackgroundCommits
from care_kb.robot.kinematics import Kinematics
from care_kb.sim.contacts import ContactMonitor
from care_kb.sim.executor import Executor

STAGES: dict[str, tuple[Any, str]] = {
    "safety_filter": (SafetyFilter, "filter"),
    "choose (inference, engagement)": (Controller, "_choose"),
    "activity runner (constraints)": (ActivityRunner, "step"),
    "engagement.choose": (Engagement, "choose"),
    "frame limit": (motion.MotionControl, "_limit_frame"),
    "motion (_move_to)": (motion.MotionControl, "_move_to"),
    "ik": (Kinematics, "ik"),
    "limit_joint_step (+ hand speed)": (motion, "limit_joint_step"),
    "execute": (motion.MotionControl, "_execute"),
    "set_joint_targets": (Executor, "set_joint_targets"),
    "contact check": (motion.MotionControl, "_contacts_now"),
    "contacts.near": (ContactMonitor, "near"),
    "contacts.depths": (ContactMonitor, "depths"),
    "kb (_write_kb)": (Controller, "_write_kb"),
    "kb commit (replay)": (BackgroundCommits, "_commit"),
    "kb dispatch (observe)": (BackgroundCommits, "_dispatch"),
    "report": (Controller, "_report"),
    "physics (advance)": (Executor, "advance"),
}
"""Each stage's label: the class (or module) and the name of the function it times."""
NOT_PIPELINE = ("pipeline", "physics (advance)")
"""Left out of a slowest step's largest stages: the whole, and the physics beside it."""


@contextmanager
def timed_stages(current: dict[str, float], calls: dict[str, int]) -> Iterator[None]:
    """Every stage wrapped in a thread-CPU timer adding to ``current`` and ``calls``; put
    back as it was (its owner's own attribute, or none: inherited) on leaving."""
    saved = [(owner, name, vars(owner).get(name)) for owner, name in STAGES.values()]

    def timed(label: str, f: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            start = time.thread_time()
            try:
                return f(*args, **kwargs)
            finally:
                current[label] += time.thread_time() - start
                calls[label] += 1
        return wrapper

    for label, (owner, name) in STAGES.items():
        setattr(owner, name, timed(label, getattr(owner, name)))
    try:
        yield
    finally:
        for owner, name, own in saved:
            if own is None:
                delattr(owner, name)
            else:
                setattr(owner, name, own)


def profile(mode: str, seed: int, seconds: float) -> list[dict[str, Any]]:
    """One row per stage (and per slowest step) of the scripted pour in ``mode``."""
    steps: list[dict[str, float]] = []
    current: dict[str, float] = defaultdict(float)
    calls: dict[str, int] = defaultdict(int)
    the_task = task("pour")
    with Session.from_scene("pouring", mode=mode, seed=seed) as session, timed_stages(current, calls):
        operator = ScriptedOperator(the_task.subgoals(session.world), seed=seed,
                                    dof="xyz" if mode == "shared" else "xyzrpy")

        def record(_report: object) -> None:
            row = dict(current)
            row["pipeline"] = session.controller.timings["pipeline_cpu"]
            steps.append(row)
            current.clear()

        current.clear()  # the session's start-up is not a step
        calls.clear()
        run(session, the_task, operator, seconds=seconds, on_step=record, paced=False,
            pacer=Pacer(100.0, False))
    n = len(steps)
    head = {"bench": "step_profile", "mode": mode, "seed": seed, "steps": n}
    rows = []
    for label in ["pipeline", *STAGES]:
        values = [row.get(label, 0.0) * 1e6 for row in steps]
        rows.append({**head, "case": label, "median_us": round(statistics.median(values), 1),
                     "mean_us": round(statistics.mean(values), 1),
                     "calls_per_step": round((n if label == "pipeline" else calls[label]) / n, 2)})
    for i in sorted(range(n), key=lambda i: -steps[i]["pipeline"])[:5]:
        largest = sorted(((k, v) for k, v in steps[i].items() if k not in NOT_PIPELINE),
                         key=lambda kv: -kv[1])[:5]
        rows.append({**head, "case": "slowest", "step": i,
                     "pipeline_ms": round(steps[i]["pipeline"] * 1e3, 2),
                     "stages_ms": {k: round(v * 1e3, 2) for k, v in largest}})
    return rows


def _line(row: dict[str, Any]) -> str:
    if row["case"] == "slowest":
        return f"  slowest step {row['step']}: {row['pipeline_ms']} ms CPU — {row['stages_ms']}"
    return (f"  {row['case']:<34} median {row['median_us']:8.1f}  mean {row['mean_us']:8.1f}"
            f"  calls/step {row['calls_per_step']:5.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_option(parser, "--quick", "a 15 s run instead of the whole task")
    add_option(parser, "--json", "one per stage and mode, and one per slowest step")
    add_option(parser, "--seed", "of the session and the simulated person", type=int, default=0)
    parser.add_argument("--mode", choices=("shared", "direct"), action="append",
                        help="the mode to profile (repeatable; default both, shared first)")
    add_option(parser, "--progress")
    args = parser.parse_args()
    modes = args.mode or ["shared", "direct"]
    seconds = 15.0 if args.quick else 60.0
    with progress_from(args) as progress:
        progress.start("step_profile", len(modes))
        results = []
        for mode in modes:
            results.append(profile(mode, args.seed, seconds))
            progress.advance(f"{mode} mode, {results[-1][0]['steps']} steps")
    for rows in results:
        if not args.json:
            print(f"{rows[0]['mode']} mode, seed {rows[0]['seed']}: {rows[0]['steps']} steps"
                  " (thread CPU µs per step)")
        for row in rows:
            print(json.dumps(row) if args.json else _line(row), flush=True)


if __name__ == "__main__":
    main()
