"""Progress of a long command: how far, how well, how long to go — on stderr, never on stdout.

    progress = Progress()                                   # stderr; a bar if it is a terminal
    progress.start("eval", total=40, work=sum(costs))       # a line at once, before any result
    progress.advance("pour shared #3 seed 3: success 27.1 s", success=True, group="pour shared",
                     work=cost)
    progress.finish()                                       # the last line (or the bar's newline)

On a terminal it is one line redrawn in place (``\\r``, cleared to its end, cut to the
terminal's width): a bar, done/total, the time spent and an estimate of the time to go, the
success rate so far overall and per group (e.g. per task and mode), then the last item. To a
pipe or a file it writes the same text as plain lines, one at the start, then at most one
every :data:`LINE_SECONDS` and always the last, so a log reads cleanly. The estimate is the
time spent per unit of work done in this run times the work left: a resumed study's journalled
trials count as done but not as speed, and items of unequal cost (a wipe against a drawer
trial) can say so through ``work``.

Our own rather than tqdm: tqdm writes its ``\\r`` refreshes into a file too, or nothing at all
(``disable=None``), so the plain lines were ours to write anyway, and then the bar is one
format call more; the two modes say the same thing from the same code (docs/decisions.md,
"Progress of long commands").
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from typing import IO

LINE_SECONDS = 10.0
"""At most one plain line in this many seconds (the first and the last are always written)."""
BAR_SECONDS = 0.2
"""At most one redraw of the terminal bar in this many seconds (the last is always drawn)."""
BAR_WIDTH = 20
MODES = ("auto", "bar", "lines", "off")


def duration(seconds: float) -> str:
    """``42 s``, ``3 min 10 s``, ``2 h 05 min``: a human's reading of a span of time."""
    s = max(0, round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def rate(succeeded: int, n: int) -> str:
    return f"{succeeded}/{n} ({100 * succeeded / n:.0f} %)" if n else "0/0"


class Progress:
    """Progress lines or a bar on ``stream`` (stderr by default); ``mode`` ``auto`` draws the bar
    on a terminal and writes lines elsewhere, ``off`` writes nothing."""

    def __init__(self, stream: IO[str] | None = None, mode: str = "auto",
                 clock: Callable[[], float] = time.monotonic, prefix: str = "") -> None:
        if mode not in MODES:
            raise ValueError(f"progress mode {mode!r}: expected one of {', '.join(MODES)}")
        self.stream = stream if stream is not None else sys.stderr
        if mode == "auto":
            isatty = getattr(self.stream, "isatty", None)
            mode = "bar" if isatty is not None and isatty() else "lines"
        self.mode = mode
        self.clock = clock
        self.prefix = prefix
        self.what, self.total, self.done = "", 0, 0
        self.succeeded = self.judged = 0
        self.work = self.work_done = self.work_before = 0.0
        self.started = self._shown = 0.0
        self.groups: dict[str, list[int]] = {}
        self.last = ""
        self._active = self._ended = False

    # ------------------------------------------------------------------------------ state
    def start(self, what: str, total: int, done: int = 0, succeeded: int | None = None,
              work: float | None = None, done_work: float = 0.0,
              groups: dict[str, tuple[int, int]] | None = None) -> None:
        """A new run of ``total`` items, ``done`` of them already done before it (``succeeded``
        of those, ``groups`` their (succeeded, n) per group: a resumed study); ``work`` is the
        items' total cost (default: one each), ``done_work`` the part already done."""
        self.finish()
        self.what, self.total, self.done = what, total, done
        self.succeeded, self.judged = (0, 0) if succeeded is None else (succeeded, done)
        self.work = float(total if work is None else work)
        self.work_done = self.work_before = float(done if work is None else done_work)
        self.groups = {g: [s, n] for g, (s, n) in (groups or {}).items()}
        self.last = ""
        self.started = self._shown = self.clock()
        self._active, self._ended = True, False
        self._show(force=True)

    def advance(self, label: str = "", success: bool | None = None, group: str | None = None,
                work: float = 1.0) -> None:
        """One item done: what it was, whether it succeeded (None: no such notion), the group
        whose running rate it joins, its cost."""
        self.done += 1
        self.work_done += work
        if success is not None:
            self.succeeded += bool(success)
            self.judged += 1
            if group is not None:
                cell = self.groups.setdefault(group, [0, 0])
                cell[0] += bool(success)
                cell[1] += 1
        self.last = label
        self._show(force=self.done >= self.total)

    def finish(self) -> None:
        """End the run: the last line written, the bar's line ended."""
        if not self._active:
            return
        self._active, self._ended = False, True
        if self.mode == "bar":
            self._show(force=True, end="\n")
        elif self.done < self.total:  # ended early (an error, a task done before its limit)
            self._show(force=True)

    def echo(self, text: str, stream: IO[str] | None = None) -> None:
        """Print ``text`` (a result, on stdout by default) without tearing the bar: on a
        terminal the bar is cleared first and drawn again after it."""
        redraw = self.mode == "bar" and self._active
        if redraw:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
        print(text, file=stream if stream is not None else sys.stdout, flush=True)
        if redraw:
            self._show(force=True)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.finish()

    # ------------------------------------------------------------------------------ text
    def eta(self) -> float | None:
        """Seconds to go: the time per unit of work done in this run × the work left."""
        ran = self.work_done - self.work_before
        if ran <= 0:
            return None
        return (self.clock() - self.started) / ran * max(0.0, self.work - self.work_done)

    def fields(self) -> list[str]:
        """The text, most important first: count, times, success so far, per group, last item."""
        out = [f"{self.prefix}{': ' if self.prefix else ''}{self.what} {self.done}/{self.total}"]
        eta = self.eta()
        spent = duration(self.clock() - self.started)
        if self.done >= self.total:
            out.append(f"done in {spent}")
        elif self._ended:
            out.append(f"ended after {spent}")
        else:
            out.append(f"{spent} spent, " + ("time to go unknown yet" if eta is None
                                             else f"about {duration(eta)} to go"))
        if self.judged:
            out.append("success " + rate(self.succeeded, self.judged))
        if len(self.groups) > 1:
            out.append(", ".join(f"{g} {rate(s, n)}" for g, (s, n) in self.groups.items()))
        if self.last:
            out.append(f"last: {self.last}")
        return out

    def bar(self) -> str:
        filled = round(BAR_WIDTH * self.done / self.total) if self.total else BAR_WIDTH
        return "[" + "#" * filled + "-" * (BAR_WIDTH - filled) + "]"

    def _show(self, force: bool = False, end: str = "") -> None:
        if self.mode == "off":
            return
        now = self.clock()
        wait = BAR_SECONDS if self.mode == "bar" else LINE_SECONDS
        if not force and now - self._shown < wait:
            return
        self._shown = now
        text = " | ".join(self.fields())
        if self.mode == "bar":
            width = _width(self.stream)
            line = f"{self.bar()} {text}"
            if len(line) > width - 1:
                line = line[: max(1, width - 2)] + "…"
            self.stream.write(f"\r{line}\x1b[K{end}")
        else:
            self.stream.write(f"{text}\n")
        self.stream.flush()


def _width(stream: IO[str]) -> int:
    try:
        columns = os.get_terminal_size(stream.fileno()).columns
    except (OSError, ValueError, AttributeError):
        columns = 0
    return columns or 80  # a terminal that does not know its size (a fresh pty) says 0
