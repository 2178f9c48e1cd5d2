"""Shared CLI plumbing: the ``--world`` and ``--json`` options and JSON printing."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def add_json(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")


def print_json(obj: Any) -> None:
    json.dump(obj, sys.stdout, indent=None, sort_keys=False, default=str)
    sys.stdout.write("\n")
