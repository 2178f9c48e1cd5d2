"""``care-kb sim``: the PyBullet executor from the shell.

``care-kb sim snapshot [--world PATH | --scene NAME] OUT.png`` builds the world in the
simulator (headless) and writes the view from the user's seat beside the robot (thesis
Fig. 33) as a PNG. Default: the built-in ``pouring`` scene.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from care_kb.cli.common import add_json, print_json
from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase, loading


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("sim", help="the PyBullet simulation: snapshots of a world")
    sub = parser.add_subparsers(dest="sim_command", metavar="SUBCOMMAND")
    sub.required = True

    snap = sub.add_parser("snapshot", help="render a world from the user's seat into a PNG")
    snap.add_argument("out", metavar="OUT.png", help="the PNG file to write")
    where = snap.add_mutually_exclusive_group()
    where.add_argument("--world", metavar="PATH", help="a world file (Turtle)")
    where.add_argument("--scene", metavar="NAME",
                       help="a built-in scene (default: pouring; `care-kb scenes` lists them)")
    snap.add_argument("--width", type=int, default=640, help="image width in pixels (640)")
    snap.add_argument("--height", type=int, default=480, help="image height in pixels (480)")
    snap.add_argument("--q", nargs=7, type=float, metavar="Q",
                      help="the arm's 7 joint angles (rad); default: the home configuration")
    add_json(snap)
    snap.set_defaults(func=cmd_snapshot)


def _open(args: argparse.Namespace) -> tuple[KnowledgeBase, str]:
    if args.world is not None:
        path = Path(args.world)
        if path.is_dir():
            raise UserError(f"--world {args.world}: is a directory; expected a world file (Turtle)")
        if not path.is_file():
            raise UserError(f"--world {args.world}: no such world file (expected a Turtle file; "
                            f"built-in scenes go with --scene: {', '.join(loading.scene_names())})")
        return KnowledgeBase.from_file(path), str(path)
    scene = args.scene or "pouring"
    return KnowledgeBase.from_scene(scene), f"scene {scene}"


def _output(text: str) -> Path:
    out = Path(text)
    if out.suffix.lower() != ".png":
        raise UserError(f"{text}: expected an output path ending in .png")
    if out.is_dir():
        raise UserError(f"{text}: is a directory; expected a PNG file path")
    parent = out.resolve().parent
    if not parent.is_dir():
        raise UserError(f"{text}: the directory {parent} does not exist")
    return out


def cmd_snapshot(args: argparse.Namespace) -> int:
    for name, value in (("--width", args.width), ("--height", args.height)):
        if not 1 <= value <= 8192:
            raise UserError(f"{name} {value}: expected a size in pixels from 1 to 8192")
    out = _output(args.out)
    kb, label = _open(args)
    if args.q is not None and not all(math.isfinite(v) for v in args.q):
        raise UserError("--q: expected 7 finite joint angles (rad)")
    from care_kb.sim import Executor  # PyBullet loads only for this command

    try:
        sim = Executor(kb, q0=args.q)
    except ValueError as exc:
        raise UserError(f"--q: {exc}") from exc
    with sim:
        try:
            path = sim.snapshot(out, args.width, args.height)
        except OSError as exc:
            raise UserError(f"{args.out}: cannot write the PNG: {exc.strerror or exc}") from exc
        cam = sim.camera()
        objects = sorted(sim.objects)
    if args.json:
        print_json({"path": str(path), "world": label, "width": args.width,
                    "height": args.height, "objects": objects,
                    "camera": {"eye": list(cam.eye), "target": list(cam.target),
                               "fov_deg": cam.fov}})
    else:
        print(path)
    return 0
