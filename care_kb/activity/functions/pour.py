"""Pour (thesis 4.5.2, Figs. 12 and 26): tilt about the bottle frame, then about its toolframe,
then return upright — with real liquid (:mod:`care_kb.sim.liquid`).

The angle comes from the user's command (the thesis scales it, so the user controls the pour
and can stop or reverse it): ``θ = POUR_GAIN · (d·û) + ω·r̂``, with ``d`` the commanded
displacement, ``û`` the horizontal direction from the bottle frame to the target's toolframe,
``ω`` the commanded rotation vector and ``r̂`` the tilt axis. A command towards the target
tilts the bottle towards it; away tilts it back; none holds the angle, and the pour goes on.

What the liquid adds (the view's :class:`~care_kb.activity.context.LiquidReading`; without
one — a KB-backed view — the thesis's geometry alone):

* phase 1 tilts only up to :data:`END_MARGIN` short of the critical angle: nothing pours
  until the mouth is over the target;
* phase 2 (entered and held while the stream would land over the target: :func:`stream_over`)
  tilts at most to :data:`MAX_POUR_TILT`, and moves the bottle so that the stream's predicted
  landing — the liquid model's stream at the tilt and fill, falling to the target's opening
  (:mod:`care_kb.geometry.stream`) — stays within :data:`AIM_WITHIN` of the target opening's
  radius from its middle (:data:`AIM_GAIN` of the miss a step, at most :data:`AIM_STEP`): the
  user sets how fast it pours, the constraint where;
* phase 3 (return upright) starts when the pour has ended (:func:`pour_ended`): something was
  poured and the user has tilted back :data:`END_MARGIN` below the critical angle, so the
  stream has stopped. The thesis's "base above the rim" test ended a pour the moment the
  bottle passed horizontal, a flick: a half-full bottle only starts to pour at ~84°.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from care_kb.activity.args import FrameArg, NumberArg, ObjectArg, UprightArg
from care_kb.activity.context import ActivityContext, LiquidReading
from care_kb.activity.functions.common import autonomous, changes_world, grip, hand_for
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
    stream_landing,
    sub3,
    tilt_angle,
)
from care_kb.kb import CARE

Array = np.ndarray

#: Radians of tilt per metre of commanded motion towards the target.
POUR_GAIN = 5.0
#: Radians per control step of the autonomous return upright.
RETURN_STEP = 0.05
#: Upright within this tilt (rad): the IK solves rotations to 1e-5 rad, so exact zero never comes.
UPRIGHT_TOLERANCE = 1e-3
#: The pour tilts no further than this (rad): past it the hand would turn over.
MAX_POUR_TILT = math.radians(130.0)
#: How far (rad) below the critical angle the source stays before it is over the target, and
#: how far the user tilts back for the pour to have ended.
END_MARGIN = math.radians(3.0)
#: How far (m) above the support the target stands on a bottle's base is kept while it turns back.
BASE_CLEARANCE = 0.01
#: A pour has happened once this much (m³, 2 mL) has left the source.
MIN_POURED = 2e-6
#: The fraction of the stream's miss corrected each step, and the most (m) in one step.
AIM_GAIN = 0.1
AIM_STEP = 0.002
#: The aim keeps the stream's landing within this fraction of the target opening's radius of
#: its middle: the source moves no more than it must (the arm's reach), and the rest of the
#: radius is the margin for the stream's changes the aim follows a step late.
AIM_WITHIN = 0.5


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


def _limited(theta: float, tilt: float, most: float) -> float:
    """``theta`` such that the tilt stays within [0, ``most``] (never forcing a tilt back)."""
    return max(-tilt, min(theta, max(0.0, most - tilt)))


@REGISTRY.geometric("pour_rotate_frame")
def pour_rotate_frame(ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array) -> Array:
    """Phase 1: the bottle tilted about its frame, axis ``l1 × l2`` (35)–(39), (39) corrected
    (docs/thesis-corrections.md); short of the critical angle (nothing pours before the mouth
    is over the target)."""
    src, _tool, F, Fc, Tc = _unpack(ctx, args)
    theta = pour_angle(commanded, current, F, Tc, pour_axis(F, Fc, Tc))
    liquid = ctx.liquid(src.name)
    most = MAX_POUR_TILT if liquid is None else min(MAX_POUR_TILT, liquid.critical_angle - END_MARGIN)
    theta = _limited(theta, tilt_angle(F), most)
    g = grip(ctx, src.name, current)
    return hand_for(pour_phase1(F, Fc, Tc, theta), g)


def _pouring(ctx: ActivityContext, args: Sequence[Any]) -> bool:
    """Whether the pour has moved liquid (:data:`MIN_POURED` since the source was upright)."""
    liquid = ctx.liquid(args[0].name)
    return liquid is not None and liquid.poured >= MIN_POURED


@REGISTRY.geometric("pour_rotate_toolframe")
@changes_world(_pouring)
def pour_rotate_toolframe(
    ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array
) -> Array:
    """Phase 2: the bottle tilted about its toolframe (the rim stays put), (40)–(41), up to
    :data:`MAX_POUR_TILT`; the stream aimed into the target's opening (:func:`aimed`)."""
    src, tool, F, Fc, Tc = _unpack(ctx, args)
    t_b = F @ tool.relative
    theta = pour_angle(commanded, current, F, Tc, pour_axis(t_b, Fc, Tc))
    theta = _limited(theta, tilt_angle(F), MAX_POUR_TILT)
    F2 = pour_phase2(F, tool.relative, Fc, Tc, theta)
    if theta < 0.0:  # tilting back about the rim sweeps the base down: clear of the support
        F2 = clear_of(F2, float(Fc[2, 3]), float(ctx.value(src.name, CARE.radius) or 0.0))
    liquid = ctx.liquid(src.name)
    if liquid is not None:
        goal_radius = float(ctx.value(args[2].name, CARE.mouthRadius) or ctx.value(args[2].name, CARE.radius))
        F2 = aimed(liquid, F2, tool.relative, Tc[:3, 3], goal_radius)
    g = grip(ctx, src.name, current)
    return hand_for(F2, g)


