"""Goals in the study (care_kb.evaluation.goal_trials, goal_judge; `care-kb eval --goal`): the
person's plan and its per-step truth, the judge reading the simulated world, the accuracy
measure, the cereal scene's placements, bad input refused before a trial runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from readme_mug import home, kitchen_with_mug  # noqa: F401  (home: a fixture)

from care_kb import Session
from care_kb.cli.main import main
from care_kb.control.goal_task import goal_plan
from care_kb.control.report import IntentionReport, StepReport
from care_kb.errors import UserError
from care_kb.evaluation.goal_judge import goal_judge
from care_kb.evaluation.goal_trials import ActionAccuracy, goal_trial, step_truth
from care_kb.evaluation.placement_sampling import CEREAL_POURS
from care_kb.evaluation.placements import placement_for_scene
from care_kb.kb import CARE, KnowledgeBase

PICK = "(pick cereal_box desk robot_arm)"
POUR = "(pour cereal_box bowl cereal robot_arm)"
PLACE = "(place cereal_box desk robot_arm)"


def test_each_sub_goal_works_toward_a_plan_action_the_lift_already_toward_the_next() -> None:
    kb = KnowledgeBase.from_scene("cereal")
    _, steps = goal_plan(kb, "(filled bowl cereal)")
    assert [str(a) for a in steps] == [PICK, POUR]
    # in front, reach | lift (heads for the pour) | pour, tilt back | carry back, put down | retreat
    assert step_truth(kb, steps) == [PICK, PICK, POUR, POUR, POUR, PLACE, PLACE, None]


def _report(top: str | None) -> StepReport:
    import numpy as np

    posterior = () if top is None else (IntentionReport(top, 0.7), IntentionReport("(other)", 0.3))
    return StepReport(t=0.0, mode="shared", command=np.zeros(6), commanded=np.eye(4), ee_pose=np.eye(4),
                      q=np.zeros(7), posterior=posterior)


def test_accuracy_counts_the_steps_whose_top_action_is_the_persons_current_one() -> None:
    index = [0]
    accuracy = ActionAccuracy([PICK, POUR, None], lambda: index[0])
    for top in (PICK, POUR, None):          # right, wrong, nothing feasible (wrong)
        accuracy(_report(top))
    index[0] = 1
    accuracy(_report(POUR))                 # right
    index[0] = 2
    accuracy(_report(POUR))                 # the retreat: not counted
    index[0] = 3
    accuracy(_report(PICK))                 # the person is done: not counted
    out = accuracy.to_dict()
    assert (out["steps"], out["correct"], out["accuracy"]) == (4, 2, 0.5)
    assert out["by_action"] == {PICK: {"correct": 1, "steps": 3}, POUR: {"correct": 1, "steps": 1}}


def test_the_goal_judge_reads_the_simulated_world_not_the_kb() -> None:
    with Session.from_scene("cereal") as session:
        kb, sim = session.world, session.sim
        literals, steps = goal_plan(kb, "(and (filled bowl cereal) (on cereal_box desk))")
        judge = goal_judge(kb, literals, steps)
        assert not judge.verdict(sim) and judge.failing == "(filled bowl cereal)"
        sim.liquids.set_volume("bowl", 1.0e-4, "cereal")   # half a glass: the plan pours a glass
        assert not judge.verdict(sim)
        sim.liquids.set_volume("bowl", 1.7e-4, "milk")     # enough, but the wrong content
        assert not judge.verdict(sim)
        sim.liquids.set_volume("bowl", 1.7e-4, "cereal")   # 85 % of a glass: at least 80 %
        assert judge.verdict(sim) and judge.failing is None
        assert kb.value("bowl", CARE.empty) is True          # the KB was not asked: it still says empty
        negated, _ = goal_plan(kb, "(not (empty cup))")
        other = goal_judge(kb, negated, ())
        assert other.holds(negated[0], sim) and not other.verdict(sim)  # the cup is empty
        sim.liquids.set_volume("cup", 1.0e-4, "milk")
        assert other.verdict(sim)
        sim.bind("cereal_box")                              # in the hand: not on the desk, not let go
        assert not judge.verdict(sim)


def test_a_literal_the_world_does_not_show_is_refused() -> None:
    kb = KnowledgeBase.from_scene("cereal")
    with pytest.raises(UserError, match=r"\(opened cereal_box\) cannot be judged"):
        goal_judge(kb, *goal_plan(kb, "(opened cereal_box)"))


def test_the_cereal_placements_keep_every_pour_reachable_and_both_conditions_come_up() -> None:
    seen = set()
    for seed in (11, 12, 13, 14):
        placement = placement_for_scene("cereal", seed)
        assert placement is not None
        seen.add(placement.variant)
        assert set(placement.poses) == {"cereal_box", "milk_bottle", "bowl", "cup"}
        scene = KnowledgeBase.from_scene("cereal")
        mirror = -1.0 if placement.variant == "box-right" else 1.0
        for name, (x, y, _, _) in placement.poses.items():
            start = scene.pose({"cereal_box": "milk_bottle", "milk_bottle": "cereal_box"}.get(name, name)
                              if mirror < 0 else name)
            y0 = start[1, 3] if name in ("cereal_box", "milk_bottle") else mirror * start[1, 3]
            assert abs(x - start[0, 3]) <= 0.04 + 1e-9 and abs(y - y0) <= 0.04 + 1e-9
    assert seen == {"box-left", "box-right"}
    assert ("cereal_box", "bowl") in CEREAL_POURS and placement_for_scene("drawer", 11) is None


def test_a_goal_trial_is_placed_planned_and_judged_from_the_placed_world() -> None:
    trial = goal_trial("cereal", "(filled cup milk)", "direct", 12, _careful(), "standard")
    placement = placement_for_scene("cereal", 12)
    assert placement is not None and trial.placement == placement.to_dict()
    assert trial.kb.pose("cup")[:2, 3].tolist() == pytest.approx(placement.pose("cup")[:2, 3].tolist())
    assert [str(a) for a in trial.steps] == ["(pick milk_bottle desk robot_arm)",
                                            "(pour milk_bottle cup milk robot_arm)"]
    assert trial.judge.poured_into == {"cup"} and trial.judge.moved == ("milk_bottle",)


def _careful():  # type: ignore[no-untyped-def]
    from care_kb.evaluation.operator import default_operator

    return default_operator().params


@pytest.mark.parametrize("args, message", [
    (["--goal", "(filled cup cereal)", "--world", "cereal"], "no plan for (filled cup cereal)"),
    (["--goal", "(opened milk_bottle)", "--world", "cereal"], "cannot be judged"),
    (["--goal", "(filled bowl cereal)", "--world", "nowhere.ttl"], "no such scene or world file"),
    (["--world", "cereal"], "give a --goal"),
    (["--goal", "(filled bowl cereal)", "--world", "cereal", "--goals", "missing.goals"], "cannot read"),
])
def test_bad_goal_studies_are_refused_in_one_line_before_any_trial(
        args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "study"
    assert main(["eval", *args, "--trials", "1", "--seed", "11", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()


@pytest.mark.usefixtures("home")
def test_a_class_added_as_data_is_poured_into_by_goal_in_both_modes_of_the_study(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The README's mug, through `care-kb classes add` and `objects add` only (no Python), then a
    study of a goal on it in shared and direct mode: planned, carried out, judged by the world."""
    world = kitchen_with_mug(tmp_path)
    capsys.readouterr()
    out = tmp_path / "study"
    assert main(["eval", "--goal", "(filled mug water)", "--world", str(world), "--modes", "shared,direct",
                 "--trials", "1", "--seed", "11", "--out", str(out), "--json"]) == 0
    trials = json.loads((out / "results.json").read_text())["trials"]
    assert [(t["task"], t["mode"]) for t in trials] == [("(filled mug water)", "shared"),
                                                        ("(filled mug water)", "direct")]
    assert all(t["placement"] == {"family": "fixed"} for t in trials)  # a world file runs as it stands
    for t in trials:  # the plan's pour into the mug, judged from the liquid in the simulated world
        pour = t["judge"]["pours"]["bottle->mug"]
        assert pour["left_source_ml"] > 0.0, (t["mode"], t["subgoals"][-3:])  # the person poured
        physical = pour["poured_ml"] >= 160.0 and pour["spilled_ml"] <= 0.05 * pour["left_source_ml"]
        assert t["success"] == physical, (t["mode"], t["judge"])
        assert (t["judge"]["failing"] is None) == t["success"]
    shared = trials[0]
    assert "(pour bottle mug water robot_arm)" in shared["completed"]
    assert shared["inference"]["steps"] > 0 and trials[1]["inference"] == {}


