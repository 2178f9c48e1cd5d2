"""``care-kb study``: the questionnaires of a study with people (thesis Appendix A).

    care-kb study sus responses.csv [--reversed] [--json]     # System Usability Scale scores
    care-kb study tasks responses.csv [--reversed] [--json]   # the task questionnaire, per task

The CSV formats, the scoring and ``--reversed`` are in ``care_kb.evaluation.questionnaires``
and docs/evaluation.md. A malformed file is refused with every problem named by row and
column, exit code 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from care_kb.cli.common import add_json, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "study", help="questionnaires of a study with people: SUS, task questionnaire"
    )
    sub = parser.add_subparsers(dest="study_command", metavar="SUBCOMMAND")
    sub.required = True
    for name, help_text, func in (
        ("sus", "System Usability Scale scores per respondent and their summary", cmd_sus),
        ("tasks", "the task questionnaire (thesis A.2.1) summarised per task", cmd_tasks),
    ):
        p = sub.add_parser(name, help=help_text)
        p.add_argument(
            "responses", metavar="RESPONSES.csv", help="one respondent a row; see docs/evaluation.md"
        )
        p.add_argument(
            "--reversed",
            action="store_true",
            help="answers coded 1 = strongly agree (the thesis form's left-to-right order)",
        )
        add_json(p)
        p.set_defaults(func=func)


def cmd_sus(args: argparse.Namespace) -> int:
    from care_kb.evaluation.questionnaires import score_sus

    result = score_sus(Path(args.responses), reversed_scale=args.reversed)
    if args.json:
        print_json(result)
        return 0
    for r in result["respondents"]:
        print(f"{r['respondent']:<16} {r['score']:6.1f}")
    s = result["summary"]
    print(
        f"SUS: n {s['n']}, mean {s['mean']:.1f}, median {s['median']:.1f}, std {s['std']:.1f}, "
        f"range {s['min']:.1f}..{s['max']:.1f}"
    )
    return 0


def _num(x: Any, digits: int = 2) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def cmd_tasks(args: argparse.Namespace) -> int:
    from care_kb.evaluation.questionnaires import summarize_tasks

    result = summarize_tasks(Path(args.responses), reversed_scale=args.reversed)
    if args.json:
        print_json(result)
        return 0
    for task in result["tasks"]:
        fav = task["favourability"]
        print(
            f"{task['task']}: {task['respondents']} respondent(s), favourability {_num(fav['mean'])}/5, "
            f"items 9-10 Spearman {_num(task['q9_q10_spearman'])}"
        )
        for item in task["items"]:
            mark = "+" if item["favourable"] else "-"
            print(
                f"  {item['item']:>2} {mark} mean {_num(item['mean'])} median {_num(item['median'], 1)} "
                f"std {_num(item['std'])} (n {item['n']})  {item['statement']}"
            )
    return 0
