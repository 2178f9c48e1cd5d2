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

Without ``--world`` the built-in ``pouring`` scene is used read-only: ``plan`` works on it,
``apply`` refuses (``--dry-run`` only checks, and works on it).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from care_kb.cli.common import add_json, print_json
from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.symbolic import planner
from care_kb.symbolic.facts import apply_effects, facts_of_change, failing_preconditions, object_types, state
from care_kb.symbolic.problem import parse_action

DEFAULT_SCENE = "pouring"


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "plan",
        help="plan for a PDDL goal in the world",
        description="Plan for a PDDL goal with up-pyperplan (optimal A* + LM-cut by default). "
        f"Without --world the built-in {DEFAULT_SCENE!r} scene is used. Exit code 1 when there is no plan.",
    )
    _add_world(p)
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
    _add_world(a)
    a.add_argument(
        "action", metavar="ACTION", help='a grounded action, e.g. "(pick cup_empty desk robot_arm)"'
    )
    a.add_argument("--dry-run", action="store_true", help="only check the preconditions; change nothing")
    add_json(a)
    a.set_defaults(func=run_apply)


def _add_world(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--world",
        type=Path,
        metavar="PATH",
        help=f"a world file (Turtle); default: the built-in {DEFAULT_SCENE!r} scene, read-only",
    )


def _load(world: Path | None) -> KnowledgeBase:
    return KnowledgeBase.from_scene(DEFAULT_SCENE) if world is None else KnowledgeBase.from_file(world)


def _where(world: Path | None) -> str:
    return f"the built-in {DEFAULT_SCENE!r} scene" if world is None else str(world)


def run_plan(args: argparse.Namespace) -> int:
    kb = _load(args.world)
    result = planner.plan(kb, args.goal, search=args.search, heuristic=args.heuristic)
    if args.json:
        print_json({"world": _where(args.world), **result.to_json()})
    else:
        print(result)
    return 0 if result.found else 1


def run_apply(args: argparse.Namespace) -> int:
    if args.world is None and not args.dry_run:
        raise UserError(
            f"apply changes the world, and the built-in {DEFAULT_SCENE!r} scene is read-only: pass "
            f"--world PATH (make one with `care-kb world new PATH --scene {DEFAULT_SCENE}`), "
            "or --dry-run to only check"
        )
    kb = _load(args.world)
    action = parse_action(args.action, object_types(kb))
    failing = failing_preconditions(action, state(kb))
    if failing:
        raise UserError(
            f"cannot apply {action} in {_where(args.world)}: precondition(s) do not hold: "
            + ", ".join(str(c) for c in failing)
        )
    report: dict[str, Any] = {"world": _where(args.world), "action": str(action), "applied": False}
    if args.dry_run:
        report["preconditions"] = "hold"
        _print_apply(
            args,
            report,
            f"{action}: all preconditions hold in {_where(args.world)} (dry run: nothing changed)",
        )
        return 0
    change = apply_effects(kb, action)
    added, removed = facts_of_change(kb, change)
    if change:
        kb.save(args.world)
    report.update(
        applied=True,
        added=sorted(str(f) for f in added),
        removed=sorted(str(f) for f in removed),
        triples_added=len(change.added),
        triples_removed=len(change.removed),
    )
    facts = [f"+{f}" for f in report["added"]] + [f"-{f}" for f in report["removed"]]
    text = f"applied {action} to {args.world}: " + (" ".join(facts) if facts else "no fact changed")
    _print_apply(args, report, text)
    return 0


def _print_apply(args: argparse.Namespace, report: dict[str, Any], text: str) -> None:
    if args.json:
        print_json(report)
    else:
        print(text)
