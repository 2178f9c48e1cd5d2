"""Grounding benchmark: problem generation and grounding on every scene and on generated worlds.

Cases (one JSON object per line with ``--json``):

* ``domain_parse`` — the first ``domain()`` call in the process (unified-planning import and
  PDDL parse; paid once per process);
* ``<scene>/state`` — :func:`care_kb.symbolic.facts.state` (prepared SPARQL);
* ``<scene>/problem`` — :func:`care_kb.symbolic.problem.make_problem` (objects, initial state
  by SPARQL, geometric atoms), as unified-planning ``Problem``;
* ``<scene>/ground`` and ``world_<n>/ground`` — our grounder (:func:`~care_kb.symbolic.
  grounding.ground`, from the KB: object types and static facts by SPARQL, static-first join)
  against the baseline ``ground_with_up`` (problem generation + unified-planning's
  ``GROUNDING`` compiler + mapping back) measured in the same run: ``speedup`` = baseline
  median / median. ``actions`` is our count; ``baseline_actions`` unified-planning's (it keeps
  self-pours, drops pours from closed bottles: see :mod:`care_kb.symbolic.grounding`);
  ``agree`` says both give the same set once its static simplifications are applied;
* ``world_<n>/problem`` — problem generation on the generated world.

Generated worlds come from ``benchmarks/worlds.py`` (``make_world(n, seed)``: tables with
bottles, cups and bowls of mixed contents); the seed is reported.

    python benchmarks/grounding.py [--quick] [--json] [--sizes 10,30,100] [--seed 0]

``--quick``: fewer repetitions, sizes 10 and 30.
"""

from __future__ import annotations

import argparse
import functools
import json
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from worlds import describe, make_world

from care_kb.cli.options import add_option, progress_from
from care_kb.kb import KnowledgeBase
from care_kb.kb.loading import scene_names
from care_kb.symbolic.domain import domain
from care_kb.symbolic.facts import state
from care_kb.symbolic.grounding import as_up_grounds, ground, ground_with_up, is_meaningful, normalised
from care_kb.symbolic.problem import make_problem


def timed(fn: Callable[[], Any], n: int) -> tuple[list[float], Any]:
    """``n`` timings in ms (after one untimed warm-up call) and the last result."""
    result = fn()
    samples = []
    for _ in range(n):
        start = time.perf_counter()
        result = fn()
        samples.append((time.perf_counter() - start) * 1000.0)
    return samples, result


def stats(samples: list[float]) -> dict[str, float]:
    ordered = sorted(samples)
    p99 = ordered[min(len(ordered) - 1, round(0.99 * (len(ordered) - 1)))]
    return {"median_ms": round(statistics.median(ordered), 3), "p99_ms": round(p99, 3)}


ECHO: Callable[[str], None] = print
"""Where result lines go: ``main`` points it at its progress's ``echo``, which keeps the bar whole."""


def emit(record: dict[str, Any], as_json: bool) -> None:
    record = {"bench": "grounding", **record}
    if as_json:
        ECHO(json.dumps(record))
    else:
        extra = ""
        if "baseline_median_ms" in record:
            extra = (
                f"  baseline {record['baseline']} {record['baseline_median_ms']:.1f} ms"
                f"  speedup {record['speedup']:.1f}x"
            )
        count = f"  actions {record['actions']}" if "actions" in record else ""
        ECHO(f"{record['case']:<28} n={record['n']:<3} median {record['median_ms']:9.2f} ms"
             f"  p99 {record['p99_ms']:9.2f} ms{count}{extra}")


def ground_case(case: str, kb: KnowledgeBase, n: int, n_baseline: int, as_json: bool, **extra: Any) -> None:
    samples, actions = timed(lambda: ground(kb), n)
    base_samples, base_actions = timed(lambda: ground_with_up(kb), n_baseline)
    ours, theirs = stats(samples), stats(base_samples)
    # the same set once unified-planning's static simplifications are applied (and its
    # meaningless self-pours dropped): tests/test_symbolic_grounding.py checks it on scenes
    up_view = {normalised(a) for a in base_actions if is_meaningful(a)}
    agree = set(as_up_grounds(actions, state(kb))) == up_view
    emit(
        {
            "case": case,
            "n": n,
            **ours,
            "actions": len(actions),
            "baseline": "ground_with_up",
            "baseline_n": n_baseline,
            "baseline_median_ms": theirs["median_ms"],
            "baseline_p99_ms": theirs["p99_ms"],
            "baseline_actions": len(base_actions),
            "speedup": round(theirs["median_ms"] / ours["median_ms"], 1),
            "agree": agree,
            **extra,
        },
        as_json,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_option(parser, "--quick", "fewer repetitions, sizes 10 and 30")
    add_option(parser, "--json", "one per case (else a line of text per case)")
    parser.add_argument("--sizes", default=None, help="generated world sizes (default 10,30,100)")
    add_option(parser, "--seed", "of the generated worlds", type=int, default=0)
    add_option(parser, "--progress")
    args = parser.parse_args(argv)
    global ECHO
    progress = progress_from(args)
    ECHO = progress.echo
    sizes = [int(s) for s in (args.sizes or ("10,30" if args.quick else "10,30,100")).split(",")]
    reps, base_reps = (3, 1) if args.quick else (20, 5)

    progress.start("grounding", len(scene_names()) + len(sizes),
                   work=len(scene_names()) * 10 + sum(sizes))  # a world's cost grows with its size
    start = time.perf_counter()
    domain()
    emit({"case": "domain_parse", "n": 1, **stats([(time.perf_counter() - start) * 1000.0])}, args.json)

    for scene in scene_names():
        kb = KnowledgeBase.from_scene(scene)
        samples, facts = timed(functools.partial(state, kb), reps)
        emit({"case": f"{scene}/state", "n": reps, **stats(samples), "facts": len(facts)}, args.json)
        samples, _ = timed(functools.partial(make_problem, kb), reps)
        emit({"case": f"{scene}/problem", "n": reps, **stats(samples)}, args.json)
        ground_case(f"{scene}/ground", kb, reps, base_reps, args.json)
        progress.advance(scene, work=10)

    for size in sizes:
        kb = make_world(size, seed=args.seed)
        counts = describe(kb)
        world_reps = max(3, reps // 2)
        samples, _ = timed(functools.partial(make_problem, kb), world_reps)
        emit(
            {"case": f"world_{size}/problem", "n": world_reps, **stats(samples), "seed": args.seed}, args.json
        )
        base = base_reps if size < 100 else max(1, base_reps // 2)
        ground_case(f"world_{size}/ground", kb, world_reps, base, args.json, seed=args.seed, classes=counts)
        progress.advance(f"world of {size} objects", work=size)
    progress.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
