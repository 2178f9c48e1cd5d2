"""Property tests (hypothesis) for care_kb.geometry."""

import math
import os

import numpy as np
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from care_kb.geometry import (
    apply_twist,
    correct_roi,
    fixture_step,
    interpolated_grasp_point,
    invert,
    is_rigid,
    make_pose,
    matrix_to_quat,
    orient_like,
    plane_from_points,
    pose_from_xyz_quat,
    pose_to_xyz_quat,
    pour_phase1,
    pour_phase2,
    project_point_on_plane,
    project_point_on_segment,
    quat_to_matrix,
    rodrigues,
    roi_coordinates,
    roi_distance_point,
    rotate_about_line,
    symmetric_grasp,
    tilt_angle,
    transform_point,
    translation,
    upright,
    with_yaw,
)
from care_kb.geometry.grasp import APPROACH_CAPTURE, ARRIVED

# GEOMETRY_EXAMPLES=3000 for a deeper local run; 200 keeps the suite fast.
EXAMPLES = int(os.environ.get("GEOMETRY_EXAMPLES", "200"))
settings.register_profile("geometry", max_examples=EXAMPLES, deadline=None)
settings.load_profile("geometry")

coord = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
small = st.floats(-0.3, 0.3, allow_nan=False, allow_infinity=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False, allow_infinity=False)
points = st.tuples(coord, coord, coord).map(np.array)
steps = st.tuples(small, small, small).map(np.array)
directions = (
    st.tuples(coord, coord, coord)
    .map(np.array)
    .filter(lambda v: np.linalg.norm(v) > 0.1)
    .map(lambda v: v / np.linalg.norm(v))
)
quats = st.tuples(coord, coord, coord, coord).map(np.array).filter(lambda q: np.linalg.norm(q) > 0.1)
rotations = quats.map(quat_to_matrix)
poses = st.builds(make_pose, rotations, points)


def on_segment(x, a, b, tol=1e-9):
    return np.linalg.norm(project_point_on_segment(x, a, b) - x) <= tol


# --- every pose output is a rigid transform -------------------------------------------------


@given(
    poses,
    points,
    directions,
    angle,
    st.tuples(small, small, small, small, small, small),
    poses,
    poses,
)
def test_pose_outputs_are_rigid(T, p, axis, theta, twist, T2, T3):
    outs = [
        invert(T),
        rotate_about_line(T, p, axis, theta),
        apply_twist(T, np.array(twist) * 10, 0.05),
        pose_from_xyz_quat(*pose_to_xyz_quat(T)),
        make_pose(rodrigues(axis, theta), p),
        orient_like(T, T2),
        with_yaw(T, theta),
        upright(T),
        symmetric_grasp(T, T2, T3),
        pour_phase1(T, T2, T3, theta),
        pour_phase2(T, T2, T3, translation(p), theta),
    ]
    for out in outs:
        assert is_rigid(out, tol=1e-9), out


@given(quats)
def test_quaternion_roundtrip(q):
    q = q / np.linalg.norm(q)
    back = matrix_to_quat(quat_to_matrix(q))
    assert back[3] >= 0
    assert min(np.linalg.norm(back - q), np.linalg.norm(back + q)) < 1e-9


@given(poses)
def test_invert_is_inverse(T):
    np.testing.assert_allclose(T @ invert(T), np.eye(4), atol=1e-12)


# --- rotations about lines -------------------------------------------------------------------


@given(poses, points, directions, angle, coord)
def test_rotate_about_line_fixes_points_on_line(T, p, axis, theta, s):
    x = p + s * axis  # a point of the line
    M = rotate_about_line(np.eye(4), p, axis, theta)  # the rotation as a transform
    np.testing.assert_allclose(transform_point(M, x), x, atol=1e-12)
    # a frame whose origin is on the line keeps its origin
    at_x = make_pose(T[:3, :3], x)
    np.testing.assert_allclose(rotate_about_line(at_x, p, axis, theta)[:3, 3], x, atol=1e-12)
    # and the result is the same rotation applied to the whole frame
    np.testing.assert_allclose(rotate_about_line(T, p, axis, theta), M @ T, atol=1e-12)


# --- zero commands ---------------------------------------------------------------------------


@given(poses, points, poses, poses)
def test_zero_command_leaves_pose_unchanged(T, target, cup, cup_tool):
    np.testing.assert_array_equal(apply_twist(T, np.zeros(6), 0.02), T)
    np.testing.assert_array_equal(fixture_step(T, target, np.zeros(3)), T[:3, 3])
    np.testing.assert_allclose(rotate_about_line(T, target, [0, 0, 1], 0.0), T, atol=1e-15)
    np.testing.assert_allclose(pour_phase1(T, cup, cup_tool, 0.0), T, atol=1e-15)
    np.testing.assert_allclose(pour_phase2(T, cup, cup, cup_tool, 0.0), T, atol=1e-12)


