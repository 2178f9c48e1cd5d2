"""A digest of every control step of the scripted pour: equal digests on two commits, equal results.

    python benchmarks/step_digest.py [--quick] [--seed N] --json

The pour of ``benchmarks/step.py`` runs unpaced (a faster-than-the-clock run waits at each KB
commit, so its results do not depend on the machine's speed) in shared and direct mode, for
three seeds from ``--seed``. Every step's command, commanded and executed hand frames, joint
configuration, activity, bindings, phase, events, held object, posterior, assistance and
candidates, and every simulated object's pose, go into a SHA-256, and at the end the KB's
triples without blank nodes (their labels differ from run to run). A change meant to make the
step cheaper and nothing else keeps every digest: run this on the change and on its base (a
worktree of it with ``PYTHONPATH``) and compare the lines. Not a timing: the figures are
``benchmarks/step.py``'s.
"""

from __future__ import annotations

import argparse
import hashlib
import json

import numpy as np
from rdflib import BNode

from care_kb.cli.options import add_option, progress_from
from care_kb.control.pacing import Pacer
from care_kb.control.report import StepReport
from care_kb.control.run import run
from care_kb.control.session import Session
from care_kb.control.tasks import task
from care_kb.devices.scripted import ScriptedOperator

MODES = ("shared", "direct")


def digest(mode: str, seed: int, seconds: float) -> dict[str, object]:
    """The pour's digest in ``mode`` with ``seed``, with its step count and outcome."""
    h = hashlib.sha256()
    steps = 0
    the_task = task("pour")
    with Session.from_scene("pouring", mode=mode, seed=seed) as session:
        operator = ScriptedOperator(the_task.subgoals(session.world), seed=seed,
                                    dof="xyz" if mode == "shared" else "xyzrpy")

        def record(r: StepReport) -> None:
            nonlocal steps
            steps += 1
            for a in (r.command, r.commanded, r.ee_pose, r.q):
                h.update(np.asarray(a, dtype=float).tobytes())
            h.update(repr((r.t, r.activity, sorted(r.bindings.items()), r.phase, r.events, r.held,
                           r.posterior, r.assistance, r.out_of_reach, r.candidates)).encode())
            for name, frame in session.controller.sim.poses().items():
                h.update(name.encode())
                h.update(np.asarray(frame, dtype=float).tobytes())

        summary = run(session, the_task, operator, seconds=seconds, on_step=record, paced=False,
                      pacer=Pacer(100.0, False))
        named = sorted(str(t) for t in session.controller.kb.graph
                       if not any(isinstance(x, BNode) for x in t))
        h.update("\n".join(named).encode())
    return {"bench": "step_digest", "case": f"{mode}:{seed}", "mode": mode, "seed": seed,
            "steps": steps, "success": summary.success, "digest": h.hexdigest()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_option(parser, "--quick", "one seed and a 15 s run instead of three seeds and the whole task")
    add_option(parser, "--json", "one per mode and seed")
    add_option(parser, "--seed", "the first of the three seeds (of the session and the simulated person)",
               type=int, default=0)
    add_option(parser, "--progress")
    args = parser.parse_args()
    seeds = [args.seed] if args.quick else [args.seed, args.seed + 1, args.seed + 2]
    seconds = 15.0 if args.quick else 60.0
    rows = []
    with progress_from(args) as progress:
        progress.start("step_digest", len(MODES) * len(seeds))
        for mode in MODES:
            for seed in seeds:
                rows.append(digest(mode, seed, seconds))
                progress.advance(f"{mode} mode, seed {seed}: {rows[-1]['steps']} steps")
    for row in rows:
        print(json.dumps(row) if args.json else row, flush=True)


if __name__ == "__main__":
    main()
