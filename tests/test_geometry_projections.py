"""Projections on lines, segments, planes and circles, on hand-checked cases."""

import math

import numpy as np
import pytest

from care_kb.geometry import (
    door_circle,
    plane_from_points,
    project_point_on_circle,
    project_point_on_line,
    project_point_on_plane,
    project_point_on_segment,
    signed_distance_to_plane,
    translation,
)


def test_project_on_line_and_segment():
    # (1, 1, 0) on the x axis: foot (1, 0, 0), the direction need not be a unit vector.
    np.testing.assert_allclose(project_point_on_line([1, 1, 0], [0, 0, 0], [3, 0, 0]), [1, 0, 0])
    # accepts a pose as the point
    np.testing.assert_allclose(
        project_point_on_line(translation([1, 1, 0]), [0, 0, 0], [1, 0, 0]), [1, 0, 0]
    )
    # segment (0,0,0)-(1,0,0): (2, 1, 0) clamps to the end (1,0,0), (−1, 1, 0) to the start.
    np.testing.assert_allclose(project_point_on_segment([2, 1, 0], [0, 0, 0], [1, 0, 0]), [1, 0, 0])
    np.testing.assert_allclose(
        project_point_on_segment([-1, 1, 0], [0, 0, 0], [1, 0, 0]), [0, 0, 0]
    )
    np.testing.assert_allclose(
        project_point_on_segment([0.3, 5, 0], [0, 0, 0], [1, 0, 0]), [0.3, 0, 0]
    )
    # a segment that is a point
    np.testing.assert_allclose(project_point_on_segment([5, 5, 5], [1, 2, 3], [1, 2, 3]), [1, 2, 3])


def test_plane_from_three_points():
    # (42)–(44): u = x, v = y, n = u × v = z.
    p1, n = plane_from_points([0, 0, 0], [2, 0, 0], [0, 3, 0])
    np.testing.assert_allclose(p1, [0, 0, 0])
    np.testing.assert_allclose(n, [0, 0, 1])
    # swapping p2 and p3 flips the normal
    _, n = plane_from_points([0, 0, 0], [0, 3, 0], [2, 0, 0])
    np.testing.assert_allclose(n, [0, 0, -1])
    with pytest.raises(ValueError, match="collinear"):
        plane_from_points([0, 0, 0], [1, 1, 1], [2, 2, 2])


# A plane tilted 30° about x: u = (1, 0, 0), v = (0, cos30°, sin30°), through p1 = (0, 0, 1).
# n = u × v = (0·s − 0·c, 0·0 − 1·s, 1·c − 0·0) = (0, −sin30°, cos30°) = (0, −0.5, 0.8660).
C30, S30 = math.cos(math.radians(30)), math.sin(math.radians(30))
P1 = np.array([0.0, 0.0, 1.0])
P2 = P1 + np.array([1.0, 0.0, 0.0])
P3 = P1 + np.array([0.0, C30, S30])


def test_plane_projection_tilted_plane():
    p1, n = plane_from_points(P1, P2, P3)
    np.testing.assert_allclose(n, [0, -0.5, C30], atol=1e-15)
    # q on the plane = p1 + 0.2·u + 0.4·v = (0.2, 0.3464, 1.2); t = q + 0.3·n̂ is 0.3 m above it:
    # t = (0.2, 0.3464 − 0.15, 1.2 + 0.2598) = (0.2, 0.1964, 1.4598).
    q = P1 + 0.2 * np.array([1.0, 0, 0]) + 0.4 * np.array([0, C30, S30])
    np.testing.assert_allclose(q, [0.2, 0.4 * C30, 1.2])
    t = q + 0.3 * n
    np.testing.assert_allclose(t, [0.2, 0.4 * C30 - 0.15, 1.2 + 0.3 * C30])
    # (45) corrected: t − ((t − p1)·n̂)·n̂ = q.
    np.testing.assert_allclose(project_point_on_plane(t, p1, n), q, atol=1e-15)
    # an unnormalised normal gives the same projection (n̂ is normalised inside)
    np.testing.assert_allclose(project_point_on_plane(t, p1, 4 * n), q, atol=1e-15)
    assert signed_distance_to_plane(t, p1, n) == pytest.approx(0.3)
    assert signed_distance_to_plane(q - 0.1 * n, p1, 2 * n) == pytest.approx(-0.1)
    # The printed (45), t − (t − p1·n)·n, subtracts the scalar p1·n = 0.866 from each component
    # of t: (t − 0.866)·n = 0.849, so it lands 0.849 m along −n from t, not at q.
    printed = t - float((t - float(P1 @ n)) @ n) * n
    assert np.linalg.norm(printed - q) > 0.1


def test_door_circle_and_projection():
    # Hinge through (1, 0, 0) along z, knob at (1.8, 0, 0.9): the circle is centred on the hinge
    # axis at the knob's height, (1, 0, 0.9), radius 0.8.
    c, a, r = door_circle([1, 0, 0], [0, 0, 2], [1.8, 0, 0.9])
    np.testing.assert_allclose(c, [1, 0, 0.9])
    np.testing.assert_allclose(a, [0, 0, 1])
    assert r == pytest.approx(0.8)
    # (1, 1, 0.5): projected on the circle's plane (z = 0.9), radial direction +y: (1, 0.8, 0.9).
    np.testing.assert_allclose(project_point_on_circle([1, 1, 0.5], c, a, r), [1, 0.8, 0.9])
    # on the axis: the fallback direction, else world x (perpendicular of the axis)
    np.testing.assert_allclose(
        project_point_on_circle([1, 0, 0.2], c, a, r, fallback=[0, -1, 1]), [1, -0.8, 0.9]
    )
    np.testing.assert_allclose(project_point_on_circle([1, 0, 0.2], c, a, r), [1.8, 0, 0.9])
    with pytest.raises(ValueError, match="hinge"):
        door_circle([1, 0, 0], [0, 0, 1], [1, 0, 0.9])
