"""A session's goal recognition (care_kb.control.goals): beside the loop, from the activities
completed, reported on each step and in the log; bad hypotheses refused up front."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from care_kb import Session
from care_kb.control.goals import PLAN_PRIOR_WEIGHT, GoalWatch
from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.teleop import main as teleop

GOALS = ("(filled bowl water)", "(bound bowl robot_arm)", "(and (filled bowl water) (on bottle desk))")


def test_the_watch_follows_the_completed_activities() -> None:
    watch = GoalWatch(KnowledgeBase.from_scene("pouring"), GOALS)
    try:
        first = watch.flush()
        assert first is not None and first.observations == ()
        assert [g.probability for g in first.goals] == pytest.approx([1 / 3] * 3)
        watch.update(["(pick bottle desk robot_arm)"])
        picked = watch.flush()
        assert picked is not None
        assert [str(o) for o in picked.observations] == ["(pick bottle desk robot_arm)"]
        p = {g.goal: g.probability for g in picked.goals}
        # the pick is on the way to pouring (and to pouring then putting the bottle back), off it to the bowl
        assert p["(filled bowl water)"] == pytest.approx(p["(and (filled bowl water) (on bottle desk))"])
        assert p["(bound bowl robot_arm)"] < p["(filled bowl water)"]
        watch.update(["(pick bottle desk robot_arm)", "(pour bottle bowl water robot_arm)",
                      "(place bottle desk robot_arm)"])
        placed = watch.flush()
        assert placed is not None and placed.best == ("(and (filled bowl water) (on bottle desk))",)
    finally:
        watch.close()


def test_a_bad_hypothesis_is_refused_when_the_session_starts() -> None:
    with pytest.raises(UserError, match="unknown predicate"):
        Session.from_scene("pouring", goals=["(full bowl)"])


def test_steps_report_the_goals_and_a_session_without_them_reports_none() -> None:
    with Session.from_scene("pouring", goals=GOALS) as session:
        assert session.goals is not None
        session.goals.flush()
        report = session.step(np.zeros(6))
        assert [g.goal for g in report.goals] and len(report.goals) == 3
        assert sum(g.probability for g in report.goals) == pytest.approx(1.0)
        assert report.to_dict()["goals"][0]["goal"] in GOALS
    with Session.from_scene("pouring") as session:
        report = session.step(np.zeros(6))
        assert session.goals is None and report.goals == () and report.to_dict()["goals"] == []


def test_teleop_logs_the_goals_and_refuses_a_bad_file(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    goals = tmp_path / "goals.txt"
    goals.write_text("\n".join(GOALS) + "\n")
    log = tmp_path / "run.jsonl"
    code = teleop(["--input", "scripted", "--goals", str(goals), "--seconds", "12", "--log", str(log)])
    assert code in (0, 1)  # 12 s: the pick is done, the pour may not be
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    assert any(line["goals"] for line in lines)
    bad = tmp_path / "bad.txt"
    bad.write_text("(filled bowl lemonade)\n")
    capsys.readouterr()
    assert teleop(["--input", "scripted", "--goals", str(bad), "--seconds", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "lemonade" in err[0]


def test_the_plan_prior_favours_what_comes_next_on_the_likely_plans() -> None:
    watch = GoalWatch(KnowledgeBase.from_scene("pouring"), GOALS)
    try:
        watch.update(["(pick bottle desk robot_arm)"])
        watch.flush()
        prior = watch.plan_prior()
        # pouring is next toward both pouring goals; setting the bottle down toward taking the bowl
        assert prior["(pour bottle bowl water robot_arm)"] == pytest.approx(
            PLAN_PRIOR_WEIGHT * (1 - watch.latest.goals[-1].probability))  # type: ignore[union-attr]
        assert prior["(place bottle desk robot_arm)"] < 0.1 * prior["(pour bottle bowl water robot_arm)"]
    finally:
        watch.close()


def test_the_session_hands_the_plan_prior_to_the_intention_posterior() -> None:
    with Session.from_scene("pouring", goals=GOALS) as session:
        assert session.goals is not None
        session.goals.flush()
        session.step(np.zeros(6))
        posterior = session.controller.posterior
        # nothing done yet: each goal's plan starts with picking up the bottle, or the bowl
        assert posterior.plan_prior["(pick bottle desk robot_arm)"] > posterior.plan_prior.get(
            "(pick bowl desk robot_arm)", 0.0)
        candidates = session.controller.ranking.candidates(session.controller.ee[:3, 3])
        with_prior = posterior.belief_of(candidates)
        posterior.plan_prior = {}
        without = posterior.belief_of(candidates)
        pick = next(a for a in with_prior.actions if str(a) == "(pick bottle desk robot_arm)")
        assert with_prior.probability(pick) > without.probability(pick)


def test_the_put_down_hears_the_next_use_of_each_object_on_the_likely_plan() -> None:
    """The bowl in hand, the goal water in it: the likely plan puts the bowl down, takes the
    bottle, pours into the bowl — so the bowl's next use after its put-down is that pour."""
    from care_kb.kb.holding import put_in_hand

    kb = KnowledgeBase.from_scene("pouring")
    bowl = kb.pose("bowl")
    bowl[2, 3] += 0.15
    put_in_hand(kb, "bowl", bowl)
    watch = GoalWatch(kb, ["(filled bowl water)", "(on bowl desk)"])
    off = GoalWatch(kb, ["(filled bowl water)"], weight=0.0)
    try:
        watch.flush()
        off.flush()
        uses = watch.next_uses()
        assert uses["bowl"] == ("pour", ("bottle", "bowl", "water", "robot_arm"))
        assert uses["bottle"] == ("pick", ("bottle", "desk", "robot_arm"))
        assert off.next_uses() == {} and off.plan_prior() == {}  # weight 0: the goals inform nothing
    finally:
        watch.close()
        off.close()
    with pytest.raises(UserError, match="plan prior weight"):
        GoalWatch(kb, ["(filled bowl water)"], weight=-1.0)
