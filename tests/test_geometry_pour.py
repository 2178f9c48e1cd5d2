"""Pouring geometry (thesis 4.5.2, (38)–(41) corrected, docs/thesis-corrections.md) on hand-checked cases."""

import math

import numpy as np
import pytest

from care_kb.geometry import (
    axis_angle_pose,
    invert,
    is_rigid,
    make_pose,
    pour_axis,
    pour_phase1,
    pour_phase2,
    rodrigues,
    rot_x,
    rot_y,
    rot_z,
    rotate_about_line,
    tilt_angle,
    translation,
    upright,
)

CUP = np.eye(4)  # cup frame f_c at the origin
CUP_TOOL = translation([0, 0, 0.1])  # cup toolframe t_c: the rim centre, 10 cm up


def test_pour_axis_bottle_left_of_cup():
    # Bottle frame f_b at (−0.2, 0, 0.1), to the left (−x) of the cup.
    # l1 = t_c − f_c = (0, 0, 0.1); l2 = t_c − f_b = (0.2, 0, 0);
    # r = l1 × l2 = (0·0 − 0.1·0, 0.1·0.2 − 0·0, 0·0 − 0·0.2) = (0, 0.02, 0) -> r̂ = +y.
    r = pour_axis(translation([-0.2, 0, 0.1]), CUP, CUP_TOOL)
    np.testing.assert_allclose(r, [0, 1, 0])
    # A positive turn about +y tips the bottle's top (z) towards +x, the cup:
    # Ry(θ)·z = (sin θ, 0, cos θ).
    assert (rodrigues(r, 0.3) @ [0, 0, 1])[0] > 0
    # Bottle on the right, (0.2, 0, 0.1): l2 = (−0.2, 0, 0), r = (0, −0.02, 0) -> −y, and a
    # positive turn again tips it towards the cup (−x).
    r = pour_axis([0.2, 0, 0.1], CUP, CUP_TOOL)
    np.testing.assert_allclose(r, [0, -1, 0])
    assert (rodrigues(r, 0.3) @ [0, 0, 1])[0] < 0
    # Bottle higher up on the left, (−0.2, 0, 0.3): l2 = (0.2, 0, −0.2), r = (0, 0.02, 0) -> +y.
    np.testing.assert_allclose(pour_axis([-0.2, 0, 0.3], CUP, CUP_TOOL), [0, 1, 0])


def test_pour_axis_degenerate_fallback():
    # Bottle straight above the cup on its axis: l1 ∥ l2, no plane. Default fallback: world x
    # made ⟂ l1 = +x.
    np.testing.assert_allclose(pour_axis([0, 0, 0.4], CUP, CUP_TOOL), [1, 0, 0])
    # An explicit fallback (0, 1, 1) made ⟂ l1 = z: (0, 1, 0).
    np.testing.assert_allclose(pour_axis([0, 0, 0.4], CUP, CUP_TOOL, fallback=[0, 1, 1]), [0, 1, 0])
    # A fallback ∥ l1 is useless: the default again.
    np.testing.assert_allclose(pour_axis([0, 0, 0.4], CUP, CUP_TOOL, fallback=[0, 0, 1]), [1, 0, 0])
    # Bottle frame at the cup's toolframe: l2 = 0 -> fallback.
    np.testing.assert_allclose(pour_axis(CUP_TOOL, CUP, CUP_TOOL), [1, 0, 0])
    # Cup frame = cup toolframe (bad data): l1 taken as world up; bottle on the left -> +y.
    np.testing.assert_allclose(pour_axis([-0.2, 0, 0.1], CUP_TOOL, CUP_TOOL), [0, 1, 0])


def test_pour_phase1_about_bottle_frame():
    # Bottle upright at (−0.2, 0, 0.1), tilted 0.3 about the line through its frame along +y:
    # the frame origin stays, its z axis becomes (sin 0.3, 0, cos 0.3).
    F = translation([-0.2, 0, 0.1])
    out = pour_phase1(F, CUP, CUP_TOOL, 0.3)
    np.testing.assert_allclose(out[:3, 3], [-0.2, 0, 0.1])
    np.testing.assert_allclose(out[:3, 2], [math.sin(0.3), 0, math.cos(0.3)], atol=1e-15)
    assert tilt_angle(out) == pytest.approx(0.3)
    # A yawed bottle (Rz(90°)): the axis is still world +y (a world line), so the top still
    # tips towards the cup. The printed (39) f_b·m(θ, r) would turn about the bottle's local y
    # = world −x, tipping it sideways (z -> (0, sin θ, cos θ)), not towards the cup.
    F = make_pose(rot_z(math.pi / 2), [-0.2, 0, 0.1])
    out = pour_phase1(F, CUP, CUP_TOOL, 0.3)
    np.testing.assert_allclose(out[:3, 2], [math.sin(0.3), 0, math.cos(0.3)], atol=1e-15)
    printed = F @ axis_angle_pose([0, 1, 0], 0.3)
    np.testing.assert_allclose(printed[:3, 2], [0, math.sin(0.3), math.cos(0.3)], atol=1e-15)


