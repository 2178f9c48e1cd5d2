"""Plans with up-pyperplan (negative preconditions compiled away, optimal search)."""

from __future__ import annotations

import pytest
from rdflib import Literal

from care_kb.errors import UserError
from care_kb.kb import CARE, WORLD, KnowledgeBase
from care_kb.symbolic.domain import domain
from care_kb.symbolic.facts import apply_effects, failing_preconditions, state
from care_kb.symbolic.planner import NO_PLAN_FOUND, SOLVED, UNSOLVABLE, plan


def steps(result) -> list[str]:
    return [str(a) for a in result.plan]


@pytest.fixture(scope="module")
def two_cups():
    return KnowledgeBase.from_scene("two_cups")


def test_two_cups_fill_the_empty_cup_by_pick_then_pour(two_cups):
    result = plan(two_cups, "(filled cup_empty water)")
    assert result.status == SOLVED and result.found
    assert result.length == 2
    assert steps(result) == ["(pick bottle desk robot_arm)", "(pour bottle cup_empty water robot_arm)"]
    assert result.optimal
    assert result.planner == "pyperplan (astar + lmcut)"
    # the plan's actions are the domain's own, with their preconditions and effects
    assert result.plan[1] == domain().action("pour").ground(("bottle", "cup_empty", "water", "robot_arm"))


def test_the_plan_executes_through_the_kb():
    kb = KnowledgeBase.from_scene("two_cups")
    result = plan(kb, "(and (filled cup_empty water) (on bottle desk))")
    assert result.length == 3
    for action in result.plan:
        assert failing_preconditions(action, state(kb)) == []
        apply_effects(kb, action)
    assert {"(filled cup_empty water)", "(on bottle desk)", "(empty bottle)"} <= {str(f) for f in state(kb)}


@pytest.mark.parametrize("goal", ["(filled cup_full water)", "(filled cereal_bowl water)"])
def test_pouring_into_the_full_cup_or_the_cereal_bowl_is_impossible(two_cups, goal):
    result = plan(two_cups, goal)
    assert result.status == UNSOLVABLE
    assert not result.found and result.plan == () and result.length is None
    assert "unsolvable" in str(result)
    assert result.to_json()["plan"] is None


def test_drawer_open_takes_grasp_then_open_drawer():
    result = plan(KnowledgeBase.from_scene("drawer"), "(open drawer)")
    assert steps(result) == ["(grasp drawer robot_arm)", "(open-drawer drawer robot_arm)"]


def test_negative_goal_and_negative_preconditions_map_back():
    kb = KnowledgeBase.from_scene("drawer")
    with kb.transaction() as g:
        g.remove((WORLD.drawer, CARE.open, Literal(False)))
        g.add((WORLD.drawer, CARE.open, Literal(True)))
    result = plan(kb, "(not (open drawer))", search="bfs")
    assert steps(result) == ["(grasp drawer robot_arm)", "(close-drawer drawer robot_arm)"]
    assert result.planner == "pyperplan (bfs)"


def test_a_closed_bottle_cannot_be_poured_from():
    kb = KnowledgeBase.from_scene("two_cups")
    with kb.transaction() as g:
        g.remove((WORLD.bottle, CARE.opened, Literal(True)))
        g.add((WORLD.bottle, CARE.opened, Literal(False)))
    assert plan(kb, "(filled cup_empty water)").status == UNSOLVABLE


def test_a_goal_that_holds_has_an_empty_plan(two_cups):
    result = plan(two_cups, "(on bottle desk)")
    assert result.status == SOLVED and result.length == 0


def test_wiping_the_window():
    result = plan(KnowledgeBase.from_scene("wiping"), "(clean window)")
    assert steps(result) == ["(pick wiper table robot_arm)", "(wipe wiper window robot_arm)"]


def test_json_result(two_cups):
    data = plan(two_cups, "(filled cup_empty water)").to_json()
    assert data["status"] == "solved"
    assert data["length"] == 2
    assert data["plan"][0] == "(pick bottle desk robot_arm)"
    assert data["planner"].startswith("pyperplan")


def test_an_incomplete_search_that_fails_says_so(two_cups):
    result = plan(two_cups, "(filled cup_full water)", search="ehs", heuristic="hff")
    assert result.status == NO_PLAN_FOUND
    assert "gave up" in str(result)
    assert not result.optimal


def test_bad_goal_and_options_raise_user_errors(two_cups):
    with pytest.raises(UserError, match="unknown object 'cup'"):
        plan(two_cups, "(filled cup water)")
    with pytest.raises(UserError, match="unknown search 'dfs'"):
        plan(two_cups, "(free robot_arm)", search="dfs")
