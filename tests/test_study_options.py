"""The option audit: every long command (``care-kb eval`` and each benchmark) gives the options
they share one meaning, and its ``--help`` says it in the shared sentence (care_kb/cli/options.py)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from care_kb.cli.options import REQUIRED_DETAIL, SHARED, help_text

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = sorted(p.name for p in (ROOT / "benchmarks").glob("*.py") if p.name != "worlds.py")
"""Every benchmark (worlds.py is the generator they share, not one)."""
COMMANDS = {"care-kb eval": [sys.executable, "-m", "care_kb", "eval"],
            **{f"benchmarks/{b}": [sys.executable, f"benchmarks/{b}"] for b in BENCHMARKS}}


def options_help(argv: list[str]) -> dict[str, str]:
    """``--help`` of a real process, wide enough that each option's help is one line: option → help."""
    done = subprocess.run([*argv, "--help"], capture_output=True, text=True, cwd=ROOT, timeout=120,
                          env={**os.environ, "COLUMNS": "100000"}, check=True)
    out = {}
    lines = done.stdout.splitlines()
    for i, line in enumerate(lines):
        match = re.match(r"^  (--[a-z-]+)(?: \S+)?(?:\s{2,}(.*))?$", line)
        if match:  # a long invocation has its help on the next line (none has no help)
            following = lines[i + 1] if i + 1 < len(lines) else ""
            below = following.strip() if following.startswith("   ") else ""
            out[match.group(1)] = match.group(2) or below
    return out


@pytest.fixture(scope="module")
def helps() -> dict[str, dict[str, str]]:
    return {name: options_help(argv) for name, argv in COMMANDS.items()}


def test_every_long_command_is_audited() -> None:
    assert {"step.py", "realtime.py", "study_throughput.py", "safety.py", "recognition.py", "ik.py",
            "inference.py", "kb.py", "grounding.py", "liquid.py", "posterior.py"} <= set(BENCHMARKS)


def test_every_long_command_has_progress_json_and_quick(helps: dict[str, dict[str, str]]) -> None:
    for name, options in helps.items():
        for option in ("--progress", "--json", "--quick"):
            assert option in options, f"{name} has no {option}"


def test_a_shared_option_means_the_same_in_every_command(helps: dict[str, dict[str, str]]) -> None:
    seen: dict[str, int] = {}
    for name, options in helps.items():
        for option, text in options.items():
            if option not in SHARED:
                continue
            seen[option] = seen.get(option, 0) + 1
            sentence = help_text(option, "x" if option in REQUIRED_DETAIL else "").replace("%%", "%")
            shared = sentence.removesuffix(" x")
            assert text.startswith(shared), f"{name} {option}: {text!r} is not {shared!r} …"
    assert seen["--seed"] >= 8 and seen["--trials"] == 2 and seen["--progress"] == len(COMMANDS)


def test_trials_say_what_a_cell_is(helps: dict[str, dict[str, str]]) -> None:
    eval_trials = helps["care-kb eval"]["--trials"]
    assert "task × mode × operator family" in eval_trials and "intention × noise level" in eval_trials
    assert "task × mode" in helps["benchmarks/study_throughput.py"]["--trials"]
    with pytest.raises(ValueError, match="say what it counts"):
        help_text("--trials")


def test_progress_and_json_streams_are_what_the_help_says() -> None:
    """--json: only JSON lines on stdout; --progress lines/off: lines on stderr, or nothing."""
    argv = [sys.executable, "benchmarks/posterior.py", "--quick", "--json"]
    lines = subprocess.run([*argv, "--progress", "lines"], capture_output=True, text=True, cwd=ROOT,
                           timeout=300, check=True)
    assert all(line.startswith('{"bench": "posterior"') for line in lines.stdout.splitlines())
    assert lines.stderr.splitlines()[0] == "posterior 0/5 | 0 s spent, time to go unknown yet"
    assert lines.stderr.splitlines()[-1].startswith("posterior 5/5 | done in")
    off = subprocess.run([*argv, "--progress", "off"], capture_output=True, text=True, cwd=ROOT,
                         timeout=300, check=True)
    assert off.stderr == "" and len(off.stdout.splitlines()) == len(lines.stdout.splitlines())
    bad = subprocess.run([*argv, "--progress", "loud"], capture_output=True, text=True, cwd=ROOT,
                         timeout=60)
    assert bad.returncode == 2 and "invalid choice: 'loud'" in bad.stderr and bad.stdout == ""
