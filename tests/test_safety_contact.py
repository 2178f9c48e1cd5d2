"""Contact (issue 16, item 4): the arm stops at what it may not press, through compliant
contacts that do not fling or creep — hand-built cases, each of which the rigid, teleported
kinematic arm before it failed (the ``git log`` of this file says how)."""

from __future__ import annotations

import numpy as np
import pytest

from care_kb.control.session import Session
from care_kb.sim._bullet import p
from care_kb.sim.contacts import ARM_TOUCH, PRESS_LIMIT, PUSH_TILT


def drive(s: Session, twist: list[float] | None, seconds: float, dt: float) -> list:
    return [s.step(twist, dt) for _ in range(round(seconds / dt))]


def hand_low_with_the_bottle_away(s: Session, height: float) -> np.ndarray:
    """The hand lowered to ``height`` above the desk, the bottle set aside meanwhile; the
    bottle's pose as it was (the desk's height is its z)."""
    T = s.sim.object_pose("bottle")
    aside = T.copy()
    aside[1, 3] = 0.3 if T[1, 3] > 0 else -0.3
    s.sim.set_object_pose("bottle", aside)
    while s.controller.ee[2, 3] > T[2, 3] + height:
        s.step([0.0, 0.0, -0.15, 0.0, 0.0, 0.0], 0.01)
    drive(s, [0.0] * 6, 0.3, 0.01)
    return T


def place_bottle(s: Session, T: np.ndarray, xy: np.ndarray) -> None:
    put = T.copy()
    put[:2, 3] = xy
    s.sim.set_object_pose("bottle", put)
    s.sim.advance(0.2)


def test_a_hand_resting_on_a_bottles_rim_does_not_tip_it_over() -> None:
    """The fuzzer's case: the thumb came down on the bottle's top rim and was held there a few
    millimetres deep; at rest, the solver pushed the bottle out of the overlap step after step,
    it tipped into the thumb, and fell off the desk within 4 s."""
    with Session.from_scene("pouring", mode="direct") as s:
        T = hand_low_with_the_bottle_away(s, 0.30)
        thumb = s.sim.link_pose("thumb")[:3, 3]
        outward = thumb[:2] - s.controller.ee[:2, 3]
        outward /= max(float(np.linalg.norm(outward)), 1e-9)
        place_bottle(s, T, thumb[:2] - 0.03 * outward)  # the rim under the thumb
        reports = drive(s, [0.0, 0.0, -0.05, 0.0, 0.0, 0.0], 3.0, 0.05)
        assert any(e["kind"] == "contact_hold" for r in reports for e in r.events)
        start = s.sim.object_pose("bottle")[:3, 3]
        drive(s, None, 8.0, 0.1)  # the deadman released: the arm at rest on the bottle
        end = s.sim.object_pose("bottle")
        assert s.sim.tilt("bottle") < 0.05
        assert float(np.linalg.norm(end[:2, 3] - start[:2])) < 0.01
        assert end[2, 3] == pytest.approx(T[2, 3], abs=0.005)  # still standing on the desk


def test_a_hand_sliding_a_bottle_over_is_held_before_it_tips() -> None:
    """Pushing a bottle near its top tips it while the touch keeps its depth (the bottle
    leaves ahead of the hand): still pushing it, held once it tilts PUSH_TILT."""
    with Session.from_scene("pouring", mode="direct") as s:
        T = hand_low_with_the_bottle_away(s, 0.20)
        ee = s.controller.ee[:3, 3]
        place_bottle(s, T, ee[:2] + np.array([0.0, 0.16]))
        reports = drive(s, [0.0, 0.08, 0.0, 0.0, 0.0, 0.0], 6.0, 0.02)
        assert any(e["kind"] == "contact_hold" for r in reports for e in r.events)
        assert s.sim.tilt("bottle") < PUSH_TILT + 0.05
        body = s.sim.body_id("bottle")
        assert float(np.linalg.norm(p.getBaseVelocity(body, physicsClientId=s.sim.client)[0])) < 0.05


@pytest.mark.parametrize("dt", [0.001, 0.01, 0.1])
def test_the_arm_stops_at_the_desk_within_its_braking_distance(dt: float) -> None:
    """At 1 kHz one step ahead is 0.2 mm while a stop from 0.2 m/s takes millimetres: the
    contact check looks where a stop would end."""
    with Session.from_scene("wiping", mode="direct") as s:
        drive(s, [0.0, 0.0, -0.2, 0.0, 0.0, 0.0], 6.0, dt)
        sim = s.sim
        points = p.getClosestPoints(sim.robot_id, sim.body_id("table"), 0.0, physicsClientId=sim.client)
        assert max((-q[8] for q in points), default=0.0) < ARM_TOUCH + PRESS_LIMIT
