"""Open and close (thesis 4.5.4, Figs. 29–31): a drawer's line fixture, a door's circle.

Both run while the articulated object is bound to the hand (the grasp action came first): the
commanded motion of the handle is projected on its path — the segment between the handle's
closed and open frames, or the knob's circle about the hinge — and never leaves it (for a
bound object, moving off the rail is impossible, so commands are projected, not passed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from care_kb.activity.args import FrameArg, NumberArg, ObjectArg, VectorArg
from care_kb.activity.context import ActivityContext
from care_kb.activity.registry import REGISTRY
from care_kb.geometry import door_circle, invert, make_pose, project_point_on_segment, rotate_about_line
from care_kb.kb import CARE

Array = np.ndarray

#: Angles within this of a limit count as at it (rad): the door's fixture stops exactly there.
ANGLE_TOL = 1e-3


@REGISTRY.geometric("line_fixture")
def line_fixture(ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array) -> Array:
    """The handle (where ``handle_closed`` puts it in the drawer's frame) moved to the point of
    the segment start → end closest to where the command would take it; the drawer's
    orientation is kept (a prismatic joint). Never passes either end."""
    obj, start, end, _ee = args
    assert isinstance(obj, ObjectArg) and isinstance(start, FrameArg) and isinstance(end, FrameArg)
    handle_rel = start.relative if start.attribute == "handle_closed" else end.relative
    H = obj.world(ctx) @ handle_rel
    X = invert(current) @ H
    H_cmd = commanded @ X
    p = project_point_on_segment(H_cmd[:3, 3], start.world(ctx)[:3, 3], end.world(ctx)[:3, 3])
    return np.asarray(make_pose(H[:3, :3], p) @ invert(X), dtype=float)


def _hinge(ctx: ActivityContext, name: str, T: Array) -> tuple[Array, Array]:
    point = ctx.relative_vector(name, CARE.hingePoint)
    axis = ctx.relative_vector(name, CARE.hingeAxis)
    point = np.zeros(3) if point is None else point
    axis = np.array([0.0, 0.0, 1.0]) if axis is None else axis
    a = T[:3, :3] @ axis
    return T[:3, :3] @ point + T[:3, 3], a / np.linalg.norm(a)


def _open_angle(ctx: ActivityContext, name: str) -> float:
    value = ctx.value(name, CARE.openAngle)
    return math.pi / 2 if value is None else float(value)


def closed_pose(ctx: ActivityContext, obj: ObjectArg) -> Array:
    """The door's frame when closed: its start pose, turned back by ``open_angle`` if open."""
    if not obj.was_open:
        return obj.start
    p, a = _hinge(ctx, obj.name, obj.start)
    return rotate_about_line(obj.start, p, a, -_open_angle(ctx, obj.name))


def opening_angle(ctx: ActivityContext, obj: ObjectArg) -> float:
    """The door's signed rotation about its hinge axis from the closed pose (positive opens)."""
    C = closed_pose(ctx, obj)
    T = obj.world(ctx)
    _p, a = _hinge(ctx, obj.name, C)
    R = T[:3, :3] @ C[:3, :3].T
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return math.atan2(0.5 * float(w @ a), 0.5 * (float(np.trace(R)) - 1.0))


@REGISTRY.phase_shift("door_angle")
def door_angle(ctx: ActivityContext, args: Sequence[Any]) -> float:
    """``angle − limit + ANGLE_TOL`` (limit 0 when not given): above 0 once the door is at
    least at the limit; ``door_angle(d)`` passes for a door at or past closed."""
    obj = args[0]
    assert isinstance(obj, ObjectArg)
    limit = args[1].value if len(args) > 1 and isinstance(args[1], NumberArg) else 0.0
    return opening_angle(ctx, obj) - limit + ANGLE_TOL


@REGISTRY.geometric("circle_fixture")
def circle_fixture(ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array) -> Array:
    """The knob's commanded motion projected on its circle about the hinge (4.5.4, last
    paragraph): the hand turned about the hinge by the angle to the projected point, the
    door's angle kept within [0, open_angle]."""
    obj, hinge_point, hinge_axis, knob, _ee = args
    assert isinstance(obj, ObjectArg) and isinstance(knob, FrameArg)
    assert isinstance(hinge_point, VectorArg) and isinstance(hinge_axis, VectorArg)
    K = knob.world(ctx)
    X = invert(current) @ K
    K_cmd = commanded @ X
    hp = hinge_point.world_point(ctx)
    centre, a, _radius = door_circle(hp, hinge_axis.world_direction(ctx), K)
    r_now = K[:3, 3] - centre
    r_cmd = K_cmd[:3, 3] - centre
    r_cmd = r_cmd - float(r_cmd @ a) * a
    if float(np.linalg.norm(r_cmd)) < 1e-12:
        return np.array(current, dtype=float)
    phi = math.atan2(float(a @ np.cross(r_now, r_cmd)), float(r_now @ r_cmd))
    angle = opening_angle(ctx, obj)
    phi = min(max(angle + phi, 0.0), _open_angle(ctx, obj.name)) - angle
    return rotate_about_line(current, hp, a, phi)
