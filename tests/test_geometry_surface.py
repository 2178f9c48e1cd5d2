"""Wiping ROI correction (thesis 4.5.3, Fig. 27) and surface distance points (Fig. 14)."""

import numpy as np
import pytest

from care_kb.geometry import (
    correct_roi,
    make_pose,
    plane_from_points,
    roi_contains,
    roi_coordinates,
    roi_distance_point,
    roi_frame,
    rot_x,
    rot_z,
    signed_distance_to_plane,
    transform_point,
    translation,
)

# A vertical window 1 m × 1 m in the plane y = 1: p1 = (0, 1, 0.5), u = p2 − p1 = +x,
# v = p3 − p1 = +z; n = u × v = (1,0,0) × (0,0,1) = (0, −1, 0) (pointing to the room at y < 1).
WINDOW = np.array([[0.0, 1.0, 0.5], [1.0, 1.0, 0.5], [0.0, 1.0, 1.5]])
# A table top 1.2 m × 0.8 m at z = 0.75.
TABLE = np.array([[0.0, 0.0, 0.75], [1.2, 0.0, 0.75], [0.0, 0.8, 0.75]])


def test_roi_frame_and_coordinates():
    p1, u, v, n = roi_frame(WINDOW)
    np.testing.assert_allclose(p1, [0, 1, 0.5])
    np.testing.assert_allclose(u, [1, 0, 0])
    np.testing.assert_allclose(v, [0, 0, 1])
    np.testing.assert_allclose(n, [0, -1, 0])
    # (0.25, 0.9, 1.3): 0.25 along u, 0.8 along v (the 0.1 off the plane is ignored)
    assert roi_coordinates(WINDOW, [0.25, 0.9, 1.3]) == pytest.approx((0.25, 0.8))
    assert roi_contains(WINDOW, [0.25, 0.9, 1.3])
    assert not roi_contains(WINDOW, [1.25, 0.9, 1.3])
    # 0.1 m in front of the window, on the normal's side: +0.1
    plane = plane_from_points(*WINDOW)
    assert signed_distance_to_plane([0.3, 0.9, 1.0], *plane) == pytest.approx(0.1)
    with pytest.raises(ValueError, match="collinear"):
        roi_frame([[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    with pytest.raises(ValueError, match="three"):
        roi_frame([[0, 0, 0], [1, 0, 0]])


def test_correct_roi_inside_projects_on_plane():
    # Command inside, 5 cm behind the glass: projected on it, (0.6, 1.0, 1.1).
    now = translation([0.5, 1.0, 1.0])
    cmd = make_pose(rot_z(0.1), [0.6, 1.05, 1.1])
    out = correct_roi(now, cmd, WINDOW)
    np.testing.assert_allclose(out[:3, 3], [0.6, 1.0, 1.1])
    np.testing.assert_allclose(out[:3, :3], rot_z(0.1))  # the commanded rotation is kept


def test_correct_roi_crossing_one_edge_keeps_other_component():
    # From (0.9, ·, 1.0) the command to (1.2, ·, 1.1) crosses the right edge (a = 1.2 > 1):
    # only a is clamped to 1, the upward component (b: 0.5 -> 0.6) is kept (Fig. 27b).
    out = correct_roi(translation([0.9, 1.0, 1.0]), translation([1.2, 0.98, 1.1]), WINDOW)
    np.testing.assert_allclose(out[:3, 3], [1.0, 1.0, 1.1])
    # Across the corner: both clamped, to (1, 1, 1.5).
    out = correct_roi(translation([0.9, 1.0, 1.0]), translation([1.3, 1.0, 1.7]), WINDOW)
    np.testing.assert_allclose(out[:3, 3], [1.0, 1.0, 1.5])
    # Across the bottom edge (b < 0): only b clamped.
    out = correct_roi(translation([0.5, 1.0, 0.6]), translation([0.4, 1.0, 0.2]), WINDOW)
    np.testing.assert_allclose(out[:3, 3], [0.4, 1.0, 0.5])


def test_correct_roi_outside_start_never_pushed_further_out():
    # Starting at a = 1.2 (outside): moving further out (1.3) holds a at 1.2, moving in (1.1)
    # is followed; b is free in both.
    now = translation([1.2, 1.0, 1.0])
    np.testing.assert_allclose(
        correct_roi(now, translation([1.3, 1, 1.1]), WINDOW)[:3, 3], [1.2, 1.0, 1.1]
    )
    np.testing.assert_allclose(
        correct_roi(now, translation([1.1, 1, 1.1]), WINDOW)[:3, 3], [1.1, 1.0, 1.1]
    )


def test_correct_roi_tilted_window():
    # The same computation in a window's own frame W (turned 0.8 about z, tilted 0.5 about x,
    # somewhere in space); the ROI is 0.8 × 0.5 in W's x-y plane. In W, the command
    # (1.0, 0.3, 0.02) from (0.7, 0.2, 0) crosses the x edge: x clamped to 0.8, y 0.3 kept,
    # z 0.02 projected to 0 -> W·(0.8, 0.3, 0).
    W = make_pose(rot_z(0.8) @ rot_x(0.5), [0.4, -0.3, 1.1])
    roi = [transform_point(W, p) for p in ([0, 0, 0], [0.8, 0, 0], [0, 0.5, 0])]
    now = translation(transform_point(W, [0.7, 0.2, 0]))
    cmd = translation(transform_point(W, [1.0, 0.3, 0.02]))
    out = correct_roi(now, cmd, roi)
    np.testing.assert_allclose(out[:3, 3], transform_point(W, [0.8, 0.3, 0.0]), atol=1e-15)


def test_correct_roi_parallelogram():
    # p1 = 0, u = (1, 0, 0), v = (0.5, 1, 0). (1.4, 0.5, 0) = a·u + b·v with b = 0.5,
    # a = 1.4 − 0.25 = 1.15 -> a clamped to 1 -> 1·u + 0.5·v = (1.25, 0.5, 0).
    roi = [[0, 0, 0], [1, 0, 0], [0.5, 1, 0]]
    assert roi_coordinates(roi, [1.4, 0.5, 0]) == pytest.approx((1.15, 0.5))
    out = correct_roi(translation([0.5, 0.5, 0]), translation([1.4, 0.5, 0]), roi)
    np.testing.assert_allclose(out[:3, 3], [1.25, 0.5, 0])


def test_roi_distance_point_table():
    # Fig. 14: a bottle beside the table, (1.5, 0.4, 0.9): projected on z = 0.75 and clamped
    # into the top: (1.2, 0.4, 0.75). A cup above the table, (0.3, 0.2, 0.9): (0.3, 0.2, 0.75).
    np.testing.assert_allclose(roi_distance_point(TABLE, [1.5, 0.4, 0.9]), [1.2, 0.4, 0.75])
    np.testing.assert_allclose(
        roi_distance_point(TABLE, translation([0.3, 0.2, 0.9])), [0.3, 0.2, 0.75]
    )
    # Under the table's far corner: the corner.
    np.testing.assert_allclose(roi_distance_point(TABLE, [-1, 2, 0]), [0, 0.8, 0.75])
