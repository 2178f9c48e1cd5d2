"""``care-kb activities``: each activity's phases and constraints, as the ODB holds them."""

from __future__ import annotations

import argparse

from care_kb.activity import activities_of_class, all_activities
from care_kb.cli.common import add_json, print_json
from care_kb.errors import UserError
from care_kb.kb import CARE, KnowledgeBase


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("activities", help="list the activities the ODB defines")
    parser.add_argument("--class", dest="cls", metavar="CLASS", help="only the activities of CLASS")
    add_json(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    kb = KnowledgeBase()
    if args.cls:
        iri = CARE[args.cls]
        if iri not in kb.known_classes():
            known = ", ".join(sorted(str(c).split("#")[1] for c in kb.known_classes()))
            raise UserError(f"unknown class {args.cls!r}; expected one of: {known}")
        activities = sorted(activities_of_class(kb, iri).values(), key=lambda a: a.action)
    else:
        activities = all_activities(kb)
    if args.json:
        print_json([a.as_dict() for a in activities])
        return 0
    for activity in activities:
        print(f"{activity.action} ({activity.defined_by}: {activity.subject} -> {activity.target})")
        for phase in activity.phases:
            print(f"  phase {phase.order} {phase.label}")
            for c in phase.constraints:
                limit = f"{c.comparison} {c.threshold}"
                extra = limit if c.threshold is not None else f"range {list(c.range)}"
                print(f"    {c.type.value:<12} {c.function}({', '.join(c.args)}) {extra}")
    return 0
