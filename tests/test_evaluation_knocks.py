"""Issue 18's "no object knocked off its support", as its own figure: the judge's
``knocked_off`` (``outcomes.KnockWatch``), on the real simulator's poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from care_kb.evaluation.outcomes import KnockWatch, judge_for
from care_kb.geometry import make_pose, rot_y
from care_kb.kb import KnowledgeBase
from care_kb.sim.executor import Executor


def _watched(task: str, scene: str, moves: list[tuple[str, np.ndarray]]) -> list[str]:
    """The judge's ``knocked_off`` after each of ``moves`` (object, pose) was shown one step."""
    kb = KnowledgeBase.from_scene(scene)
    judge = judge_for(task, kb)
    with Executor(kb, mode="kinematic") as sim:
        judge(kb, sim)
        for name, pose in moves:
            sim.set_object_pose(name, pose)
            judge(kb, sim)
    knocked: list[str] = judge.details()["knocked_off"]
    return knocked


def test_nothing_is_knocked_off_when_nothing_but_the_tasks_object_moves() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    bottle = kb.pose("bottle")
    off_the_desk = bottle.copy()
    off_the_desk[:3, 3] = [0.2, -0.8, 0.0]  # the bottle, the task's own object, on the floor
    assert _watched("pour", "pouring", []) == []
    assert _watched("pour", "pouring", [("bottle", off_the_desk)]) == []


def test_a_bowl_pushed_off_the_desk_is_knocked_off() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    bowl = kb.pose("bowl")
    beyond = bowl.copy()
    beyond[0, 3] = 1.10  # the desk ends at x = 1.0: it fell to the floor
    beyond[2, 3] = 0.0
    assert _watched("pick-place", "pouring", [("bowl", beyond)]) == ["bowl"]


def test_a_bowl_tipped_over_counts_even_if_it_is_later_set_upright() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    bowl = kb.pose("bowl")
    tipped = make_pose(rot_y(math.radians(45.0)), bowl[:3, 3])
    assert _watched("pour", "pouring", [("bowl", tipped)]) == ["bowl"]
    assert _watched("pour", "pouring", [("bowl", tipped), ("bowl", bowl)]) == ["bowl"]
    # a bowl nudged across the desk, upright, still stands on its support
    nudged = bowl.copy()
    nudged[1, 3] += 0.05
    assert _watched("pour", "pouring", [("bowl", nudged)]) == []


def test_the_watch_covers_what_stood_on_a_support_and_not_the_tasks_objects() -> None:
    assert KnockWatch(KnowledgeBase.from_scene("pouring"), ("bottle",)).start == {"bowl": "desk",
                                                                                  "desk": "floor"}
    assert KnockWatch(KnowledgeBase.from_scene("wiping"), ("wiper",)).start == {"window": "table",
                                                                                "table": "floor"}
    assert "drawer" not in KnockWatch(KnowledgeBase.from_scene("drawer"), ("drawer",)).start


@pytest.mark.parametrize("task", ["pour", "pick-place", "wipe", "drawer"])
def test_every_judge_reports_it(task: str) -> None:
    scene = {"pour": "pouring", "pick-place": "pouring", "wipe": "wiping", "drawer": "drawer"}[task]
    assert _watched(task, scene, []) == []


def test_the_report_lists_the_trials_that_knocked_something_off() -> None:
    from care_kb.evaluation.report import knocked_table
    from care_kb.evaluation.trial import TrialResult

    def trial(seed: int, judge: dict) -> TrialResult:
        return TrialResult(task="pour", mode="shared", index=seed, seed=seed, variant="v", placement={},
                           success=True, kb_success=True, seconds=1.0, time_limit=90.0, path_length=0.0,
                           effort=0.0, corrections=0, ik_failures=0, safety_holds=0, completed=[],
                           subgoals=[], judge=judge, events={}, wall_seconds=0.0)

    table = knocked_table([trial(7, {"knocked_off": []}), trial(8, {"knocked_off": ["bowl"]}),
                           trial(9, {"knocked_off": []})])
    assert table.splitlines()[2] == "| careful | pour | shared | 1/3 | 8 (bowl) |"
    assert knocked_table([trial(7, {})]).splitlines()[2] == "| careful | pour | shared | – | – |"
