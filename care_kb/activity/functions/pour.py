"""Pour (thesis 4.5.2, Figs. 12 and 26): tilt about the bottle frame, then about its toolframe,
then return upright.

The angle comes from the user's command (the thesis scales it, so the user controls the pour
and can stop or reverse it): ``θ = POUR_GAIN · (d·û) + ω·r̂``, with ``d`` the commanded
displacement, ``û`` the horizontal direction from the bottle frame to the target's toolframe,
``ω`` the commanded rotation vector and ``r̂`` the tilt axis. A command towards the target
tilts the bottle towards it; away tilts it back.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from care_kb.activity.args import FrameArg, NumberArg, ObjectArg, UprightArg
from care_kb.activity.context import ActivityContext
from care_kb.activity.functions.common import autonomous, grip, hand_for
from care_kb.activity.functions.place import tilt_from_upright
from care_kb.activity.registry import REGISTRY
from care_kb.geometry import (
    dot3,
    norm3,
    pour_axis,
    pour_phase1,
    pour_phase2,
    rotate_about_line,
    rotation_vector,
    sub3,
    tilt_angle,
)

Array = np.ndarray

#: Radians of tilt per metre of commanded motion towards the target.
POUR_GAIN = 5.0
#: Radians per control step of the autonomous return upright.
RETURN_STEP = 0.05
#: Upright within this tilt (rad): the IK solves rotations to 1e-5 rad, so exact zero never comes.
UPRIGHT_TOLERANCE = 1e-3


def pour_angle(commanded: Array, current: Array, F: Array, Tc: Array, axis: Array) -> float:
    """The tilt angle of one step from the user's command (see the module docstring)."""
    toward = sub3(Tc[:3, 3].tolist(), F[:3, 3].tolist())  # floats: numpy's arithmetic, less cost
    toward[2] = 0.0
    n = norm3(toward)
    theta = 0.0
    if n > 1e-9:
        d = sub3(commanded[:3, 3].tolist(), current[:3, 3].tolist())
        theta += POUR_GAIN * dot3(d, [toward[0] / n, toward[1] / n, toward[2] / n])
    theta += dot3(rotation_vector(commanded[:3, :3] @ current[:3, :3].T).tolist(), axis.tolist())
    return theta


def _unpack(ctx: ActivityContext, args: Sequence[Any]) -> tuple[ObjectArg, FrameArg, Array, Array, Array]:
    src, src_tool, goal, goal_tool = args
    assert isinstance(src, ObjectArg) and isinstance(src_tool, FrameArg) and isinstance(goal_tool, FrameArg)
    return src, src_tool, src.world(ctx), goal.world(ctx), goal_tool.world(ctx)


@REGISTRY.geometric("pour_rotate_frame")
def pour_rotate_frame(ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array) -> Array:
    """Phase 1: the bottle tilted about its frame, axis ``l1 × l2`` (35)–(39), (39) corrected."""
    src, _tool, F, Fc, Tc = _unpack(ctx, args)
    theta = pour_angle(commanded, current, F, Tc, pour_axis(F, Fc, Tc))
    theta = max(theta, -tilt_angle(F))  # tilting back stops at upright
    g = grip(ctx, src.name, current)
    return hand_for(pour_phase1(F, Fc, Tc, theta), g)


@REGISTRY.geometric("pour_rotate_toolframe")
def pour_rotate_toolframe(
    ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array
) -> Array:
    """Phase 2: the bottle tilted about its toolframe (the rim stays put), (40)–(41)."""
    src, tool, F, Fc, Tc = _unpack(ctx, args)
    t_b = F @ tool.relative
    theta = pour_angle(commanded, current, F, Tc, pour_axis(t_b, Fc, Tc))
    theta = max(theta, -tilt_angle(F))
    g = grip(ctx, src.name, current)
    return hand_for(pour_phase2(F, tool.relative, Fc, Tc, theta), g)


@REGISTRY.phase_shift("above")
def above(ctx: ActivityContext, args: Sequence[Any]) -> float:
    """Negative when point ``a`` is above the rim circle of ``b`` (radius ``r``): the larger of
    the horizontal distance beyond the radius and the height below ``b`` (metres)."""
    a, b, radius = args
    assert isinstance(radius, NumberArg)
    pa, pb = a.point(ctx), b.point(ctx)
    horizontal = float(math.hypot(pa[0] - pb[0], pa[1] - pb[1]))
    return max(horizontal - radius.value, float(pb[2] - pa[2]))


@REGISTRY.phase_shift("frame_above_toolframe")
def frame_above_toolframe(ctx: ActivityContext, args: Sequence[Any]) -> float:
    """How much higher the bottle frame (its base) is than its toolframe (its rim): positive
    once the bottle is tilted past horizontal, i.e. the pour has ended (Fig. 12c)."""
    obj, tool = args
    return float(obj.point(ctx)[2] - tool.point(ctx)[2])


def _upright_finished(ctx: ActivityContext, args: Sequence[Any], current: Array) -> bool:
    src, up = args
    assert isinstance(up, UprightArg)
    return tilt_from_upright(src.world(ctx), up.up_local)[0] <= UPRIGHT_TOLERANCE


@REGISTRY.geometric("return_upright")
@autonomous(_upright_finished)
def return_upright(ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array) -> Array:
    """Phase 3: back to upright, ``RETURN_STEP`` per step, turning the bottle about a line
    through the hand (the thesis leaves the transition to the arm controller). Turning about
    the bottle frame instead — the phase-1 tilt reversed — swings the hand up by the bottle's
    length and often out of the arm's reach: with the scripted operator it stalled 3 of 8
    pours. The heading is kept. Autonomous; ends upright."""
    src, up = args
    assert isinstance(src, ObjectArg) and isinstance(up, UprightArg)
    F = src.world(ctx)
    angle, k = tilt_from_upright(F, up.up_local)
    if angle <= UPRIGHT_TOLERANCE:
        return np.array(current, dtype=float)
    g = grip(ctx, src.name, current)
    return hand_for(rotate_about_line(F, current[:3, 3], k, min(angle, RETURN_STEP)), g)
