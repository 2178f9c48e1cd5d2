"""Intention-inference benchmark (issue 3): the precondition graph against the naive way.

Worlds from ``benchmarks/worlds.py`` (``make_world(n, seed, rooms=…)``): tables carrying
bottles, cups, bowls and cereal bowls of mixed contents, spread over several rooms 10 m apart,
and one manipulator on a wheelchair (its base moves). For each size (10, 100, 1,000 objects):

* ``build_reach`` — creating the live graph that covers the objects within reach of the base
  (``IntentionEngine(kb, reach=R)``: grounding, state, roles, distance points);
* ``build_world`` — the graph of the whole world, for the sizes whose estimated build stays
  under a minute (the others are reported as skipped, with the estimate);
* ``query_within_reach`` / ``query_within_reach_holding`` — ``engine.feasible()`` on the live
  graph, hand free / holding a bottle (lazy distance-based geometric checks run); baseline
  ``naive_reground_within_reach``: on each query read the objects and the state from the KB
  (SPARQL), keep those within reach, ground them and evaluate every precondition;
* ``query_world`` — the whole-world graph's query; baseline ``naive_reground``: ``ground(kb)``
  and ``state(kb)`` and every precondition evaluated on each query, as the thesis describes;
* beside the naive baseline of each query case, the fair one (``cached_baseline_median_ms``,
  ``speedup_vs_cached``): :class:`CachedEvaluator` — grounding cached, facts in memory, only
  the evaluation of every precondition per query;
* ``fact_change`` — one fact flipped in the graph (``graph.apply``): the edges of its two
  conditions move between the tables; ``free robot_arm`` (the fact with most edges) and an
  ``on`` fact are timed;
* ``apply_effects`` — one action's effects written through the KB (a validated transaction):
  ``median_ms`` is the graph's event handling (``facts_of_change`` + edge moves),
  ``end_to_end_median_ms`` the whole ``apply_effects`` (SHACL validation included);
* ``follow_base_move`` — the base moves to another table or room: the live graph adds the
  objects entering reach and removes those leaving; baseline ``rebuild`` builds the reach graph
  afresh at the new pose.

Each line: ``median_ms``, ``p99_ms`` (wall), ``cpu_median_ms`` (thread CPU time, which a loaded
machine does not inflate), the graph's edge counts against the thesis' n·a·p bound where it
applies, and ``baseline_median_ms`` / ``speedup`` where there is a baseline. Figures and the
command are recorded in ``docs/bench_inference.md``.

    python benchmarks/inference.py [--quick] [--json] [--sizes 10,100,1000] [--seed S]
                                   [--rooms R] [--reach METRES]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from worlds import make_world

from care_kb.cli.options import add_option, progress_from
from care_kb.inference import DEFAULT_REACH, GeometricRegistry, IntentionEngine
from care_kb.inference.points import DistancePoints
from care_kb.inference.sync import within_reach
from care_kb.kb import CARE, WORLD, KnowledgeBase
from care_kb.symbolic.domain import domain
from care_kb.symbolic.facts import (
    accepts_facts,
    apply_effects,
    object_types,
    state,
)
from care_kb.symbolic.grounding import ground, ground_facts
from care_kb.symbolic.types import Fact, GroundAction

ARM = "robot_arm"
WORLD_BUILD_LIMIT_S = 60.0
TABLE_SPACING = 1.2
ROOM_SPACING = 10.0


# --------------------------------------------------------------------------- measuring
class Samples:
    def __init__(self) -> None:
        self.wall: list[float] = []
        self.cpu: list[float] = []

    def add(self, wall_s: float, cpu_s: float) -> None:
        self.wall.append(wall_s * 1000.0)
        self.cpu.append(cpu_s * 1000.0)


def timed(fn: Callable[[], Any], n: int, warmup: int = 1) -> Samples:
    for _ in range(warmup):
        fn()
    out = Samples()
    for _ in range(n):
        start, cpu = time.perf_counter(), time.thread_time()
        fn()
        out.add(time.perf_counter() - start, time.thread_time() - cpu)
    return out


def p99(values: list[float]) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, math.ceil(0.99 * len(ordered)) - 1)]


def record(case: str, n: int, samples: Samples, **extra: Any) -> dict[str, Any]:
    out: dict[str, Any] = {
        "bench": "inference",
        "case": case,
        "n": n,
        "median_ms": round(statistics.median(samples.wall), 4),
        "p99_ms": round(p99(samples.wall), 4),
        "cpu_median_ms": round(statistics.median(samples.cpu), 4),
        "samples": len(samples.wall),
    }
    out.update(extra)
    return out


def with_baseline(line: dict[str, Any], name: str, baseline: Samples) -> dict[str, Any]:
    base = statistics.median(baseline.wall)
    line.update(
        baseline=name,
        baseline_median_ms=round(base, 3),
        baseline_cpu_median_ms=round(statistics.median(baseline.cpu), 3),
        baseline_samples=len(baseline.wall),
        speedup=round(base / line["median_ms"], 1) if line["median_ms"] > 0 else None,
    )
    return line


# ------------------------------------------------------------------------------ naive way
def naive_world(kb: KnowledgeBase, registry: GeometricRegistry) -> list[GroundAction]:
    """The thesis' slow way: ground everything and test every precondition, per query."""
    facts = state(kb)
    geometric = domain().geometric
    check = registry.bind(kb)
    return sorted(
        a
        for a in ground(kb)
        if all(check(c.fact) == c.positive if c.fact.predicate in geometric else c.holds(facts)
               for c in a.preconditions)
    )


