"""Forward kinematics against PyBullet, Jacobians, manipulability."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pybullet as pb
import pytest

from care_kb.robot import (
    ARM_JOINTS,
    FINGER_JOINTS,
    HAND_FRAMES,
    MAX_OPENING,
    Kinematics,
    load_robot,
    pos_quat_from_pose,
)


@pytest.fixture(scope="module")
def kin() -> Kinematics:
    return Kinematics(load_robot())


@pytest.fixture(scope="module")
def bullet(kin: Kinematics) -> Iterator[tuple[int, int, dict[str, int], dict[str, int]]]:
    client = pb.connect(pb.DIRECT)
    base_pos, base_quat = pos_quat_from_pose(kin.robot.base_pose)
    body = pb.loadURDF(str(kin.robot.urdf), base_pos.tolist(), base_quat.tolist(),
                       useFixedBase=True, physicsClientId=client)
    joints, links = {}, {}
    for j in range(pb.getNumJoints(body, physicsClientId=client)):
        info = pb.getJointInfo(body, j, physicsClientId=client)
        joints[info[1].decode()] = j
        links[info[12].decode()] = j
    yield client, body, joints, links
    pb.disconnect(client)


def _rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    cos = (np.trace(a.T @ b) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


def test_fk_agrees_with_pybullet_link_frames(kin: Kinematics, bullet) -> None:
    client, body, joints, links = bullet
    rng = np.random.default_rng(7)
    worst_pos, worst_rot = 0.0, 0.0
    for _ in range(200):
        q = rng.uniform(kin.robot.lower, kin.robot.upper)
        fingers = rng.uniform(0.0, MAX_OPENING / 2, size=2)
        for name, value in zip((*ARM_JOINTS, *FINGER_JOINTS), (*q, *fingers), strict=True):
            pb.resetJointState(body, joints[name], float(value), physicsClientId=client)
        ours = kin.frames(q, fingers)
        for frame in HAND_FRAMES:
            state = pb.getLinkState(body, links[frame], computeForwardKinematics=True,
                                    physicsClientId=client)
            pos, quat = np.array(state[4]), np.array(state[5])
            rot = np.array(pb.getMatrixFromQuaternion(quat.tolist())).reshape(3, 3)
            worst_pos = max(worst_pos, float(np.linalg.norm(ours[frame][:3, 3] - pos)))
            worst_rot = max(worst_rot, _rotation_angle(ours[frame][:3, :3], rot))
    assert worst_pos <= 1e-6
    assert worst_rot <= 1e-5


def test_ee_fk_matches_full_model(kin: Kinematics) -> None:
    """The arm-only model of the IK hot path and the full model give the same ee."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(kin.robot.lower, kin.robot.upper)
        np.testing.assert_allclose(kin.fk(q), kin.frames(q, 0.05)["ee"], atol=1e-12)


def test_straight_arm_is_singular(kin: Kinematics) -> None:
    """All zeros: the arm points straight up, joints 1, 3, 5 and 7 share one axis, so the
    Jacobian loses rank (at least 2) and Yoshikawa's measure is 0."""
    q0 = np.zeros(7)
    jac = kin.jacobian(q0)
    np.testing.assert_allclose(jac[3:, [0, 2, 4, 6]], np.tile([[0], [0], [1]], 4), atol=1e-9)
    assert np.linalg.matrix_rank(jac, tol=1e-9) <= 5
    assert kin.manipulability(q0) < 1e-6  # exactly 0 in exact arithmetic


def test_manipulability_of_a_bent_arm(kin: Kinematics) -> None:
    q = np.array([0.0, 0.6, 0.0, -1.4, 0.0, 0.8, 0.0])
    jac = kin.jacobian(q, reference="local")
    expected = float(np.sqrt(np.linalg.det(jac @ jac.T)))
    assert kin.manipulability(q) == pytest.approx(expected)
    assert expected > 1e-3
    singular_values = np.linalg.svd(jac, compute_uv=False)
    assert expected == pytest.approx(float(np.prod(singular_values)))


@pytest.mark.parametrize("frame", HAND_FRAMES)
def test_world_jacobian_matches_finite_differences(kin: Kinematics, frame: str) -> None:
    rng = np.random.default_rng(11)
    q = rng.uniform(kin.robot.lower, kin.robot.upper) * 0.8
    jac = kin.jacobian(q, frame, reference="world")
    h = 1e-6
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        plus, minus = kin.fk(q + dq, frame), kin.fk(q - dq, frame)
        lin = (plus[:3, 3] - minus[:3, 3]) / (2 * h)
        drot = (plus[:3, :3] - minus[:3, :3]) / (2 * h) @ kin.fk(q, frame)[:3, :3].T
        ang = np.array([drot[2, 1], drot[0, 2], drot[1, 0]])
        np.testing.assert_allclose(jac[:3, i], lin, atol=1e-6)
        np.testing.assert_allclose(jac[3:, i], ang, atol=1e-6)


def test_finger_frames_move_with_opening(kin: Kinematics) -> None:
    q = np.array([0.1, 0.4, 0.0, -1.0, 0.0, 0.6, 0.0])
    thumb, fore = kin.finger_frames(q, 0.08)
    assert np.linalg.norm(fore[:3, 3] - thumb[:3, 3]) == pytest.approx(0.08)
    ee = kin.fk(q)
    # closing direction: from thumb to forefinger along ee +y
    direction = (fore[:3, 3] - thumb[:3, 3]) / 0.08
    np.testing.assert_allclose(direction, ee[:3, 1], atol=1e-12)


def test_fk_refuses_bad_input(kin: Kinematics) -> None:
    with pytest.raises(ValueError, match="expected 7"):
        kin.fk([0.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        kin.fk([0.0] * 6 + [float("inf")])
    beyond = np.zeros(7)
    beyond[3] = kin.robot.upper[3] + 1e-4  # a simulator's overshoot: FK is still defined
    assert np.all(np.isfinite(kin.fk(beyond)))
    with pytest.raises(ValueError, match="unknown frame"):
        kin.frames(np.zeros(7), frames=("nose",))


def test_fk_reached_is_fk_bit_for_bit(kin: Kinematics) -> None:
    """The control loop takes the hand's pose from the IK result it just followed."""
    rng = np.random.default_rng(3)
    q = np.array([0.0, 0.4, 0.0, -1.4, 0.0, 0.8, 0.0])  # a bent arm, clear of the limits
    for _ in range(20):
        target = kin.fk(q + rng.normal(scale=0.05, size=7))
        result = kin.ik(target, seed=q, restarts=False)
        assert result.success and result.pose is not None
        assert kin.fk_reached(result.q, result).tobytes() == kin.fk(result.q).tobytes()
        other = result.q + 0.01  # not the configuration it reached: computed afresh
        assert kin.fk_reached(other, result).tobytes() == kin.fk(other).tobytes()
        q = result.q
