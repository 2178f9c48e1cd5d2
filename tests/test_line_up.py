"""Where a person lines up before taking an object (care_kb.control.sight.open_side): their own
side unless something stands in the way, then the least turn that opens a way in."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.control.sight import BEHIND_LINE_UP, HAND_CLEARANCE, line_up_point, open_side
from care_kb.control.tasks import in_front_of
from care_kb.devices.base import Observation
from care_kb.geometry import make_pose
from care_kb.kb import KnowledgeBase

BOTTLE = np.array([0.75, 0.0, 0.72])
TOWARD = np.array([-1.0, 0.0, 0.0])  # the arm's base lies along -x


def _room(side: np.ndarray, obstacle: tuple[np.ndarray, float], own: float = 0.035,
          distance: float = 0.16) -> float:
    """Hand-rolled: the gap between the way in along ``side`` and the obstacle's footprint."""
    c, r = obstacle
    a, b = BOTTLE[:2] + own * side, BOTTLE[:2] + (distance + BEHIND_LINE_UP) * side
    s = np.clip((c[:2] - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    return float(np.linalg.norm(c[:2] - (a + s * (b - a)))) - r


def test_nothing_in_the_way_is_the_persons_own_side() -> None:
    assert np.allclose(open_side(BOTTLE, 0.035, TOWARD, 0.16, []), [-1.0, 0.0])
    far = (np.array([0.75, 0.5, 0.72]), 0.08)  # a bowl well to the left
    assert np.allclose(open_side(BOTTLE, 0.035, TOWARD, 0.16, [far]), [-1.0, 0.0])


def test_a_bowl_in_front_turns_the_way_in_to_the_first_open_side() -> None:
    bowl = (np.array([0.555, 0.0, 0.72]), 0.08)  # 19.5 cm in front, on the line to the base
    side = open_side(BOTTLE, 0.035, TOWARD, 0.16, [bowl])
    turn = math.degrees(math.atan2(abs(side[1]), -side[0]))
    # by hand: at 40° the bowl's centre is 19.5·sin 40° = 12.5 cm off the way in, < 8 + 6 cm;
    # at 60° it is 16.9 cm off: open
    assert turn == pytest.approx(60.0)
    assert _room(side, bowl) >= HAND_CLEARANCE


def test_the_more_open_of_two_sides_is_taken() -> None:
    # the bowl in front and a little to the left (+y): the right side (-y) opens first
    bowl = (np.array([0.56, 0.06, 0.72]), 0.08)
    side = open_side(BOTTLE, 0.035, TOWARD, 0.16, [bowl])
    assert side[1] < 0.0
    assert _room(side, bowl) >= HAND_CLEARANCE


def test_no_open_side_falls_back_to_the_persons_own() -> None:
    ring = [(BOTTLE + 0.2 * np.array([math.cos(a), math.sin(a), 0.0]), 0.1)
            for a in np.linspace(0.0, 2 * math.pi, 12, endpoint=False)]
    assert np.allclose(open_side(BOTTLE, 0.035, TOWARD, 0.16, ring), [-1.0, 0.0])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0.35, 1.1), st.floats(-0.4, 0.4), st.floats(0.02, 0.1)),
                max_size=4))
def test_the_way_in_is_clear_or_the_persons_own_side(obstacles: list[tuple[float, float, float]]) -> None:
    placed = [(np.array([x, y, 0.72]), r) for x, y, r in obstacles
              if np.hypot(x - BOTTLE[0], y - BOTTLE[1]) > r + 0.035]
    side = open_side(BOTTLE, 0.035, TOWARD, 0.16, placed)
    assert abs(float(np.linalg.norm(side)) - 1.0) < 1e-9
    assert side @ TOWARD[:2] >= math.cos(math.radians(80.0)) - 1e-9  # never from the far side
    if not np.allclose(side, TOWARD[:2]):
        assert all(_room(side, o) >= HAND_CLEARANCE - 1e-9 for o in placed)


def test_the_simulated_person_lines_up_beside_a_bowl_in_front() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    base = kb.pose("robot_arm")[:3, 3]
    bottle = base + np.array([0.76, 0.0, 0.72 - base[2]])
    bowl = base + np.array([0.57, 0.0, 0.72 - base[2]])
    seen = Observation(ee_position=np.array([0.6, 0.0, 1.0]),
                       objects={"bottle": make_pose(np.eye(3), bottle), "bowl": make_pose(np.eye(3), bowl)})
    target = in_front_of(kb, "bottle")(seen)
    assert np.isclose(np.linalg.norm(target[:2] - bottle[:2]), 0.16)
    assert np.linalg.norm(target[:2] - bowl[:2]) > 0.08 + HAND_CLEARANCE  # not over the bowl
    # the same point for the study's placement check and the direct-mode person
    height = target[2] - bottle[2]
    assert np.allclose(line_up_point(kb, "bottle", {"bottle": bottle, "bowl": bowl}, 0.16, height), target)