def naive_within_reach(kb: KnowledgeBase, registry: GeometricRegistry, reach: float) -> list[GroundAction]:
    """The slow way restricted to the objects within reach: read, filter, ground, test."""
    dom = domain()
    types = object_types(kb)
    base = kb.pose(ARM)[:3, 3]
    points = DistancePoints(kb)  # fresh: class data and poses read again from the KB
    near = {n: t for n, t in types.items() if within_reach(points, dom, n, t, base, reach)}
    facts = state(kb)
    static = accepts_facts(kb, types)
    check = registry.bind(kb)
    return sorted(
        a
        for a in ground_facts(near, static, dom=dom)
        if all(check(c.fact) == c.positive if c.fact.predicate in dom.geometric else c.holds(facts)
               for c in a.preconditions)
    )


class CachedEvaluator:
    """The strongest evaluator without a graph: the grounding done once (the actions sorted
    once, so a query's answer needs no sort), the facts read once into a set, and each query
    only evaluates every action's preconditions — the symbolic ones against the set, the
    geometric ones by the same registry the graph uses. It is told nothing when the world
    changes (the graph follows the KB's changes; keeping this cache true would cost a re-read),
    so it is the most favourable comparison for the baseline."""

    def __init__(self, kb: KnowledgeBase, registry: GeometricRegistry, reach: float | None) -> None:
        dom = domain()
        types = object_types(kb)
        if reach is not None:
            base = kb.pose(ARM)[:3, 3]
            points = DistancePoints(kb)
            types = {n: t for n, t in types.items() if within_reach(points, dom, n, t, base, reach)}
            actions = ground_facts(types, accepts_facts(kb, types), dom=dom)
        else:
            actions = ground(kb)
        self.geometric = dom.geometric
        self.actions = sorted(actions)
        self.facts = frozenset(state(kb))
        self.check = registry.bind(kb)

    def feasible(self) -> list[GroundAction]:
        facts, check, geometric = self.facts, self.check, self.geometric
        return [a for a in self.actions
                if all(check(c.fact) == c.positive if c.fact.predicate in geometric else c.holds(facts)
                       for c in a.preconditions)]


def with_cached(line: dict[str, Any], cached: Samples) -> dict[str, Any]:
    """The fair baseline beside the naive one: :class:`CachedEvaluator`'s query."""
    base = statistics.median(cached.wall)
    line.update(
        cached_baseline="cached_grounding_facts_in_memory",
        cached_baseline_median_ms=round(base, 4),
        cached_baseline_cpu_median_ms=round(statistics.median(cached.cpu), 4),
        speedup_vs_cached=round(base / line["median_ms"], 1) if line["median_ms"] > 0 else None,
    )
    return line


