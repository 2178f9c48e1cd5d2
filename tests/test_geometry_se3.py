"""SE(3) basics of care_kb.geometry, each on a case worked out by hand in the comments."""

import math

import numpy as np
import pytest

from care_kb.geometry import (
    apply_twist,
    axis_angle_pose,
    invert,
    is_rigid,
    make_pose,
    matrix_to_quat,
    matrix_to_rpy,
    orthonormalize,
    pose_from_xyz_quat,
    pose_to_xyz_quat,
    quat_to_matrix,
    rodrigues,
    rot_x,
    rot_y,
    rot_z,
    rotate_about_line,
    rotation_angle,
    rpy_to_matrix,
    transform_point,
    translation,
    with_yaw,
    yaw_of,
)

S45 = math.sqrt(0.5)


def test_make_pose_layout():
    T = make_pose(rot_z(math.pi / 2), [1.0, 2.0, 3.0])
    assert T.shape == (4, 4)
    np.testing.assert_allclose(T[:3, 3], [1, 2, 3])
    np.testing.assert_allclose(T[3], [0, 0, 0, 1])
    with pytest.raises(ValueError, match="3x3"):
        make_pose(np.eye(4), [0, 0, 0])
    with pytest.raises(ValueError, match="3-vector"):
        make_pose(np.eye(3), [0, 0])


