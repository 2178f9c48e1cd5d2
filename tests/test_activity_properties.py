"""Property tests (hypothesis) of the constraint functions and the runner."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st
from test_activity_support import (
    SIDE_GRASP,
    clearance,
    drawer_kb,
    drive,
    holding,
    pouring_kb,
    runner_for,
    wiping_kb,
    zero,
)

from care_kb.activity import ActivityContext, kinematic_view
from care_kb.activity.args import resolve_ref
from care_kb.activity.functions import common, pick, pour, wipe
from care_kb.activity.functions.place import tilt_from_upright
from care_kb.geometry import (
    apply_twist,
    invert,
    is_rigid,
    make_pose,
    roi_contains,
    roi_frame,
    rot_x,
    rot_z,
    signed_distance_to_plane,
    translation,
)
from care_kb.kb import CARE

POURING = pouring_kb()
WIPING = wiping_kb()
DRAWER = drawer_kb()

step = st.floats(-0.02, 0.02, allow_nan=False)
rot = st.floats(-0.1, 0.1, allow_nan=False)
command = st.tuples(step, step, step, rot, rot, rot)
commands = st.lists(command, min_size=1, max_size=25)


def commanded(current: np.ndarray, c: tuple[float, ...]) -> np.ndarray:
    return apply_twist(current, np.array(c), 1.0)


def run(runner, view, cs):
    """Step through commands; the hand goes where the runner says; skills done at once."""
    out = []
    for c in cs:
        cur = view.frame("ee")
        res = runner.step(commanded(cur, c), cur)
        for s in res.skills:
            if s.kind == "bind":
                view.bind(s.object)
            else:
                view.release()
        if res.skills:
            runner.skill_done()
        view.set_frames(res.frame)
        out.append((cur, res))
        if res.done or res.cancelled:
            break
    return out


@settings(max_examples=30, deadline=None)
@given(st.floats(-0.25, 0.25), st.floats(-0.25, 0.25), st.floats(-0.1, 0.1), commands)
def test_pick_outputs_are_rigid_and_a_zero_command_then_holds(dx, dy, dz, cs):
    bottle = POURING.pose("bottle")
    view = kinematic_view(POURING, translation(bottle[:3, 3] + [dx - 0.1, dy, 0.12 + dz]))
    runner, _ = runner_for(POURING, "pick", ("bottle", "desk", "robot_arm"), view)
    for _, res in run(runner, view, cs):
        assert is_rigid(res.frame, 1e-9)
    _assert_zero_holds(runner, view)


def _assert_zero_holds(runner, view):
    if runner.done or runner.cancelled:
        return
    drive(runner, view, zero, 1)  # settle: a phase entered by the last move applies itself
    if runner.done or runner.cancelled or runner.latched:
        return  # the autonomous segments move on their own (tested below)
    for _ in range(3):
        cur = view.frame("ee")
        res = runner.step(cur.copy(), cur)
        if res.skills:
            return
        assert np.allclose(res.frame, cur, atol=1e-9), f"phase {res.phase} moved under a zero command"
        view.set_frames(res.frame)


@settings(max_examples=30, deadline=None)
@given(st.floats(-0.1, 0.1), st.floats(-0.3, 0.3), st.floats(0.0, 0.3), st.floats(-1.5, 1.5), commands)
def test_pour_outputs_are_rigid_and_a_zero_command_holds(x, y, z, tilt, cs):
    F = make_pose(rot_x(tilt), [0.62 + x, 0.15 + y, 0.78 + z])
    view = holding(POURING, "bottle", F)
    runner, _ = runner_for(POURING, "pour", ("bottle", "bowl", "water", "robot_arm"), view)
    for _, res in run(runner, view, cs):
        assert is_rigid(res.frame, 1e-9)
    _assert_zero_holds(runner, view)


@settings(max_examples=25, deadline=None)
@given(st.floats(-1.5, 3.0), st.floats(-math.pi, math.pi))
def test_return_upright_moves_under_a_zero_command_and_stops_upright(tilt, yaw):
    R = rot_z(yaw) @ rot_x(tilt)
    if R[2, 2] > -0.01:  # phase 3 needs the bottle past horizontal
        R = rot_z(yaw) @ rot_x(2.0)
    F = make_pose(R, np.array([0.62, 0.15, 0.90]) - 0.24 * R[:, 2])  # the rim over the bowl
    view = holding(POURING, "bottle", F)
    hand = view.frame("ee")[:3, 3].copy()
    runner, _ = runner_for(POURING, "pour", ("bottle", "bowl", "water", "robot_arm"), view)
    results = drive(runner, view, zero, 200)
    assert results[-1].done and all(r.phase == 3 for r in results)
    assert tilt_from_upright(view.pose("bottle"), np.array([0.0, 0.0, 1.0]))[0] <= pour.UPRIGHT_TOLERANCE
    assert np.allclose(view.frame("ee")[:3, 3], hand, atol=1e-9)  # turned about the hand
    yaw_after = math.atan2(view.pose("bottle")[1, 0], view.pose("bottle")[0, 0])
    assert math.isfinite(yaw_after)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.05, 0.65), st.floats(0.05, 1.15), st.floats(-math.pi, math.pi))
def test_lift_moves_under_a_zero_command_and_stops_at_its_end(x, y, yaw):
    F = make_pose(rot_z(yaw), [0.3 + x, -0.6 + y, 0.72])  # anywhere on the desk top
    view = kinematic_view(POURING, F @ SIDE_GRASP)
    view.set_pose("bottle", F)
    runner, _ = runner_for(POURING, "pick", ("bottle", "desk", "robot_arm"), view)
    results = drive(runner, view, zero, 100)
    assert results[-1].done
    heights = [r.frame[2, 3] for r in results]
    assert heights == sorted(heights)  # up only
    assert abs(view.pose("bottle")[2, 3] - (0.72 + clearance(POURING, "bottle"))) < 1e-9
    assert np.allclose(view.pose("bottle")[:2, 3], F[:2, 3])  # straight up
    cur = view.frame("ee")
    assert np.allclose(runner.step(cur, cur).frame, cur)  # done: nothing moves on its own


def _wipe_setup(a: float, b: float):
    tool_rel = WIPING.relative_pose("wiper", CARE.toolframe)
    assert tool_rel is not None
    roi_local = WIPING.roi("window")
    assert roi_local is not None
    W = WIPING.pose("window")
    roi = (W[:3, :3] @ roi_local.T).T + W[:3, 3]
    p = roi[0] + a * (roi[1] - roi[0]) + b * (roi[2] - roi[0])
    F = translation(p - tool_rel[:3, 3])
    view = holding(WIPING, "wiper", F, WIPING.grasps("wiper")[0].frame)
    return view, roi, tool_rel


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0), commands)
# a turn about the vertical, then zero commands: the alignment must not turn it back on its own
@example(0.0, 0.0, [(0.0, 0.0, 0.0, 0.0, 0.0, 0.0625)])
def test_wiping_toolframe_stays_on_the_plane_and_inside_the_roi(a, b, cs):
    view, roi, tool_rel = _wipe_setup(a, b)
    runner, _ = runner_for(WIPING, "wipe", ("wiper", "window", "robot_arm"), view)
    X = invert(view.frame("ee")) @ view.pose("wiper") @ tool_rel  # the toolframe in the hand
    p1, _u, _v, n = roi_frame(roi)
    for cur, res in run(runner, view, cs):
        if res.done:
            break
        T = res.frame @ X
        if abs(signed_distance_to_plane(T[:3, 3], p1, n)) > 1e-9:
            # The only way off the plane: a command mostly away from the pane (contact broken).
            away = n if signed_distance_to_plane(cur[:3, 3], p1, n) >= 0 else -n
            assert wipe.breaks_contact(T[:3, 3] - (cur @ X)[:3, 3], away)
            return
        assert roi_contains(roi, T[:3, 3], tol=1e-9)
    _assert_zero_holds(runner, view)


@settings(max_examples=40, deadline=None)
@given(st.floats(-0.3, 0.0), st.floats(-0.25, 0.25), st.floats(-0.1, 0.1), commands)
def test_the_grasp_fixture_never_passes_its_target(dx, dy, dz, cs):
    ctx = ActivityContext(kinematic_view(POURING, np.eye(4)), POURING)
    b = {"o": "bottle"}
    args = tuple(resolve_ref(ctx, r, b) for r in ("o", "o.grasp", "o.symmetry_axis", "ee"))
    bottle = POURING.pose("bottle")
    cur = translation(bottle[:3, 3] + [-0.2 + dx, dy, 0.10 + dz])
    for c in cs:
        _, G = common.target_grasp(bottle, args[1], cur)
        out = pick.grasp_fixture(ctx, args, commanded(cur, c), cur)
        to_target = G[:3, 3] - cur[:3, 3]
        dist = float(np.linalg.norm(to_target))
        moved = out[:3, 3] - cur[:3, 3]
        if dist > 1e-12:
            assert float(moved @ to_target) / dist <= dist + 1e-12
            if float(moved @ to_target) >= 0:  # projected: on the line, not beyond the target
                assert np.linalg.norm(np.cross(moved, to_target)) <= 1e-9
        cur = make_pose(cur[:3, :3], out[:3, 3])


@settings(max_examples=30, deadline=None)
@given(commands)
def test_the_drawer_handle_never_leaves_its_rail(cs):
    D = DRAWER.pose("drawer")
    view = kinematic_view(DRAWER, D @ DRAWER.grasps("drawer")[0].frame)
    view.bind("drawer")
    runner, _ = runner_for(DRAWER, "open-drawer", ("drawer", "robot_arm"), view)
    for _, res in run(runner, view, [(c[0] * 5, c[1] * 5, c[2] * 5, *c[3:]) for c in cs]):
        assert is_rigid(res.frame, 1e-9)
        if view.held() != "drawer":
            break
        moved = invert(D) @ view.pose("drawer")
        assert np.allclose(moved[:3, :3], np.eye(3), atol=1e-9)
        assert np.allclose(moved[1:3, 3], 0.0, atol=1e-9)
        assert -1e-12 <= moved[0, 3] <= 0.30 + 1e-12
    _assert_zero_holds(runner, view)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 2 * math.pi), st.floats(0.12, 0.5), st.floats(-0.1, 0.3))
def test_a_symmetric_grasp_never_needs_the_hand_to_travel_around_the_object(azimuth, r, h):
    ctx = ActivityContext(kinematic_view(POURING, np.eye(4)), POURING)
    grasps = resolve_ref(ctx, "o.grasp", {"o": "bottle"})
    bottle = POURING.pose("bottle")
    o = bottle[:3, 3]
    hand = translation(o + np.array([r * math.cos(azimuth), r * math.sin(azimuth), h]))
    _, G = common.target_grasp(bottle, grasps, hand)
    g = G[:3, 3] - o
    e = hand[:3, 3] - o
    # Same side (azimuth) as the hand, at the grasp's radius: the hand only moves radially.
    assert abs(math.hypot(*g[:2]) - 0.10) < 1e-9
    cos = float(g[:2] @ e[:2]) / (math.hypot(*g[:2]) * math.hypot(*e[:2]))
    assert cos > 1 - 1e-9
    horizontal = math.hypot(*(G[:2, 3] - hand[:2, 3]))
    assert abs(horizontal - (r - 0.10)) < 1e-9
    # ...and it points at the axis.
    approach = G[:3, 2]
    assert float(approach[:2] @ (-e[:2])) / math.hypot(*e[:2]) > 1 - 1e-9
