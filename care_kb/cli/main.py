"""The ``care-kb`` console script: one sub-command group per module in ``care_kb.cli``.

Every group module exposes ``register(subparsers)``, which adds its parsers and sets
``func`` on each; ``func(args)`` returns an exit code. Errors a user can cause are raised
as :class:`care_kb.errors.UserError` and reported here as one line on stderr.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from care_kb import __version__
from care_kb.errors import UserError

# Group modules, in the order their commands appear in ``care-kb --help``.
GROUPS = (
    "scenes",
    "world",
    "objects",
    "classes",
    "query",
    "plan",
    "recognize",
    "validate",
    "infer",
    "activities",
    "robot",
    "sim",
    "eval",
    "report",
    "study",
    "teleop",
    "replay",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="care-kb",
        description="CARE-KB: knowledge base, planning and shared-autonomy teleoperation.",
    )
    parser.add_argument("--version", action="version", version=f"care-kb {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for group in GROUPS:
        try:
            module = importlib.import_module(f"care_kb.cli.{group}")
        except ModuleNotFoundError as exc:
            if exc.name == f"care_kb.cli.{group}":
                continue  # group not built yet
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
    except UserError as exc:
        print(f"care-kb: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:
        return 0
    return int(code or 0)


if __name__ == "__main__":
    sys.exit(main())
