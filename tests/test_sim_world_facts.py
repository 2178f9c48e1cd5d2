"""The world's facts follow its geometry (care_kb.sim.world_facts): an object knocked off the
desk comes to rest on the floor, one tipped over is on nothing, and the KB and the intention
graph follow on read-back."""

from __future__ import annotations

import math

import numpy as np
import pytest

from care_kb.control.session import Session
from care_kb.geometry import make_pose, rot_x
from care_kb.kb import CARE, KnowledgeBase
from care_kb.sim.world_facts import REST_DISTANCE, TIPPED_ANGLE, resting_on, supports_of
from care_kb.symbolic import apply_effects
from care_kb.symbolic.facts import observed_predicates


def _offered(session: Session) -> set[str]:
    return {str(a) for a in session.engine.feasible()}


def test_resting_on_hand_checked() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    planes = supports_of(kb)
    on_desk = kb.pose("bottle")
    assert resting_on(on_desk, planes, "floor") == "desk"
    lifted = on_desk.copy()
    lifted[2, 3] += REST_DISTANCE + 0.005
    assert resting_on(lifted, planes, "floor") is None
    on_floor = make_pose(np.eye(3), [2.0, 0.0, 0.0])
    assert resting_on(on_floor, planes, "floor") == "floor"
    assert resting_on(on_floor, planes, None) is None
    leaning = on_desk.copy()
    leaning[:3, :3] = rot_x(TIPPED_ANGLE + 0.05)[:3, :3]
    assert resting_on(leaning, planes, "floor") is None


def test_a_bottle_knocked_off_the_desk_comes_to_rest_on_the_floor() -> None:
    with Session.from_scene("pouring") as s:
        assert "(pick bottle desk robot_arm)" in _offered(s)
        over_the_edge = make_pose(np.eye(3), [1.3, -0.15, 0.9])  # past the desk's far edge
        s.sim.set_object_pose("bottle", over_the_edge)
        for _ in range(300):
            s.sim.advance(0.01)
        s.sim.read_back()
        T = s.sim.object_pose("bottle")
        kb = s.world
        # at rest on the floor (standing, or lying: its axis at most its radius up), not 38 m below
        assert -0.005 < T[2, 3] < 0.04
        assert kb.pose("bottle")[:3, 3] == pytest.approx(T[:3, 3], abs=1e-5)
        assert kb.value("bottle", CARE.on) in (kb.iri("floor"), None)
        assert (kb.value("bottle", CARE.on) is None) == (kb.value("bottle", CARE.tipped) is True)
        assert not any(a.startswith("(pick bottle") for a in _offered(s))


def test_a_bottle_set_down_on_the_floor_is_on_the_floor() -> None:
    with Session.from_scene("pouring") as s:
        s.sim.set_object_pose("bottle", make_pose(np.eye(3), [1.3, -0.15, 0.01]))
        for _ in range(100):
            s.sim.advance(0.01)
        s.sim.read_back()
        kb = s.world
        assert kb.value("bottle", CARE.on) == kb.iri("floor")
        assert kb.value("bottle", CARE.tipped) is None
        picks = {(a.args[0], a.args[1]) for a in s.engine.feasible() if a.name == "pick"}
        assert ("bottle", "desk") not in picks


def test_a_tipped_bottle_is_on_nothing_and_not_offered() -> None:
    with Session.from_scene("pouring") as s:
        T = s.sim.object_pose("bottle")
        lying = make_pose(rot_x(math.pi / 2)[:3, :3], T[:3, 3] + [0.0, 0.0, 0.036])
        s.sim.set_object_pose("bottle", lying)
        for _ in range(100):
            s.sim.advance(0.01)
        s.sim.read_back()
        kb = s.world
        assert kb.value("bottle", CARE.tipped) is True
        assert kb.value("bottle", CARE.on) is None
        assert not any("bottle" in a for a in _offered(s))
        # and stood up again, it is on the desk and offered once more
        s.sim.set_object_pose("bottle", T)
        s.sim.advance(0.01)
        s.sim.read_back()
        assert kb.value("bottle", CARE.tipped) is None
        assert kb.value("bottle", CARE.on) == kb.iri("desk")
        assert "(pick bottle desk robot_arm)" in _offered(s)


def test_a_pour_whose_activity_completes_asserts_no_fill() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    assert observed_predicates(kb) >= {"on", "filled", "empty", "bound", "free"}
    with Session(kb) as s:
        pour = next(a for a in s.engine.feasible() if a.name == "pick")
        # effects of the world's own predicates are left to the read-back
        before = set(kb.graph)
        apply_effects(kb, pour, skip_observed=True)
        assert set(kb.graph) == before
