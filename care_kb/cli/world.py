"""``care-kb world new PATH --scene NAME``: start a world file from a built-in scene."""

from __future__ import annotations

import argparse
from pathlib import Path

from care_kb.cli.common import add_json, print_json
from care_kb.cli.worldopt import DEFAULT_SCENE
from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase, loading, worldlock
from care_kb.kb.knowledge_base import SAVED_HEADER


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("world", help="make world files", description="Make world files.")
    group = parser.add_subparsers(dest="world_command", metavar="ACTION")
    group.required = True
    new = group.add_parser(
        "new",
        help="write a world file from a built-in scene",
        description="Write a world file (Turtle) that starts as a copy of a built-in scene; "
        "then change it with `care-kb objects add|remove --world PATH` or `care-kb update --world PATH`. "
        "Those commands rewrite the file from its triples: comments and layout are not kept "
        "(the file's first lines say so).",
    )
    new.add_argument("path", metavar="PATH", help="the world file to write")
    new.add_argument(
        "--scene",
        default=DEFAULT_SCENE,
        metavar="NAME",
        help=f"the built-in scene to start from (default: {DEFAULT_SCENE}; `care-kb scenes` lists them)",
    )
    new.add_argument("--force", action="store_true", help="overwrite PATH if it exists")
    add_json(new)
    new.set_defaults(func=run_new)


def run_new(args: argparse.Namespace) -> int:
    path = Path(args.path)
    source = loading.scene_path(args.scene)  # unknown scene: a clear error
    if path.is_dir():
        raise UserError(f"{path} is a directory; expected a world file path such as {path / 'world.ttl'}")
    if path.exists() and not args.force:
        raise UserError(f"{path} exists; pass --force to overwrite it")
    kb = KnowledgeBase.from_file(source)  # the scene validates before it is copied
    with worldlock.locked(path):
        loading.write_atomically(path, SAVED_HEADER + source.read_text(encoding="utf-8"))
    objects = kb.instances()
    if args.json:
        print_json({"path": str(path), "scene": args.scene, "instances": objects})
    else:
        print(f"wrote {path} (scene {args.scene}: {', '.join(objects)})")
    return 0
