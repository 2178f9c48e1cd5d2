"""``care-kb validate``: ontology, object database, PDDL domain and world consistency.

Each check prints ``ok`` or ``fail`` with its findings; the exit code is 1 when any fails. The
SHACL checks run on the whole graph (ontology + ODB + user classes + world) once, through
:mod:`care_kb.kb.fastshacl` (~1-2 s instead of ~12 s), and each violation is reported under the
world when its focus node is one of the world's nodes, else under the object database.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rdflib import OWL, RDF, Graph, URIRef

from care_kb import paths
from care_kb.cli.common import add_json, print_json
from care_kb.cli.worldopt import DEFAULT_SCENE
from care_kb.errors import UserError
from care_kb.kb import CARE, WORLD, KnowledgeBase, editing, fastshacl, loading
from care_kb.kb.namespaces import SH, is_valid_name, local_name


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "validate",
        help="check the ontology, the object database, the PDDL domain and a world",
        description="Check the ontology and shapes parse; the object database (and user classes) "
        "conform to the SHACL shapes; the PDDL domain parses with unified-planning and mirrors the "
        "ontology; the world conforms to the shapes, its names are PDDL names, and its objects rest "
        "on their supports without colliding. Exit code 1 when a check fails.",
    )
    parser.add_argument(
        "--world",
        metavar="PATH",
        help=f"the world file (or a built-in scene's name); default: the built-in {DEFAULT_SCENE!r} scene",
    )
    add_json(parser)
    parser.set_defaults(func=run)


class Check:
    def __init__(self, name: str) -> None:
        self.name = name
        self.problems: list[str] = []
        self.notes: list[str] = []
        self.seconds = 0.0

    @property
    def ok(self) -> bool:
        return not self.problems

    def as_dict(self) -> dict[str, Any]:
        return {
            "check": self.name,
            "ok": self.ok,
            "problems": self.problems,
            "notes": self.notes,
            "seconds": round(self.seconds, 3),
        }


def _timed(check: Check, fn: Callable[[Check], None]) -> Check:
    start = time.perf_counter()
    try:
        fn(check)
    except UserError as exc:
        check.problems.append(" ".join(str(exc).split("\n  - ")))
    check.seconds = time.perf_counter() - start
    return check


def _load_world(given: str | None) -> tuple[Graph | None, Path, str | None]:
    """The world's own triples (unvalidated), its path, and a load error if any."""
    if given is None or (not Path(given).exists() and given in loading.scene_names()):
        path = loading.scene_path(DEFAULT_SCENE if given is None else given)
    else:
        path = Path(given)
    try:
        return loading.parse_turtle(path, limit=True), path, None
    except UserError as exc:
        return None, path, str(exc)