def test_pour_phase2_about_bottle_toolframe():
    # Bottle frame at (−0.2, 0, 0.1) already tilted 0.5 about +y; its rim (toolframe) is
    # 0.25 m up its z axis: t̄_b = Trans(0, 0, 0.25), so
    # t_b = (−0.2 + 0.25·sin 0.5, 0, 0.1 + 0.25·cos 0.5) = (−0.0801, 0, 0.3194).
    # l2 = t_c − t_b = (0.0801, 0, −0.2194); r' = l1 × l2 = (0, 0.1·0.0801, 0) -> +y.
    tool_rel = translation([0, 0, 0.25])
    F = make_pose(rot_y(0.5), [-0.2, 0, 0.1])
    rim = np.array([-0.2 + 0.25 * math.sin(0.5), 0, 0.1 + 0.25 * math.cos(0.5)])
    np.testing.assert_allclose((F @ tool_rel)[:3, 3], rim)
    np.testing.assert_allclose(pour_axis(F @ tool_rel, CUP, CUP_TOOL), [0, 1, 0])
    out = pour_phase2(F, tool_rel, CUP, CUP_TOOL, 0.2)
    # The rim stays where it is; the bottle is now tilted 0.7; (41) f'_b = t'_b·t̄_b⁻¹ puts
    # the base at rim − Ry(0.7)·(0, 0, 0.25).
    np.testing.assert_allclose((out @ tool_rel)[:3, 3], rim, atol=1e-15)
    np.testing.assert_allclose(out[:3, :3], rot_y(0.7), atol=1e-15)
    np.testing.assert_allclose(
        out[:3, 3], rim - 0.25 * np.array([math.sin(0.7), 0, math.cos(0.7)]), atol=1e-15
    )
    # Same as rotating the bottle frame itself about the world line through the rim.
    np.testing.assert_allclose(out, rotate_about_line(F, rim, [0, 1, 0], 0.2), atol=1e-15)
    np.testing.assert_allclose(
        out, (rotate_about_line(F @ tool_rel, rim, [0, 1, 0], 0.2) @ invert(tool_rel)), atol=1e-15
    )
    # Phase 1 by the same angle would have moved the rim.
    assert np.linalg.norm((pour_phase1(F, CUP, CUP_TOOL, 0.2) @ tool_rel)[:3, 3] - rim) > 0.04


def test_pour_degenerate_uses_current_tilt_axis():
    # Rim straight above the cup axis while the bottle is tilted 0.5 about +y: the plane of
    # t_b, f_c, t_c is undefined, so the tilt continues about the bottle's current tilt axis
    # up × z_b = (0, 0, 1) × (sin 0.5, 0, cos 0.5) = (0, sin 0.5, 0) -> +y.
    tool_rel = translation([0, 0, 0.25])
    R = rot_y(0.5)
    F = make_pose(R, np.array([0, 0, 0.3]) - R @ [0, 0, 0.25])  # rim at (0, 0, 0.3)
    out = pour_phase2(F, tool_rel, CUP, CUP_TOOL, 0.1)
    np.testing.assert_allclose(out[:3, :3], rot_y(0.6), atol=1e-15)
    np.testing.assert_allclose((out @ tool_rel)[:3, 3], [0, 0, 0.3], atol=1e-15)


def test_tilt_angle_by_hand():
    assert tilt_angle(np.eye(4)) == 0.0
    assert tilt_angle(make_pose(rot_y(0.4), [1, 2, 3])) == pytest.approx(0.4)
    assert tilt_angle(make_pose(rot_x(-0.4) @ rot_z(1.0), [0, 0, 0])) == pytest.approx(0.4)
    assert tilt_angle(make_pose(rot_x(math.pi), [0, 0, 0])) == pytest.approx(math.pi)
    assert tilt_angle(make_pose(rot_z(2.0), [0, 0, 0])) == pytest.approx(0.0)


def test_upright_keeps_position_and_yaw():
    # Heading 0.7, then tilted 1.0 about the horizontal axis h = (cos 0.2, sin 0.2, 0):
    # upright undoes exactly the tilt: Rz(0.7), same position.
    h = [math.cos(0.2), math.sin(0.2), 0.0]
    T = make_pose(rodrigues(h, 1.0) @ rot_z(0.7), [0.3, -0.1, 0.9])
    out = upright(T)
    np.testing.assert_allclose(out[:3, :3], rot_z(0.7), atol=1e-12)
    np.testing.assert_allclose(out[:3, 3], [0.3, -0.1, 0.9])
    assert is_rigid(out)
    # Already upright: unchanged.
    np.testing.assert_allclose(
        upright(make_pose(rot_z(-2.0), [1, 1, 1])), make_pose(rot_z(-2.0), [1, 1, 1]), atol=1e-15
    )
    # Upside down, Rx(π): turned about its own x axis (1, 0, 0) -> the identity.
    np.testing.assert_allclose(upright(make_pose(rot_x(math.pi), [0, 0, 0])), np.eye(4), atol=1e-15)
    # The thesis resets the rotation to the identity: that would lose the heading 0.7.
    assert not np.allclose(out[:3, :3], np.eye(3))
