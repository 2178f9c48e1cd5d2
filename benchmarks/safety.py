"""Fuzzed motion safety: every built-in scene, both modes, several dt, random and hostile commands.

    python benchmarks/safety.py [--quick] [--steps N] --json

Each (scene, mode) session is driven by a seeded command stream made of episodes: heading for
a random object of the scene (what engages the shared-mode activities: orient, approach, grasp,
lift), random twists, full-speed jitter that flips sign every step, bursts of zero commands,
of ``None`` (no new command: the deadman), of NaN / oversized / wrong-shape twists; each
episode at a dt drawn from :data:`DTS` or, in some, a new dt every step. After every step
:class:`care_kb.control.audit.MotionAudit` measures the executed motion (joint angles, hand
pose, PyBullet contacts and velocities). One JSON line per invariant: the steps checked, the
violations (target 0) and the worst ratio to its limit, with where it happened; a last line
``case = "all"`` has the totals and the wall time.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from care_kb.cli.options import add_option, progress_from
from care_kb.control.audit import INVARIANTS, MotionAudit, merge
from care_kb.control.session import Session
from care_kb.kb.loading import scene_names

DTS = (0.001, 0.004, 0.01, 0.02, 0.05, 0.1)
"""Control periods (s) the episodes use: 1 kHz to 10 Hz."""
EPISODE_STEPS = (20, 400)
"""Steps per episode (uniform)."""


def commands(session: Session, rng: np.random.Generator) -> Iterator[tuple[str, float, Any]]:
    """Endless (label, dt, twist) triples for ``session``."""
    names = list(session.sim.objects)
    while True:
        kind = str(rng.choice(["toward", "toward", "toward", "random", "jitter", "zero", "none",
                               "hostile", "toward_then_zero"]))
        steps = int(rng.integers(*EPISODE_STEPS))
        fixed_dt = float(rng.choice(DTS))
        varying = rng.random() < 0.2
        target = session.sim.object_pose(str(rng.choice(names)))[:3, 3] + rng.normal(0, 0.05, 3)
        target[2] += 0.1
        for i in range(steps):
            dt = float(rng.choice(DTS)) if varying else fixed_dt
            label = f"{kind}{'/varying-dt' if varying else ''}"
            if kind in ("toward", "toward_then_zero") and not (kind == "toward_then_zero" and i > steps // 2):
                d = target - session.controller.ee[:3, 3]
                n = float(np.linalg.norm(d))
                v = 0.25 * d / n if n > 1e-3 else np.zeros(3)
                yield label, dt, [*(v + rng.normal(0, 0.02, 3)), *rng.normal(0, 0.1, 3)]
            elif kind == "random":
                yield label, dt, [*rng.uniform(-0.4, 0.4, 3), *rng.uniform(-2.0, 2.0, 3)]
            elif kind == "jitter":
                sign = 1.0 if i % 2 == 0 else -1.0
                yield label, dt, [sign * 0.3, -sign * 0.3, sign * 0.2, sign * 1.5, 0.0, -sign * 1.5]
            elif kind == "none":
                yield label, dt, None
            elif kind == "hostile":
                bad = [[math.nan] * 6, [1e3, 0, 0, 0, 0, 0], [0.0] * 5, [math.inf, 0, 0, 0, 0, 0],
                       "fast", [[0.1, 0, 0], [0, 0, 0]], [0.5, 0.5, 0.5, 9.0, 9.0, 9.0]]
                yield label, dt, bad[int(rng.integers(len(bad)))] if rng.random() < 0.5 else \
                    [*rng.uniform(-0.3, 0.3, 3), *rng.uniform(-1.5, 1.5, 3)]
            else:  # zero, and the second half of toward_then_zero
                yield label, dt, [0.0] * 6


def fuzz(scene: str, mode: str, steps: int, seed: int) -> dict[str, dict[str, Any]]:
    rng = np.random.default_rng(seed)
    with Session.from_scene(scene, mode=mode, seed=seed) as session:
        audit = MotionAudit(session)
        stream = commands(session, rng)
        for _ in range(steps):
            label, dt, twist = next(stream)
            audit.before(label)
            report = session.step(twist, dt)
            audit.after(report, dt)
        return audit.summary()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_option(parser, "--quick", "6,000 steps instead of 100,000")
    parser.add_argument("--steps", type=int, default=None, help="total steps (default 100,000)")
    add_option(parser, "--seed", "session i's seed is N*1000 + i", type=int, default=0)
    add_option(parser, "--json", "one per invariant, then the totals (the output without it too)")
    add_option(parser, "--progress")
    args = parser.parse_args()
    total = args.steps if args.steps is not None else (6_000 if args.quick else 100_000)
    if total < 1:
        parser.error(f"--steps: expected a positive number, got {total}")
    cases = [(scene, mode) for scene in scene_names() for mode in ("shared", "direct")]
    per_case = math.ceil(total / len(cases))
    started = time.perf_counter()
    summaries = []
    with progress_from(args) as progress:  # a session without a violation counts as a success
        progress.start("safety", len(cases))
        for i, (scene, mode) in enumerate(cases):
            summaries.append(fuzz(scene, mode, per_case, args.seed * 1000 + i))
            found = sum(x["violations"] for x in summaries[-1].values())
            progress.advance(f"{scene} {mode}: {per_case} steps, {found} violations", found == 0, mode)
    merged = merge(summaries)
    for name in INVARIANTS:
        row = merged[name]
        print(json.dumps({"bench": "safety", "case": name, "steps": per_case * len(cases),
                          "checked": row["checked"], "violations": row["violations"],
                          "worst_ratio": row["worst_ratio"], "worst_at": row["worst_at"]}))
    print(json.dumps({"bench": "safety", "case": "all", "steps": per_case * len(cases),
                      "sessions": len(cases), "dts": list(DTS),
                      "violations": sum(merged[n]["violations"] for n in INVARIANTS),
                      "wall_s": round(time.perf_counter() - started, 1), "loadavg": list(os.getloadavg())}))


if __name__ == "__main__":
    main()
