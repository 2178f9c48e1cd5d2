"""KB benchmark: SPARQL select and update latency on worlds of 100 / 1,000 / 10,000 objects.

Worlds are generated programmatically: bottles and cups (alternating) on tables of 4 x 4
places, the tables in a row, plus the manipulator and the five contents. Each case runs in
the same process against a baseline:

* ``load_world`` — ``KnowledgeBase(world)``: the static graph and the world copied into the
  recording store (no validation; no baseline);
* ``select_by_class`` — ``SELECT ?o WHERE { ?o a ?cls }`` with ``cls`` bound (``care:Cup``);
* ``select_on_support`` — ``SELECT ?o WHERE { ?o care:on ?s }`` with ``s`` bound (a table);
* ``select_facts`` — ``SELECT ?p ?v WHERE { ?o ?p ?v }`` with ``o`` bound (one object);
* ``select_subclass`` — every container, through ``a/rdfs:subClassOf*`` (a property path);
* ``update_prepared`` — toggle one bottle's ``care:opened`` with a prepared update and
  ``initBindings`` inside ``kb.transaction(validate=False)``;
* ``update_validated`` — the same toggle through ``kb.update`` (parse, transaction, SHACL
  check of the constraints of the touched node that read ``care:opened``, change event),
  baseline the prepared update followed by every shape of the touched node
  (``fastshacl.violations`` with a focus, no ``changed``: the check before it was narrowed);
* ``validate_world`` — SHACL validation of every world instance (``kb.check_world``'s job):
  :mod:`care_kb.kb.fastshacl` (each SPARQL constraint parsed once) against pyshacl on the
  same shapes graph with rdflib parsing each query string per focus node (baseline only at
  100 objects: it grows by ~30 ms per instance; the case runs up to 1,000).

Wall-clock times are ``*_ms``; ``cpu_median_ms`` is the same calls' thread CPU time, which a
loaded machine does not inflate.

For the selects and ``update_prepared`` the measured path is the *prepared* query with
``initBindings`` (``kb.query``, prepared once and cached by text) and the baseline is the same
query as an *unprepared string* with the value formatted in (``graph.query(text)``, parsed
every call). Each line reports ``median_ms``, ``p99_ms``, ``baseline_median_ms`` and
``speedup`` (baseline median / median).

    python benchmarks/kb.py [--quick] [--json] [--sizes 100,1000,10000] [--n N] [--seed S]
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import pyshacl
from rdflib import RDF, Graph, Literal, URIRef
from rdflib.plugins.sparql import prepareUpdate

from care_kb.cli.options import add_option, progress_from
from care_kb.geometry import translation
from care_kb.kb import CARE, PREFIXES, WORLD, KnowledgeBase, fastshacl
from care_kb.kb.objects import add_pose

PLACES = 4  # a table holds PLACES x PLACES objects, 0.2 m apart
TABLE = 0.8
PREFIX_TEXT = "".join(f"PREFIX {p}: <{ns}>\n" for p, ns in PREFIXES.items())


def make_world(n_objects: int) -> Graph:
    """Bottles and cups on tables; the manipulator; the contents."""
    g = Graph()
    arm = WORLD.robot_arm
    g.add((arm, RDF.type, CARE.Manipulator))
    g.add((arm, CARE.free, Literal(True)))
    add_pose(g, arm, translation([0.0, 0.0, 0.6]))
    for content in ("Water", "Juice", "Coffee", "Milk", "Cereal"):
        g.add((WORLD[content.lower()], RDF.type, CARE[content]))
    per_table = PLACES * PLACES
    n_tables = -(-n_objects // per_table)
    for t in range(n_tables):
        table = WORLD[f"table{t}"]
        x0 = 1.0 * t
        g.add((table, RDF.type, CARE.Table))
        g.add((table, CARE.clean, Literal(False)))
        add_pose(g, table, translation([x0, -0.4, 0.0]))
        for k in range(min(per_table, n_objects - t * per_table)):
            i = t * per_table + k
            obj = WORLD[f"obj{i}"]
            x = x0 + 0.1 + 0.2 * (k % PLACES)
            y = -0.3 + 0.2 * (k // PLACES)
            add_pose(g, obj, translation([x, y, 0.72]))
            g.add((obj, CARE.on, table))
            if i % 2 == 0:
                g.add((obj, RDF.type, CARE.Bottle))
                g.add((obj, CARE.filled, WORLD.water))
                g.add((obj, CARE.empty, Literal(False)))
                g.add((obj, CARE.opened, Literal(True)))
            else:
                g.add((obj, RDF.type, CARE.Cup))
                g.add((obj, CARE.empty, Literal(True)))
    return g




class Samples(list[float]):
    """Wall-clock milliseconds, with the CPU milliseconds of the same calls in ``cpu``."""

    def __init__(self) -> None:
        super().__init__()
        self.cpu: list[float] = []


def timed(fn: Callable[[int], Any], n: int, warmup: int = 3) -> Samples:
    for i in range(warmup):
        fn(i)
    out = Samples()
    for i in range(n):
        start, cpu = time.perf_counter(), time.thread_time()
        fn(i)
        out.append((time.perf_counter() - start) * 1000.0)
        out.cpu.append((time.thread_time() - cpu) * 1000.0)
    return out


def stats(samples: list[float]) -> tuple[float, float]:
    ordered = sorted(samples)
    p99 = ordered[min(len(ordered) - 1, round(0.99 * (len(ordered) - 1)))]
    return statistics.median(ordered), p99


def record(
    case: str,
    objects: int,
    samples: list[float],
    baseline: str | None = None,
    base: list[float] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    median, p99 = stats(samples)
    row: dict[str, Any] = {
        "bench": "kb",
        "case": case,
        "objects": objects,
        "n": len(samples),
        "median_ms": round(median, 4),
        "p99_ms": round(p99, 4),
    }
    if isinstance(samples, Samples) and samples.cpu:
        row["cpu_median_ms"] = round(statistics.median(samples.cpu), 4)
    if baseline is not None and base:
        b_median, b_p99 = stats(base)
        row.update(
            baseline=baseline,
            baseline_median_ms=round(b_median, 4),
            baseline_p99_ms=round(b_p99, 4),
            speedup=round(b_median / median, 1) if median > 0 else None,
        )
        if isinstance(base, Samples) and base.cpu:
            row["baseline_cpu_median_ms"] = round(statistics.median(base.cpu), 4)
    row.update(extra)
    return row


def bench_size(
    n_objects: int, reps: int, rng: random.Random, validate_up_to: int = 1000
) -> list[dict[str, Any]]:
    rows = []
    world = make_world(n_objects)
    built: list[KnowledgeBase] = []
    load = timed(lambda i: built.append(KnowledgeBase(world)), 1, warmup=0)
    kb = built[0]
    rows.append(record("load_world", n_objects, load, triples=len(kb.graph)))
    objects = [f"obj{i}" for i in range(n_objects)]
    tables = sorted({str(o) for o in world.objects(None, CARE.on)})
    picks = [rng.choice(objects) for _ in range(reps + 10)]
    table_picks = [rng.choice(tables) for _ in range(reps + 10)]

    def compare(
        case: str,
        prepared_text: str,
        binding: Callable[[int], dict[str, Any]],
        formatted: Callable[[int], str],
    ) -> None:
        count = [0]

        def prepared(i: int) -> None:
            count[0] = len(list(kb.query(prepared_text, binding(i))))

        def unprepared(i: int) -> None:
            count[0] = len(list(kb.graph.query(PREFIX_TEXT + formatted(i))))

        fast = timed(prepared, reps)
        rows_found = count[0]
        slow = timed(unprepared, reps)
        rows.append(record(case, n_objects, fast, "unprepared_string", slow, rows=rows_found))

    compare(
        "select_by_class",
        "SELECT ?o WHERE { ?o a ?cls }",
        lambda i: {"cls": CARE.Cup},
        lambda i: f"SELECT ?o WHERE {{ ?o a <{CARE.Cup}> }}",
    )
    compare(
        "select_on_support",
        "SELECT ?o WHERE { ?o care:on ?s }",
        lambda i: {"s": URIRef(table_picks[i])},
        lambda i: f"SELECT ?o WHERE {{ ?o care:on <{table_picks[i]}> }}",
    )
    compare(
        "select_facts",
        "SELECT ?p ?v WHERE { ?o ?p ?v }",
        lambda i: {"o": WORLD[picks[i]]},
        lambda i: f"SELECT ?p ?v WHERE {{ <{WORLD[picks[i]]}> ?p ?v }}",
    )
    compare(
        "select_subclass",
        "SELECT ?o WHERE { ?o a/rdfs:subClassOf* ?cls }",
        lambda i: {"cls": CARE.Container},
        lambda i: f"SELECT ?o WHERE {{ ?o a/rdfs:subClassOf* <{CARE.Container}> }}",
    )

    # Updates: toggle care:opened of one bottle (true <-> false), one transaction each.
    bottles = [o for o in objects if int(o[3:]) % 2 == 0]
    toggle = "DELETE { ?b care:opened ?old } INSERT { ?b care:opened ?new } WHERE { ?b care:opened ?old }"
    prepared_update = prepareUpdate(toggle, initNs=dict(PREFIXES))
    state: dict[str, bool] = dict.fromkeys(bottles, True)

    def flip(name: str) -> tuple[Literal, Literal]:
        old = state[name]
        state[name] = not old
        return Literal(old), Literal(not old)

    bottle_picks = [rng.choice(bottles) for _ in range(reps + 10)]

    def upd_prepared(i: int) -> None:
        name = bottle_picks[i]
        old, new = flip(name)
        with kb.transaction(validate=False) as g:
            g.update(prepared_update, initBindings={"b": WORLD[name], "old": old, "new": new})

    def upd_string(i: int) -> None:
        name = bottle_picks[i]
        old, new = flip(name)
        text = (
            f"{PREFIX_TEXT}DELETE {{ <{WORLD[name]}> care:opened {old.n3()} }} "
            f"INSERT {{ <{WORLD[name]}> care:opened {new.n3()} }} WHERE {{ }}"
        )
        with kb.transaction(validate=False) as g:
            g.update(text)

    fast = timed(upd_prepared, reps)
    slow = timed(upd_string, reps)
    rows.append(record("update_prepared", n_objects, fast, "unprepared_string", slow))

    def upd_validated(i: int) -> None:
        name = bottle_picks[i]
        old, new = flip(name)
        kb.update(toggle, {"b": WORLD[name], "old": old, "new": new})

    def fast_check(i: int) -> None:
        name = bottle_picks[i]
        old, new = flip(name)
        with kb.transaction(validate=False) as g:
            g.update(prepared_update, initBindings={"b": WORLD[name], "old": old, "new": new})
        assert not fastshacl.violations(kb.graph, [WORLD[name]])

    v_reps = max(10, reps // 4)
    kb_path = timed(upd_validated, v_reps)
    fast_path = timed(fast_check, v_reps)
    rows.append(
        record(
            "update_validated",
            n_objects,
            kb_path,
            "prepared_update+fastshacl_focus",
            fast_path,
            note="baseline: every shape of the touched node, as before the check was narrowed",
        )
    )

    focus = [WORLD[o] for o in kb.instances()]
    if n_objects <= validate_up_to:  # ~9 ms of CPU per instance: 10,000 would take minutes
        reps_v = 1 if n_objects > 100 else 3
        fast_validate = timed(lambda i: fastshacl.violations(kb.graph, focus), reps_v, warmup=1)
        if n_objects <= 100:
            shapes = fastshacl.focus_shapes(kb.graph, focus)
            slow_validate = timed(lambda i: pyshacl.validate(kb.graph, shacl_graph=shapes, inference="none",
                                                             inplace=True, allow_warnings=True), 1, warmup=0)
            rows.append(
                record("validate_world", n_objects, fast_validate, "pyshacl_string_queries", slow_validate)
            )
        else:
            rows.append(record("validate_world", n_objects, fast_validate))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_option(parser, "--quick", "fewer repetitions; validate_world at 100 objects only (make bench)")
    add_option(parser, "--json", "one per case and size (else a line of text each)")
    parser.add_argument("--sizes", default="100,1000,10000", help="world sizes (objects), comma-separated")
    parser.add_argument("--n", type=int, default=None, help="repetitions per case (default 200, quick 30)")
    add_option(parser, "--seed", "of the generated worlds and the queried objects", type=int, default=0)
    add_option(parser, "--progress")
    args = parser.parse_args(argv)
    reps = args.n or (30 if args.quick else 200)
    rng = random.Random(args.seed)
    sizes = [int(s) for s in args.sizes.split(",") if s]
    if not args.json:
        print(f"# kb benchmark, seed {args.seed}, {reps} repetitions")
    progress = progress_from(args)
    progress.start("kb", len(sizes), work=sum(sizes))  # a world's cost grows with its size
    for size in sizes:
        # 10,000 objects: the class selects return 5,000 rows, a second each: fewer repetitions
        size_reps = reps if size <= 1000 else max(10 if args.quick else 20, reps // 10)
        for row in bench_size(size, size_reps, rng, validate_up_to=100 if args.quick else 1000):
            row["seed"] = args.seed
            if args.json:
                progress.echo(json.dumps(row))
            else:
                base = (
                    f"  vs {row['baseline']} {row['baseline_median_ms']:.3f} ms (x{row['speedup']})"
                    if "baseline" in row
                    else ""
                )
                progress.echo(f"{row['case']:<18} {size:>6} objects  median {row['median_ms']:9.3f} ms  "
                              f"p99 {row['p99_ms']:9.3f} ms{base}")
        progress.advance(f"{size} objects", work=size)
    progress.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