# --- the wiping ROI ---------------------------------------------------------------------------

sizes = st.floats(0.1, 1.5, allow_nan=False)
skews = st.floats(-0.5, 0.5, allow_nan=False)
unit_interval = st.floats(0.0, 1.0, allow_nan=False)


@st.composite
def rois(draw):
    """A rectangle or parallelogram w × h (skewed by k·w) placed anywhere, at any angle."""
    W = draw(poses)
    w, h, k = draw(sizes), draw(sizes), draw(skews)
    local = ([0, 0, 0], [w, 0, 0], [k * w, h, 0])
    return np.array([transform_point(W, p) for p in local])


@given(rois(), unit_interval, unit_interval, small, st.lists(steps, min_size=1, max_size=25), rotations)
def test_correct_roi_stays_on_plane_and_inside(roi, a0, b0, off, commands, R):
    p1, n = plane_from_points(*roi)
    u, v = roi[1] - roi[0], roi[2] - roi[0]
    now = make_pose(R, p1 + a0 * u + b0 * v + off * n)  # inside, possibly off the plane
    for d in commands:
        cmd = now.copy()
        cmd[:3, 3] += d
        now = correct_roi(now, cmd, roi)
        assert is_rigid(now)
        assert abs(float((now[:3, 3] - p1) @ n)) <= 1e-9
        a, b = roi_coordinates(roi, now)
        assert -1e-9 <= a <= 1 + 1e-9 and -1e-9 <= b <= 1 + 1e-9
        # a command that stays inside the ROI is followed exactly (projected on the plane)
        ca, cb = roi_coordinates(roi, cmd)
        if 0 <= ca <= 1 and 0 <= cb <= 1:
            np.testing.assert_allclose(now[:3, 3], project_point_on_plane(cmd, p1, n), atol=1e-9)


@given(rois(), points)
def test_roi_distance_point_in_roi(roi, q):
    x = roi_distance_point(roi, q)
    p1, n = plane_from_points(*roi)
    assert abs(float((x - p1) @ n)) <= 1e-9
    a, b = roi_coordinates(roi, x)
    assert -1e-9 <= a <= 1 + 1e-9 and -1e-9 <= b <= 1 + 1e-9


@given(points, points, directions)
def test_plane_projection_on_plane_and_along_normal(t, p1, n):
    q = project_point_on_plane(t, p1, n)
    assert abs(float((q - p1) @ n)) <= 1e-9
    assert np.linalg.norm(np.cross(t - q, n)) <= 1e-9  # moved along the normal only


# --- the virtual fixture ---------------------------------------------------------------------


@given(points, points, steps)
@example(np.array([0.09375, 0.0, 0.5]), np.array([0.0, 0.125, 0.0]),  # a CI draw: d ⟂ the line
         np.array([0.125, 0.09375, 5.29529127658734e-224]))
def test_fixture_step_never_passes_target(current, target, d):
    dist = float(np.linalg.norm(target - current))
    assume(dist > ARRIVED)  # arrived: no line to follow (the hand leaves or holds)
    u = (target - current) / dist
    # exactly perpendicular commands are toward or away only by the rounding of the dot product
    # (numpy's here, the fixture's own there): hypothesis found both signs
    assume(abs(d @ u) > 1e-12 * np.linalg.norm(d))
    out = fixture_step(current, target, d)
    if d @ u >= 0:
        assert on_segment(out, current, target)
        assert np.linalg.norm(target - out) <= dist + 1e-12
    else:
        np.testing.assert_allclose(out, current + d)  # away: passes through


@given(points, points, steps, steps)
def test_fixture_step_with_approach_never_passes_target(current, target, d, approach):
    # Whatever the approach direction, a command that pushes along it or toward the target
    # stays on the segment to the target: the hand is never pushed through the object.
    dist = float(np.linalg.norm(target - current))
    assume(dist > ARRIVED and np.linalg.norm(approach) > 1e-6)  # arrived: no line to follow
    u = (target - current) / dist
    assume(abs(d @ u) > 1e-12 * np.linalg.norm(d))  # perpendicular within rounding: see above
    out = fixture_step(current, target, d, approach=approach)
    if d @ u >= 0 or (d @ approach > 0 and dist < APPROACH_CAPTURE):
        assert on_segment(out, current, target)
    else:
        np.testing.assert_allclose(out, current + d)


@given(points, points, st.lists(steps, min_size=1, max_size=40))
@example(np.array([0.0, 0.0, 0.00390625]), np.array([0.0, 0.25, 0.0]),  # a CI draw: the first step
         [np.array([0.0, 0.25, 0.0]), np.array([0.0, 0.0, 0.25])])     # stops 61 µm short, arrived
@example(np.array([0.0, 0.25, 5e-324]), np.array([0.0, 0.0, 0.0]),     # a CI draw 5e-324 m off the
         [np.array([0.0, 0.0, 0.25])])                                # line: perpendicular, skipped
