"""The options every long command shares — ``care-kb eval`` and each ``benchmarks/*.py`` — with
one meaning and one help text.

    add_option(parser, "--trials", "task × mode × operator family", default="20")
    add_option(parser, "--progress")
    progress = progress_from(args)          # care_kb.progress.Progress on stderr, as asked

An option's help is its shared sentence, then what it is in this command after a colon (the
cell ``--trials`` counts per, what ``--quick`` shortens); a test reads every command's
``--help`` and holds each to its sentence (tests/test_study_options.py).
"""

from __future__ import annotations

import argparse
from typing import Any

from care_kb.progress import LINE_SECONDS, MODES, Progress

SHARED: dict[str, str] = {
    "--trials": "trials per cell, a cell being",
    "--seed": "seed every random draw comes from, reported with the results (default 0)",
    "--quick": "a short run, to see that it works, not for figures",
    "--json": "print JSON on stdout, one object per line (progress stays on stderr)",
    "--workers": "worker processes that run trials at once (default: 2, or fewer if the machine "
                 "has fewer cores)",
    "--out": "directory the results and the report go into (created if missing)",
    "--progress": f"progress on stderr: auto (a bar with the time to go and the success so far on a "
                  f"terminal, else plain lines, one every {LINE_SECONDS:.0f} s), bar, lines or off "
                  f"(default auto)",
}
"""Each shared option's sentence: what it means in every command that has it."""
REQUIRED_DETAIL = ("--trials",)
"""Options whose sentence is not whole without the command's own part (what a cell is)."""


def help_text(name: str, detail: str = "") -> str:
    """The shared sentence of ``name``, then the command's own part."""
    if name in REQUIRED_DETAIL and not detail:
        raise ValueError(f"{name}: say what it counts in this command")
    text = SHARED[name]
    if detail:
        text += (" " if name in REQUIRED_DETAIL else "; here: ") + detail
    return text.replace("%", "%%")  # argparse formats help with %


def add_option(parser: argparse.ArgumentParser, name: str, detail: str = "", **kwargs: Any) -> None:
    """Add shared option ``name`` to ``parser`` with its shared help (and ``detail``)."""
    if name in ("--quick", "--json"):
        kwargs.setdefault("action", "store_true")
    if name == "--progress":
        kwargs.setdefault("default", "auto")
        kwargs.setdefault("choices", MODES)
    parser.add_argument(name, help=help_text(name, detail), **kwargs)


def progress_from(args: argparse.Namespace) -> Progress:
    """The progress reporter ``--progress`` asks for, on stderr."""
    return Progress(mode=getattr(args, "progress", "auto"))
