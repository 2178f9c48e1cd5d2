"""``care-kb infer`` and ``care-kb graph``: intention inference on a world.

``care-kb infer [--world PATH] [--ee X,Y,Z] [--within METRES] [--json]`` prints the feasible
actions ranked by the distance from the reference point to each action's focus object
(thesis 4.4): the object the hand holds, if any, else the end effector at ``--ee``, else a
stand-in end effector 0.4 m in front of and 0.3 m above the manipulator's base (the KB does
not know where the end effector is). Geometric preconditions use the distance-based default
(a pouring frame / the handle's open position within 1 m of the base).

``care-kb infer --history LOG.jsonl [--world PATH] [--json]`` replays a command history (a
teleop ``--log`` file: one JSON line per step) into the command-history posterior
(:mod:`care_kb.inference.posterior`) and prints it: the final probabilities of the feasible
candidates, and which one the posterior named first, for how long
(:mod:`care_kb.inference.history`). The world is the one the history started in (``--world``;
replayed in memory, the file is not changed).

``care-kb graph [--world PATH] [--format json|dot]`` prints the intention graph: its nodes,
and its edges in the enabled / disabled tables keyed by condition (thesis Snippet 4), or
Graphviz dot (thesis Fig. 16: enabled green, disabled red dashed, geometric dotted).

Without ``--world`` the built-in ``pouring`` scene is used (``--world NAME`` opens another built-in
scene; :mod:`care_kb.cli.worldopt`). Both commands only read the world.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from care_kb.cli.common import add_json, print_json
from care_kb.cli.worldopt import World, add_world, open_world
from care_kb.errors import UserError
from care_kb.inference.engine import IntentionEngine
from care_kb.inference.export import graph_dot, graph_json
from care_kb.inference.history import read_history, replay
from care_kb.inference.ranking import DEFAULT_EE_OFFSET

FORMATS = ("json", "dot")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "infer",
        help="rank the feasible actions of the world",
        description="Feasible actions of the world (intention graph query), ranked by the distance "
        "from the held object or the end effector to each action's focus object.",
    )
    add_world(p)
    p.add_argument(
        "--ee",
        metavar="X,Y,Z",
        help="end-effector position in metres (world frame); default: the held object's frame, else "
        f"the manipulator's base + {tuple(float(v) for v in DEFAULT_EE_OFFSET)} in its frame",
    )
    p.add_argument(
        "--within",
        metavar="METRES",
        help="search only from objects within this distance of the manipulator's base",
    )
    p.add_argument(
        "--history",
        metavar="LOG.jsonl",
        help="replay a command history (a teleop --log file) into the posterior and print it",
    )
    add_json(p)
    p.set_defaults(func=run_infer)

    g = subparsers.add_parser(
        "graph",
        help="print the intention graph (nodes, enabled / disabled edge tables)",
        description="The intention graph: a node per object, a path per grounded action, an edge "
        "per precondition, in enabled / disabled tables keyed by condition.",
    )
    add_world(g)
    g.add_argument("--format", default="json", metavar="FORMAT", help="json (default) or dot")
    g.set_defaults(func=run_graph)


def _load(args: argparse.Namespace) -> World:
    return open_world(args)


def parse_ee(text: str | None) -> list[float] | None:
    """``"X,Y,Z"`` → three finite floats; UserError otherwise."""
    if text is None:
        return None
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise UserError(f"--ee {text!r}: expected three numbers in metres, X,Y,Z (e.g. 0.5,0,0.9)")
    return values


def parse_within(text: str | None) -> float | None:
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not math.isfinite(value) or value < 0:
        raise UserError(f"--within {text!r}: expected a distance in metres, a number >= 0")
    return value


def run_infer(args: argparse.Namespace) -> int:
    if args.history is not None:
        return run_history(args)
    ee = parse_ee(args.ee)
    within = parse_within(args.within)
    world = _load(args)
    with IntentionEngine(world.kb, subscribe=False) as engine:
        held = engine.live.holding()
        reference = engine.reference_point(ee)
        candidates = engine.candidates(ee, within=within)
    source = "held" if held is not None else "ee" if ee is not None else "default"
    if args.json:
        print_json(
            {
                "world": world.label,
                "holding": held,
                "reference": {"kind": source, "point": [round(float(v), 6) for v in reference]},
                "candidates": [dict(rank=i + 1, **c.as_dict()) for i, c in enumerate(candidates)],
            }
        )
        return 0
    where = ", ".join(f"{float(v):.3f}" for v in reference)
    what = {"held": f"held object {held}", "ee": "end effector", "default": "default end effector"}[source]
    print(f"reference: {what} at ({where})")
    if not candidates:
        print("no feasible action")
        return 0
    width = max(len(str(c.action)) for c in candidates)
    print(f"{'rank':>4}  {'distance':>9}  {'action':<{width}}  focus")
    for i, c in enumerate(candidates, 1):
        print(f"{i:>4}  {c.distance:>8.3f}m  {c.action!s:<{width}}  {c.focus}")
    return 0


def run_graph(args: argparse.Namespace) -> int:
    fmt = str(args.format).lower()
    if fmt not in FORMATS:
        raise UserError(f"--format {args.format!r}: expected one of {', '.join(FORMATS)}")
    world = _load(args)
    with IntentionEngine(world.kb, subscribe=False) as engine:
        if fmt == "json":
            print_json(graph_json(engine.graph))
        else:
            sys.stdout.write(graph_dot(engine.graph))
    return 0


def run_history(args: argparse.Namespace) -> int:
    """``care-kb infer --history LOG.jsonl``: the posterior after replaying the history."""
    for option in ("ee", "within"):
        if getattr(args, option) is not None:
            raise UserError(f"--{option} does not apply with --history (the history says where the hand was)")
    rows = list(read_history(args.history))  # malformed lines are refused before anything runs
    if not rows:
        raise UserError(f"--history {args.history}: no steps in it")
    world = _load(args)
    result = replay(world.kb, rows)
    if args.json:
        print_json(
            {
                "world": world.label,
                "history": str(args.history),
                "steps": result.steps,
                "seconds": round(result.seconds, 4),
                "posterior": [dict(rank=i + 1, action=str(a), p=round(p, 6))
                              for i, (a, p) in enumerate(result.belief.items())],
                "top": [span.as_dict() for span in result.spans],
                "completed": result.completed,
                "unknown_actions": result.skipped,
            }
        )
        return 0
    print(f"replayed {result.steps} steps ({result.seconds:.2f} s) of {args.history} in {world.label}")
    if result.completed:
        print("completed: " + ", ".join(result.completed))
    if result.skipped:
        print("not in this world (effects skipped): " + ", ".join(result.skipped))
    items = result.belief.items()
    if not items:
        print("no feasible action at the end")
    else:
        width = max(len(str(a)) for a, _ in items)
        print(f"{'rank':>4}  {'p':>6}  action")
        for i, (a, p) in enumerate(items, 1):
            print(f"{i:>4}  {p:>6.3f}  {a!s:<{width}}")
    print("top candidate over time:")
    for span in result.spans:
        print(f"  {span.start:7.2f} – {span.end:7.2f} s  {span.action}  (peak {span.peak:.2f})")
    return 0
