"""The teleop status line: one line that fits the terminal, whatever its width.

It is made of fields in order of importance — who drives and whose clock, the time, the
activity and its phase (shared mode) or what the hand holds (direct mode), then the most
probable actions with their probabilities — and the least important fields are dropped,
whole, until the line fits in one column less than the terminal; who drives, the time and
the activity stay, cut with ``…`` if even they do not fit (it never wraps: a wrapped ``\\r``
line scrolls). The width is read on every redraw, so resizing the window works.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from typing import IO

from care_kb.control.report import StepReport

REDRAW_SECONDS = 0.25
"""Simulated seconds between redraws."""


def short(action: str, manipulator: str | None) -> str:
    """An action without its parentheses and the arm's name, which every action carries."""
    words = action.strip("()").split()
    return " ".join(w for w in words if w != manipulator) if manipulator else " ".join(words)


def status_fields(report: StepReport, simulated: bool, manipulator: str | None = None) -> list[str]:
    """The line's fields, most important first: who drives, the time, the active activity
    with its probability and phase (shared mode; what the hand holds in direct mode), the
    most probable goal (a session given goal hypotheses), then the other probable actions."""
    fields = []
    if simulated:
        fields.append("simulated person, simulated time")
    fields.append(f"t={report.t:.2f}s")
    probability = {c.action: c.probability for c in report.posterior}
    if report.mode == "direct":
        fields += ["direct control", f"holding {report.held}" if report.held else "hand empty"]
    elif report.activity:
        p = probability.get(report.activity)
        shown = short(report.activity, manipulator) + (f" {p:.2f}" if p is not None else "")
        fields.append(f"{shown} [{report.phase} {report.phase_label}]".replace(" ]", "]"))
    else:
        fields.append("no activity")
    if report.out_of_reach:
        fields.append(f"out of reach: {short(report.out_of_reach.split(' phase ')[0], manipulator)} (yours)")
    if report.goals:
        top = report.goals[0]
        fields.append(f"goal {short(top.goal, manipulator)} {top.probability:.2f}")
    if report.posterior:
        others = [f"{short(c.action, manipulator)} {c.probability:.2f}"
                  for c in report.posterior if c.action != report.activity]
    else:
        others = [f"{short(c.action, manipulator)} {c.distance:.2f}m" for c in report.candidates]
    return fields + others[:2]


def status_line(report: StepReport, width: int, simulated: bool = False,
                manipulator: str | None = None) -> str:
    """The fields that fit in ``width - 1`` columns, joined. The least important go first,
    down to who drives, the time and the activity, which are cut (``…``) if even they do not
    fit. A narrow terminal gets the short note on who drives."""
    fields = status_fields(report, simulated, manipulator)
    limit = max(width - 1, 1)
    if simulated and len(" | ".join(fields)) > limit:
        fields[0] = "sim person, sim time"
    keep = 3 if simulated else 2
    while len(fields) > keep and len(" | ".join(fields)) > limit:
        fields.pop()
    line = " | ".join(fields)
    return line if len(line) <= limit else line[: limit - 1] + "…"


def terminal_width(stream: IO[str]) -> int:
    try:
        import os

        return os.get_terminal_size(stream.fileno()).columns
    except (OSError, ValueError, AttributeError):
        return shutil.get_terminal_size((80, 24)).columns


def status_printer(stream: IO[str], simulated: bool, manipulator: str | None = None,
                   width: Callable[[], int] | None = None) -> Callable[[StepReport], None]:
    """The run's ``on_step`` that redraws the line every :data:`REDRAW_SECONDS`."""
    last = [-1.0]
    columns = width or (lambda: terminal_width(stream))

    def show(report: StepReport) -> None:
        if report.t - last[0] < REDRAW_SECONDS:
            return
        last[0] = report.t
        w = columns()
        line = status_line(report, w, simulated, manipulator)
        stream.write("\r" + line.ljust(max(w - 1, 1)))
        stream.flush()

    return show
