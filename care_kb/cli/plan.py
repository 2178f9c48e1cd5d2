"""``care-kb plan`` and ``care-kb apply``: planning for a goal, applying one grounded action.

``care-kb plan [--world PATH] --goal "(filled cup_empty water)" [--search S] [--heuristic H] [--json]``
prints the plan, its length and the planner; exit code 0 with a plan, 1 without one (the goal
is unsolvable, or an incomplete search gave up), 2 on bad input.

``care-kb apply [--world PATH] "(pick cup_empty desk robot_arm)" [--dry-run] [--json]`` checks
the grounded action's preconditions against the world and refuses, listing the failing ones,
if any does not hold; otherwise it applies the effects as one validated transaction and
writes the world file atomically. Geometric preconditions (``pour-frame-reachable``,
``handle-reachable``) are treated as holding: the command has no geometric evaluator (the
intention layer's registry is not wired in), as the planner assumes.

``--world`` is the shared option (:mod:`care_kb.cli.worldopt`): a world file, or a built-in
scene's name, read-only; without it the built-in ``pouring`` scene. ``plan`` works on any;
``apply`` refuses a read-only one (``--dry-run`` only checks, and works on it) and holds the
file's writer lock from reading it to saving it.
"""

from __future__ import annotations

import argparse
from typing import Any

from care_kb.cli.common import add_json, print_json
from care_kb.cli.worldopt import DEFAULT_SCENE, World, add_world, open_world
from care_kb.errors import UserError
from care_kb.symbolic import planner
from care_kb.symbolic.facts import apply_effects, facts_of_change, failing_preconditions, object_types, state
from care_kb.symbolic.problem import parse_action


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "plan",
        help="plan for a PDDL goal in the world",
        description="Plan for a PDDL goal with up-pyperplan (optimal A* + LM-cut by default). "
        f"Without --world the built-in {DEFAULT_SCENE!r} scene is used. Exit code 1 when there is no plan.",
    )
    add_world(p)
    p.add_argument(
        "--goal",
        required=True,
        metavar="GOAL",
        help='a PDDL goal: an atom "(filled cup_empty water)", "(not ATOM)" or "(and ...)" of those',
    )
    p.add_argument(
        "--search", default="astar", choices=planner.SEARCHES, help="pyperplan search (default astar)"
    )
    p.add_argument(
        "--heuristic", default="lmcut", choices=planner.HEURISTICS, help="pyperplan heuristic (default lmcut)"
    )
    add_json(p)
    p.set_defaults(func=run_plan)

    a = subparsers.add_parser(
        "apply",
        help="apply one grounded action's effects to the world",
        description="Check a grounded action's preconditions against the world and apply its effects "
        "as one transaction; the world file is rewritten atomically. Geometric preconditions are "
        "treated as holding.",
    )
    add_world(a, writes=True)
    a.add_argument(
        "action", metavar="ACTION", help='a grounded action, e.g. "(pick cup_empty desk robot_arm)"'
    )
    a.add_argument("--dry-run", action="store_true", help="only check the preconditions; change nothing")
    add_json(a)
    a.set_defaults(func=run_apply)


def run_plan(args: argparse.Namespace) -> int:
    world = open_world(args)
    result = planner.plan(world.kb, args.goal, search=args.search, heuristic=args.heuristic)
    if args.json:
        print_json({"world": world.label, **result.to_json()})
    else:
        print(result)
    return 0 if result.found else 1


def run_apply(args: argparse.Namespace) -> int:
    world = open_world(args, writes=not args.dry_run, command="apply")
    try:
        return _apply(args, world)
    finally:
        world.close()


def _apply(args: argparse.Namespace, world: World) -> int:
    kb = world.kb
    action = parse_action(args.action, object_types(kb))
    failing = failing_preconditions(action, state(kb))
    if failing:
        raise UserError(
            f"cannot apply {action} in {world.label}: precondition(s) do not hold: "
            + ", ".join(str(c) for c in failing)
        )
    report: dict[str, Any] = {"world": world.label, "action": str(action), "applied": False}
    if args.dry_run:
        report["preconditions"] = "hold"
        _print_apply(
            args,
            report,
            f"{action}: all preconditions hold in {world.label} (dry run: nothing changed)",
        )
        return 0
    change = apply_effects(kb, action)
    added, removed = facts_of_change(kb, change)
    if change:
        world.save()
    report.update(
        applied=True,
        added=sorted(str(f) for f in added),
        removed=sorted(str(f) for f in removed),
        triples_added=len(change.added),
        triples_removed=len(change.removed),
    )
    facts = [f"+{f}" for f in report["added"]] + [f"-{f}" for f in report["removed"]]
    text = f"applied {action} to {world.label}: " + (" ".join(facts) if facts else "no fact changed")
    _print_apply(args, report, text)
    return 0


def _print_apply(args: argparse.Namespace, report: dict[str, Any], text: str) -> None:
    if args.json:
        print_json(report)
    else:
        print(text)
