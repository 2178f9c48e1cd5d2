"""Hand skills in the simulator: closing on an object, holding it, letting go; handles drive
their joints. Headless; the arm is placed with the robot layer's IK (the controller's path).
"""

from __future__ import annotations

import numpy as np
import pytest

from care_kb.geometry import make_pose, rot_z, rotate_about_line, rotation_angle, translation
from care_kb.kb import CARE, KnowledgeBase
from care_kb.robot.kinematics import Kinematics
from care_kb.sim import Executor, finger_closure
from care_kb.sim.parts import Part

Y = np.eye(4)  # ee frame = part frame: the fingers close along y


def ik(kin: Kinematics, target: np.ndarray, seed: np.ndarray | None) -> np.ndarray:
    result = kin.ik(target, seed)
    assert result.success, result.message
    return result.q


def at_grasp(sim: Executor, kin: Kinematics, name: str) -> np.ndarray:
    """Put the hand (open) at the object's first grasp; the configuration."""
    target = sim.kb.pose(name) @ sim.kb.grasps(name)[0].frame
    q = ik(kin, target, None)  # a cold solve, with restarts
    sim.reset_joints(q)
    assert np.allclose(sim.link_pose("ee"), target, atol=1e-5)
    return q


def move_by(sim: Executor, kin: Kinematics, q: np.ndarray, delta: np.ndarray,
            steps: int = 10, physics: int = 4) -> np.ndarray:
    """Move the ee by the world translation ``delta`` in small IK steps."""
    start = sim.link_pose("ee")
    for i in range(1, steps + 1):
        q = ik(kin, translation(delta * i / steps) @ start, q)
        sim.set_joint_targets(q)
        sim.step(physics)
    return q


# ------------------------------------------------------------------- closing the fingers
def test_fingers_close_on_a_centred_box() -> None:
    box = (Part.box((0.02, 0.04, 0.02), (0.0, 0.0, 0.08)),)
    c = finger_closure(box, Y, (0.025, 0.10), (0.05, 0.05), (0.05, 0.05))
    assert c.thumb == pytest.approx(0.02) and c.forefinger == pytest.approx(0.02)
    assert c.opening == pytest.approx(0.04) and c.contact


def test_fingers_close_on_an_off_centre_object() -> None:
    box = (Part.box((0.02, 0.04, 0.02), (0.0, 0.01, 0.08)),)
    c = finger_closure(box, Y, (0.025, 0.10), (0.05, 0.05), (0.05, 0.05))
    assert c.thumb == pytest.approx(0.01) and c.forefinger == pytest.approx(0.03)


def test_fingers_meeting_nothing_close_fully() -> None:
    box = (Part.box((0.02, 0.04, 0.02), (0.0, 0.0, 0.30)),)  # beyond the fingertips
    c = finger_closure(box, Y, (0.025, 0.10), (0.05, 0.05), (0.05, 0.05))
    assert c.opening == 0.0 and not c.thumb_contact and not c.forefinger_contact


def test_fingers_stop_at_the_first_surface_along_their_length() -> None:
    # a cylinder across the fingertips (axis x): its widest chord is where the fingers stop
    cyl = (Part.cylinder(0.03, 0.05, (0.0, 0.0, 0.10), rotation=make_pose(
        np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0.0]]), np.zeros(3))[:3, :3]),)
    c = finger_closure(cyl, Y, (0.025, 0.10), (0.05, 0.05), (0.05, 0.05), samples=7)
    assert c.opening == pytest.approx(0.06, abs=1e-6)  # the diameter, at s = 0.10


def test_a_finger_already_inside_stays() -> None:
    box = (Part.box((0.02, 0.20, 0.02), (0.0, 0.0, 0.08)),)  # wider than the hand
    c = finger_closure(box, Y, (0.025, 0.10), (0.05, 0.05), (0.05, 0.05))
    assert c.thumb == pytest.approx(0.05) and c.forefinger == pytest.approx(0.05)


# --------------------------------------------------------------------- holding objects
def breakfast_kb() -> KnowledgeBase:
    """Breakfast with the cup moved to (0.75, 0.10) on the desk: at the scene's (0.62, 0.15)
    lifting the cup by its side grasp runs joint 4 into its limit."""
    kb = KnowledgeBase.from_scene("breakfast")
    kb.set_pose("cup", translation([0.75, 0.10, 0.72]))
    return kb


