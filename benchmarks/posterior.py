"""Per-step cost of the command-history posterior (issue 8): one ``IntentionPosterior.update``.

The posterior runs on every control step (the 1 kHz-capable loop), after the candidates are
ranked. Cases, each timed over many steps of a hand moving toward a goal:

* ``update_pick_3`` — ``two_cups_symmetric``, hand free: three pick candidates;
* ``update_holding_3`` — the same scene holding the bottle: place + two pours (the held object
  carried by the commanded motion, an ROI target for the desk);
* ``update_sponge_2`` — ``sponge_table``: place and wipe, inside wiping's sweep band;
* ``update_sponge_fade_2`` — the same where the sponge starts, 14 cm up: above the band, in
  its fade (both the approach and the sweep are computed);
* ``update_cups_N`` — ``two_cups_symmetric`` with N extra empty cups on the desk (N + 3 pick
  candidates), to show the cost per candidate.

Baseline (same run, same candidates): ``engine.rank`` of the feasible actions — what the
controller already pays every step the hand moves — so ``ratio`` is the posterior's cost
relative to the ranking it sits on.

    python benchmarks/posterior.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

import numpy as np

from care_kb.cli.options import add_option, progress_from
from care_kb.inference import IntentionEngine, Motion
from care_kb.kb import KnowledgeBase
from care_kb.kb.editing import add_object, pose_at
from care_kb.kb.holding import put_in_hand
from care_kb.kb.namespaces import CARE
from care_kb.progress import Progress


def _timed(fn: Any, n: int) -> list[float]:
    for _ in range(20):
        fn()
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def _p99(values: list[float]) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(0.99 * len(s)))]


def _case(name: str, kb: KnowledgeBase, hand: np.ndarray, held: str | None, n: int) -> dict[str, Any]:
    engine = IntentionEngine(kb)
    post = engine.posterior()
    grip = None if held is None else np.linalg.inv(hand) @ kb.pose(held)
    commanded = hand.copy()
    commanded[:3, 3] += [0.0006, 0.0004, -0.0003]
    held_pose = None if grip is None else hand @ grip
    candidates = engine.candidates(ee=hand[:3, 3])
    reference = engine.reference_point(hand[:3, 3])
    feasible = engine.feasible()

    def update() -> None:
        post.update(candidates, Motion(hand, commanded, held, held_pose), 0.01)

    def rank() -> None:
        engine.rank(feasible, reference)

    samples = _timed(update, n)
    baseline = _timed(rank, n)
    engine.close()
    med, base = statistics.median(samples), statistics.median(baseline)
    return {"bench": "posterior", "case": name, "n": n, "candidates": len(candidates),
            "median_ms": round(med, 4), "p99_ms": round(_p99(samples), 4),
            "per_candidate_us": round(1e3 * med / max(1, len(candidates)), 2),
            "baseline": "rank", "baseline_median_ms": round(base, 4), "ratio": round(med / base, 3)}


def cases(n: int, quick: bool, progress: Progress) -> list[dict[str, Any]]:
    """Every case, ``n`` updates each; ``progress`` told of each as it ends."""
    lines: list[dict[str, Any]] = []
    extras = (5,) if quick else (5, 20)
    progress.start("posterior", 4 + len(extras))

    def measured(line: dict[str, Any]) -> None:
        lines.append(line)
        progress.advance(f"{line['case']}: median {line['median_ms']:.4f} ms")

    kb = KnowledgeBase.from_scene("two_cups_symmetric")
    hand = pose_at(0.55, 0.05, 0.95)
    measured(_case("update_pick_3", kb, hand, None, n))

    kb = KnowledgeBase.from_scene("two_cups_symmetric")
    bottle = kb.pose("bottle")
    bottle[2, 3] += 0.15
    put_in_hand(kb, "bottle", bottle)
    hand = bottle @ kb.grasps("bottle")[0].frame
    measured(_case("update_holding_3", kb, hand, "bottle", n))

    kb = KnowledgeBase.from_scene("sponge_table")
    sponge = kb.pose("sponge")
    sponge[2, 3] = 0.76  # inside the sweep band
    hand = sponge @ kb.grasps("sponge")[0].frame
    kb.set_pose("sponge", sponge)
    measured(_case("update_sponge_2", kb, hand, "sponge", n))

    kb = KnowledgeBase.from_scene("sponge_table")  # where it starts, 14 cm up: in the sweep's fade
    sponge = kb.pose("sponge")
    hand = sponge @ kb.grasps("sponge")[0].frame
    measured(_case("update_sponge_fade_2", kb, hand, "sponge", n))

    for extra in extras:
        kb = KnowledgeBase.from_scene("two_cups_symmetric")
        for i in range(extra):
            add_object(kb, f"mug{i}", CARE.Cup, on="desk")
        measured(_case(f"update_cups_{extra + 3}", kb, pose_at(0.55, 0.05, 0.95), None, n))
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_option(parser, "--quick", "500 updates a case instead of 5,000")
    add_option(parser, "--json", "one per case (else a line of text per case)")
    add_option(parser, "--progress")
    args = parser.parse_args(argv)
    n = 500 if args.quick else 5000
    with progress_from(args) as progress:
        lines = cases(n, args.quick, progress)
    for line in lines:
        if args.json:
            print(json.dumps(line))
        else:
            print(f"{line['case']:<21} {line['candidates']:>3} candidates  "
                  f"median {line['median_ms']:.4f} ms  "
                  f"p99 {line['p99_ms']:.4f} ms  ({line['per_candidate_us']:.1f} µs each; "
                  f"ranking {line['baseline_median_ms']:.4f} ms)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