def test_fixture_sequence_stays_on_segment(start, target, commands):
    # A user who keeps pushing towards the target (any sideways part, any size) moves along
    # the segment start -> target, gets monotonically closer and stops at the target.
    assume(np.linalg.norm(target - start) > 1e-3)
    p = start
    for d in commands:
        gap = float(np.linalg.norm(target - p))
        if gap < ARRIVED:
            break  # arrived (no line to follow within ARRIVED): the next phase takes over
        along = d @ (target - p)
        if abs(along) <= 1e-12 * np.linalg.norm(d) * gap:
            continue  # perpendicular to the line within rounding: neither toward nor away
        if along < 0:
            d = -d
        new = fixture_step(p, target, d)
        assert on_segment(new, start, target, tol=1e-9)
        assert np.linalg.norm(target - new) <= gap + 1e-12
        p = new


# --- symmetric grasps ------------------------------------------------------------------------


def cylinder(F, axis_local, x):
    """(distance to the axis, height along it, radial vector) of x about the object's axis."""
    a = F[:3, :3] @ axis_local / np.linalg.norm(axis_local)
    r = x - F[:3, 3]
    h = float(r @ a)
    radial = r - h * a
    return float(np.linalg.norm(radial)), h, radial


@st.composite
def grasps_pointing_at_axis(draw):
    """A grasp (object frame, axis z) at radius r, azimuth α, height h, approaching (its z axis)
    horizontally towards the axis, with any roll about the approach."""
    r = draw(st.floats(0.02, 0.3))
    alpha, roll = draw(angle), draw(angle)
    h = draw(st.floats(-0.2, 0.3))
    radial = np.array([math.cos(alpha), math.sin(alpha), 0.0])
    z = -radial
    x0 = np.array([0.0, 0.0, 1.0])
    y0 = np.cross(z, x0)
    R = rodrigues(z, roll) @ np.column_stack([x0, y0, z])
    return make_pose(R, r * radial + [0, 0, h])


@given(poses, grasps_pointing_at_axis(), points)
def test_symmetric_grasp_properties(F, G_rel, e):
    axis_local = np.array([0.0, 0.0, 1.0])
    d_e, _, e_rad = cylinder(F, axis_local, e)
    assume(d_e > 1e-3)
    G = F @ G_rel
    out = symmetric_grasp(F, G_rel, e, axis_local)
    d0, h0, _ = cylinder(F, axis_local, G[:3, 3])
    d1, h1, radial = cylinder(F, axis_local, out[:3, 3])
    # keeps the grasp's distance to the axis and its height
    assert abs(d1 - d0) <= 1e-9 and abs(h1 - h0) <= 1e-9
    # on the hand's side: its azimuth equals the hand's (no travelling around the object)
    np.testing.assert_allclose(radial / d1, e_rad / d_e, atol=1e-9)
    # points the hand at the axis (the approach z axis is −radial)
    np.testing.assert_allclose(out[:3, 2], -radial / d1, atol=1e-9)
    # the same point as the interpolated grasp point of phase 2
    np.testing.assert_allclose(interpolated_grasp_point(F, G, e, axis_local), out[:3, 3], atol=1e-9)


@given(poses, poses, points, directions)
def test_symmetric_grasp_any_axis_keeps_grasp_relative_to_object(F, G_rel, e, axis_local):
    # For any symmetry axis the result is the predefined grasp turned about that axis: its
    # distance and height are kept, and its azimuth is the hand's.
    d_e, _, e_rad = cylinder(F, axis_local, e)
    d0, h0, _ = cylinder(F, axis_local, (F @ G_rel)[:3, 3])
    assume(d_e > 1e-3 and d0 > 1e-3)
    out = symmetric_grasp(F, G_rel, e, axis_local)
    d1, h1, radial = cylinder(F, axis_local, out[:3, 3])
    assert abs(d1 - d0) <= 1e-9 and abs(h1 - h0) <= 1e-9
    np.testing.assert_allclose(radial / d1, e_rad / d_e, atol=1e-9)


# --- pouring ---------------------------------------------------------------------------------


@given(poses, poses, poses, poses, angle)
def test_pour_phases_keep_their_pivot(F, tool_rel, cup, cup_tool, theta):
    np.testing.assert_allclose(pour_phase1(F, cup, cup_tool, theta)[:3, 3], F[:3, 3], atol=1e-12)
    out = pour_phase2(F, tool_rel, cup, cup_tool, theta)
    np.testing.assert_allclose((out @ tool_rel)[:3, 3], (F @ tool_rel)[:3, 3], atol=1e-9)


@given(poses)
def test_upright_properties(T):
    out = upright(T)
    np.testing.assert_allclose(out[:3, 2], [0, 0, 1], atol=1e-12)
    np.testing.assert_array_equal(out[:3, 3], T[:3, 3])
    assert tilt_angle(out) <= 1e-12
    np.testing.assert_allclose(upright(out), out, atol=1e-12)