@pytest.fixture
def breakfast() -> tuple[Executor, Kinematics]:
    sim = Executor(breakfast_kb(), mode="kinematic")
    yield sim, Kinematics(sim.robot)
    sim.close()


def test_bind_closes_the_fingers_on_the_cup(breakfast) -> None:
    sim, kin = breakfast
    at_grasp(sim, kin, "cup")
    assert sim.finger_opening() == pytest.approx(0.10)
    binding = sim.bind("cup")
    assert sim.bound == "cup" and binding.closure.contact
    r = sim.kb.number("cup", CARE.radius)
    assert sim.finger_opening() == pytest.approx(2 * r, abs=2e-3)
    # the fingertips touch the cup's wall on both sides
    thumb, fore = (sim.link_pose(n)[:3, 3] for n in ("thumb", "forefinger"))
    axis = sim.object_pose("cup")[:3, 3]
    for tip in (thumb, fore):
        assert np.linalg.norm((tip - axis)[:2]) == pytest.approx(r, abs=3e-3)


def test_a_bound_object_follows_the_hand_and_stays_where_released(breakfast) -> None:
    sim, kin = breakfast
    q = at_grasp(sim, kin, "cup")
    sim.bind("cup")
    ee0, cup0 = sim.link_pose("ee"), sim.object_pose("cup")
    grip = np.linalg.inv(ee0) @ cup0
    # lift and carry: the cup keeps its pose in the hand
    q = move_by(sim, kin, q, np.array([0.0, 0.0, 0.12]))
    q = move_by(sim, kin, q, np.array([0.0, 0.10, 0.0]))
    ee1, cup1 = sim.link_pose("ee"), sim.object_pose("cup")
    assert np.linalg.norm(cup1[:3, 3] - cup0[:3, 3]) == pytest.approx(np.hypot(0.12, 0.10), abs=1e-4)
    assert np.allclose(np.linalg.inv(ee1) @ cup1, grip, atol=1e-6)
    # put it down 10 cm to the left of where it was, let go, take the hand away
    q = move_by(sim, kin, q, np.array([0.0, 0.0, -0.12]))
    placed = sim.object_pose("cup")
    assert sim.release() == "cup" and sim.bound is None
    assert sim.finger_opening() == pytest.approx(0.10)
    q = move_by(sim, kin, q, np.array([0.0, 0.0, 0.15]))
    sim.step(240)
    rest = sim.object_pose("cup")
    assert np.linalg.norm(rest[:3, 3] - placed[:3, 3]) < 2e-3
    assert rotation_angle(rest, placed) < 0.02
    assert np.linalg.norm(rest[:3, 3] - (cup0[:3, 3] + [0, 0.10, 0])) < 3e-3


def test_dynamic_mode_carries_the_object_by_the_constraint() -> None:
    sim = Executor(breakfast_kb(), mode="dynamic")
    try:
        kin = Kinematics(sim.robot)
        q = at_grasp(sim, kin, "cup")
        sim.bind("cup")
        sim.step(60)
        grip = np.linalg.inv(sim.link_pose("ee")) @ sim.object_pose("cup")
        z0 = sim.object_pose("cup")[2, 3]
        q = move_by(sim, kin, q, np.array([0.0, 0.0, 0.10]), steps=10, physics=24)
        sim.step(240)
        assert np.allclose(sim.joint_positions(), q, atol=1e-3)  # the motors got there
        held = np.linalg.inv(sim.link_pose("ee")) @ sim.object_pose("cup")
        assert np.linalg.norm(held[:3, 3] - grip[:3, 3]) < 5e-3
        assert rotation_angle(held, grip) < 0.05
        assert sim.object_pose("cup")[2, 3] == pytest.approx(z0 + 0.10, abs=5e-3)
        # released in the air, it falls back onto the desk
        sim.release()
        sim.step(480)
        assert sim.object_pose("cup")[2, 3] == pytest.approx(0.72, abs=3e-3)
    finally:
        sim.close()


def test_bind_refuses_static_objects_and_a_second_object(breakfast) -> None:
    sim, kin = breakfast
    with pytest.raises(ValueError, match="static"):
        sim.bind("desk")
    at_grasp(sim, kin, "cup")
    sim.bind("cup")
    with pytest.raises(ValueError, match="already holds cup"):
        sim.bind("bottle")
    assert sim.release() == "cup"
    assert sim.release() is None


