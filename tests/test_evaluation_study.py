"""``care-kb eval``: a quick study runs, writes its report, and is reproducible for a seed
whatever the number of worker processes; bad input is refused before anything is written."""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from care_kb.cli.main import main
from care_kb.evaluation.metrics import describe
from care_kb.evaluation.study import QUICK_TASKS, trial_seed
from care_kb.evaluation.trial import TrialResult, TrialSpec, run_trial

PNG = b"\x89PNG\r\n\x1a\n"
FIGURES = ("times.png", *(f"paths_{t}.png" for t in QUICK_TASKS))
COMPARED = ("success", "kb_success", "seconds", "path_length", "effort", "corrections", "ik_failures",
            "safety_holds", "completed", "subgoals", "judge", "variant", "placement")


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict, str]:
    out = tmp_path_factory.mktemp("study") / "eval"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(["eval", "--quick", "--seed", "4", "--out", str(out), "--json", "--workers", "2"])
    assert code == 0
    return out, json.loads((out / "results.json").read_text()), stdout.getvalue()


def test_quick_study_writes_the_report(quick: tuple[Path, dict, str]) -> None:
    out, results, stdout = quick
    for name in ("report.md", "results.json", *FIGURES):
        assert (out / name).is_file(), name
    for name in FIGURES:
        assert (out / name).read_bytes()[:8] == PNG
    summary = json.loads(stdout.strip().splitlines()[-1])  # --json: the last line is the summary
    rows = {(r["task"], r["mode"]): r for r in summary["summary"]}
    assert set(rows) == {(t, m) for t in QUICK_TASKS for m in ("shared", "direct")}
    for row in rows.values():
        assert row["trials"] == 1 and 0.0 <= row["success_rate"] <= 1.0
        for metric in ("seconds", "path_length", "effort", "corrections", "ik_failures", "safety_holds"):
            assert set(row[metric]) >= {"n", "mean", "median", "std", "iqr"}
    assert len(results["trials"]) == 4
    assert summary["seed_set"] == results["study"]["seed_set"] == "development"  # study seed 4
    assert summary["placements"] == results["study"]["placements"] == "standard"
    for trial in results["trials"]:
        assert trial["seed"] == trial_seed(4, 0)
        assert trial["placement"]["seed"] == trial["seed"] and trial["placement"]["poses"]
        assert trial["placements"] == "standard"
    report = (out / "report.md").read_text()
    assert "**Seed set: development**" in report
    assert "Table 1" in report and "| Drawer opening |" in report and "![times.png](times.png)" in report
    # the same placement in both modes
    by_task = {}
    for trial in results["trials"]:
        by_task.setdefault(trial["task"], []).append(trial["placement"])
    assert all(a == b for a, b in by_task.values())


def test_a_trial_rerun_alone_gives_the_same_result(quick: tuple[Path, dict, str]) -> None:
    """The study ran in 2 worker processes; the same trial in this process is identical."""
    _, results, _ = quick
    recorded = next(t for t in results["trials"] if t["task"] == "drawer" and t["mode"] == "direct")
    spec = TrialSpec("drawer", "direct", 0, recorded["seed"], recorded["time_limit"])
    again = run_trial(spec).to_dict(with_path=False)
    for key in COMPARED:
        assert again[key] == recorded[key], key
    assert TrialResult.from_dict(recorded).seed == recorded["seed"]


def test_describe_spread() -> None:
    s = describe([1.0, 2.0, 3.0, 4.0])
    assert (s.n, s.mean, s.median, s.min, s.max) == (4, 2.5, 2.5, 1.0, 4.0)
    assert s.q1 == 1.75 and s.q3 == 3.25 and s.iqr == 1.5
    assert s.std == pytest.approx(1.2910, abs=1e-4)
    assert describe([]).mean is None and describe([]).n == 0


@pytest.mark.parametrize("args, message", [
    (["--tasks", "juggle"], "--tasks: unknown 'juggle'"),
    (["--tasks", ""], "--tasks: expected"),
    (["--modes", "manual"], "--modes: unknown 'manual'"),
    (["--trials", "0"], "--trials: expected an integer 1..1000"),
    (["--trials", "many"], "--trials"),
    (["--seed", "-3"], "--seed"),
    (["--seed", "500"], "--seed 500: study seeds 100-999 are in neither set"),  # the seed protocol
    (["--placements", "huge"], "--placements: unknown placement set 'huge'; expected one of: standard, wide"),
    (["--workers", "0"], "--workers"),
])
def test_bad_input_is_refused_and_nothing_written(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                  args: list[str], message: str) -> None:
    out = tmp_path / "eval"
    assert main(["eval", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()


def test_bad_operator_file_and_out_path(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "op.toml"
    bad.write_text("speed = 3\n")
    out = tmp_path / "eval"
    assert main(["eval", "--out", str(out), "--operator", str(bad)]) == 2
    assert "unknown operator parameter" in capsys.readouterr().err
    assert main(["eval", "--out", str(out), "--operator", str(tmp_path / "none.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    a_file = tmp_path / "file"
    a_file.write_text("")
    assert main(["eval", "--out", str(a_file)]) == 2
    assert "not a directory" in capsys.readouterr().err
    assert not out.exists() and a_file.read_text() == ""


def _children(pid: int) -> set[int]:
    """The live processes whose parent is ``pid`` (from /proc; zombies excluded)."""
    out = set()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.add(int(entry))
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads the process table from /proc")
def test_sigterm_ends_the_study_and_its_workers():
    # SIGTERM's default action would end the study at once and leave its spawned workers
    # running their trials on.
    script = ("from care_kb.evaluation.study import StudyConfig, run_study\n"
              "run_study(StudyConfig(tasks=('pour',), modes=('shared', 'direct'), trials=4, workers=2))\n")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        workers: set[int] = set()
        while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
            workers = {c for c in _children(proc.pid) if "spawn_main" in _cmdline(c)}
        assert len(workers) == 2, "the study's two workers never started"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) != 0
        # terminated with the study, not when their pour trial (10 s and more) ends
        deadline = time.monotonic() + 3
        while any(map(_alive, workers)) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(map(_alive, workers)), "workers outlived the study"
    finally:
        if proc.poll() is None:
            proc.kill()


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""
