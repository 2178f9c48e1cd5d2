"""Pick geometry (thesis 4.5.1, (18)–(30) corrected: docs/thesis-corrections.md) on hand-checked cases."""

import math

import numpy as np
import pytest

from care_kb.geometry import (
    GRASP_ROTATION_WEIGHT,
    closest_grasp,
    finger_distances,
    fixture_step,
    interpolated_grasp_point,
    make_pose,
    orient_like,
    rot_y,
    rot_z,
    symmetric_grasp,
    translation,
)

HALF_PI = math.pi / 2


def test_closest_grasp_by_position():
    # Object at (1, 0, 0); grasps at −x and +x of it (world (0.9,0,0) and (1.1,0,0));
    # hand at (0.5, 0, 0): distances 0.4 and 0.6, same rotation -> grasp 0.
    F = translation([1, 0, 0])
    grasps = [translation([-0.1, 0, 0]), translation([0.1, 0, 0])]
    i, G = closest_grasp(F, grasps, translation([0.5, 0, 0]))
    assert i == 0
    np.testing.assert_allclose(G[:3, 3], [0.9, 0, 0])
    # The graspset is relative to the object (16): turn the object by 180° and the grasp at
    # local −x is at world (1.1, 0, 0), now the far one -> grasp 1 (local +x -> world (0.9,0,0)).
    F = make_pose(rot_z(math.pi), [1, 0, 0])
    i, G = closest_grasp(F, grasps, translation([0.5, 0, 0]))
    assert i == 1
    np.testing.assert_allclose(G[:3, 3], [0.9, 0, 0], atol=1e-15)
    with pytest.raises(ValueError, match="empty"):
        closest_grasp(F, [], np.eye(4))


def test_closest_grasp_rotation_weight():
    assert pytest.approx(0.1) == GRASP_ROTATION_WEIGHT
    # Same position, one grasp turned π about z, one 0.5 rad: the smaller turn wins.
    grasps = [make_pose(rot_z(math.pi), [0, 0, 0]), make_pose(rot_z(0.5), [0, 0, 0])]
    assert closest_grasp(np.eye(4), grasps, translation([0.3, 0, 0]))[0] == 1
    # Trade-off: g0 0.30 m away but turned π (cost 0.30 + 0.1·π = 0.614), g1 0.50 m away and
    # not turned (cost 0.50) -> g1; with rotation_weight 0 the nearer g0 wins.
    grasps = [make_pose(rot_z(math.pi), [0.3, 0, 0]), translation([0, 0.5, 0])]
    assert closest_grasp(np.eye(4), grasps, np.eye(4))[0] == 1
    assert closest_grasp(np.eye(4), grasps, np.eye(4), rotation_weight=0.0)[0] == 0


def test_orient_like_keeps_position():
    # (17): the rotation of the grasp frame, the position of the end effector.
    E = make_pose(rot_z(0.3), [1, 2, 3])
    G = make_pose(rot_y(1.0), [0, 0, 0])
    out = orient_like(E, G)
    np.testing.assert_allclose(out[:3, :3], rot_y(1.0))
    np.testing.assert_allclose(out[:3, 3], [1, 2, 3])


# A bottle at the origin whose single predefined grasp is at −x, 0.1 m from the axis and
# 0.08 m up, approaching along its z axis = world +x (Ry(90°) maps z to x): it points at the
# bottle from −x.
GRASP_AT_MINUS_X = make_pose(rot_y(HALF_PI), [-0.1, 0.0, 0.08])


