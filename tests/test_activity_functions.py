"""Every constraint function on a hand-checked case; arg resolution; the registry is complete."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from rdflib import Graph, Literal
from test_activity_support import (
    SIDE_GRASP,
    clearance,
    drawer_kb,
    holding,
    pouring_kb,
    runner_for,
    wiping_kb,
)

from care_kb.activity import REGISTRY, ActivityContext, Skill, all_activities, kinematic_view
from care_kb.activity.args import (
    DistancePointArg,
    FrameArg,
    GraspSetArg,
    NumberArg,
    ObjectArg,
    RobotFrameArg,
    RoiArg,
    UprightArg,
    VectorArg,
    bind_parameters,
    domain_parameters,
    resolve_ref,
)
from care_kb.activity.executor import apply_range
from care_kb.activity.functions import common, opening, pick, place, pour, wipe
from care_kb.errors import UserError
from care_kb.geometry import (
    invert,
    make_pose,
    rodrigues,
    rot_x,
    rot_y,
    rot_z,
    rotation_angle,
    tilt_angle,
    translation,
)
from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.namespaces import PREFIXES
from care_kb.symbolic.types import GroundAction

PICK = {"o": "bottle", "s": "desk", "m": "robot_arm"}
POUR = {"src": "bottle", "goal": "bowl", "l": "water", "m": "robot_arm"}


@pytest.fixture()
def kb() -> KnowledgeBase:
    return pouring_kb()


def ctx_at(kb: KnowledgeBase, ee: np.ndarray) -> ActivityContext:
    return ActivityContext(kinematic_view(kb, ee), kb)


def refs(ctx: ActivityContext, bindings: dict[str, str], *names: str) -> tuple:
    return tuple(resolve_ref(ctx, n, bindings) for n in names)


# ------------------------------------------------------------------ registry and args
def test_every_function_the_odb_names_is_registered_with_its_kind():
    kb = KnowledgeBase()
    named = {(c.type, c.function) for a in all_activities(kb) for p in a.phases for c in p.constraints}
    assert named
    missing = sorted(f"{k.value}:{f}" for k, f in named if not REGISTRY.has(k, f))
    assert not missing


def test_bind_parameters_from_the_domain():
    assert domain_parameters()["pour"] == ("src", "goal", "l", "m")
    ga = GroundAction("pick", ("bottle", "desk", "robot_arm"))
    assert bind_parameters(ga) == PICK
    assert bind_parameters(ga, ["?x", "?y", "?z"]) == {"x": "bottle", "y": "desk", "z": "robot_arm"}
    with pytest.raises(UserError):
        bind_parameters(GroundAction("pick", ("bottle",)))
    with pytest.raises(UserError):
        bind_parameters(GroundAction("juggle", ()))


def test_references_resolve_to_typed_values(kb):
    ctx = ctx_at(kb, np.eye(4))
    o, grasp, axis, tool, dp, clear, up, ee = refs(
        ctx,
        PICK,
        "o",
        "o.grasp",
        "o.symmetry_axis",
        "o.toolframe",
        "s.distance_point",
        "o.place_clearance",
        "o.upright",
        "ee",
    )
    assert isinstance(o, ObjectArg) and o.name == "bottle"
    assert isinstance(grasp, GraspSetArg) and len(grasp.grasps) == 1 and grasp.axis is not None
    assert isinstance(axis, VectorArg) and np.allclose(axis.local, [0, 0, 1])
    assert isinstance(tool, FrameArg) and np.allclose(tool.world(ctx)[:3, 3], [0.55, -0.15, 0.96])
    assert isinstance(dp, DistancePointArg) and dp.kind == "roi"
    assert isinstance(clear, NumberArg) and clear.value == pytest.approx(clearance(kb, "bottle"))
    assert isinstance(up, UprightArg) and np.allclose(up.up_local, [0, 0, 1])
    assert isinstance(ee, RobotFrameArg)
    (radius, pf) = refs(ctx, POUR, "goal.radius", "goal.pouring_frame")
    assert radius.value == pytest.approx(0.08)
    assert np.allclose(pf.world(ctx)[:3, 3], [0.62, 0.15, 0.86])
    with pytest.raises(UserError):
        resolve_ref(ctx, "q.grasp", PICK)
    with pytest.raises(UserError):
        resolve_ref(ctx, "s.hinge_axis", PICK)
    wiper_kb = wiping_kb()
    (none,) = refs(ctx_at(wiper_kb, np.eye(4)), {"o": "wiper"}, "o.symmetry_axis")
    assert none is None
    (roi,) = refs(ctx_at(wiper_kb, np.eye(4)), {"s": "window"}, "s.roi")
    assert isinstance(roi, RoiArg) and np.allclose(
        roi.world(ctx_at(wiper_kb, np.eye(4)))[0], [0.71, -0.06, 0.76]
    )


def test_class_data_is_read_once(kb):
    ctx = ctx_at(kb, np.eye(4))
    (before,) = refs(ctx, PICK, "o.place_clearance")
    with kb.transaction(validate=False) as g:  # the class changes after the activity started
        g.add((CARE.Bottle, CARE.placeClearance, Literal(0.5)))
    assert kb.number("bottle", CARE.placeClearance) == pytest.approx(0.5)
    (after,) = refs(ctx, PICK, "o.place_clearance")
    assert before.value == after.value != pytest.approx(0.5)  # cached at the start
    (fresh,) = refs(ctx_at(kb, np.eye(4)), PICK, "o.place_clearance")
    assert fresh.value == pytest.approx(0.5)  # a new activity reads it again


# ------------------------------------------------------------------ distances
def test_distance_to_the_desk_is_the_height_above_its_top(kb):
    ctx = ctx_at(kb, np.eye(4))
    args = refs(ctx, PICK, "o", "s.distance_point")
    assert common.distance(ctx, args) == pytest.approx(0.0)
    ctx.world.set_pose("bottle", translation([0.55, -0.15, 0.77]))  # type: ignore[attr-defined]
    assert common.distance(ctx, args) == pytest.approx(0.05)
    assert common.distance(ctx, args[::-1]) == pytest.approx(0.05)


def test_distance_to_the_centre_and_to_the_grasp(kb):
    ctx = ctx_at(kb, translation([0.15, -0.15, 0.84]))
    # Bottle centre: 0.12 m above its base at (0.55, -0.15, 0.72).
    assert common.distance(ctx, refs(ctx, PICK, "ee", "o.distance_point")) == pytest.approx(0.40)
    # The grasp turned toward the hand: 0.10 m from the axis at 0.82 m, on the hand's side.
    d = common.distance(ctx, refs(ctx, PICK, "ee", "o.grasp"))
    assert d == pytest.approx(math.hypot(0.30, 0.02))


def test_finger_distance_is_zero_at_the_grasp_and_grows_with_the_offset(kb):
    G = kb.pose("bottle") @ SIDE_GRASP
    args_names = ("o", "o.grasp", "thumb", "forefinger")
    ctx = ctx_at(kb, G)
    assert common.finger_distance(ctx, refs(ctx, PICK, *args_names)) == pytest.approx(0.0, abs=1e-12)
    back = G @ translation([0, 0, -0.02])  # 2 cm back along the approach
    ctx = ctx_at(kb, back)
    assert common.finger_distance(ctx, refs(ctx, PICK, *args_names)) == pytest.approx(0.02)


# ------------------------------------------------------------------------ pick
def test_align_grasp_points_the_hand_at_the_bottle_from_its_side(kb):
    ctx = ctx_at(kb, np.eye(4))
    args = refs(ctx, PICK, "o", "o.grasp", "o.symmetry_axis", "ee")
    cmd = translation([0.55, 0.15, 0.80])  # on +y of the bottle
    out = pick.align_grasp(ctx, args, cmd, cmd)
    assert np.allclose(out[:3, 3], cmd[:3, 3])  # (17): position untouched
    assert np.allclose(out[:3, 2], [0, -1, 0], atol=1e-12)  # approach toward the axis
    # An asymmetric object keeps the predefined grasp's rotation.
    wkb = wiping_kb()
    wctx = ctx_at(wkb, np.eye(4))
    wargs = refs(wctx, {"o": "wiper"}, "o", "o.grasp", "o.symmetry_axis", "ee")
    out = pick.align_grasp(wctx, wargs, cmd, cmd)
    assert rotation_angle(out, wkb.pose("wiper") @ wkb.grasps("wiper")[0].frame) == pytest.approx(
        0.0, abs=1e-9
    )


def test_grasp_fixture_projects_clamps_and_lets_go(kb):
    ctx = ctx_at(kb, np.eye(4))
    args = refs(ctx, PICK, "o", "o.grasp", "o.symmetry_axis", "ee")
    cur = translation([0.35, -0.15, 0.82])  # target: (0.45, -0.15, 0.82)
    diagonal = translation([0.36, -0.14, 0.83])
    assert np.allclose(pick.grasp_fixture(ctx, args, diagonal, cur)[:3, 3], [0.36, -0.15, 0.82])
    past = translation([0.60, -0.15, 0.82])
    assert np.allclose(pick.grasp_fixture(ctx, args, past, cur)[:3, 3], [0.45, -0.15, 0.82])
    away = translation([0.30, -0.10, 0.85])
    assert np.allclose(pick.grasp_fixture(ctx, args, away, cur)[:3, 3], [0.30, -0.10, 0.85])


def test_lift_raises_by_steps_and_stops_at_the_clearance(kb):
    view = holding(kb, "bottle", kb.pose("bottle"))
    ctx = ActivityContext(view, kb)
    args = refs(ctx, PICK, "o", "s.distance_point", "o.place_clearance")
    cur = view.frame("ee")
    out = pick.lift(ctx, args, cur, cur)
    assert out[2, 3] == pytest.approx(cur[2, 3] + pick.LIFT_STEP)
    c = clearance(kb, "bottle")
    view.set_frames(_lifted(cur, c - 0.002))
    out = pick.lift(ctx, args, view.frame("ee"), view.frame("ee"))
    assert out[2, 3] == pytest.approx(cur[2, 3] + c)
    assert not pick.lift.finished(ctx, args, view.frame("ee"))  # type: ignore[attr-defined]
    view.set_frames(_lifted(cur, c))
    assert pick.lift.finished(ctx, args, view.frame("ee"))  # type: ignore[attr-defined]


def _lifted(T: np.ndarray, dz: float) -> np.ndarray:
    out = T.copy()
    out[2, 3] += dz
    return out


def test_bind_and_release_name_the_object(kb):
    view = holding(kb, "bottle", kb.pose("bottle"))
    ctx = ActivityContext(view, kb)
    assert pick.bind(ctx, refs(ctx, PICK, "o")) == [Skill("bind", "bottle")]
    assert place.release(ctx, ()) == [Skill("release", "bottle")]


def test_keep_upright_rights_the_held_object_keeping_its_heading(kb):
    F = make_pose(rot_z(0.7) @ rot_x(0.3), [0.5, 0.0, 0.9])
    view = holding(kb, "bottle", F)
    ctx = ActivityContext(view, kb)
    args = refs(ctx, PICK, "o", "o.upright")
    cur = view.frame("ee")
    out = place.keep_upright(ctx, args, cur, cur)
    new_F = out @ invert(cur) @ F
    assert tilt_angle(new_F) == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(new_F[:3, 3], F[:3, 3])


# ------------------------------------------------------------------------ pour
def _pour_ctx(kb: KnowledgeBase, F: np.ndarray) -> tuple[ActivityContext, tuple]:
    ctx = ActivityContext(holding(kb, "bottle", F), kb)
    return ctx, refs(ctx, POUR, "src", "src.toolframe", "goal", "goal.toolframe")


def test_pour_angle_scales_the_command_toward_the_target():
    F = translation([0.0, 0.0, 0.0])
    Tc = translation([1.0, 0.0, 0.07])
    cur = translation([0.0, 0.0, 0.1])
    cmd = translation([0.01, 0.02, 0.1])  # 1 cm toward, 2 cm sideways
    assert pour.pour_angle(cmd, cur, F, Tc, np.array([0, 1, 0])) == pytest.approx(pour.POUR_GAIN * 0.01)
    turned = make_pose(rot_y(0.1), [0.0, 0.0, 0.1])  # a rotation command about the axis adds
    assert pour.pour_angle(turned, cur, F, Tc, np.array([0, 1, 0])) == pytest.approx(0.1)


def test_pour_phase1_tilts_about_the_bottle_frame_toward_the_bowl(kb):
    F = translation([0.62, -0.10, 0.80])  # beside the bowl on -y
    ctx, args = _pour_ctx(kb, F)
    cur = ctx.frame("ee")
    cmd = cur @ translation([0, 0, 0])
    cmd[1, 3] += 0.01  # 1 cm toward the bowl
    out = pour.pour_rotate_frame(ctx, args, cmd, cur)
    new_F = out @ invert(cur) @ F
    assert np.allclose(new_F[:3, 3], F[:3, 3])  # about the bottle frame
    assert tilt_angle(new_F) == pytest.approx(pour.POUR_GAIN * 0.01)
    assert new_F[1, 2] > 0  # the top tips toward the bowl (+y)


def test_pour_phase2_keeps_the_rim_fixed(kb):
    R = rot_x(-0.5)  # tipped toward +y
    rim = np.array([0.62, 0.12, 0.95])
    F = make_pose(R, rim - 0.24 * R[:, 2])
    ctx, args = _pour_ctx(kb, F)
    cur = ctx.frame("ee")
    cmd = cur.copy()
    cmd[1, 3] += 0.01
    out = pour.pour_rotate_toolframe(ctx, args, cmd, cur)
    new_F = out @ invert(cur) @ F
    assert np.allclose((new_F @ translation([0, 0, 0.24]))[:3, 3], rim)
    assert tilt_angle(new_F) == pytest.approx(0.5 + pour.POUR_GAIN * 0.01)


def test_above_and_frame_above_toolframe(kb):
    ctx, _ = _pour_ctx(kb, translation([0.62, 0.10, 0.80]))
    tool, goal_tool, radius = refs(ctx, POUR, "src.toolframe", "goal.toolframe", "goal.radius")
    # The rim at (0.62, 0.10, 1.04): 5 cm from the bowl's axis (radius 8 cm), 0.97 m above its rim.
    assert pour.above(ctx, (tool, goal_tool, radius)) == pytest.approx(-0.03)
    assert pour.frame_above_toolframe(ctx, refs(ctx, POUR, "src", "src.toolframe")) == pytest.approx(-0.24)
    ctx, _ = _pour_ctx(kb, make_pose(rot_x(2.0), [0.62, 0.0, 1.0]))
    assert pour.frame_above_toolframe(ctx, refs(ctx, POUR, "src", "src.toolframe")) == pytest.approx(
        -0.24 * math.cos(2.0)
    )


def test_return_upright_turns_back_by_steps_about_the_hand(kb):
    F = make_pose(rot_z(0.4) @ rot_x(2.0), [0.62, 0.0, 1.0])
    ctx, _ = _pour_ctx(kb, F)
    args = refs(ctx, POUR, "src", "src.upright")
    cur = ctx.frame("ee")
    out = pour.return_upright(ctx, args, cur, cur)
    new_F = out @ invert(cur) @ F
    assert tilt_angle(new_F) == pytest.approx(2.0 - pour.RETURN_STEP)
    assert np.allclose(out[:3, 3], cur[:3, 3])  # the hand stays where it is, only turns
    assert not np.allclose(new_F[:3, 3], F[:3, 3])
    assert not pour.return_upright.finished(ctx, args, cur)  # type: ignore[attr-defined]


# ------------------------------------------------------------------------ wipe
def _wipe_ctx(tool_point: np.ndarray) -> tuple[ActivityContext, tuple]:
    kb = wiping_kb()
    tool_rel = kb.relative_pose("wiper", CARE.toolframe)
    assert tool_rel is not None
    # The wiper level, its x axis (its toolframe's z, the contact normal) pointing at the
    # window (+x); held at its only grasp, on the robot's side of the pane.
    F = translation(tool_point - tool_rel[:3, 3])
    view = holding(kb, "wiper", F, kb.grasps("wiper")[0].frame)
    ctx = ActivityContext(view, kb)
    return ctx, refs(ctx, {"t": "wiper", "s": "window"}, "t", "t.toolframe", "s", "s.roi")


def test_correct_roi_keeps_the_toolframe_on_the_pane_and_inside():
    # Window ROI: x = 0.71, y in [-0.06, 0.46], z in [0.76, 1.18].
    ctx, args = _wipe_ctx(np.array([0.71, 0.40, 1.00]))
    tool = args[1]
    cur = ctx.frame("ee")
    cmd = cur.copy()
    cmd[:3, 3] += [0.004, 0.10, 0.05]  # into the pane, across the +y edge, up
    out = wipe.correct_roi(ctx, args, cmd, cur)
    T_new = out @ invert(cur) @ tool.world(ctx)
    assert np.allclose(T_new[:3, 3], [0.71, 0.46, 1.05])  # only the offending y clamped
    away = cur.copy()
    away[0, 3] -= 0.02  # straight back toward the robot: contact broken, passes through
    assert np.allclose(wipe.correct_roi(ctx, args, away, cur), away)


def _skewed_wipe_ctx(tool_point: np.ndarray, yaw: float) -> tuple[ActivityContext, tuple]:
    """As :func:`_wipe_ctx`, with the wiper turned ``yaw`` about the vertical (picked up at an
    angle to the window) and its toolframe at ``tool_point``."""
    kb = wiping_kb()
    tool_rel = kb.relative_pose("wiper", CARE.toolframe)
    assert tool_rel is not None
    F = make_pose(rot_z(yaw), np.zeros(3))
    F[:3, 3] = tool_point - F[:3, :3] @ tool_rel[:3, 3]
    view = holding(kb, "wiper", F, kb.grasps("wiper")[0].frame)
    ctx = ActivityContext(view, kb)
    return ctx, refs(ctx, {"t": "wiper", "s": "window"}, "t", "t.toolframe", "s", "s.roi")


def test_align_to_surface_turns_the_edge_toward_flat_about_the_edge_a_step_at_a_time():
    # The wiper picked up 30° off the window (its contact normal 30° from +x, the pane's
    # inward normal), its edge on the pane (x = 0.71). One step turns it by ALIGN_STEP about
    # the vertical, about the edge's centre: the edge stays where the user steers it (here:
    # 1 cm along the pane). Within ALIGN_STEP of flat, the step lands on flat. 5 cm in front
    # of the pane, and 3 mm, it does not turn yet (first onto the glass).
    yaw = math.radians(30.0)
    ctx, args = _skewed_wipe_ctx(np.array([0.66, 0.20, 1.00]), yaw)
    cur = ctx.frame("ee")
    assert np.array_equal(wipe.align_to_surface(ctx, args, cur, cur), cur)
    ctx, args = _skewed_wipe_ctx(np.array([0.707, 0.20, 1.00]), yaw)
    cur = ctx.frame("ee")
    assert np.array_equal(wipe.align_to_surface(ctx, args, cur, cur), cur)
    ctx, args = _skewed_wipe_ctx(np.array([0.71, 0.20, 1.00]), yaw)
    tool = args[1]
    cur = ctx.frame("ee")
    cmd = cur.copy()
    cmd[1, 3] += 0.01
    out = wipe.align_to_surface(ctx, args, cmd, cur)
    T_cmd, T_new = cmd @ invert(cur) @ tool.world(ctx), out @ invert(cur) @ tool.world(ctx)
    step = wipe.ALIGN_STEP
    assert np.allclose(T_new[:3, :3], rot_z(-step) @ T_cmd[:3, :3], atol=1e-12)
    assert np.allclose(T_new[:3, 2], [math.cos(yaw - step), math.sin(yaw - step), 0.0], atol=1e-12)
    assert np.allclose(T_new[:3, 3], T_cmd[:3, 3], atol=1e-12)  # the edge where it was steered
    assert rotation_angle(out[:3, :3], cmd[:3, :3]) == pytest.approx(step)
    ctx, args = _skewed_wipe_ctx(np.array([0.71, 0.20, 1.00]), 0.5 * step)
    cur = ctx.frame("ee")
    cmd = cur.copy()
    cmd[1, 3] += 0.01
    T_new = wipe.align_to_surface(ctx, args, cmd, cur) @ invert(cur) @ args[1].world(ctx)
    assert np.allclose(T_new[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)  # the contact normal into the pane
    # the user's motion drives the turn: none holding still, ALIGN_PER_METRE of a small motion
    ctx, args = _skewed_wipe_ctx(np.array([0.71, 0.20, 1.00]), yaw)
    cur = ctx.frame("ee")
    assert np.array_equal(wipe.align_to_surface(ctx, args, cur, cur), cur)
    cmd = cur.copy()
    cmd[1, 3] += 0.0002
    out = wipe.align_to_surface(ctx, args, cmd, cur)
    assert rotation_angle(out[:3, :3], cmd[:3, :3]) == pytest.approx(wipe.ALIGN_PER_METRE * 0.0002)
    # already flat: nothing to turn
    ctx, args = _wipe_ctx(np.array([0.71, 0.20, 1.00]))
    cur = ctx.frame("ee")
    assert np.allclose(wipe.align_to_surface(ctx, args, cur, cur), cur, atol=1e-12)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3), st.floats(0.0, math.pi),
       st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3))
def test_flat_on_is_the_least_rotation_putting_the_normal_into_the_surface(axis, angle, into):
    assume(np.linalg.norm(axis) > 1e-3 and np.linalg.norm(into) > 1e-3)
    u = np.asarray(into) / np.linalg.norm(into)
    T = make_pose(rodrigues(np.asarray(axis), angle), [0.3, -0.2, 0.9])
    out = wipe.flat_on(T, u)
    assert np.allclose(out[:3, 2], u, atol=1e-9)
    assert np.allclose(out[:3, 3], T[:3, 3])
    assert np.allclose(out[:3, :3].T @ out[:3, :3], np.eye(3), atol=1e-9)
    # the least rotation: by the angle between the normal and where it must point, no more
    turned = rotation_angle(out[:3, :3], T[:3, :3])
    assert turned == pytest.approx(math.acos(float(np.clip(T[:3, 2] @ u, -1.0, 1.0))), abs=1e-6)


# ------------------------------------------------------------------------ opening
def test_line_fixture_keeps_the_drawer_handle_on_its_rail():
    kb = drawer_kb()
    D = kb.pose("drawer")  # x axis along world -x
    view = kinematic_view(kb, D @ kb.grasps("drawer")[0].frame)
    view.bind("drawer")
    ctx = ActivityContext(view, kb)
    args = refs(ctx, {"d": "drawer"}, "d", "d.handle_closed", "d.handle_open", "ee")
    cur = view.frame("ee")
    cmd = cur.copy()
    cmd[:3, 3] += [-0.05, 0.03, 0.02]
    out = opening.line_fixture(ctx, args, cmd, cur)
    assert np.allclose(out[:3, 3], cur[:3, 3] + [-0.05, 0, 0])
    assert np.allclose(out[:3, :3], cur[:3, :3])
    far = cur.copy()
    far[0, 3] -= 1.0
    assert np.allclose(opening.line_fixture(ctx, args, far, cur)[:3, 3], cur[:3, 3] + [-0.30, 0, 0])
    push = cur.copy()
    push[0, 3] += 0.1  # it is closed: cannot go further in
    assert np.allclose(opening.line_fixture(ctx, args, push, cur)[:3, 3], cur[:3, 3])


DOOR_WORLD = """
@prefix care: <https://care-kb.org/ontology#> .
@prefix : <https://care-kb.org/world#> .
:robot_arm a care:Manipulator ; care:pose [ a care:Pose ; care:x 0.0 ; care:y 0.0 ; care:z 0.6 ] .
:door a care:Door ; care:pose [ a care:Pose ; care:x 1.0 ; care:y 0.0 ; care:z 0.0 ] ; care:open false .
"""


def door_kb() -> KnowledgeBase:
    g = Graph()
    for prefix, ns in PREFIXES.items():
        g.bind(prefix, ns)
    g.parse(data=DOOR_WORLD, format="turtle")
    return KnowledgeBase(g)


def test_circle_fixture_turns_the_knob_about_the_hinge_within_its_range():
    kb = door_kb()
    Dp = kb.pose("door")
    view = kinematic_view(kb, Dp @ kb.grasps("door")[0].frame)
    view.bind("door")
    ctx = ActivityContext(view, kb)
    args = refs(ctx, {"d": "door"}, "d", "d.hinge_point", "d.hinge_axis", "d.toolframe", "ee")
    d_args = refs(ctx, {"d": "door"}, "d")
    assert opening.door_angle(ctx, d_args) == pytest.approx(opening.ANGLE_TOL)
    cur = view.frame("ee")
    cmd = cur.copy()
    cmd[0, 3] -= 0.05  # pull toward the robot (-x): the door opens (+z turn)
    out = opening.circle_fixture(ctx, args, cmd, cur)
    knob = Dp @ kb.relative_pose("door", CARE.toolframe)
    r = math.hypot(knob[0, 3] - 1.0, knob[1, 3])
    new_knob = out @ invert(cur) @ knob
    assert math.hypot(new_knob[0, 3] - 1.0, new_knob[1, 3]) == pytest.approx(r)
    assert new_knob[2, 3] == pytest.approx(knob[2, 3])
    view.set_frames(out)
    angle = opening.opening_angle(ctx, d_args[0])
    assert 0.0 < angle < 0.1
    closing = view.frame("ee")
    closing[0, 3] += 0.5  # push hard: stops at closed
    out = opening.circle_fixture(ctx, args, closing, view.frame("ee"))
    view.set_frames(out)
    assert opening.opening_angle(ctx, d_args[0]) == pytest.approx(0.0, abs=1e-12)


# ------------------------------------------------------------------------ ranges
def test_apply_range_takes_only_the_listed_axes():
    cmd = make_pose(rot_z(0.3), [1.0, 2.0, 3.0])
    con = make_pose(rot_x(0.5), [4.0, 5.0, 6.0])
    out = apply_range(cmd, con, (0, 2))
    assert np.allclose(out[:3, 3], [4.0, 2.0, 6.0]) and np.allclose(out[:3, :3], cmd[:3, :3])
    out = apply_range(cmd, con, (3, 4, 5))
    assert np.allclose(out[:3, 3], cmd[:3, 3]) and np.allclose(out[:3, :3], con[:3, :3])
    # A single rotation axis: the rotation about world z from the constrained frame only.
    con = make_pose(rot_z(0.9) @ rot_z(0.3), [0, 0, 0])
    out = apply_range(cmd, con, (5,))
    assert np.allclose(out[:3, :3], rot_z(1.2))
    assert np.allclose(apply_range(cmd, con, ()), cmd)


def test_runner_binds_its_args_at_the_start(kb):
    view = kinematic_view(kb, np.eye(4))
    runner, _ = runner_for(kb, "pick", ("bottle", "desk", "robot_arm"), view)
    assert runner.phase_count == 3 and runner.phase == 0


def test_clear_of_raises_a_tilted_base_above_the_support_hand_checked():
    # a bottle of radius 3.5 cm tilted 60°: its base circle's lowest point is r·sin 60° below
    # its origin; with the origin 5 mm above the desk it would be 25 mm under it
    F = make_pose(rot_x(math.radians(60.0)), [0.6, 0.0, 0.725])
    out = pour.clear_of(F, 0.72, 0.035)
    lowest = out[2, 3] - 0.035 * math.sin(math.radians(60.0))
    assert lowest == pytest.approx(0.72 + pour.BASE_CLEARANCE)
    assert np.allclose(out[:3, :3], F[:3, :3]) and np.allclose(out[:2, 3], F[:2, 3])
    high = make_pose(rot_x(math.radians(60.0)), [0.6, 0.0, 0.9])
    assert np.array_equal(pour.clear_of(high, 0.72, 0.035), high)  # clear already: unchanged
