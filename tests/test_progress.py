"""Progress of long commands (care_kb/progress.py): a bar on a terminal, plain lines to a pipe,
always on stderr; the time to go and the running success rates, checked by hand."""

from __future__ import annotations

import fcntl
import io
import json
import os
import pty
import select
import struct
import subprocess
import sys
import termios
import textwrap
from pathlib import Path

import pytest

from care_kb.progress import LINE_SECONDS, Progress, duration

ROOT = Path(__file__).resolve().parents[1]


class Clock:
    """A clock the test moves by hand (the ETA's arithmetic, not the machine's speed)."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_durations_read_as_a_person_reads_them() -> None:
    assert [duration(s) for s in (0, 42.4, 60, 190, 3600, 7500)] == [
        "0 s", "42 s", "1 min 00 s", "3 min 10 s", "1 h 00 min", "2 h 05 min"]


def test_time_to_go_and_running_success_by_hand() -> None:
    clock, log = Clock(), io.StringIO()
    progress = Progress(log, mode="lines", clock=clock)
    progress.start("eval", 4, work=10.0)  # items of cost 4, 3, 2, 1
    assert log.getvalue() == "eval 0/4 | 0 s spent, time to go unknown yet\n"  # a line at once
    clock.now += 20.0
    progress.advance("pour shared #0", True, "pour shared", work=4.0)
    # 4 of 10 units in 20 s: 5 s a unit, 6 units left -> 30 s; the line is due (20 s > 10 s)
    assert log.getvalue().splitlines()[-1] == (
        "eval 1/4 | 20 s spent, about 30 s to go | success 1/1 (100 %) | last: pour shared #0")
    clock.now += 3.0  # within LINE_SECONDS of the last line: nothing written
    progress.advance("pour direct #0", False, "pour direct", work=3.0)
    assert len(log.getvalue().splitlines()) == 2
    clock.now += LINE_SECONDS
    progress.advance("drawer shared #0", True, "drawer shared", work=2.0)
    assert log.getvalue().splitlines()[-1] == (
        "eval 3/4 | 33 s spent, about 4 s to go | success 2/3 (67 %) | pour shared 1/1 (100 %), "
        "pour direct 0/1 (0 %), drawer shared 1/1 (100 %) | last: drawer shared #0")
    clock.now += 1.0  # the last item: always written, at once
    progress.advance("drawer direct #0", True, "drawer direct", work=1.0)
    assert log.getvalue().splitlines()[-1].startswith("eval 4/4 | done in 34 s | success 3/4 (75 %)")
    progress.finish()
    assert len(log.getvalue().splitlines()) == 4


def test_a_resumed_run_counts_its_journalled_items_as_done_not_as_speed() -> None:
    clock, log = Clock(), io.StringIO()
    progress = Progress(log, mode="lines", clock=clock)
    progress.start("eval", 10, done=6, succeeded=5, groups={"pour shared": (5, 6)})
    assert log.getvalue() == "eval 6/10 | 0 s spent, time to go unknown yet | success 5/6 (83 %)\n"
    clock.now += 12.0
    progress.advance("pour shared #6", False, "pour shared")
    # one item in 12 s (the six journalled ones took no time of this run): 3 left -> 36 s
    assert log.getvalue().splitlines()[-1] == (
        "eval 7/10 | 12 s spent, about 36 s to go | success 5/7 (71 %) | last: pour shared #6")


def test_a_run_that_ends_early_says_so_and_off_writes_nothing() -> None:
    clock, log = Clock(), io.StringIO()
    with Progress(log, mode="lines", clock=clock) as progress:
        progress.start("liquid", 6000)
        clock.now += 3.0
        progress.advance()
    assert log.getvalue().splitlines()[-1] == "liquid 1/6000 | ended after 3 s"
    quiet = io.StringIO()
    with Progress(quiet, mode="off") as progress:
        progress.start("x", 2)
        progress.advance("a", True)
    assert quiet.getvalue() == ""
    with pytest.raises(ValueError, match="expected one of"):
        Progress(quiet, mode="loud")


def test_the_bar_is_cut_to_the_terminal_and_echo_keeps_it_whole(capsys: pytest.CaptureFixture[str]) -> None:
    clock, screen = Clock(), io.StringIO()  # not a terminal: 80 columns assumed
    progress = Progress(screen, mode="bar", clock=clock)
    progress.start("safety", 2)
    clock.now += 5.0
    progress.advance("a label " * 30, True, "shared")
    frames = screen.getvalue().split("\r")[1:]
    assert frames[0] == "[--------------------] safety 0/2 | 0 s spent, time to go unknown yet\x1b[K"
    last = frames[-1].removesuffix("\x1b[K")
    assert last.startswith("[##########----------] safety 1/2 | 5 s spent, about 5 s to go | success 1/1")
    assert len(last) == 79 and last.endswith("…")  # one column spare: a full line would wrap
    progress.echo('{"case": 1}')
    assert capsys.readouterr().out == '{"case": 1}\n'  # the result on stdout …
    assert screen.getvalue().split("\r")[-2] == "\x1b[K"  # … after the bar was cleared, then redrawn
    progress.finish()
    assert screen.getvalue().endswith("\n")


SCRIPT = textwrap.dedent("""
    import json, time
    from care_kb.progress import Progress
    with Progress() as progress:
        progress.start("demo", 3)
        for i in range(3):
            time.sleep(0.3)
            progress.advance(f"item {i}", i != 1, "odd" if i % 2 else "even")
            print(json.dumps({"item": i}), flush=True)