def estimated_world_actions(kb: KnowledgeBase) -> int:
    """How many actions grounding the whole world would give (counted, not built)."""
    dom = domain()
    types = object_types(kb)
    count = {t: 0 for t in dom.parents}
    for t in types.values():
        for a in dom.ancestors(t):
            count[a] = count.get(a, 0) + 1
    accepts = len(accepts_facts(kb, types))
    arms = count.get("manipulator", 0)
    total = 2 * count.get("portable", 0) * count.get("support", 0) * arms
    total += count.get("bottle", 0) * accepts * arms  # pours (a bottle into itself aside)
    total += count.get("wipingtool", 0) * count.get("surface", 0) * arms
    total += 4 * count.get("articulated", 0) * arms
    return total


# ----------------------------------------------------------------------------- the world
def base_positions(kb: KnowledgeBase) -> list[tuple[float, float, float]]:
    """In front of each table's middle (0.5 m from it), the tables of every room in turn."""
    spots = []
    for name in kb.instances(CARE.Table):
        T = kb.pose(name)
        x, y = float(T[0, 3]), float(T[1, 3])
        spots.append((round(y // ROOM_SPACING), x, (x - 0.1, y + 0.4, 0.6)))
    spots.sort()
    return [p for _, _, p in spots]


def move_base(kb: KnowledgeBase, xyz: tuple[float, float, float]) -> None:
    T = kb.pose(ARM)
    T[:3, 3] = xyz
    kb.set_pose(ARM, T)


def named(engine: IntentionEngine, text: str) -> GroundAction:
    return next(a for a in engine.graph.paths if str(a) == text)


# ------------------------------------------------------------------------------ one size
def bench_size(n: int, args: argparse.Namespace) -> list[dict[str, Any]]:
    quick = args.quick
    lines: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    kb = make_world(n, seed=args.seed, rooms=args.rooms, validate=False)
    world_s = time.perf_counter() - t0
    n_objects = len(object_types(kb))
    spots = base_positions(kb)
    move_base(kb, spots[0])
    reach = args.reach
    registry = GeometricRegistry.default(reach)

    # ---- build: the reachable set
    builds = Samples()
    for _ in range(1 if quick else 3):
        start, cpu = time.perf_counter(), time.thread_time()
        probe = IntentionEngine(kb, reach=reach, registry=registry, subscribe=False)
        builds.add(time.perf_counter() - start, time.thread_time() - cpu)
    stats = probe.graph.stats()
    lines.append(
        record(
            "build_reach", n, builds, objects_in_world=n_objects, covered=len(probe.live.scope),
            reach_m=reach, world_generation_s=round(world_s, 2), **stats.as_dict(),
        )
    )

    # ---- build: the whole world, where it stays under a minute
    per_action_s = args.per_action_s or 1e-3  # measured on the first size built; 1 ms before
    estimate = estimated_world_actions(kb)
    world_engine: IntentionEngine | None = None
    if estimate * per_action_s <= WORLD_BUILD_LIMIT_S and (not quick or n <= 100):
        samples = Samples()
        start, cpu = time.perf_counter(), time.thread_time()
        world_engine = IntentionEngine(kb, registry=registry)  # follows the KB from now on
        samples.add(time.perf_counter() - start, time.thread_time() - cpu)
        ws = world_engine.graph.stats()
        args.per_action_s = max(args.per_action_s or 0.0, samples.wall[0] / 1000.0 / max(1, ws.actions))
        lines.append(record("build_world", n, samples, objects_in_world=n_objects, **ws.as_dict()))
    else:
        lines.append(
            {
                "bench": "inference", "case": "build_world", "n": n, "skipped": True,
                "estimated_actions": estimate,
                "estimated_s": round(estimate * per_action_s, 1),
                "reason": f"estimated build over {WORLD_BUILD_LIMIT_S:.0f} s"
                if not quick or n <= 100 else "--quick",
            }
        )

    # ---- the live reach graph
    engine = IntentionEngine(kb, reach=reach, registry=registry, subscribe=False)
    handler_times = Samples()

    def handler(change: Any) -> None:
        start, cpu = time.perf_counter(), time.thread_time()
        engine.live.on_change(change)
        handler_times.add(time.perf_counter() - start, time.thread_time() - cpu)

    kb.subscribe(handler)
    reps = 200 if quick else 2000
    naive_reps = 2 if quick else 5

    # hand free
    feasible = engine.feasible()
    q = timed(engine.feasible, reps, warmup=5)
    naive = timed(lambda: naive_within_reach(kb, registry, reach), naive_reps)
    assert naive_within_reach(kb, registry, reach) == feasible, "live graph and naive way disagree"
    cached = CachedEvaluator(kb, registry, reach)
    assert cached.feasible() == feasible, "live graph and cached evaluator disagree"
    lines.append(
        with_cached(with_baseline(
            record("query_within_reach", n, q, feasible=len(feasible), edges=engine.graph.stats().edges),
            "naive_reground_within_reach",
            naive,
        ), timed(cached.feasible, reps // 4, warmup=2))
    )

    # holding a bottle (geometric checks run)
    # holding a filled bottle, uncapped first if need be (a KB update), so that pours are offered
    filled = {f.args[0] for f in engine.graph.facts if f.predicate == "filled"}
    bottles = sorted(
        a for a in feasible if a.name == "pick" and kb.is_a(a.args[0], CARE.Bottle) and a.args[0] in filled
    )
    if bottles and Fact("opened", (bottles[0].args[0],)) not in engine.graph.facts:
        kb.update(
            "DELETE { ?b care:opened false } INSERT { ?b care:opened true } WHERE {}",
            {"b": WORLD[bottles[0].args[0]]},
        )
    held_line = None
    if bottles:
        pick = bottles[0]
        apply_effects(kb, pick)
        feasible_h = engine.feasible()
        calls0 = sum(registry.calls.values())
        q = timed(engine.feasible, reps, warmup=5)
        geometric_per_query = (sum(registry.calls.values()) - calls0) / (reps + 5)
        naive = timed(lambda: naive_within_reach(kb, registry, reach), naive_reps)
        assert naive_within_reach(kb, registry, reach) == feasible_h
        cached = CachedEvaluator(kb, registry, reach)
        assert cached.feasible() == feasible_h
        cached_q = timed(cached.feasible, reps // 4, warmup=2)
        held_line = with_baseline(
            record(
                "query_within_reach_holding", n, q, holding=pick.args[0], feasible=len(feasible_h),
                geometric_checks_per_query=round(geometric_per_query, 2),
            ),
            "naive_reground_within_reach",
            naive,
        )
        lines.append(with_cached(held_line, cached_q))
        place = next(a for a in engine.graph.paths if a.name == "place" and a.args[:2] == pick.args[:2])
        apply_effects(kb, place)

    # ---- whole-world query against the naive whole-world way
    if world_engine is not None:
        feasible_w = world_engine.feasible()
        q = timed(world_engine.feasible, max(20, reps // 10), warmup=2)
        naive = timed(lambda: naive_world(kb, registry), naive_reps if n <= 100 else 1)
        assert naive_world(kb, registry) == feasible_w
        cached = CachedEvaluator(kb, registry, None)
        assert cached.feasible() == feasible_w
        lines.append(
            with_cached(with_baseline(
                record("query_world", n, q, feasible=len(feasible_w), edges=world_engine.graph.stats().edges),
                "naive_reground",
                naive,
            ), timed(cached.feasible, max(20, reps // 10), warmup=2))
        )
        world_engine.close()

    # ---- one fact change in the graph
    graph = engine.graph
    for fact in (Fact("free", (ARM,)), next((f for f in sorted(graph.facts) if f.predicate == "on"), None)):
        if fact is None:
            continue
        holds = fact in graph.facts
        moved = [0]

        def flip(fact: Fact = fact, moved: list[int] = moved) -> None:
            if fact in graph.facts:
                moved[0] = graph.apply(removed=(fact,))
            else:
                moved[0] = graph.apply(added=(fact,))

        samples = timed(flip, reps * 2 + (1 if holds else 0), warmup=2)
        if (fact in graph.facts) != holds:
            flip()
        lines.append(record("fact_change", n, samples, fact=str(fact), edges_moved=moved[0]))
    graph.check_invariants()

    # ---- one action's effects through the KB
    feasible = engine.feasible()
    pick = next(a for a in feasible if a.name == "pick")
    place = next(a for a in engine.graph.paths if a.name == "place" and a.args[:2] == pick.args[:2])
    end_to_end = Samples()
    handler_times.wall.clear()
    handler_times.cpu.clear()
    for i in range(20 if quick else 100):
        action = pick if i % 2 == 0 else place
        start, cpu = time.perf_counter(), time.thread_time()
        apply_effects(kb, action)
        end_to_end.add(time.perf_counter() - start, time.thread_time() - cpu)
    line = record("apply_effects", n, handler_times, action=f"{pick} / {place}")
    line.update(
        end_to_end_median_ms=round(statistics.median(end_to_end.wall), 3),
        end_to_end_cpu_median_ms=round(statistics.median(end_to_end.cpu), 3),
    )
    lines.append(line)
    engine.graph.check_invariants()

    # ---- following the base as it moves
    handler_times.wall.clear()
    handler_times.cpu.clear()
    end_to_end = Samples()
    rebuild = Samples()
    entering: list[int] = []
    leaving: list[int] = []
    route = spots[1 : 1 + (3 if quick else 8)] or [(spots[0][0] + TABLE_SPACING, spots[0][1], 0.6)]
    if len(route) < 2:
        route = [*route, (spots[0][0], spots[0][1] + ROOM_SPACING / 2, 0.6)]
    route.append(spots[0])
    for spot in route:
        before = set(engine.live.scope)
        start, cpu = time.perf_counter(), time.thread_time()
        move_base(kb, spot)
        end_to_end.add(time.perf_counter() - start, time.thread_time() - cpu)
        after = set(engine.live.scope)
        entering.append(len(after - before))
        leaving.append(len(before - after))
        start, cpu = time.perf_counter(), time.thread_time()
        fresh = IntentionEngine(kb, reach=reach, registry=registry, subscribe=False)
        rebuild.add(time.perf_counter() - start, time.thread_time() - cpu)
        assert fresh.feasible() == engine.feasible() and fresh.graph.objects == engine.graph.objects
    line = record(
        "follow_base_move", n, handler_times, moves=len(route),
        entering_median=statistics.median(entering), leaving_median=statistics.median(leaving),
        end_to_end_median_ms=round(statistics.median(end_to_end.wall), 3),
    )
    lines.append(with_baseline(line, "rebuild", rebuild))
    kb.unsubscribe(handler)
    engine.graph.check_invariants()
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_option(parser, "--quick", "fewer repetitions; whole world only up to 100")
    add_option(parser, "--json", "one per case and size (else a Python dict each)")
    parser.add_argument("--sizes", default="10,100,1000")
    add_option(parser, "--seed", "of the generated worlds and the queries", type=int, default=0)
    add_option(parser, "--progress")
    parser.add_argument("--rooms", type=int, default=3)
    parser.add_argument("--reach", type=float, default=DEFAULT_REACH)
    args = parser.parse_args(argv)
    args.per_action_s = None
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    # warm-up: the domain parse and the first SPARQL query are paid once per process
    IntentionEngine(make_world(5, seed=args.seed, validate=False), subscribe=False).feasible()
    header = {"bench": "inference", "case": "setup", "seed": args.seed, "rooms": args.rooms,
              "reach_m": args.reach, "sizes": sizes, "quick": args.quick}
    print(json.dumps(header) if args.json else header, flush=True)
    with progress_from(args) as progress:
        progress.start("inference", len(sizes), work=sum(sizes))  # a world's cost grows with its size
        for n in sizes:
            for line in bench_size(n, args):
                progress.echo(json.dumps(line) if args.json
                              else str({k: v for k, v in line.items() if k not in ("bench",)}))
            progress.advance(f"{n} objects", work=n)
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