def test_symmetric_grasp_hand_at_plus_y():
    # Hand at +y. (g−o)_⊥ = (−0.1, 0, 0), (e−o)_⊥ = (0, 0.5, 0): azimuth
    # atan2(z·((−1,0,0)×(0,1,0)), (−1,0,0)·(0,1,0)) = atan2(−1, 0) = −90°. Rz(−90°) maps
    # (−0.1,0,0) to (0, 0.1, 0) and the approach +x to −y: a frame at +y pointing −y.
    out = symmetric_grasp(np.eye(4), GRASP_AT_MINUS_X, translation([0, 0.5, 0.3]))
    np.testing.assert_allclose(out[:3, 3], [0, 0.1, 0.08], atol=1e-15)
    np.testing.assert_allclose(out[:3, 2], [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(out[:3, :3], rot_z(-HALF_PI) @ rot_y(HALF_PI), atol=1e-15)
    # The hand may be given as a position.
    np.testing.assert_allclose(symmetric_grasp(np.eye(4), GRASP_AT_MINUS_X, [0, 0.5, 0.3]), out)


def test_symmetric_grasp_in_object_frame():
    # Bottle at (1, 2, 0) turned 90° about z: the grasp at local −x is at world −y of the bottle,
    # (1, 1.9, 0.08), approaching +y. Hand at +x of the bottle, (1.6, 2, 0.2): the azimuth is
    # +90° from −y to +x, so the grasp is at (1.1, 2, 0.08) pointing −x.
    F = make_pose(rot_z(HALF_PI), [1, 2, 0])
    out = symmetric_grasp(F, GRASP_AT_MINUS_X, [1.6, 2, 0.2])
    np.testing.assert_allclose(out[:3, 3], [1.1, 2, 0.08], atol=1e-15)
    np.testing.assert_allclose(out[:3, 2], [-1, 0, 0], atol=1e-15)


def test_symmetric_grasp_tilted_axis():
    # A bottle lying on its side: F = Ry(90°), so its symmetry axis (local z) is world +x.
    # grasp_rel position (−0.1, 0, 0.05) -> world Ry(90°)·(−0.1,0,0.05) = (0.05, 0, 0.1):
    # 0.05 along the axis, 0.1 above it. Hand at (0.3, 0.4, 0): (e−o)_⊥ = (0, 0.4, 0), so the
    # grasp goes to (0.05, 0.1, 0): same height along the axis, same distance, hand's side.
    F = make_pose(rot_y(HALF_PI), [0, 0, 0])
    out = symmetric_grasp(F, translation([-0.1, 0, 0.05]), [0.3, 0.4, 0])
    np.testing.assert_allclose(out[:3, 3], [0.05, 0.1, 0], atol=1e-15)


def test_symmetric_grasp_degenerate_cases():
    # Hand on the axis: the azimuth is undefined -> the predefined grasp, unchanged.
    out = symmetric_grasp(np.eye(4), GRASP_AT_MINUS_X, [0, 0, 0.5])
    np.testing.assert_allclose(out, GRASP_AT_MINUS_X)
    # Grasp on the axis (a top grasp): unchanged too.
    top = make_pose(rot_y(math.pi), [0, 0, 0.3])
    np.testing.assert_allclose(symmetric_grasp(np.eye(4), top, [0.5, 0.5, 0]), top)


def test_interpolated_grasp_point_erratum():
    # Object at (1, 0, 0), grasp at (0.9, 0, 0.1): d_gf = 0.1, height 0.1. Hand at (1, 0.6, 0.4):
    # (e−o)_xy = (0, 0.6) -> p(g'') = (1, 0, 0) + 0.1·(0, 1, 0) at z = 0.1 = (1, 0.1, 0.1).
    F = translation([1, 0, 0])
    G = translation([0.9, 0, 0.1])
    out = interpolated_grasp_point(F, G, [1, 0.6, 0.4])
    np.testing.assert_allclose(out, [1, 0.1, 0.1])
    # The printed (24)–(26): r = d_ef/d_gf = 0.6/0.1 = 6, g''x = 6·1 − 5·0.9 = 1.5,
    # g''y = 6·0.6 − 5·0 = 3.6 — 3.5 m away from the object: not what the text describes.
    printed = np.array([6 * 1 - 5 * 0.9, 6 * 0.6 - 5 * 0.0, 0.1])
    assert np.linalg.norm(printed - out) > 1.0
    # Hand on the axis: keep the grasp's own direction, p(g'') = p(g).
    np.testing.assert_allclose(interpolated_grasp_point(F, G, [1, 0, 0.7]), [0.9, 0, 0.1])
    # Consistent with the symmetric grasp's position (same point, phase 1 vs phase 2).
    e = np.array([0.3, -0.4, 0.2])
    sym = symmetric_grasp(np.eye(4), GRASP_AT_MINUS_X, e)
    np.testing.assert_allclose(
        interpolated_grasp_point(np.eye(4), GRASP_AT_MINUS_X, e), sym[:3, 3], atol=1e-15
    )


def test_fixture_step_by_hand():
    # Current (0,0,0), target (0.1,0,0), û = +x.
    p, t = np.zeros(3), np.array([0.1, 0, 0])
    # toward the target: d·û = 0.02 -> projected: (0.02, 0, 0), the sideways 0.01 dropped
    np.testing.assert_allclose(fixture_step(p, t, [0.02, 0.01, 0]), [0.02, 0, 0])
    # away (d·û = −0.01 < 0): passes through unprojected, so the user can cancel
    np.testing.assert_allclose(fixture_step(p, t, [-0.01, 0.005, 0]), [-0.01, 0.005, 0])
    # a large command stops at the target (min(0.5, 0.1) = 0.1)
    np.testing.assert_allclose(fixture_step(p, t, [0.5, 0, 0]), [0.1, 0, 0])
    # a purely sideways command (d·û = 0) is projected to no motion
    np.testing.assert_allclose(fixture_step(p, t, [0, 0.01, 0]), [0, 0, 0])
    # at the target: no direction, the command passes through
    np.testing.assert_allclose(fixture_step(t, t, [0, 0.01, 0]), [0.1, 0.01, 0])
    # poses accepted for current and target
    np.testing.assert_allclose(
        fixture_step(translation(p), translation(t), [0.02, 0, 0]), [0.02, 0, 0]
    )
    # The printed (28)–(30): v = p(e) − p(g'') = (−0.1,0,0), ē = p(e) − p(e') = −d and
    # p(e) + (ē·‖v‖)·‖v‖ = −0.01·d: for d = (0.02, 0.01, 0) it moves to (−0.0002, −0.0001, 0),
    # backwards. The corrected step moves to (0.02, 0, 0).
    printed = p - 0.1 * 0.1 * np.array([0.02, 0.01, 0])
    assert printed[0] < 0 < fixture_step(p, t, [0.02, 0.01, 0])[0]


def test_fixture_step_pushing_on_along_the_approach_is_toward_the_target():
    # Target (0.1, 0, 0) straight down the approach â = -z from (0.1, 0.003, 0.001): û is
    # almost −y, the user pushes down (d = (0, 0, −0.01)): d·û ≈ −0.003 < 0 would pass through
    # the object; with the approach the hand advances min(max(d·û, d·â), dist) along û.
    p, t = np.array([0.1, 0.003, 0.001]), np.array([0.1, 0.0, 0.0])
    dist = float(np.linalg.norm(t - p))
    out = fixture_step(p, t, [0.0, 0.0, -0.01], approach=[0.0, 0.0, -1.0])
    np.testing.assert_allclose(out, t)  # 0.01 ≥ dist ≈ 0.0032: stops at the target
    assert dist < 0.01
    # A small push (1 mm) advances 1 mm along the line, not along the command.
    out = fixture_step(p, t, [0.0, 0.0, -0.001], approach=[0.0, 0.0, -1.0])
    np.testing.assert_allclose(out, p + 0.001 * (t - p) / dist)
    # Farther than APPROACH_CAPTURE the thesis's rule alone holds: sideways-and-down passes.
    far = np.array([0.1, 0.05, -0.002])  # d·û = −0.01·0.002/0.05 < 0
    np.testing.assert_allclose(fixture_step(far, t, [0.0, 0.0, -0.01], approach=[0.0, 0.0, -1.0]),
                               far + [0.0, 0.0, -0.01])
    # Pulling back against the approach and away from the target still passes (cancel).
    np.testing.assert_allclose(fixture_step(p, t, [0.0, 0.01, 0.01], approach=[0.0, 0.0, -1.0]),
                               p + [0.0, 0.01, 0.01])


def test_finger_distances_by_hand():
    # Hand now at (0.5, 0, 0); thumb and forefinger 5 cm either side along x, 2 cm along y,
    # 10 cm ahead: relative d_{e,t} (32) = (±0.05, 0.02, 0.1).
    E = translation([0.5, 0, 0])
    thumb = translation([0.55, 0.02, 0.1])
    fore = translation([0.45, 0.02, 0.1])
    # Candidate ė: at (1, 0, 0) turned 90° about z. (33): t' = ė·d: Rz(90°)·(0.05, 0.02, 0.1)
    # = (−0.02, 0.05, 0.1) -> thumb' = (0.98, 0.05, 0.1); forefinger' = (0.98, −0.05, 0.1).
    E_dot = make_pose(rot_z(HALF_PI), [1, 0, 0])
    # Object point (1, 0.05, 0.1): (34) thumb: ‖(−0.02, 0, 0)‖ = 0.02;
    # forefinger: ‖(−0.02, −0.1, 0)‖ = √(0.0004 + 0.01) = 0.10198.
    d = finger_distances([1, 0.05, 0.1], E, [thumb, fore], E_dot)
    np.testing.assert_allclose(d, [0.02, math.sqrt(0.0104)])
    # Candidate = current hand: the fingers' current distances.
    d = finger_distances([1, 0.05, 0.1], E, [thumb, fore], E)
    np.testing.assert_allclose(
        d, [np.linalg.norm([0.45, -0.03, 0]), np.linalg.norm([0.55, -0.03, 0])]
    )
