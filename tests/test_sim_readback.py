"""Poses read back from the simulator into the KB: moved objects only, one transaction."""

from __future__ import annotations

import numpy as np
import pytest

from care_kb.geometry import make_pose, rot_z, rotation_angle, translation
from care_kb.kb import Change, KnowledgeBase
from care_kb.sim import Executor


def changes(kb: KnowledgeBase) -> list[Change]:
    seen: list[Change] = []
    kb.subscribe(seen.append)
    return seen


def test_nothing_moved_nothing_written() -> None:
    kb = KnowledgeBase.from_scene("two_cups")
    seen = changes(kb)
    with Executor(kb, mode="kinematic") as sim:
        assert sim.read_back() == []
        sim.set_joint_targets(sim.joint_positions() + 0.1)  # the arm is no KB object
        assert sim.read_back() == []
    assert seen == []


def test_resting_objects_stay_at_their_kb_poses() -> None:
    """Objects resting on the desk start asleep at their KB poses: no solver creep."""
    for scene in ("two_cups", "wiping"):
        kb = KnowledgeBase.from_scene(scene)
        with Executor(kb, mode="dynamic") as sim:
            for _ in range(4):
                sim.step(120)
                assert sim.read_back() == [], scene


def test_an_object_in_the_air_falls_and_comes_to_rest(tmp_path) -> None:
    kb = KnowledgeBase.from_scene("pouring")
    kb.set_pose("bottle", translation([0.0, 0.0, 0.03]) @ kb.pose("bottle"))
    with Executor(kb, mode="dynamic") as sim:
        sim.step(240)
        assert sim.read_back() == ["bottle"]
        assert kb.pose("bottle")[2, 3] == pytest.approx(0.72, abs=1e-3)
        sim.step(720)  # asleep on the desk after a while
        sim.read_back()
        sim.step(240)
        assert sim.read_back() == []


def test_moved_objects_are_written_in_one_transaction() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    seen = changes(kb)
    with Executor(kb, mode="kinematic", gravity=0.0) as sim:
        T = translation([0.05, -0.02, 0.1]) @ kb.pose("bottle") @ make_pose(rot_z(0.3), np.zeros(3))
        sim.set_object_pose("bottle", T)
        sim.set_object_pose("bowl", translation([0.0, 0.0, 5e-7]) @ kb.pose("bowl"))  # below 1e-6
        written = sim.read_back()
        assert written == ["bottle"]
        assert len(seen) == 1
        K = kb.pose("bottle")
        S = sim.object_pose("bottle")
        assert np.allclose(K[:3, 3], S[:3, 3], atol=1e-6) and rotation_angle(K, S) < 1e-6
        assert np.allclose(K, T, atol=1e-6)
        gap = sim.object_pose("bowl")[2, 3] - kb.pose("bowl")[2, 3]
        assert gap == pytest.approx(5e-7, abs=1e-7)  # left alone: under the 1e-6 m threshold
        assert sim.read_back() == []  # the KB now agrees


def test_read_back_into_another_kb() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    other = KnowledgeBase.from_scene("pouring")
    x0 = kb.pose("bowl")[0, 3]
    with Executor(kb, mode="kinematic", gravity=0.0) as sim:
        sim.set_object_pose("bowl", translation([0.1, 0.0, 0.0]) @ kb.pose("bowl"))
        assert sim.read_back(other) == ["bowl"]
    assert other.pose("bowl")[0, 3] == pytest.approx(x0 + 0.1)
    assert kb.pose("bowl")[0, 3] == pytest.approx(x0)


def test_a_drawer_is_read_back_at_its_joint_displaced_frame() -> None:
    kb = KnowledgeBase.from_scene("drawer")
    closed = kb.pose("drawer")
    with Executor(kb, mode="kinematic") as sim:
        sim.set_joint_value("drawer", 0.2)
        assert sim.read_back() == ["drawer"]  # the night stand did not move
        expected = closed @ translation([0.2, 0.0, 0.0])
        assert np.allclose(kb.pose("drawer"), expected, atol=1e-9)
        assert expected[0, 3] == pytest.approx(closed[0, 3] - 0.2)  # out of the front, towards the robot
    # a world saved with the drawer open is rebuilt open, at the same frame
    with Executor(kb) as again:
        assert again.joint_value("drawer") == pytest.approx(0.2)
        assert np.allclose(again.object_pose("drawer"), expected, atol=1e-9)


def test_read_back_after_the_physics_ran() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    with Executor(kb, mode="dynamic") as sim:
        sim.set_object_pose("bottle", translation([0.0, 0.0, 0.05]) @ kb.pose("bottle"))
        sim.step(480)  # it falls back onto the desk
        assert "bottle" in sim.read_back()
        assert kb.pose("bottle")[2, 3] == pytest.approx(0.72, abs=1e-3)
        assert np.allclose(kb.pose("bottle"), sim.object_pose("bottle"), atol=1e-6)