""")


def _on_a_terminal(argv: list[str]) -> tuple[str, str]:
    """Run ``argv`` with stderr on a real pseudo-terminal and stdout on a pipe; both outputs."""
    primary, secondary = pty.openpty()
    fcntl.ioctl(secondary, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 200, 0, 0))  # 200 columns
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=secondary, cwd=ROOT)
    os.close(secondary)
    screen = b""
    while True:
        ready, _, _ = select.select([primary], [], [], 1.0)
        if ready:
            try:
                chunk = os.read(primary, 4096)
            except OSError:  # the child closed the terminal
                break
            if not chunk:
                break
            screen += chunk
        elif proc.poll() is not None:
            break
    out = proc.stdout.read().decode() if proc.stdout else ""
    assert proc.wait(timeout=120) == 0
    os.close(primary)
    return out, screen.decode()


def test_on_a_terminal_a_bar_redrawn_in_place_on_stderr_only() -> None:
    out, screen = _on_a_terminal([sys.executable, "-c", SCRIPT])
    assert [json.loads(line) for line in out.splitlines()] == [{"item": i} for i in range(3)]
    frames = [f.split("\x1b[K")[0] for f in screen.split("\r") if f.strip()]
    assert frames[0].startswith("[--------------------] demo 0/3")
    assert any(f.startswith("[#######-------------] demo 1/3 |") and "to go" in f for f in frames)
    assert frames[-1].startswith("[####################] demo 3/3 | done in")
    assert "success 2/3 (67 %) | even 2/2 (100 %), odd 0/1 (0 %)" in frames[-1]
    assert screen.endswith("\n") and screen.count("\n") <= 2  # one line, redrawn (pty: \r\n)


def test_to_a_pipe_plain_lines_on_stderr() -> None:
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, cwd=ROOT,
                          timeout=120, check=True)
    assert [json.loads(line) for line in done.stdout.splitlines()] == [{"item": i} for i in range(3)]
    lines = done.stderr.splitlines()
    assert "\r" not in done.stderr and "\x1b" not in done.stderr
    assert lines[0] == "demo 0/3 | 0 s spent, time to go unknown yet"
    assert lines[-1].startswith("demo 3/3 | done in ") and lines[-1].endswith(
        "| success 2/3 (67 %) | even 2/2 (100 %), odd 0/1 (0 %) | last: item 2")
    assert len(lines) == 2  # within LINE_SECONDS: the first line and the last only


def test_a_benchmark_draws_its_bar_on_a_terminal_and_keeps_stdout_json() -> None:
    out, screen = _on_a_terminal([sys.executable, "benchmarks/posterior.py", "--quick", "--json"])
    rows = [json.loads(line) for line in out.splitlines()]
    assert [r["case"] for r in rows][:2] == ["update_pick_3", "update_holding_3"]
    frames = [f.split("\x1b[K")[0] for f in screen.split("\r") if f.strip()]
    assert frames[0].startswith("[--------------------] posterior 0/5")
    assert frames[-1].startswith("[####################] posterior 5/5 | done in")
