"""Sweeps (care_kb.evaluation.sweep): the grid a file asks for, its trials (the same seeds at
every point, each point's parameters applied), the refusals, and the report's section."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from care_kb.cli.main import main
from care_kb.errors import UserError
from care_kb.evaluation.journal import Journal, read
from care_kb.evaluation.study import StudyConfig, trial_specs
from care_kb.evaluation.sweep import assistance, label, load_sweep


def sweep_file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


def test_the_grid_is_every_combination_in_the_files_order(tmp_path: Path) -> None:
    points = load_sweep(sweep_file(tmp_path, "[operator]\ndirection_noise = [0.1, 0.5]\n"
                                   "[assistance]\nengage = [0.5, 0.6, 0.7]\n"))
    assert len(points) == 6
    assert points[0] == (("operator.direction_noise", 0.1), ("assistance.engage", 0.5))
    assert label(points[-1]) == "direction_noise=0.5, engage=0.7"
    posterior, arbitration = assistance(points[1])
    assert posterior is None and arbitration is not None and arbitration.engage == 0.6


@pytest.mark.parametrize("text, message", [
    ("[person]\nspeed = [1]\n", "unknown section [person]"),
    ("[operator]\nspeed = [1]\n", "[operator] has no parameter 'speed'"),
    ("[operator]\ndirection_noise = []\n", "must be a non-empty list"),
    ("[operator]\ndirection_noise = 0.1\n", "must be a non-empty list"),
    ("[operator]\ndirection_noise = ['a']\n", "expected finite numbers"),
    ("[placements]\ncondition = [3]\n", "expected condition names"),
    ("[assistance]\nengage = [0.1]\n", "engage=0.1: arbitration: expected 0 < release < engage"),
    ("", "sweeps nothing"),
    ("[operator\n", "not TOML"),
    ("[operator]\ndirection_noise = [" + ", ".join(str(i / 100) for i in range(15)) + "]\n"
     "[assistance]\nbeta = [" + ", ".join(str(100 + i) for i in range(15)) + "]\n", "225 combinations"),
])
def test_a_bad_sweep_is_refused_in_one_line(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(UserError, match=message.replace("[", r"\[").replace("(", r"\(")):
        load_sweep(sweep_file(tmp_path, text))


def test_every_point_runs_the_same_trials_with_its_own_parameters(tmp_path: Path) -> None:
    points = load_sweep(sweep_file(tmp_path, "[operator]\ndirection_noise = [0.1, 0.5]\n"
                                   "[placements]\ncondition = ['facing', 'away']\n"))
    config = StudyConfig(tasks=("drawer",), modes=("shared",), trials=3, sweep=points)
    specs = trial_specs(config)
    assert len(specs) == 4 * 3 and len({s.key for s in specs}) == len(specs)
    by_point: dict[str, list[int]] = {}
    for s in specs:
        by_point.setdefault(label(s.point), []).append(s.seed)
        assert s.operator.direction_noise == dict(s.point)["operator.direction_noise"]
    assert len({tuple(seeds) for seeds in by_point.values()}) == 1  # the same seeds at each point
    away = [s for s in specs if dict(s.point)["placements.condition"] == "away"]
    from care_kb.evaluation.placements import placement_for
    from care_kb.evaluation.sweep import condition

    assert {placement_for(s.task, s.seed, condition(s.point)).variant for s in away} == {"away"}
    bad = load_sweep(sweep_file(tmp_path, "[placements]\ncondition = ['far-bowl-front']\n"))
    with pytest.raises(UserError, match="unknown drawer variant 'far-bowl-front'"):
        trial_specs(StudyConfig(tasks=("drawer",), sweep=bad))


def test_the_journal_keeps_the_sweep(tmp_path: Path) -> None:
    points = load_sweep(sweep_file(tmp_path, "[assistance]\nengage = [0.6, 0.7]\n"))
    config = StudyConfig(tasks=("drawer",), sweep=points)
    Journal.start(tmp_path / "study", config).close()
    saved, _ = read(tmp_path / "study")
    assert saved.sweep == points


def test_a_sweep_study_reports_each_point_and_plots_each_parameter(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    file = sweep_file(tmp_path, "[assistance]\nengage = [0.6, 0.7]\n")
    out = tmp_path / "study"
    assert main(["eval", "--tasks", "drawer", "--modes", "shared", "--quick", "--sweep", str(file),
                 "--out", str(out), "--workers", "1", "--json"]) == 0
    report = (out / "report.md").read_text()
    assert "## Sweep" in report and "| engage=0.6 | drawer | shared |" in report
    assert "| engage=0.7 | drawer | shared |" in report
    assert (out / "sweep_engage.png").stat().st_size > 1000
    trials = json.loads((out / "results.json").read_text())["trials"]
    assert sorted(t["point"] for t in trials) == ["engage=0.6", "engage=0.7"]
    assert {t["seed"] for t in trials} == {trials[0]["seed"]}
    capsys.readouterr()
    assert main(["eval", "--sweep", str(tmp_path / "none.toml"), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot read it" in err[0] and not (tmp_path / "x").exists()
