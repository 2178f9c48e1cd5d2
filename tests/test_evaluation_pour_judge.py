"""The pour judge reads the physical world: synthetic pours through the simulator (the bottle
moved frame by frame, the liquid flowing as it will) — a slow full pour passes, a flick over
the bowl, a spill, too little, a bottle left lying, tilted or still held, and a bowl knocked
over fail."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from care_kb.evaluation.outcomes import PourJudge
from care_kb.geometry import make_pose, rot_x, rot_y
from care_kb.kb import KnowledgeBase
from care_kb.sim.executor import Executor

MOUTH = np.array([0.0, 0.0, 0.24])  # the bottle's toolframe
DT = 0.01


def tilted(angle: float, mouth_at: np.ndarray) -> np.ndarray:
    R = rot_y(angle)[:3, :3]
    return make_pose(R, np.asarray(mouth_at) - R @ MOUTH)


Pour = Callable[[Executor], Iterator[np.ndarray]]


def judged(pour: Pour, end: Callable[[np.ndarray], np.ndarray] | None = None, *,
           after: Callable[[Executor], None] | None = None) -> tuple[bool, dict]:
    """Run ``pour`` (bottle frames, one a step), put the bottle back where it stood (or at
    ``end(home)``), do ``after`` to the world, let it settle, and ask the judge."""
    kb = KnowledgeBase.from_scene("pouring")
    judge = PourJudge(kb)
    ok = False
    with Executor(kb, mode="kinematic") as sim:
        home = sim.object_pose("bottle")
        for T in pour(sim):
            sim.set_object_pose("bottle", T)
            sim.advance(DT)
            ok = judge(kb, sim)
        final = home if end is None else end(home)
        sim.set_object_pose("bottle", final)
        if after is not None:
            after(sim)
        for _ in range(60):
            sim.advance(DT)
            ok = judge(kb, sim)
    return ok, judge.details()


def slow_pour(offset: np.ndarray, until: float = 2.1e-4) -> Pour:
    """The mouth held 14 cm above the bowl's bottom (shifted by ``offset``), tilted slowly from
    70° on, holding the tilt once it pours, until ``until`` m³ left the bottle (a glass,
    200 mL, and a little); then back."""
    def pour(sim: Executor) -> Iterator[np.ndarray]:
        over = sim.object_pose("bowl")[:3, 3] + np.array([0.0, 0.0, 0.14]) + offset
        angle = math.radians(70.0)
        steps = 0
        while sim.liquids.left["bottle"] < until and steps < 3000:
            if sim.liquids.flowing("bottle") < 3e-5:
                angle = min(angle + 0.002, math.radians(120.0))
            yield tilted(angle, over)
            steps += 1
        while angle > 0.0:
            angle = max(0.0, angle - 0.01)
            yield tilted(angle, over)
    return pour


def test_a_slow_full_pour_into_the_bowl_passes() -> None:
    ok, details = judged(slow_pour(np.array([-0.03, 0.0, 0.0])))
    assert ok, details
    assert details["poured_ml"] >= 160.0 and details["spilled_ml"] <= 0.05 * details["left_source_ml"]
    assert details["pour_seconds"] > 1.0


def test_a_flick_over_the_bowl_fails() -> None:
    def flick(sim: Executor) -> Iterator[np.ndarray]:
        over = sim.object_pose("bowl")[:3, 3] + np.array([-0.03, 0.0, 0.14])
        for k in range(16):  # to 100° in 0.15 s, and straight back
            yield tilted(math.radians(100.0) * k / 15, over)
        for k in range(15, -1, -1):
            yield tilted(math.radians(100.0) * k / 15, over)

    ok, details = judged(flick)
    assert not ok
    assert details["max_tilt_deg"] >= 99.0 and details["poured_ml"] < 160.0


def test_a_pour_beside_the_bowl_spills_and_fails() -> None:
    ok, details = judged(slow_pour(np.array([-0.20, 0.0, 0.0])))
    assert not ok
    assert details["spilled_ml"] > 0.05 * details["left_source_ml"]


def test_a_good_pour_with_the_bottle_left_lying_fails() -> None:
    def lying(home: np.ndarray) -> np.ndarray:
        return make_pose(rot_x(math.pi / 2)[:3, :3], home[:3, 3] + [0.0, 0.0, 0.036])

    ok, details = judged(slow_pour(np.array([-0.03, 0.0, 0.0])), end=lying)
    assert not ok
    assert details["poured_ml"] >= 160.0  # the pour itself was fine


GOOD = np.array([-0.03, 0.0, 0.0])


def test_a_clean_pour_of_too_little_fails() -> None:
    ok, details = judged(slow_pour(GOOD, until=1.2e-4))  # 120 mL of the 160 mL needed
    assert not ok
    assert details["poured_ml"] < 160.0 and details["spilled_ml"] <= 0.05 * details["left_source_ml"]


def test_a_good_pour_with_the_bottle_still_in_the_hand_fails() -> None:
    def grip(sim: Executor) -> None:
        sim.bind("bottle")

    ok, details = judged(slow_pour(GOOD), after=grip)
    assert not ok
    assert details["poured_ml"] >= 160.0


def test_a_good_pour_with_the_bottle_put_back_tilted_fails() -> None:
    """Standing on the desk but 15° from upright (beyond the 8° the judges allow), held so."""
    def tilted_home(home: np.ndarray) -> np.ndarray:
        return make_pose(home[:3, :3] @ rot_x(math.radians(15.0))[:3, :3], home[:3, 3])

    kb = KnowledgeBase.from_scene("pouring")
    with Executor(kb, mode="kinematic") as sim:
        judge = PourJudge(kb)
        for T in slow_pour(GOOD)(sim):
            sim.set_object_pose("bottle", T)
            sim.advance(DT)
            judge(kb, sim)
        home = kb.pose("bottle")
        sim.set_object_pose("bottle", tilted_home(home))
        verdicts = [judge(kb, sim) for _ in range(40)]  # the state as built, not advanced
        assert not any(verdicts)
        sim.set_object_pose("bottle", home)  # the same pour, the bottle upright: passes
        assert [judge(kb, sim) for _ in range(40)][-1]


def test_a_good_pour_then_the_bowl_knocked_over_fails() -> None:
    def topple(sim: Executor) -> None:
        bowl = sim.object_pose("bowl")
        over = make_pose(rot_x(math.radians(100.0))[:3, :3], bowl[:3, 3] + [0.0, 0.0, 0.05])
        sim.set_object_pose("bowl", over)

    ok, details = judged(slow_pour(GOOD), after=topple)
    assert not ok
    assert details["poured_ml"] < 160.0  # the bowl poured its water out


def test_wilson_interval_hand_checked() -> None:
    from care_kb.evaluation.report import wilson

    lo, hi = wilson(19, 20)  # 95 %: Wilson's (0.764, 0.991)
    assert (round(lo, 3), round(hi, 3)) == (0.764, 0.991)
    assert wilson(0, 0) == (0.0, 1.0)
    lo, hi = wilson(20, 20)
    assert hi == 1.0 and round(lo, 3) == 0.839


def test_the_goal_pour_table_gives_each_pour_its_medians_and_the_goals_success() -> None:
    """Hand-made goal trials: three cup pours (two reached the goal) and one bowl pour; the
    medians and ranges by hand (left the source: 192, 330, 196 mL), Wilson's 2/3 (0.208,
    0.939), no row for a trial that did not pour, and no table without a goal trial's pour."""
    from care_kb.evaluation.report import goal_pour_table
    from care_kb.evaluation.trial import TrialResult

    def trial(task: str, pour: str | None, success: bool, into: float, spilled: float) -> TrialResult:
        pours = {} if pour is None else {pour: {"poured_ml": into, "spilled_ml": spilled,
                                                "left_source_ml": into + spilled}}
        return TrialResult(task=task, mode="shared", index=0, seed=0, variant="v", placement={},
                           success=success, kb_success=success, seconds=1.0, time_limit=90.0,
                           path_length=1.0, effort=1.0, corrections=0, ik_failures=0, safety_holds=0,
                           completed=[], subgoals=[], judge={"pours": pours}, events={}, wall_seconds=1.0)

    cup = "(filled cup milk)"
    table = goal_pour_table([trial(cup, "milk_bottle->cup", True, 190.0, 2.0),
                             trial(cup, "milk_bottle->cup", False, 30.0, 300.0),
                             trial(cup, "milk_bottle->cup", True, 195.0, 1.0),
                             trial("(filled bowl cereal)", "cereal_box->bowl", True, 200.0, 0.0),
                             trial("pour", None, False, 0.0, 0.0)], ("shared",))
    rows = table.splitlines()[2:]
    assert len(rows) == 2
    bowl, cup_row = rows
    assert bowl.startswith("| (filled bowl cereal) | cereal_box->bowl | careful | shared | 1 | 1/1 ")
    assert cup_row == ("| (filled cup milk) | milk_bottle->cup | careful | shared | 3 | 2/3 (21%–94%) "
                       "| 190.0 (30.0–195.0) | 2.0 (1.0–300.0) | 196.0 (192.0–330.0) |")
    assert goal_pour_table([trial("pour", None, True, 0.0, 0.0)], ("shared",)) == ""
