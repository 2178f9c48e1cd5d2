"""``care-kb teleop``: the teleoperation program, ``python -m care_kb.teleop``, as a sub-command."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    from care_kb import teleop

    parser = sub.add_parser("teleop", help="teleoperate the simulated arm (python -m care_kb.teleop)",
                            description=(teleop.__doc__ or "").split("\n\n")[0].replace("``", ""))
    teleop.add_arguments(parser)
    parser.set_defaults(func=teleop.run_args)
