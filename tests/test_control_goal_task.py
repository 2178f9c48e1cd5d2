"""A task given as a goal (care_kb.control.goal_task): planned, carried out action by action by
the simulated person, judged by the goal holding in the world; what it cannot do is refused."""

from __future__ import annotations

import pytest
from readme_mug import home, kitchen_with_mug  # noqa: F401  (home: a fixture)

from care_kb.control.goal_task import goal_task
from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.teleop import main as teleop


def test_the_plan_becomes_a_persons_sub_goals_and_what_is_held_is_put_back() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    task = goal_task(kb, "(filled bowl water)", "pouring")
    assert "(pick bottle desk robot_arm); (pour bottle bowl water robot_arm)" in task.description
    labels = [g.label for g in task.subgoals(kb)]
    assert labels == ["in front of bottle", "reach bottle", "lift", "pour into bowl", "tilt back",
                      "carry bottle", "put bottle down", "retreat"]  # put back: the goal did not need it


def test_a_goal_already_true_needs_nothing_but_moving_the_hand_away() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    task = goal_task(kb, "(on bottle desk)")
    assert [g.label for g in task.subgoals(kb)] == ["retreat"] and "nothing to do" in task.description


@pytest.mark.parametrize("scene, goal, message", [
    ("pouring", "(filled bowl lemonade)", "lemonade"),
    ("pouring", "(filled bottle milk)", "no plan"),
    ("drawer", "(open drawer)", "the plan needs (grasp"),
])
def test_goals_the_person_cannot_reach_are_refused(scene: str, goal: str, message: str) -> None:
    with pytest.raises(UserError, match=message.replace("(", r"\(")):
        goal_task(KnowledgeBase.from_scene(scene), goal)


def test_teleop_reaches_a_goal_with_the_simulated_person(capsys: pytest.CaptureFixture[str]) -> None:
    assert teleop(["--input", "scripted", "--goal", "(filled bowl water)", "--seconds", "60"]) == 0
    assert "goal (filled bowl water) in pouring (shared): succeeded" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--goal", "(filled bowl water)", "--task", "pour"], "drop --task"),
    (["--goal", "(filled bowl water)", "--mode", "direct"], "shared mode only"),
])
def test_teleop_refuses_a_goal_with_a_task_or_in_direct_mode(args: list[str], message: str,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert teleop(["--input", "scripted", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


@pytest.mark.usefixtures("home")
def test_the_readmes_mug_added_as_data_only_is_poured_into_by_goal(tmp_path,  # type: ignore[no-untyped-def]
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """The README's class example, as written, through `care-kb classes add` and `objects add`:
    no Python; then a goal on it, planned and carried out by the simulated person."""
    world = kitchen_with_mug(tmp_path)
    kb = KnowledgeBase.from_file(world)
    task = goal_task(kb, "(filled mug water)")
    assert "(pour bottle mug water robot_arm)" in task.description
    assert "pour into mug" in [g.label for g in task.subgoals(kb)]
    capsys.readouterr()
    assert teleop(["--input", "scripted", "--world", str(world), "--goal", "(filled mug water)",
                   "--seconds", "90"]) == 0, capsys.readouterr().err[-400:]
