"""The inference-accuracy study (issue 8): its figures computed by hand, one trial of each of
the sponge's intentions on the real pipeline, and ``care-kb eval --tasks inference``."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from care_kb.cli.main import main
from care_kb.errors import UserError
from care_kb.evaluation import inference
from care_kb.evaluation.inference import InferenceSpec, accuracy, run_inference_trial, settling, summarize
from care_kb.evaluation.study import StudyConfig

A, B = "(pick a s m)", "(pick b s m)"


def test_accuracy_skips_the_first_quarter() -> None:
    names = [B] * 4 + [A, B, A, A, A, A, B, A]  # 12 steps: the first 3 are not scored
    assert accuracy(names, A) == pytest.approx(6 / 9)  # scored: B A B A A A A B A
    assert accuracy([], A) == 0.0


def test_settling_is_when_the_rule_names_it_for_good() -> None:
    times = [0.01 * (i + 1) for i in range(6)]
    assert settling([B, A, B, A, A, A], times, A) == pytest.approx(0.03)  # from step 4 (t = 0.04 − dt)
    assert settling([A] * 6, times, A) == 0.0
    assert settling([A, A, B], times[:3], A) is None


@pytest.mark.parametrize("intention", ["place sponge", "wipe table"])
def test_one_trial_on_the_pipeline(intention: str) -> None:
    trial = run_inference_trial(InferenceSpec("sponge_table", intention, 0.1, 0, 7))
    assert trial.steps > 50 and trial.ended in ("engaged", "operator")
    assert trial.posterior_accuracy >= 0.8
    # the closest-object rule cannot tell them apart: it names place all along (ties by name)
    # — until the hand lets go of the sponge: the world then shows it on the table, where
    # picking it is what is closest (the last step of the put-down)
    if intention == "place sponge":
        assert 1.0 - 1.0 / (0.75 * trial.steps) <= trial.closest_accuracy <= 1.0
    else:
        assert trial.closest_accuracy == 0.0
    again = run_inference_trial(InferenceSpec("sponge_table", intention, 0.1, 0, 7))
    assert again.posterior_accuracy == trial.posterior_accuracy and again.steps == trial.steps
    row = summarize([trial])[0]
    assert row["task"] == "inference" and row["scene"] == "sponge_table" and row["noise"] == 0.1
    assert set(row) >= {"posterior_accuracy", "closest_accuracy", "posterior_settling_s",
                        "closest_settling_s"}


def test_care_kb_eval_tasks_inference(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # one intention, one trial: the command's plumbing, not the figures (BENCHMARKS.md has those)
    monkeypatch.setattr(inference, "QUICK_INTENTIONS", {"sponge_table": ("place sponge",)})
    out = tmp_path / "eval"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(["eval", "--tasks", "inference", "--quick", "--out", str(out), "--json",
                     "--workers", "1"])
    assert code == 0
    summary = json.loads(stdout.getvalue().strip().splitlines()[-1])
    rows = [r for r in summary["summary"] if r["task"] == "inference"]
    assert [(r["scene"], r["noise"]) for r in rows] == [("sponge_table", 0.25)]
    assert 0.0 <= rows[0]["posterior_accuracy"] <= 1.0 and rows[0]["closest_accuracy"] == 1.0
    report = (out / "report.md").read_text()
    assert "Inference accuracy" in report
    assert "Table 1" not in report and "seed set: development" in report  # no empty table of trials
    data = json.loads((out / "results.json").read_text())
    assert data["extras"]["inference"]["trials"][0]["intention"] == "place sponge"


def test_the_study_covers_every_scene_and_noise_level() -> None:
    specs = inference.specs(StudyConfig(tasks=("inference",), trials=2))
    scenes = {s.scene for s in specs}
    assert scenes == {"two_cups_symmetric", "two_cups", "sponge_table", "pouring", "breakfast"}
    assert set(inference.AMBIGUOUS) == {"two_cups_symmetric", "two_cups", "sponge_table"}
    # the scenes not built to be ambiguous come after the others: the 12 ambiguous intentions
    # keep the seeds they had (k = 1 … 12), the new ones take k = 13 …
    ambiguous = sorted({s.seed for s in specs if s.scene in inference.AMBIGUOUS})
    assert ambiguous == [1000 * k + i for k in range(1, 13) for i in range(2)]
    assert min(s.seed for s in specs if s.scene not in inference.AMBIGUOUS) == 13_000
    assert {s.noise for s in specs} == set(inference.NOISE_LEVELS)
    at = [s for s in specs if s.noise == 0.1]
    assert len({s.seed for s in at}) == len(at)  # a seed per intention and trial …
    assert {s.seed for s in at} == {s.seed for s in specs if s.noise == 0.5}  # … at every noise level


def test_the_study_runs_as_many_trials_as_asked_each_with_its_own_seed() -> None:
    n_intentions = sum(len(v) for v in inference.INTENTIONS.values())
    for trials in (1, 4, 25):  # 25 > 10: the old 10·k + index seeds collided across intentions
        specs = inference.specs(StudyConfig(tasks=("inference",), trials=trials, seed=3))
        assert len(specs) == n_intentions * len(inference.NOISE_LEVELS) * trials
        at = [s for s in specs if s.noise == 0.25]
        assert len({s.seed for s in at}) == len(at) == n_intentions * trials
        assert all(3 * 100_000 <= s.seed < 4 * 100_000 for s in specs)  # the study seed's block
    assert len(inference.specs(StudyConfig(tasks=("inference",)))) == n_intentions * 3 * 20  # the default
    quick = inference.specs(StudyConfig(tasks=("inference",), trials=25, quick=True))
    assert {s.noise for s in quick} == {0.25} and {s.index for s in quick} == {0}
    with pytest.raises(UserError, match="trials"):
        inference.specs(StudyConfig(tasks=("inference",), trials=1001))


def test_every_operator_family_runs_the_same_trials_with_its_own_person() -> None:
    from care_kb.evaluation.operator import load_operators

    config = StudyConfig(tasks=("inference",), trials=2, operators=load_operators("careful,bci"))
    specs = inference.specs(config)
    careful = [s for s in specs if s.family == "careful"]
    bci = [s for s in specs if s.family == "bci"]
    assert len(careful) == len(bci) == len(specs) // 2
    assert [(s.scene, s.intention, s.noise, s.seed) for s in careful] == [
        (s.scene, s.intention, s.noise, s.seed) for s in bci]  # the same trials …
    assert all(s.operator.update_rate > 0 and s.operator.reaction_delay >= 0.2 for s in bci)  # … a BCI user
    assert all(s.operator.update_rate == 0 for s in careful)
    assert len({s.key for s in specs}) == len(specs)


def test_the_summary_has_a_row_per_family_scene_and_noise_level() -> None:
    from care_kb.evaluation.inference import InferenceTrial, markdown, per_intention

    def trial(family: str, accuracy: float) -> InferenceTrial:
        return InferenceTrial("pouring", "pick bottle", "(pick bottle desk robot_arm)", 0.25, 0, 1,
                              2.0, 200, "engaged", accuracy, 0.5, accuracy, 1.0, None, [], 0.1,
                              operator=family)

    rows = summarize([trial("careful", 1.0), trial("bci", 0.5), trial("bci", 0.7)])
    assert [(r["operator"], r["trials"], r["posterior_accuracy"]) for r in rows] == [
        ("careful", 1, 1.0), ("bci", 2, 0.6)]
    text = markdown(rows, per_intention([trial("careful", 1.0), trial("bci", 0.5)]))
    assert "| careful | pouring | 0.25 | 1 | 100.0% [100.0, 100.0] |" in text  # with its interval
    assert "| bci | pouring | pick bottle |" in text