def predicted_landing(liquid: LiquidReading, F: Array, tool_rel: Array, z: float) -> tuple[Array, Array]:
    """(lip, landing): where the stream out of the source at ``F`` (its mouth centred on its
    toolframe ``tool_rel``) leaves it and where it crosses height ``z`` (the target's
    opening), from the liquid model's stream at ``F``'s tilt and the fill now — the lip
    straight below when nothing would flow or the lip is below ``z``."""
    lip, landing = stream_landing(F, tool_rel[:3, 3], liquid.opening, _speed(liquid, F), z)
    return lip, landing if landing is not None else np.array([lip[0], lip[1], z])


def _speed(liquid: LiquidReading, F: Array) -> float:
    """The speed (m/s) of the stream out of the source at ``F`` (0: none would flow)."""
    if liquid.stream_speed is None:
        return 0.0
    return liquid.stream_speed(math.atan2(math.hypot(float(F[0, 2]), float(F[1, 2])), float(F[2, 2])))


def aimed(liquid: LiquidReading, F: Array, tool_rel: Array, centre: Array, radius: float) -> Array:
    """``F`` moved level so that the stream it would pour lands within :data:`AIM_WITHIN` of
    the target opening's ``radius`` from its middle (``centre``): :data:`AIM_GAIN` of the miss
    a step, at most :data:`AIM_STEP`. The landing is predicted (:func:`predicted_landing`),
    not the lip's: a stream falls on outward, 2·√(head·drop) — 10 cm from 24 cm up, more than
    a cup's radius (issue 20). The rest of the radius is the margin, whatever the class.

    Once the stream has stopped at the end of a pour (nothing would flow, something has), the
    source tilts back where it is: aiming the lip itself then would swing it the stream's
    travel back over the opening while it turns."""
    if liquid.poured >= MIN_POURED and _speed(liquid, F) <= 0.0:
        return F
    _lip, landing = predicted_landing(liquid, F, tool_rel, float(centre[2]))
    off = np.array([landing[0] - centre[0], landing[1] - centre[1]])
    d = float(np.linalg.norm(off))
    within = AIM_WITHIN * radius
    if d <= within:
        return F
    step = -AIM_GAIN * (1.0 - within / d) * off
    size = float(np.linalg.norm(step))
    if size > AIM_STEP:
        step *= AIM_STEP / size
    out = np.array(F, dtype=float)
    out[:2, 3] += step
    return out