# ------------------------------------------------------------------------ drawer and door
def test_a_bound_drawer_handle_moved_along_the_axis_opens_the_drawer() -> None:
    # the scene's night stand stands where the arm can pull the handle the drawer's whole travel
    kb = KnowledgeBase.from_scene("drawer")
    with Executor(kb, mode="kinematic") as sim:
        kin = Kinematics(sim.robot)
        q = at_grasp(sim, kin, "drawer")
        binding = sim.bind("drawer")
        assert binding.closure.opening == pytest.approx(0.02, abs=1e-3)  # the bar's diameter
        axis = kb.pose("drawer")[:3, 0]  # the drawer's x: out of the front, towards the robot
        assert np.allclose(axis, [-1, 0, 0], atol=1e-9)
        q = move_by(sim, kin, q, 0.15 * axis, steps=15)
        assert sim.joint_value("drawer") == pytest.approx(0.15, abs=1e-4)
        # motion across the axis does not move it; pushing past closed stops at closed
        q = move_by(sim, kin, q, np.array([0.0, 0.03, 0.02]), steps=3)
        assert sim.joint_value("drawer") == pytest.approx(0.15, abs=1e-4)
        q = move_by(sim, kin, q, -0.2 * axis, steps=20)
        assert sim.joint_value("drawer") == pytest.approx(0.0, abs=1e-9)
        # the slide follows the hand's displacement since the bind: 5 cm past closed,
        # then 10 cm back out leaves the drawer 5 cm open, the handle in the hand again
        q = move_by(sim, kin, q, 0.1 * axis, steps=10)
        assert sim.joint_value("drawer") == pytest.approx(0.05, abs=1e-4)
        grasp = sim.object_pose("drawer") @ kb.grasps("drawer")[0].frame
        assert np.allclose(sim.link_pose("ee")[:3, 3], grasp[:3, 3] + [0, 0.03, 0.02], atol=1e-4)
        q = move_by(sim, kin, q, 0.05 * axis, steps=5)
        sim.release()
        move_by(sim, kin, q, 0.12 * axis, steps=6)  # back off along the approach
        sim.step(60)
        assert sim.joint_value("drawer") == pytest.approx(0.1, abs=1e-4)


def test_a_bound_door_knob_moved_on_its_circle_turns_the_hinge(tmp_path) -> None:
    world = tmp_path / "door.ttl"
    world.write_text("""
@prefix care: <https://care-kb.org/ontology#> .
@prefix : <https://care-kb.org/world#> .
:robot_arm a care:Manipulator ; care:pose [ a care:Pose ; care:x 0.0 ; care:y 0.0 ; care:z 0.60 ] ;
    care:free true .
:door a care:Door ; care:pose [ a care:Pose ; care:x 1.05 ; care:y -0.7 ; care:z 0.0 ] ;
    care:open false .
""", encoding="utf-8")
    kb = KnowledgeBase.from_file(world)
    with Executor(kb, mode="kinematic") as sim:
        kin = Kinematics(sim.robot)
        q = at_grasp(sim, kin, "door")
        sim.bind("door")
        grasp = sim.link_pose("ee")
        hinge = kb.pose("door")[:3, 3]
        for i in range(1, 11):
            target = rotate_about_line(grasp, hinge, [0, 0, 1], 0.05 * i)
            q = ik(kin, target, q)
            sim.set_joint_targets(q)
        assert sim.joint_value("door") == pytest.approx(0.5, abs=1e-4)
        door = sim.object_pose("door")
        assert np.allclose(door[:3, :3], rot_z(0.5), atol=1e-4)
        knob = door @ kb.relative_pose("door", CARE.toolframe)
        assert np.linalg.norm(knob[:3, 3] - (target @ np.linalg.inv(kb.grasps("door")[0].frame)
                                             @ kb.relative_pose("door", CARE.toolframe))[:3, 3]) < 1e-3
        sim.release()
        assert sim.joint_value("door") == pytest.approx(0.5, abs=1e-4)


def test_the_hand_pushes_a_resting_object(breakfast) -> None:
    """Objects start asleep; a hand running into one wakes and pushes it."""
    sim, kin = breakfast
    q = at_grasp(sim, kin, "cup")
    x0 = sim.object_pose("cup")[0, 3]
    move_by(sim, kin, q, np.array([0.09, 0.0, 0.0]), steps=9, physics=8)  # the palm hits it
    sim.step(240)
    assert sim.object_pose("cup")[0, 3] > x0 + 0.01
    assert sim.read_back() == ["cup"]
