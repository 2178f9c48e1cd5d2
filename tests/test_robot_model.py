"""The URDF and the robot model: names, limits, hand geometry, base pose."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pybullet as pb
import pytest

from care_kb.robot import (
    ARM_JOINTS,
    FINGER_JOINTS,
    HAND_FRAMES,
    MAX_OPENING,
    Kinematics,
    default_base_pose,
    finger_positions,
    load_robot,
    pedestal_box,
    pos_quat_from_pose,
    pose_from_pos_quat,
    urdf_path,
)

IIWA_LIMITS = [2.96705972839, 2.09439510239, 2.96705972839, 2.09439510239, 2.96705972839,
               2.09439510239, 3.05432619099]


@pytest.fixture(scope="module")
def kin() -> Kinematics:
    return Kinematics(load_robot())


def test_urdf_is_self_contained_with_relative_meshes() -> None:
    path = urdf_path()
    assert path.is_absolute() and path.name == "iiwa_hand.urdf"
    text = path.read_text()
    meshes = sorted(set(part.split('"')[0] for part in text.split('filename="')[1:]))
    assert meshes, "the arm links have meshes"
    for mesh in meshes:
        assert not mesh.startswith(("/", "package:")), mesh
        assert (path.parent / mesh).is_file(), mesh


def test_arm_keeps_iiwa_names_and_limits() -> None:
    robot = load_robot()
    assert robot.joint_names == ARM_JOINTS == tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))
    np.testing.assert_allclose(robot.upper, IIWA_LIMITS)
    np.testing.assert_allclose(robot.lower, -np.array(IIWA_LIMITS))
    assert np.all(robot.velocity > 0) and np.all(robot.velocity < 3.0)


def test_pinocchio_and_pybullet_load_the_same_file() -> None:
    model = pin.buildModelFromUrdf(str(urdf_path()))
    for name in (*ARM_JOINTS, *FINGER_JOINTS):
        assert model.existJointName(name)
    for name in HAND_FRAMES:
        assert model.existFrame(name)
    client = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(urdf_path()), useFixedBase=True, physicsClientId=client)
        joints = {pb.getJointInfo(body, j, physicsClientId=client)[1].decode()
                  for j in range(pb.getNumJoints(body, physicsClientId=client))}
        links = {pb.getJointInfo(body, j, physicsClientId=client)[12].decode()
                 for j in range(pb.getNumJoints(body, physicsClientId=client))}
    finally:
        pb.disconnect(client)
    assert set(ARM_JOINTS) | set(FINGER_JOINTS) <= joints
    assert set(HAND_FRAMES) <= links


def test_default_base_pose() -> None:
    base = default_base_pose()
    np.testing.assert_allclose(base[:3, 3], [0.0, 0.0, 0.60])
    np.testing.assert_allclose(base[:3, :3], np.eye(3))
    robot = load_robot()
    assert not robot.base_pose.flags.writeable
    np.testing.assert_allclose(robot.base_pose, base)


def test_base_pose_is_a_parameter(kin: Kinematics) -> None:
    base = pose_from_pos_quat([0.1, -0.2, 0.5], [0, 0, np.sin(0.3), np.cos(0.3)])
    moved = Kinematics(load_robot(base))
    q = np.array([0.3, -0.4, 0.2, 1.1, -0.5, 0.7, 0.1])
    np.testing.assert_allclose(moved.fk(q), base @ kin.fk(q, in_base=True), atol=1e-12)
    np.testing.assert_allclose(moved.fk(q, in_base=True), kin.fk(q, in_base=True), atol=1e-12)


def test_bad_base_pose_is_refused() -> None:
    with pytest.raises(ValueError, match="rigid"):
        load_robot(np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="4×4"):
        load_robot(np.eye(3))


def test_hand_geometry(kin: Kinematics) -> None:
    """ee z points along the fingers, y closes; fingertips 0.10 m out, thumb on −y."""
    q = np.array([0.2, 0.5, -0.3, -1.2, 0.4, 0.9, -0.6])
    for opening in (0.0, 0.04, MAX_OPENING):
        frames = kin.frames(q, opening)
        ee_inv = np.linalg.inv(frames["ee"])
        thumb = (ee_inv @ frames["thumb"])[:3, 3]
        fore = (ee_inv @ frames["forefinger"])[:3, 3]
        np.testing.assert_allclose(thumb, [0.0, -opening / 2, 0.10], atol=1e-12)
        np.testing.assert_allclose(fore, [0.0, opening / 2, 0.10], atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(fore - thumb), opening, atol=1e-12)
        np.testing.assert_allclose((ee_inv @ frames["thumb"])[:3, :3], np.eye(3), atol=1e-12)


def test_finger_positions() -> None:
    np.testing.assert_allclose(finger_positions(0.06), [0.03, 0.03])
    np.testing.assert_allclose(finger_positions([0.01, 0.02]), [0.01, 0.02])
    with pytest.raises(ValueError, match="opening"):
        finger_positions(0.2)
    with pytest.raises(ValueError, match="outside"):
        finger_positions([0.0, 0.07])


def test_check_q_names_the_bad_joint() -> None:
    robot = load_robot()
    with pytest.raises(ValueError, match="expected 7"):
        robot.check_q([0.0] * 6)
    with pytest.raises(ValueError, match="lbr_iiwa_joint_4"):
        robot.check_q([0, 0, 0, 2.5, 0, 0, 0])
    with pytest.raises(ValueError, match="lbr_iiwa_joint_1"):
        robot.check_q([float("nan"), 0, 0, 0, 0, 0, 0])


def test_quaternion_round_trip_is_xyzw() -> None:
    pose = pose_from_pos_quat([1, 2, 3], [0, 0, 1, 0])  # 180° about z
    np.testing.assert_allclose(pose[:3, :3], np.diag([-1.0, -1.0, 1.0]), atol=1e-12)
    pos, quat = pos_quat_from_pose(pose)
    np.testing.assert_allclose(pos, [1, 2, 3])
    np.testing.assert_allclose(quat, [0, 0, 1, 0], atol=1e-12)


def test_pedestal_box_reaches_from_the_floor_to_the_base() -> None:
    centre, half = pedestal_box(default_base_pose())
    np.testing.assert_allclose(centre, [0.0, 0.0, 0.30])
    np.testing.assert_allclose(half[2], 0.30)
    assert centre[2] + half[2] == pytest.approx(0.60)
    with pytest.raises(ValueError, match="pedestal"):
        pedestal_box(np.eye(4))
