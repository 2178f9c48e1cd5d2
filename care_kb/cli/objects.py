"""``care-kb objects list|add|remove``: the instances of a world, with their poses and facts."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from care_kb.cli.common import add_json, print_json
from care_kb.cli.worldopt import add_world, open_world
from care_kb.kb import CARE, editing


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "objects", help="list, add and remove object instances", description="The instances of a world."
    )
    group = parser.add_subparsers(dest="objects_command", metavar="ACTION")
    group.required = True

    ls = group.add_parser(
        "list",
        help="name, class, pose (x y z yaw) and facts of each object",
        description="List the world's objects: name, class, pose (x y z in m, yaw in rad) and facts; "
        "then its contents (water, juice, ...).",
    )
    add_world(ls)
    add_json(ls)
    ls.set_defaults(func=run_list)

    add = group.add_parser(
        "add",
        help="add an object with the facts its class requires",
        description="Add an instance with the facts its class requires: containers care:empty (or "
        "care:filled with --filled-with), bottles care:opened true, drawers and doors care:open false, "
        "surfaces care:clean false, manipulators care:free true, portable objects care:on a support. "
        "With --on and no --at a free spot on the support's region of interest is chosen; a pose that "
        "collides with another object or floats is refused.",
    )
    add.add_argument(
        "name", metavar="NAME", help="the new instance's name (a letter or _, then letters, digits, _ -)"
    )
    add.add_argument(
        "--class", dest="cls", required=True, metavar="CLASS", help="its class, e.g. Cup (`classes list`)"
    )
    add.add_argument(
        "--on", metavar="SUPPORT", help="the support it stands on (a table, desk, shelf, tray, night stand)"
    )
    add.add_argument(
        "--at", metavar="X,Y,Z[,YAW]", help="its pose: position in m, heading in rad (default 0)"
    )
    add.add_argument("--filled-with", metavar="CONTENT", help="a container's content instance, e.g. water")
    add_world(add, writes=True)
    add_json(add)
    add.set_defaults(func=run_add)

    rm = group.add_parser(
        "remove",
        help="remove an object, its pose and every fact about it",
        description="Remove an instance, its pose and every fact mentioning it. Refused while other "
        "objects refer to it (things on a support, held by a manipulator, filled with a content, part of "
        "it); removing a held object frees the manipulator.",
    )
    rm.add_argument("name", metavar="NAME")
    add_world(rm, writes=True)
    add_json(rm)
    rm.set_defaults(func=run_remove)


def _fact_text(facts: dict[str, Any]) -> str:
    def text(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return ",".join(text(x) for x in v)
        return str(v)

    return " ".join(f"{k}={text(v)}" for k, v in facts.items())


def run_list(args: argparse.Namespace) -> int:
    world = open_world(args)
    kb = world.kb
    objects = [editing.object_summary(kb, n) for n in kb.instances(CARE.Object)]
    contents = [editing.object_summary(kb, n) for n in kb.instances(CARE.Content)]
    if args.json:
        print_json({"world": world.label, "objects": objects, "contents": contents})
        return 0
    print(f"# {world.label}")
    rows = [["NAME", "CLASS", "X", "Y", "Z", "YAW", "FACTS"]]
    for o in objects:
        p = o["pose"] or {}
        nums = [f"{p[k]:.3f}" if k in p else "-" for k in ("x", "y", "z", "yaw")]
        rows.append([o["name"], o["class"], *nums, _fact_text(o["facts"])])
    widths = [max(len(r[i]) for r in rows) for i in range(6)]
    for r in rows:
        cells = [r[0].ljust(widths[0]), r[1].ljust(widths[1])]
        cells += [c.rjust(widths[i]) for i, c in enumerate(r[2:6], start=2)]
        print("  ".join([*cells, r[6]]).rstrip())
    if contents:
        print("contents: " + ", ".join(f"{c['name']} ({c['class']})" for c in contents))
    return 0


def run_add(args: argparse.Namespace) -> int:
    world = open_world(args, writes=True, command="objects add")
    kb = world.kb
    try:
        cls = editing.resolve_class(kb, args.cls)
        at = editing.parse_at(args.at) if args.at is not None else None
        added = editing.add_object(kb, args.name, cls, on=args.on, at=at, filled_with=args.filled_with)
        world.save()
    finally:
        world.close()
    for warning in added.warnings:
        print(f"care-kb: warning: {warning}", file=sys.stderr)
    summary = editing.object_summary(kb, args.name)
    if args.json:
        print_json(
            {
                **summary,
                "chosen_spot": added.chosen,
                "added": len(added.change.added),
                "warnings": list(added.warnings),
                "world": str(world.path),
            }
        )
        return 0
    where = ""
    if summary["pose"]:
        p = summary["pose"]
        how = "free spot chosen" if added.chosen else "as given"
        on = f" on {added.support}" if added.support else ""
        where = f"{on} at x={p['x']:.3f} y={p['y']:.3f} z={p['z']:.3f} yaw={p['yaw']:.3f} ({how})"
    print(f"added {args.name} ({summary['class']}){where}; facts: {_fact_text(summary['facts'])}")
    print(f"{len(added.change.added)} triples added; saved {world.path}")
    return 0


def run_remove(args: argparse.Namespace) -> int:
    world = open_world(args, writes=True, command="objects remove")
    try:
        removed = editing.remove_object(world.kb, args.name)
        world.save()
    finally:
        world.close()
    if args.json:
        print_json(
            {
                "removed": args.name,
                "freed": list(removed.freed),
                "triples_removed": len(removed.change.removed),
                "world": str(world.path),
            }
        )
        return 0
    freed = f"; {', '.join(removed.freed)} is free now" if removed.freed else ""
    print(f"removed {args.name} ({len(removed.change.removed)} triples){freed}; saved {world.path}")
    return 0
