"""``care-kb report DIR``: a study's report rebuilt from its journal alone.

    care-kb report eval/            # report.md, figures and results.json from eval/trials.jsonl

The journal (``study.json`` and ``trials.jsonl``, :mod:`care_kb.evaluation.journal`) is what
``care-kb eval`` writes as trials end; a study that was interrupted is reported with the trials
it finished (its report says how many of how many). Studies of another kind (``--tasks
inference``) are not journalled and are left out.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from care_kb.cli.common import add_json, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "report",
        help="rebuild a study's report from its journal (DIR/study.json, DIR/trials.jsonl)",
        description="Rebuild report.md, the figures and results.json of the study in DIR from its "
        "journal alone.",
    )
    parser.add_argument("dir", metavar="DIR", help="the study's directory (care-kb eval --out DIR)")
    add_json(parser)
    parser.set_defaults(func=cmd_report)


def cmd_report(args: argparse.Namespace) -> int:
    from care_kb.evaluation.journal import read
    from care_kb.evaluation.metrics import summarize
    from care_kb.evaluation.report import write_report
    from care_kb.evaluation.study import trial_specs

    out = Path(args.dir)
    config, results = read(out)
    order = {spec.key: i for i, spec in enumerate(trial_specs(config))}
    results = sorted((r for r in results if r.key in order), key=lambda r: order[r.key])
    wall = sum(r.wall_seconds for r in results)  # the trials' own time: the run's is not journalled
    files = write_report(out, config, results, summarize(results), wall)
    line = f"{len(results)} of {len(order)} trials reported in {out}/report.md"
    if args.json:
        print_json({"trials": len(results), "of": len(order), "out": str(out),
                    "files": [str(f) for f in files]})
    else:
        print(line)
    return 0
