"""A study's journal: every trial recorded as it ends, an interrupted study resumed with the
trials it lacks (the same results as an uninterrupted run), the report rebuilt from it alone."""

from __future__ import annotations

import io
import json
from dataclasses import replace
from pathlib import Path

import pytest

from care_kb.cli.main import main
from care_kb.errors import UserError
from care_kb.evaluation.journal import CONFIG_FILE, TRIALS_FILE, Journal, read
from care_kb.evaluation.operator import load_operators
from care_kb.evaluation.study import StudyConfig, quick_config, run_study
from care_kb.evaluation.trial import TrialResult
from care_kb.progress import Progress

VOLATILE = ("wall_seconds", "cpu_seconds")
"""What differs between two runs of the same trial: the machine's time, not the trial."""


def config() -> StudyConfig:
    base = StudyConfig(tasks=("drawer",), modes=("shared", "direct"), seed=7, workers=1,
                       operators=load_operators("careful,tremor"))
    return quick_config(base, tasks_given=True)


def same(a: TrialResult, b: TrialResult) -> bool:
    da, db = a.to_dict(), b.to_dict()
    return all(da[k] == db[k] for k in da if k not in VOLATILE)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[TrialResult]]:
    out = tmp_path_factory.mktemp("study")
    journal = Journal.start(out, config())
    results = run_study(config(), record=journal)
    journal.close()
    return out, results


Study = tuple[Path, list[TrialResult]]


def key(r: TrialResult) -> tuple[str, str, str, int]:
    return r.operator, r.task, r.mode, r.index


def test_every_trial_is_journalled_with_the_studys_options(uninterrupted: Study) -> None:
    out, results = uninterrupted
    assert len(results) == 4  # 2 families × 2 modes × 1 trial
    lines = (out / TRIALS_FILE).read_text().splitlines()
    assert len(lines) == 4
    assert {(json.loads(line)["operator"], json.loads(line)["mode"]) for line in lines} == {
        ("careful", "shared"), ("careful", "direct"), ("tremor", "shared"), ("tremor", "direct")}
    saved, journalled = read(out)
    assert saved.to_dict() | {"workers": 0} == config().to_dict() | {"workers": 0}
    assert ([r.to_dict() for r in sorted(journalled, key=key)]
            == [r.to_dict() for r in sorted(results, key=key)])


def test_a_resumed_study_runs_only_what_is_missing_and_gives_the_same_results(
        uninterrupted: Study, tmp_path: Path) -> None:
    out, results = uninterrupted
    lines = (out / TRIALS_FILE).read_text().splitlines()
    (tmp_path / CONFIG_FILE).write_text((out / CONFIG_FILE).read_text())
    # interrupted after two trials, the third cut short in the middle of its line
    (tmp_path / TRIALS_FILE).write_text(lines[0] + "\n" + lines[2] + "\n" + lines[1][:40])
    journal = Journal.resume(tmp_path)
    assert len(journal.done) == 2
    log = io.StringIO()
    with Progress(log, mode="lines") as progress:
        resumed = run_study(replace(journal.config, workers=1), progress=progress, record=journal)
    journal.close()
    lines_logged = log.getvalue().splitlines()
    assert lines_logged[0].startswith("eval 2/4 |")  # the journalled two count as done …
    assert lines_logged[-1].startswith("eval 4/4 | done in")  # … and two more ran
    assert [(r.operator, r.mode) for r in resumed] == [(r.operator, r.mode) for r in results]
    assert all(same(a, b) for a, b in zip(resumed, results, strict=True))
    assert len((tmp_path / TRIALS_FILE).read_text().splitlines()) == 4  # the cut line is gone


def test_a_damaged_journal_is_refused(tmp_path: Path, uninterrupted: Study) -> None:
    out, _ = uninterrupted
    with pytest.raises(UserError, match="no study journal here"):
        read(tmp_path)
    (tmp_path / CONFIG_FILE).write_text((out / CONFIG_FILE).read_text())
    lines = (out / TRIALS_FILE).read_text().splitlines()
    (tmp_path / TRIALS_FILE).write_text(lines[0] + "\n{not json\n" + lines[1] + "\n")
    with pytest.raises(UserError, match=rf"{TRIALS_FILE}:2: not a trial result"):
        read(tmp_path)
    (tmp_path / CONFIG_FILE).write_text(json.dumps({"journal_format": 99}))
    with pytest.raises(UserError, match="expected a journal of format 1, got 99"):
        read(tmp_path)


def test_report_rebuilds_the_report_from_the_journal(uninterrupted: Study, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    out, results = uninterrupted
    for name in (CONFIG_FILE, TRIALS_FILE):
        (tmp_path / name).write_text((out / name).read_text())
    assert main(["report", str(tmp_path), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert printed["trials"] == printed["of"] == 4
    document = json.loads((tmp_path / "results.json").read_text())
    assert sorted(t["success"] for t in document["trials"]) == sorted(r.success for r in results)
    assert "drawer" in (tmp_path / "report.md").read_text()


def test_resume_refuses_options_of_its_own_and_a_directory_without_a_journal(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "--resume", str(tmp_path), "--trials", "5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "drop --trials" in err[0]
    assert main(["eval", "--resume", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no study journal here" in err[0]
    assert main(["report", str(tmp_path / "none")]) == 2
    assert "no study journal here" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_eval_resume_on_the_command_line_finishes_the_study(uninterrupted: Study, tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    out, results = uninterrupted
    (tmp_path / CONFIG_FILE).write_text((out / CONFIG_FILE).read_text())
    lines = (out / TRIALS_FILE).read_text().splitlines()
    (tmp_path / TRIALS_FILE).write_text("\n".join(lines[:3]) + "\n")  # one trial missing
    assert main(["eval", "--resume", str(tmp_path), "--workers", "1", "--json"]) == 0
    captured = capsys.readouterr()
    assert "3 of 4 trials journalled" in captured.err
    logged = captured.err.splitlines()[1:]  # not a terminal: plain lines, the first at once
    assert logged[0].startswith("eval 3/4 |") and logged[-1].startswith("eval 4/4 | done in")
    assert captured.err.count("last: ") == 1  # the one trial that ran
    document = json.loads((tmp_path / "results.json").read_text())
    assert sorted((t["operator"], t["mode"], t["success"]) for t in document["trials"]) == sorted(
        (r.operator, r.mode, r.success) for r in results)
