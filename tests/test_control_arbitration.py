"""Arbitration (issue 8): selection with hysteresis, strength, the blend; and the controller
engaging by the posterior in the disambiguation scenes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.control.arbitration import Arbiter, ArbitrationParams, blend
from care_kb.control.session import Session
from care_kb.errors import UserError
from care_kb.geometry import rodrigues, rotation_angle
from care_kb.inference import Belief
from care_kb.symbolic import GroundAction

LEFT = GroundAction("pour", ("bottle", "cup_left", "water", "robot_arm"))
RIGHT = GroundAction("pour", ("bottle", "cup_right", "water", "robot_arm"))
DT = 0.01


def belief(p_left: float) -> Belief:
    pairs = sorted([(LEFT, p_left), (RIGHT, 1.0 - p_left)], key=lambda x: -x[1])
    return Belief(tuple(a for a, _ in pairs), tuple(p for _, p in pairs))


def test_selection_needs_the_engage_threshold_and_keeps_it_with_hysteresis() -> None:
    arbiter = Arbiter(ArbitrationParams(engage=0.6, release=0.2))
    assert arbiter.update(belief(0.55)) is None  # the top is not confident yet
    assert arbiter.update(belief(0.62)) == LEFT
    # noise around an even split does not switch it: the other must reach 0.6 itself
    for p in (0.45, 0.52, 0.41, 0.58, 0.43, 0.5):
        assert arbiter.update(belief(p)) == LEFT
    assert arbiter.update(belief(0.39)) == RIGHT  # RIGHT at 0.61: the user turned
    assert arbiter.update(belief(0.55)) == RIGHT  # and back only past 0.6 for LEFT
    assert arbiter.update(belief(0.6)) == LEFT


def test_an_infeasible_selection_is_dropped() -> None:
    arbiter = Arbiter()
    arbiter.update(belief(0.9))
    only_right = Belief((RIGHT,), (1.0,))
    assert arbiter.update(only_right) == RIGHT
    three = Belief((RIGHT, LEFT, GroundAction("place", ("bottle", "desk", "robot_arm"))), (0.45, 0.4, 0.15))
    arbiter.update(Belief((LEFT,), (1.0,)))
    assert arbiter.update(three) == LEFT  # 0.4: below engage, above release — kept
    assert arbiter.update(Belief(three.actions, (0.45, 0.15, 0.4))) is None  # below release


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=200))
def test_the_selection_switches_only_across_the_band(ps: list[float]) -> None:
    arbiter = Arbiter()
    previous = None
    for p in ps:
        selected = arbiter.update(belief(p))
        if previous is not None and selected != previous:
            # a switch happens only when the newly selected one has reached engage
            assert selected is not None and belief(p).probability(selected) >= 0.6
        previous = selected or previous


def test_strength_rises_from_min_to_full() -> None:
    arbiter = Arbiter(ArbitrationParams(engage=0.6, full=0.9, min_strength=0.5))
    assert arbiter.strength(0.6) == 0.5
    assert arbiter.strength(0.75) == pytest.approx(0.75)
    assert arbiter.strength(0.95) == 1.0
    with pytest.raises(UserError):
        ArbitrationParams(engage=0.4)
    with pytest.raises(UserError):
        ArbitrationParams(release=0.7)


def test_blend_interpolates_position_and_rotation() -> None:
    a = np.eye(4)
    b = np.eye(4)
    b[:3, :3] = rodrigues([0.0, 0.0, 1.0], 0.8)
    b[:3, 3] = [0.1, -0.2, 0.3]
    half = blend(a, b, 0.5)
    assert np.allclose(half[:3, 3], [0.05, -0.1, 0.15])
    assert rotation_angle(half, a) == pytest.approx(0.4)
    assert rotation_angle(half, b) == pytest.approx(0.4)
    assert np.allclose(blend(a, b, 1.0), b) and np.allclose(blend(a, b, 0.0), a)


# -------------------------------------------------------------------- in the controller
def run_toward(session: Session, goal: np.ndarray, seconds: float, noise: float = 0.0,
               seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    reports = []
    for _ in range(int(seconds / DT)):
        held = session.sim.bound
        point = session.sim.object_pose(held)[:3, 3] if held else session.controller.ee[:3, 3]
        to = goal - point
        if np.linalg.norm(to) < 0.01:
            break
        d = to / np.linalg.norm(to) + noise * rng.standard_normal(3)
        reports.append(session.step(list(0.06 * d / np.linalg.norm(d)) + [0.0, 0.0, 0.0], DT))
    return reports


def test_sponge_session_starts_holding_down_means_place_and_sweeping_turns_it_into_wiping() -> None:
    with Session.from_scene("sponge_table", seed=0) as s:
        assert s.sim.bound == "sponge"
        sponge = s.sim.object_pose("sponge")
        assert np.allclose(sponge[:3, 3], s.world.pose("sponge")[:3, 3], atol=2e-3)
        assert sponge[2, 2] > 0.999
        start = sponge[:3, 3]
        top = 0.72
        # straight down to 3 cm above the table: putting it down is meant, place engages
        reports = run_toward(s, np.array([start[0], start[1], top + 0.03]), 4.0)
        assert reports[-1].activity == "(place sponge table robot_arm)" and reports[-1].phase == 1
        assert reports[-1].posterior[0].action == "(place sponge table robot_arm)"
        # then along the table, sinking to it: the posterior turns to wiping, place is
        # cancelled before it lets go, and wiping engages on contact
        goal = np.array([start[0], start[1] + 0.25, top - 0.005])
        more = run_toward(s, goal, 6.0)
        cancelled = [e for r in more for e in r.events if e["kind"] == "activity_cancelled"]
        assert [e["action"] for e in cancelled] == ["(place sponge table robot_arm)"]
        assert s.sim.bound == "sponge"  # never put down
        assert more[-1].activity == "(wipe sponge table robot_arm)" and more[-1].phase == 1
        assert more[-1].to_dict()["posterior"][0] == {"action": "(wipe sponge table robot_arm)",
                                                      "p": pytest.approx(1.0, abs=0.05)}


def test_no_flicker_between_two_cups() -> None:
    with Session.from_scene("two_cups_symmetric", seed=0) as s:
        cup = s.world.pose("cup_left")[:3, 3]
        # over the bottle, not through its top: the arm stops at what it may not touch (a
        # contact hold, issue 16), and a straight line from the start brushes the bottle
        reports = run_toward(s, cup + [-0.12, 0.0, 0.30], 4.0, noise=0.3, seed=4)
        reports += run_toward(s, cup + [-0.12, 0.0, 0.05], 6.0, noise=0.3, seed=5)
        chosen = [e["action"] for r in reports for e in r.events if e["kind"] == "candidate"]
        assert chosen == ["(pick cup_left desk robot_arm)"], chosen
        assert reports[-1].activity == "(pick cup_left desk robot_arm)" and reports[-1].phase >= 1


def test_a_put_down_lets_go_only_once_the_posterior_is_sure_the_sponge_is_not_for_wiping(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # The posterior held at place 0.7 / wipe 0.3: place is selected and engages 8 cm up, but at
    # the table — where wiping could engage too — it does not let go below the arbiter's
    # ``full`` (0.9); at 0.95 it does, on the next step.
    with Session.from_scene("sponge_table", seed=0) as s:
        place, wipe = (next(c.action for c in s.controller.ranking.candidates(s.controller.ee[:3, 3])
                            if c.action.name == name) for name in ("place", "wipe"))
        p_place = 0.7

        def held_belief(*_args: object) -> Belief:
            s.controller.posterior.belief = Belief((place, wipe), (p_place, 1.0 - p_place))
            return s.controller.posterior.belief

        monkeypatch.setattr(s.controller.posterior, "update", held_belief)
        start = s.sim.object_pose("sponge")[:3, 3]
        reports = run_toward(s, np.array([start[0], start[1], 0.72 - 0.02]), 4.0)
        on_table = [r for r in reports if s.sim.bound and r.activity == str(place)]
        assert reports[-1].activity == str(place) and reports[-1].phase == 1  # engaged, held
        assert s.sim.bound == "sponge" and on_table
        assert -0.002 < s.sim.gap("sponge", "table") <= 0.002  # resting on the table, not in it
        p_place = 0.95
        done = [s.step([0.0] * 6, DT) for _ in range(100)]
        assert done[0].phase == 2 and any(e["kind"] == "skill" for e in done[0].events)  # at once
        assert any(e["kind"] == "activity_done" and e["action"] == str(place) for r in done for e in r.events)
        assert s.sim.bound is None
