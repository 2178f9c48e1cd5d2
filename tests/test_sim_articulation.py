"""Drawer slides and door hinges as geometry: frames at joint values, the joint a hand drives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from care_kb.geometry import make_pose, rot_z, rotate_about_line, translation
from care_kb.sim import Articulation

# a drawer facing -x (turned a half turn about z), sliding out along its own x
CLOSED = make_pose(rot_z(math.pi), [0.65, 0.0, 0.4])
SLIDE = Articulation("prismatic", CLOSED, np.array([1.0, 0, 0]), np.zeros(3), 0.0, 0.30)
# a door at (1, -0.5), hinge along z through its frame, opening up to 1.5 rad
DOOR = make_pose(np.eye(3), [1.0, -0.5, 0.0])
HINGE = Articulation("revolute", DOOR, np.array([0, 0, 1.0]), np.zeros(3), 0.0, 1.5)


def test_a_slide_moves_the_frame_along_its_axis() -> None:
    T = SLIDE.frame_at(0.1)
    assert np.allclose(T[:3, 3], [0.55, 0.0, 0.4])  # out of the front: towards -x
    assert np.allclose(T[:3, :3], CLOSED[:3, :3])
    assert SLIDE.value_of(T) == pytest.approx(0.1)


def test_a_hand_on_the_slide_drives_it_along_the_axis_only_within_the_travel() -> None:
    hand = np.array([0.52, 0.0, 0.4])
    assert SLIDE.follow(0.0, hand, hand + np.array([-0.12, 0.0, 0.0])) == pytest.approx(0.12)
    assert SLIDE.follow(0.0, hand, hand + np.array([-0.12, 0.05, -0.03])) == pytest.approx(0.12)
    assert SLIDE.follow(0.0, hand, hand + np.array([0.05, 0.0, 0.0])) == 0.0  # pushed: stays closed
    assert SLIDE.follow(0.1, hand, hand + np.array([-0.5, 0.0, 0.0])) == pytest.approx(0.30)  # fully open
    assert SLIDE.follow(0.2, hand, hand + np.array([0.05, 0.0, 0.0])) == pytest.approx(0.15)


def test_a_hinge_turns_the_frame_about_its_line() -> None:
    T = HINGE.frame_at(0.4)
    assert np.allclose(T, rotate_about_line(DOOR, DOOR[:3, 3], [0, 0, 1], 0.4))
    assert HINGE.value_of(T) == pytest.approx(0.4)
    # an off-origin hinge point: the frame's origin moves on the circle about it
    off = Articulation("revolute", DOOR, np.array([0, 0, 1.0]), np.array([0.0, 0.1, 0.0]), 0, 3)
    T = off.frame_at(math.pi / 2)
    assert np.allclose(T[:3, 3], [1.1, -0.4, 0.0])


def test_a_hand_on_the_knob_drives_the_hinge_by_its_angle_about_the_axis() -> None:
    knob = DOOR @ np.array([-0.17, 0.72, 1.0, 1.0])
    for angle in (0.0, 0.3, 1.2):
        moved = rotate_about_line(translation(knob[:3]), DOOR[:3, 3], [0, 0, 1], angle)
        # the height and the distance from the hinge do not matter, only the angle
        hand = moved[:3, 3] + [0.0, 0.0, 0.2]
        assert HINGE.follow(0.0, knob[:3], hand) == pytest.approx(angle, abs=1e-12)
    past = rotate_about_line(translation(knob[:3]), DOOR[:3, 3], [0, 0, 1], 2.0)[:3, 3]
    assert HINGE.follow(0.0, knob[:3], past) == pytest.approx(1.5)  # the stop
    back = rotate_about_line(translation(knob[:3]), DOOR[:3, 3], [0, 0, 1], -0.5)[:3, 3]
    assert HINGE.follow(0.2, knob[:3], back) == 0.0  # closed
    on_axis = DOOR[:3, 3] + [0, 0, 1.0]
    assert HINGE.follow(0.7, knob[:3], on_axis) == pytest.approx(0.7)  # no angle: unchanged