@REGISTRY.phase_shift("stream_over")
def stream_over(ctx: ActivityContext, args: Sequence[Any]) -> float:
    """Negative while the stream the source would pour now lands within ``r`` of the target's
    toolframe (horizontally) with its lip above it: the larger of the landing's distance
    beyond ``r`` and the lip's height below the toolframe (metres; :func:`predicted_landing`).
    Phase 2 holds while the aim keeps the landing inside, wherever that puts the rim.

    Once something has poured (:data:`MIN_POURED`) the lip above the opening is enough: the
    pour is under way and phase 2's aim is the remedy for a miss (phase 1 has none). Tilting
    back to its end, the stream shortens faster than the aim follows (the lip is set back by
    its travel: 10 cm for a cup), and stops; phase 3 follows (:func:`pour_ended`). Without a
    liquid model, :func:`above` of the source's toolframe (the thesis's rim test)."""
    src, tool, goal_tool, radius = args
    assert isinstance(src, ObjectArg) and isinstance(tool, FrameArg) and isinstance(radius, NumberArg)
    liquid = ctx.liquid(src.name)
    if liquid is None:
        return above(ctx, (tool, goal_tool, radius))
    c = goal_tool.point(ctx)
    lip, landing = predicted_landing(liquid, src.world(ctx), tool.relative, float(c[2]))
    below = float(c[2] - lip[2])
    if liquid.poured >= MIN_POURED:
        return max(below, -radius.value)
    horizontal = float(math.hypot(landing[0] - c[0], landing[1] - c[1]))
    return max(horizontal - radius.value, below)


@REGISTRY.phase_shift("above")
def above(ctx: ActivityContext, args: Sequence[Any]) -> float:
    """Negative when point ``a`` is above the rim circle of ``b`` (radius ``r``): the larger of
    the horizontal distance beyond the radius and the height below ``b`` (metres)."""
    a, b, radius = args
    assert isinstance(radius, NumberArg)
    pa, pb = a.point(ctx), b.point(ctx)
    horizontal = float(math.hypot(pa[0] - pb[0], pa[1] - pb[1]))
    return max(horizontal - radius.value, float(pb[2] - pa[2]))


@REGISTRY.phase_shift("pour_ended")
def pour_ended(ctx: ActivityContext, args: Sequence[Any]) -> float:
    """Positive once the pour has ended: at least :data:`MIN_POURED` has left the source since
    it was upright, and it is tilted back more than :data:`END_MARGIN` below its critical angle
    (the radians to spare); −1 before. Without a liquid model, the thesis's test: how much
    higher the bottle frame (its base) is than its toolframe (:func:`frame_above_toolframe`)."""
    src, _tool = args
    liquid = ctx.liquid(src.name)
    if liquid is None:
        return frame_above_toolframe(ctx, args)
    if liquid.poured < MIN_POURED:
        return -1.0
    return liquid.critical_angle - END_MARGIN - tilt_angle(src.world(ctx))


@REGISTRY.phase_shift("frame_above_toolframe")
def frame_above_toolframe(ctx: ActivityContext, args: Sequence[Any]) -> float:
    """How much higher the bottle frame (its base) is than its toolframe (its rim): positive
    once the bottle is tilted past horizontal, i.e. the pour has ended (Fig. 12c)."""
    obj, tool = args
    return float(obj.point(ctx)[2] - tool.point(ctx)[2])


def _upright_finished(ctx: ActivityContext, args: Sequence[Any], current: Array) -> bool:
    src, up, *_goal = args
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
    src, up, *goal = args
    assert isinstance(src, ObjectArg) and isinstance(up, UprightArg)
    F = src.world(ctx)
    angle, k = tilt_from_upright(F, up.up_local)
    if angle <= UPRIGHT_TOLERANCE:
        return np.array(current, dtype=float)
    g = grip(ctx, src.name, current)
    F2 = rotate_about_line(F, current[:3, 3], k, min(angle, RETURN_STEP))
    if goal:  # the target stands on the support below: the bottle's base stays clear of it
        F2 = clear_of(F2, float(goal[0].world(ctx)[2, 3]), float(ctx.value(src.name, CARE.radius) or 0.0))
    return hand_for(F2, g)


def clear_of(F: Array, floor: float, radius: float) -> Array:
    """``F`` raised, if need be, so that the lowest point of its base (a circle of ``radius``
    about its origin, ⟂ its z axis) is :data:`BASE_CLEARANCE` above ``floor``: turned upright
    about the hand or tilted back about its rim, a bottle held low sweeps its base down, and
    the arm stops at a support it may not touch (issue 16's contact hold)."""
    az = float(F[2, 2])
    lowest = float(F[2, 3]) - radius * math.sqrt(max(0.0, 1.0 - az * az))
    deficit = floor + BASE_CLEARANCE - lowest
    if deficit <= 0.0:
        return F
    out = np.array(F, dtype=float)
    out[2, 3] += deficit
    return out
