"""``care-kb classes list|add|remove``: the object database's classes, and user class files.

A class file accepted by ``classes add`` is copied into ``$CARE_KB_HOME/classes/`` (default
``~/.local/share/care-kb/classes/``), which every later command loads after the shipped ODB.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rdflib import RDFS, URIRef

from care_kb.cli.common import add_json, print_json
from care_kb.errors import UserError
from care_kb.kb import CARE, KnowledgeBase, editing, loading
from care_kb.kb.namespaces import local_name

_KINDS = {"geometric": CARE.Geometric, "end_effector": CARE.EndEffector, "phase_shift": CARE.PhaseShift}


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "classes",
        help="list the object classes; add a class file",
        description=f"The object database's classes. User class files live in {loading.user_classes_dir()} "
        "($CARE_KB_HOME/classes).",
    )
    group = parser.add_subparsers(dest="classes_command", metavar="ACTION")
    group.required = True

    ls = group.add_parser("list", help="every class: parent, PDDL type, shape and size, defining file")
    add_json(ls)
    ls.set_defaults(func=run_list)

    add = group.add_parser(
        "add",
        help="validate a class file (Turtle) and install it for later commands",
        description="Validate FILE.ttl against the SHACL shapes together with the ontology and the ODB "
        "and, if it conforms, copy it into the user classes directory "
        f"({loading.user_classes_dir()}), where every later command finds it. A class file may only add "
        "classes under known ones, reusing existing constraint functions and PDDL actions.",
    )
    add.add_argument("file", metavar="FILE.ttl")
    add.add_argument(
        "--replace", action="store_true", help="replace an installed class file of the same name"
    )
    add_json(add)
    add.set_defaults(func=run_add)

    rm = group.add_parser("remove", help="uninstall a user class file (by file name)")
    rm.add_argument("file", metavar="FILE.ttl", help="the installed file's name, e.g. mug.ttl")
    rm.set_defaults(func=run_remove)


def _dims(kb: KnowledgeBase, cls: URIRef) -> str:
    shape = editing.class_value(kb, cls, CARE.shape)
    if shape is None:
        return ""
    if shape == CARE.Cylinder:
        r, h = editing.class_value(kb, cls, CARE.radius), editing.class_value(kb, cls, CARE.height)
        return f"Cylinder r={r} h={h}"
    sizes = [editing.class_value(kb, cls, p) for p in (CARE.sizeX, CARE.sizeY, CARE.sizeZ)]
    return f"{local_name(shape)} {'x'.join(str(s) for s in sizes)}"


def class_rows(kb: KnowledgeBase) -> list[dict[str, Any]]:
    sources = editing.class_sources()
    user_dir = loading.user_classes_dir().resolve()
    rows = []
    for cls in kb.known_classes():
        parents = sorted(
            f"care:{local_name(p)}" for p in kb.graph.objects(cls, RDFS.subClassOf) if isinstance(p, URIRef)
        )
        source = sources.get(cls)
        where = ""
        if source is not None:
            resolved = source.resolve()
            where = (
                f"user:{source.name}"
                if resolved.parent == user_dir
                else f"{source.parent.name}/{source.name}"
            )
        rows.append(
            {
                "class": f"care:{local_name(cls)}",
                "iri": str(cls),
                "parents": parents,
                "pddl_type": editing.class_value(kb, cls, CARE.pddlType),
                "shape": _dims(kb, cls),
                "source": where,
            }
        )
    return rows


def run_list(args: argparse.Namespace) -> int:
    kb = KnowledgeBase()
    rows = class_rows(kb)
    if args.json:
        print_json(rows)
        return 0
    table = [["CLASS", "PARENT", "PDDL", "SHAPE", "FILE"]]
    for r in rows:
        table.append(
            [r["class"], ",".join(r["parents"]) or "-", r["pddl_type"] or "-", r["shape"] or "-", r["source"]]
        )
    widths = [max(len(t[i]) for t in table) for i in range(5)]
    for t in table:
        print("  ".join(c.ljust(w) for c, w in zip(t, widths, strict=True)).rstrip())
    return 0


def _registered_functions() -> set[tuple[Any, str]]:
    """Constraint functions registered in Python (besides those the ODB already uses)."""
    try:
        from care_kb.activity import REGISTRY
    except ImportError:  # the activity layer is optional for class checks
        return set()
    return {(_KINDS[kind.value], name) for kind, name in REGISTRY.functions if kind.value in _KINDS}


def run_add(args: argparse.Namespace) -> int:
    checked = editing.check_class_file(
        Path(args.file), replace=args.replace, functions=_registered_functions()
    )
    target = editing.install_class_file(checked)
    names = [f"care:{local_name(c)}" for c in checked.classes]
    if args.json:
        print_json({"installed": str(target), "classes": names})
    else:
        print(f"accepted {args.file}: {', '.join(names)}; installed as {target}")
    return 0


def run_remove(args: argparse.Namespace) -> int:
    target = loading.user_classes_dir() / Path(args.file).name
    if not target.is_file():
        installed = sorted(p.name for p in loading.user_classes_dir().glob("*.ttl"))
        raise UserError(
            f"no installed class file {Path(args.file).name!r}; installed: {', '.join(installed) or '(none)'}"
        )
    target.unlink()
    loading.reset_static()
    print(f"removed {target}")
    return 0