def test_invert_by_hand():
    # T = Rz(90°) at (1, 0, 0).  T⁻¹ = [Rᵀ, −Rᵀp]: Rᵀ = Rz(−90°) maps (1,0,0) to (0,−1,0),
    # so −Rᵀp = (0, 1, 0).  T⁻¹ takes T's origin (1,0,0) back to the world origin.
    T = make_pose(rot_z(math.pi / 2), [1.0, 0.0, 0.0])
    Ti = invert(T)
    np.testing.assert_allclose(Ti[:3, :3], rot_z(-math.pi / 2), atol=1e-15)
    np.testing.assert_allclose(Ti[:3, 3], [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(transform_point(Ti, [1.0, 0.0, 0.0]), [0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(T @ Ti, np.eye(4), atol=1e-15)


def test_quaternion_by_hand():
    # 90° about z: q = [0, 0, sin 45°, cos 45°]; it maps x to y.
    R = quat_to_matrix([0.0, 0.0, S45, S45])
    np.testing.assert_allclose(R, rot_z(math.pi / 2), atol=1e-15)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(matrix_to_quat(rot_z(math.pi / 2)), [0, 0, S45, S45])
    # Half turn about x: q = [1, 0, 0, 0] <-> diag(1, −1, −1) (Shepperd's x branch).
    np.testing.assert_allclose(quat_to_matrix([1, 0, 0, 0]), np.diag([1.0, -1.0, -1.0]))
    np.testing.assert_allclose(matrix_to_quat(np.diag([1.0, -1.0, -1.0])), [1, 0, 0, 0])
    np.testing.assert_allclose(matrix_to_quat(np.diag([-1.0, 1.0, -1.0])), [0, 1, 0, 0])
    np.testing.assert_allclose(matrix_to_quat(np.diag([-1.0, -1.0, 1.0])), [0, 0, 1, 0])
    # Order is [x, y, z, w]: the identity is [0, 0, 0, 1], not [1, 0, 0, 0].
    np.testing.assert_allclose(matrix_to_quat(np.eye(3)), [0, 0, 0, 1])
    # Not normalised, or negated: same rotation; matrix_to_quat returns w >= 0.
    np.testing.assert_allclose(quat_to_matrix([0, 0, 2, 2]), rot_z(math.pi / 2), atol=1e-15)
    np.testing.assert_allclose(matrix_to_quat(quat_to_matrix([0, 0, -S45, -S45])), [0, 0, S45, S45])
    with pytest.raises(ValueError):
        quat_to_matrix([0, 0, 0, 0])


def test_pose_xyz_quat_roundtrip():
    T = pose_from_xyz_quat([0.1, -0.2, 0.3], [0.0, 0.0, S45, S45])
    np.testing.assert_allclose(T[:3, :3], rot_z(math.pi / 2), atol=1e-15)
    p, q = pose_to_xyz_quat(T)
    np.testing.assert_allclose(p, [0.1, -0.2, 0.3])
    np.testing.assert_allclose(q, [0, 0, S45, S45])


def test_rpy_by_hand():
    # roll = 90°: a rotation about x, so y goes to z.
    np.testing.assert_allclose(rpy_to_matrix(math.pi / 2, 0, 0) @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    # Fixed axes x, then y, then z: R = Rz(yaw)·Ry(pitch)·Rx(roll).
    R = rpy_to_matrix(0.1, 0.2, 0.3)
    np.testing.assert_allclose(R, rot_z(0.3) @ rot_y(0.2) @ rot_x(0.1))
    np.testing.assert_allclose(matrix_to_rpy(R), (0.1, 0.2, 0.3))
    # Gimbal lock (pitch = 90°): yaw folded into roll, the rotation is still reproduced.
    R = rpy_to_matrix(0.4, math.pi / 2, 0.0)
    np.testing.assert_allclose(rpy_to_matrix(*matrix_to_rpy(R)), R, atol=1e-12)
    assert yaw_of(with_yaw(translation([1, 2, 3]), 0.3)) == pytest.approx(0.3)
    np.testing.assert_allclose(with_yaw(translation([1, 2, 3]), 0.3)[:3, 3], [1, 2, 3])


def test_rpy_matches_pybullet():
    pb = pytest.importorskip("pybullet")
    q = pb.getQuaternionFromEuler([0.1, 0.2, 0.3])
    np.testing.assert_allclose(quat_to_matrix(q), rpy_to_matrix(0.1, 0.2, 0.3), atol=1e-12)
    np.testing.assert_allclose(
        np.array(pb.getMatrixFromQuaternion(q)).reshape(3, 3), quat_to_matrix(q), atol=1e-12
    )


def test_rodrigues_about_z_maps_x_to_y():
    R = rodrigues([0, 0, 1], math.pi / 2)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(R, rot_z(math.pi / 2), atol=1e-15)


def test_rodrigues_erratum_entry_2_3():
    # docs/thesis-corrections.md, (38): entry (2,3) is y·z·(1−cθ) − x·sθ; the thesis prints y·z·(1−cθ) − z·sθ.
    # About x by 90° (x=1, y=z=0, c=0, s=1): corrected = 0 − 1 = −1 (= Rx(90°)[1,2] = −sin),
    # printed = 0 − 0 = 0.
    R = rodrigues([1, 0, 0], math.pi / 2)
    assert R[1, 2] == pytest.approx(-1.0)
    np.testing.assert_allclose(R, rot_x(math.pi / 2), atol=1e-15)
    # A general axis (1, 2, 2)/3, θ = 0.7: x = 1/3, y = z = 2/3.
    x, y, z = 1 / 3, 2 / 3, 2 / 3
    c, s = math.cos(0.7), math.sin(0.7)
    corrected = y * z * (1 - c) - x * s
    printed = y * z * (1 - c) - z * s
    R = rodrigues([1, 2, 2], 0.7)  # not normalised on input: normalised inside
    assert R[1, 2] == pytest.approx(corrected)
    assert abs(R[1, 2] - printed) > 0.1
    assert is_rigid(make_pose(R, [0, 0, 0]))


def test_rodrigues_normalises_and_rejects_zero_axis():
    np.testing.assert_allclose(rodrigues([0, 0, 5], 0.3), rot_z(0.3), atol=1e-15)
    with pytest.raises(ValueError, match="axis"):
        rodrigues([0, 0, 0], 0.3)
    M = axis_angle_pose([0, 1, 0], 0.2)
    np.testing.assert_allclose(M[:3, :3], rot_y(0.2))
    np.testing.assert_allclose(M[:3, 3], 0)


def test_rotate_about_line_by_hand():
    # A frame at (2, 0, 0) rotated 90° about the vertical line through (1, 0, 0): its origin
    # is 1 m from the line along +x and goes to 1 m along +y: (1, 1, 0); its axes turn by Rz(90°).
    T = translation([2.0, 0.0, 0.0])
    out = rotate_about_line(T, [1.0, 0.0, 0.0], [0, 0, 1], math.pi / 2)
    np.testing.assert_allclose(out[:3, 3], [1.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(out[:3, :3], rot_z(math.pi / 2), atol=1e-15)
    # The printed (39) T·m(θ, r) rotates about the frame's own origin: position unchanged.
    printed = T @ axis_angle_pose([0, 0, 1], math.pi / 2)
    assert np.linalg.norm(printed[:3, 3] - out[:3, 3]) > 0.5
    # And for a rotated frame it uses local axes: T = Rx(90°); about world z, the result's
    # z axis is Rz(90°)·Rx(90°)·z = Rz(90°)·(0,−1,0) = (1, 0, 0); post-multiplying gives (0,−1,0).
    T = make_pose(rot_x(math.pi / 2), [0, 0, 0])
    out = rotate_about_line(T, [0, 0, 0], [0, 0, 1], math.pi / 2)
    np.testing.assert_allclose(out[:3, 2], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(
        (T @ axis_angle_pose([0, 0, 1], math.pi / 2))[:3, 2], [0, -1, 0], atol=1e-15
    )


def test_apply_twist_by_hand():
    # From the origin, [0.1, 0, 0, 0, 0, 1] for 0.5 s: moved 0.05 m along x, turned 0.5 rad about z.
    out = apply_twist(np.eye(4), [0.1, 0, 0, 0, 0, 1.0], 0.5)
    np.testing.assert_allclose(out[:3, 3], [0.05, 0, 0])
    np.testing.assert_allclose(out[:3, :3], rot_z(0.5), atol=1e-15)
    # A pure rotation turns the frame about its own origin: position stays (1, 0, 0).
    out = apply_twist(translation([1, 0, 0]), [0, 0, 0, 0, 0, 2.0], 0.25)
    np.testing.assert_allclose(out[:3, 3], [1, 0, 0])
    # World axes (pre-multiplied): Rx(90°) turned 90° about world z has its z axis at +x
    # (see test_rotate_about_line_by_hand); a local (post-multiplied) turn would give (0,−1,0).
    out = apply_twist(make_pose(rot_x(math.pi / 2), [0, 0, 0]), [0, 0, 0, 0, 0, 1.0], math.pi / 2)
    np.testing.assert_allclose(out[:3, 2], [1, 0, 0], atol=1e-15)
    # Zero twist: the pose unchanged (exact copy, not the same object).
    T = make_pose(rot_y(0.3), [1, 2, 3])
    out = apply_twist(T, np.zeros(6), 0.01)
    assert out is not T
    np.testing.assert_array_equal(out, T)
    with pytest.raises(ValueError, match="twist"):
        apply_twist(T, [0, 0, 0], 0.01)


def test_is_rigid_rejects_non_rigid():
    assert is_rigid(np.eye(4))
    assert is_rigid(make_pose(rot_z(1.0), [1, 2, 3]))
    assert not is_rigid(make_pose(2 * np.eye(3), [0, 0, 0]))  # scaled
    assert not is_rigid(make_pose(np.diag([1.0, 1.0, -1.0]), [0, 0, 0]))  # reflection, det −1
    bad_row = np.eye(4)
    bad_row[3, 0] = 0.1
    assert not is_rigid(bad_row)
    nan = np.eye(4)
    nan[0, 3] = np.nan
    assert not is_rigid(nan)
    assert not is_rigid(np.eye(3))
    slightly = make_pose(rot_z(0.1) + 1e-6, [0, 0, 0])
    assert not is_rigid(slightly)
    assert is_rigid(slightly, tol=1e-5)
    assert is_rigid(make_pose(orthonormalize(rot_z(0.1) + 1e-6), [0, 0, 0]))


def test_rotation_angle_by_hand():
    assert rotation_angle(np.eye(3), rot_z(0.3)) == pytest.approx(0.3)
    assert rotation_angle(rot_x(0.2), rot_x(-0.5)) == pytest.approx(0.7)
    assert rotation_angle(np.eye(3), rot_y(math.pi)) == pytest.approx(math.pi)
    # accurate for tiny angles, where arccos((tr − 1)/2) would return 0 or ~1e-8 noise
    assert rotation_angle(np.eye(4), make_pose(rot_z(1e-9), [0, 0, 0])) == pytest.approx(1e-9)


def test_rotation_vector_inverts_rodrigues_including_half_turns() -> None:
    # hand-checked: a quarter turn about z is (0, 0, pi/2); a half turn about x is (pi, 0, 0)
    from care_kb.geometry import rodrigues, rotation_vector

    assert np.allclose(rotation_vector(rodrigues([0, 0, 1], np.pi / 2)), [0, 0, np.pi / 2])
    assert np.allclose(np.abs(rotation_vector(rodrigues([1, 0, 0], np.pi))), [np.pi, 0, 0])
    assert np.allclose(rotation_vector(np.eye(3)), 0.0)
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    assert np.allclose(rotation_vector(rodrigues(axis, 2.5)), 2.5 * axis)


def _nearest_rotation_by_svd(M: np.ndarray) -> np.ndarray:
    """The reference: the nearest rotation from the SVD, ``U·diag(1, 1, det(U·Vᵀ))·Vᵀ``."""
    U, _, Vt = np.linalg.svd(M)
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


def test_orthonormalize_drifted_rotation_by_hand():
    # diag(1 + ε, 1 + ε, 1 + ε) is a rotation scaled by 1 + ε: its nearest rotation is I.
    np.testing.assert_allclose(orthonormalize(np.eye(3) * (1 + 1e-9)), np.eye(3), atol=1e-15)
    # rot_z(0.3) with its first column stretched by 1e-8: the polar factor is rot_z(0.3) up to
    # second order in the stretch (the symmetric part takes it all).
    R = rot_z(0.3)
    R[:, 0] *= 1 + 1e-8
    np.testing.assert_allclose(orthonormalize(R), rot_z(0.3), atol=1e-14)


@pytest.mark.parametrize("M", [
    np.diag([2.0, 0.5, 1.0]),                      # far from a rotation, det 1: the SVD path
    np.diag([1.0, 1.0, -1.0]) @ rot_x(0.4),        # a reflection: the nearest rotation flips z
    rot_y(1.0) + 1e-3,                             # beyond the polar path's reach
])
def test_orthonormalize_far_matrices_match_the_svd(M):
    out = orthonormalize(M)
    np.testing.assert_allclose(out, _nearest_rotation_by_svd(M), atol=1e-12)
    assert is_rigid(make_pose(out, [0, 0, 0]), tol=1e-12)


def test_orthonormalize_near_rotations_match_the_svd():
    rng = np.random.default_rng(7)
    for _ in range(200):
        axis = rng.normal(size=3)
        R = rodrigues(axis, rng.uniform(-math.pi, math.pi))
        M = R + rng.normal(scale=10 ** rng.uniform(-16, -7), size=(3, 3))
        out = orthonormalize(M)
        np.testing.assert_allclose(out, _nearest_rotation_by_svd(M), atol=1e-13)
        np.testing.assert_allclose(out.T @ out, np.eye(3), atol=1e-14)
