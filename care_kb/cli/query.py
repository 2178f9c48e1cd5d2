"""``care-kb query`` (SPARQL SELECT / ASK / CONSTRUCT) and ``care-kb update`` (SPARQL UPDATE).

Both run on the whole graph (ontology + ODB + world) with the prefixes ``care:``, ``world:``,
``rdf:``, ``rdfs:``, ``owl:``, ``xsd:`` (and ``sh:``) pre-bound, and reach nothing else (no LOAD,
SERVICE, FROM, named graphs: :mod:`care_kb.kb.sparql_guard`). An update is one transaction held
to the rules of a world (:mod:`care_kb.kb.user_sparql`): a change that violates the shapes,
changes the ontology or the ODB, or breaks the geometry is rolled back, and the world file is
written (atomically, under the writer lock) only when the update succeeded and changed something.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from decimal import Decimal
from typing import Any

from rdflib import XSD, BNode, Graph, Literal
from rdflib.plugins.sparql import prepareQuery, prepareUpdate
from rdflib.query import ResultRow

from care_kb.cli.common import print_json
from care_kb.cli.worldopt import add_world, open_world, read_text_arg
from care_kb.errors import UserError
from care_kb.kb import PREFIXES, user_sparql
from care_kb.kb.editing import short


def register(sub: argparse._SubParsersAction) -> None:
    q = sub.add_parser(
        "query",
        help="run a SPARQL SELECT / ASK / CONSTRUCT on the world",
        description="Run a SPARQL query on the ontology, the ODB and the world together. Prefixes care:, "
        "world:, rdf:, rdfs:, owl:, xsd: are pre-bound. SELECT prints rows (names shortened to care:X / "
        "world:x in the table; full IRIs in json and csv), ASK true or false, CONSTRUCT Turtle.",
    )
    q.add_argument("sparql", nargs="?", metavar="SPARQL", help="the query text")
    q.add_argument("--file", metavar="F", help="read the query from F (- for standard input)")
    q.add_argument(
        "--format", choices=("table", "json", "csv"), default=None, help="output format (default table)"
    )
    q.add_argument("--json", action="store_true", help="same as --format json")
    add_world(q)
    q.set_defaults(func=run_query)

    u = sub.add_parser(
        "update",
        help="run a SPARQL UPDATE on a world file (validated, rolled back on violation)",
        description="Run a SPARQL UPDATE (INSERT / DELETE) on a world file as one transaction: it is "
        "validated against the SHACL shapes and rolled back on a violation; the file is written "
        "atomically only on success. Prints what changed.",
    )
    u.add_argument("sparql", nargs="?", metavar="SPARQL", help="the update text")
    u.add_argument("--file", metavar="F", help="read the update from F (- for standard input)")
    u.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_world(u, writes=True)
    u.set_defaults(func=run_update)


def _is_update(text: str) -> bool:
    try:
        prepareUpdate(text, initNs=dict(PREFIXES))
    except Exception:
        return False
    return True


def _is_query(text: str) -> bool:
    try:
        prepareQuery(text, initNs=dict(PREFIXES))
    except Exception:
        return False
    return True


def _json_value(node: Any) -> Any:
    if node is None:
        return None
    if isinstance(node, Literal):
        value = node.toPython()
        if isinstance(value, Decimal):
            return float(value)
        return value if isinstance(value, bool | int | float | str) else str(node)
    if isinstance(node, BNode):
        return f"_:{node}"
    return str(node)


def _csv_value(node: Any) -> str:
    if node is None:
        return ""
    if isinstance(node, BNode):
        return f"_:{node}"
    return str(node)


def _bind(graph: Graph) -> Graph:
    for prefix, ns in PREFIXES.items():
        graph.bind(prefix, ns, override=True)
    return graph


def run_query(args: argparse.Namespace) -> int:
    text = read_text_arg(args.sparql, args.file, "SPARQL query")
    fmt = "json" if args.json else (args.format or "table")
    world = open_world(args)
    try:
        result = user_sparql.run_query(world.kb, text)
    except UserError as exc:
        if _is_update(text):
            raise UserError(
                "this is a SPARQL UPDATE, not a query; run it with `care-kb update --world PATH`"
            ) from exc
        raise
    if result.type == "ASK":
        answer = bool(result.askAnswer)
        if fmt == "json":
            print_json({"boolean": answer})
        else:
            print("true" if answer else "false")
        return 0
    if result.type in ("CONSTRUCT", "DESCRIBE"):
        graph = _bind(Graph())
        for triple in result.graph or []:
            graph.add(triple)
        if fmt == "json":
            sys.stdout.write(graph.serialize(format="json-ld", indent=1) + "\n")
        elif fmt == "csv":
            writer = csv.writer(sys.stdout, lineterminator="\n")
            writer.writerow(["subject", "predicate", "object"])
            for s, p, o in sorted(graph):
                writer.writerow([_csv_value(s), _csv_value(p), _csv_value(o)])
        else:
            sys.stdout.write(graph.serialize(format="turtle"))
        return 0
    names = [str(v) for v in (result.vars or [])]
    rows = [[row[i] for i in range(len(names))] for row in result if isinstance(row, ResultRow)]
    if fmt == "json":
        print_json(
            {
                "vars": names,
                "rows": [{n: _json_value(v) for n, v in zip(names, r, strict=True)} for r in rows],
            }
        )
    elif fmt == "csv":
        writer = csv.writer(sys.stdout, lineterminator="\n")
        writer.writerow(names)
        for r in rows:
            writer.writerow([_csv_value(v) for v in r])
    else:
        table = [names] + [["" if v is None else short(v) for v in r] for r in rows]
        widths = [max(len(t[i]) for t in table) for i in range(len(names))]
        for t in table:
            print("  ".join(c.ljust(w) for c, w in zip(t, widths, strict=True)).rstrip())
        print(f"({len(rows)} row{'s' if len(rows) != 1 else ''})")
    return 0


_PLAIN = {XSD.boolean, XSD.integer, XSD.decimal, XSD.double, XSD.float}


def _triple_text(triple: tuple[Any, Any, Any]) -> str:
    s, p, o = triple
    obj = json.dumps(str(o)) if isinstance(o, Literal) and o.datatype not in _PLAIN else short(o)
    return f"{short(s)} {short(p)} {obj}"


def run_update(args: argparse.Namespace) -> int:
    text = read_text_arg(args.sparql, args.file, "SPARQL update")
    world = open_world(args, writes=True, command="update")
    try:
        change = user_sparql.run_update(world.kb, text)
        if change:
            world.save()
    except UserError as exc:
        if "SPARQL syntax error" in str(exc) and _is_query(text):
            raise UserError("this is a SPARQL query, not an update; run it with `care-kb query`") from exc
        raise
    finally:
        world.close()
    added = sorted(_triple_text(t) for t in change.added)
    removed = sorted(_triple_text(t) for t in change.removed)
    if args.json:
        print(
            json.dumps({"added": added, "removed": removed, "saved": bool(change), "world": str(world.path)})
        )
        return 0
    for line in removed:
        print(f"- {line}")
    for line in added:
        print(f"+ {line}")
    if change:
        print(f"{len(added)} added, {len(removed)} removed; saved {world.path}")
    else:
        print(f"no change; {world.path} not written")
    return 0
