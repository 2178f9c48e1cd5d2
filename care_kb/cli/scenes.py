"""``care-kb scenes``: the built-in scenes, each with its description and instances."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rdflib import RDF, URIRef

from care_kb.cli.common import add_json, print_json
from care_kb.kb import CARE, WORLD, KnowledgeBase, loading
from care_kb.kb.namespaces import local_name


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "scenes",
        help="list the built-in scenes",
        description="List the built-in scenes (sim/scenes/*.ttl) with a description and their instances. "
        "Start a world of your own from one with `care-kb world new PATH --scene NAME`.",
    )
    add_json(parser)
    parser.set_defaults(func=run)


def description(path: Path) -> str:
    """The Turtle file's first comment line after its prefixes."""
    for line in path.read_text(encoding="utf-8").splitlines():
        stripped = line.strip()
        if not stripped or stripped.lower().startswith(("@prefix", "prefix", "@base", "base")):
            continue
        if stripped.startswith("#"):
            return stripped.lstrip("#").strip()
        break
    return ""


def scene_info(name: str) -> dict[str, Any]:
    path = loading.scene_path(name)
    world = loading.parse_turtle(path)
    kb = KnowledgeBase(world, source=path)  # for the class hierarchy; no validation needed
    objects: list[dict[str, str]] = []
    contents: list[dict[str, str]] = []
    for s, o in sorted(world.subject_objects(RDF.type)):
        if not (isinstance(s, URIRef) and str(s).startswith(str(WORLD)) and isinstance(o, URIRef)):
            continue
        entry = {"name": local_name(s), "class": f"care:{local_name(o)}"}
        (contents if kb.is_subclass(o, CARE.Content) else objects).append(entry)
    return {
        "name": name,
        "description": description(path),
        "path": str(path),
        "objects": objects,
        "contents": contents,
    }


def run(args: argparse.Namespace) -> int:
    scenes = [scene_info(name) for name in loading.scene_names()]
    if args.json:
        print_json(scenes)
        return 0
    width = max(len(s["name"]) for s in scenes) + 2
    for scene in scenes:
        pad = " " * width
        print(f"{scene['name']:<{width}}{scene['description']}")
        objects = ", ".join(f"{o['name']} ({o['class'][5:]})" for o in scene["objects"])
        print(f"{pad}objects: {objects}")
        print(f"{pad}contents: {', '.join(c['name'] for c in scene['contents'])}")
    return 0