# ------------------------------------------------------------------ the paired comparison
def _trial(seed: int, weight: float, accuracy: float, seconds: float, success: bool = True,
           family: str = "careful") -> dict:  # type: ignore[type-arg]
    return {"operator": family, "task": "(filled bowl cereal)", "mode": "shared", "seed": seed,
            "sweep": {"goals.plan_prior_weight": weight}, "success": success, "seconds": seconds,
            "inference": {"accuracy": accuracy}}


def test_the_arms_are_paired_by_trial_seed_with_t_intervals_checked_by_hand() -> None:
    from care_kb.evaluation.paired import rows, t_interval

    # differences 0.1, 0.2, 0.3: mean 0.2, s = 0.1, t(0.975, 2) = 4.303 → 0.2 ± 0.2484
    low, high = t_interval([0.1, 0.2, 0.3])  # type: ignore[misc]
    assert (low, high) == pytest.approx((0.2 - 0.24843, 0.2 + 0.24843), abs=1e-4)
    assert t_interval([0.5]) is None
    trials = [_trial(1, 0.0, 0.5, 30.0), _trial(1, 1.0, 0.6, 28.0),
              _trial(2, 1.0, 0.9, 20.0), _trial(2, 0.0, 0.7, 25.0),     # order does not matter
              _trial(3, 0.0, 0.6, 40.0), _trial(3, 1.0, 0.9, 90.0, success=False),
              _trial(4, 0.0, 0.6, 40.0)]                                 # unpaired: left out
    row = rows(trials)[0]
    assert (row["pairs"], row["accuracy_low"], row["accuracy_high"]) == (3, 0.6, 0.8)
    assert row["accuracy_diff"] == pytest.approx(0.2) and row["accuracy_diff_ci"] == pytest.approx(
        [round(0.2 - 0.24843, 4), round(0.2 + 0.24843, 4)], abs=1e-4)
    # time: only the pairs that succeeded in both arms (seeds 1, 2): −2 and −5 s
    assert (row["time_pairs"], row["time_diff_s"]) == (2, -3.5)
    assert (row["successes_low"], row["successes_high"]) == (3, 2)
    assert row["median_s_low"] == 27.5 and row["median_s_high"] == 24.0


def test_the_comparison_refuses_a_study_without_two_arms(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    from care_kb.evaluation.paired import main as paired

    results = tmp_path / "results.json"
    results.write_text(json.dumps({"trials": [_trial(1, 1.0, 0.5, 30.0)]}))
    assert paired([str(results)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "expected a sweep of two values" in err[0]