def run(args: argparse.Namespace) -> int:
    checks: list[Check] = []

    def ontology(check: Check) -> None:
        onto = loading.parse_turtle(paths.ontology_dir() / "care.ttl")
        shapes = loading.parse_turtle(paths.ontology_dir() / "shapes.ttl")
        n_classes = len(set(onto.subjects(RDF.type, OWL.Class)))
        n_props = len(set(onto.subjects(RDF.type, OWL.ObjectProperty))) + len(
            set(onto.subjects(RDF.type, OWL.DatatypeProperty))
        )
        n_shapes = len(set(shapes.subjects(RDF.type, SH.NodeShape)))
        check.notes.append(
            f"care.ttl: {n_classes} classes, {n_props} properties; shapes.ttl: {n_shapes} node shapes"
        )

    checks.append(_timed(Check("ontology"), ontology))

    world_graph, world_path, load_error = _load_world(args.world)
    static_files = loading.static_files()
    try:
        kb = KnowledgeBase(world_graph, source=world_path)
    except UserError as exc:  # a broken user class file
        kb = None
        checks.append(Check("object database"))
        checks[-1].problems.append(str(exc))
    found: list[fastshacl.Violation] = []
    world_nodes: set[Any] = fastshacl.nodes_of(world_graph) if world_graph is not None else set()
    world_nodes = {n for n in world_nodes if not (isinstance(n, URIRef) and str(n).startswith(str(CARE)))}
    world_nodes |= fastshacl.target_nodes()  # "exactly one manipulator" is about the world

    def odb(check: Check) -> None:
        assert kb is not None
        found.extend(fastshacl.violations(kb.graph))
        check.problems += [str(v) for v in found if v.focus not in world_nodes]
        n_classes = len(kb.known_classes())
        user = [p.name for p in static_files if p.parent == loading.user_classes_dir()]
        check.notes.append(
            f"{n_classes} classes from {len(static_files)} files"
            + (f" (user classes: {', '.join(user)})" if user else "")
        )

    if kb is not None:
        checks.append(_timed(Check("object database"), odb))

    def domain(check: Check) -> None:
        from care_kb.symbolic.domain import domain as load_domain

        try:
            dom = load_domain()
        except Exception as exc:  # unified-planning's parse errors, DomainError
            check.problems.append(f"{paths.pddl_domain()}: {' '.join(str(exc).split())}")
            return
        static = KnowledgeBase()
        onto_types = {str(o): s for s, o in static.graph.subject_objects(CARE.pddlType)}
        onto_preds = {str(o): s for s, o in static.graph.subject_objects(CARE.pddlPredicate)}
        for t in sorted(set(dom.parents) - set(onto_types)):
            check.problems.append(f"PDDL type {t} has no ontology class (care:pddlType {t!r})")
        for t in sorted(set(onto_types) - set(dom.parents)):
            check.problems.append(f"{editing.short(onto_types[t])} care:pddlType {t!r} is not a domain type")
        for p in sorted(set(dom.predicates) - set(onto_preds)):
            check.problems.append(f"PDDL predicate {p} has no ontology property (care:pddlPredicate {p!r})")
        for p in sorted(set(onto_preds) - set(dom.predicates)):
            check.problems.append(
                f"{editing.short(onto_preds[p])} care:pddlPredicate {p!r} is not a domain predicate"
            )
        for activity in sorted(set(static.graph.subjects(RDF.type, CARE.Activity)), key=str):
            action = str(static.graph.value(activity, CARE.action))
            if action not in dom.actions:
                check.problems.append(
                    f"{editing.short(activity)}: care:action {action!r} is not a domain action"
                )
                continue
            params = set(dom.actions[action].parameter_names)
            for role in (CARE.subject, CARE.target, CARE.focus):
                value = static.graph.value(activity, role)
                if value is not None and str(value) not in params:
                    check.problems.append(
                        f"{editing.short(activity)}: care:{local_name(role)} {str(value)!r} is not a "
                        f"parameter of {action} ({', '.join(sorted(params))})"
                    )
        check.notes.append(
            f"{paths.pddl_domain().name}: {len(dom.parents)} types, {len(dom.predicates)} predicates, "
            f"{len(dom.actions)} actions"
        )

    checks.append(_timed(Check("domain"), domain))

    def world(check: Check) -> None:
        if load_error is not None:
            check.problems.append(load_error)
            return
        if kb is None:
            check.problems.append("not checked: the object database does not load")
            return
        check.problems += [str(v) for v in found if v.focus in world_nodes]
        assert world_graph is not None
        check.problems += kb.world_problems(world_graph)
        for s in sorted(
            {s for s in kb.graph.subjects(RDF.type, None) if str(s).startswith(str(WORLD))}, key=str
        ):
            if not is_valid_name(local_name(str(s))):
                check.problems.append(f"{local_name(str(s))!r} is not a valid name (also a PDDL name)")
        check.problems += editing.geometry_problems(kb)
        check.notes.append(f"{world_path}: {len(kb.instances())} instances")

    checks.append(_timed(Check("world"), world))

    ok = all(c.ok for c in checks)
    if args.json:
        print_json({"ok": ok, "world": str(world_path), "checks": [c.as_dict() for c in checks]})
    else:
        for c in checks:
            print(f"{c.name:<16} {'ok' if c.ok else 'fail'}  ({c.seconds:.2f} s)")
            for note in c.notes:
                print(f"    {note}")
            for problem in c.problems:
                print(f"  - {problem}")
    return 0 if ok else 1
