"""Place (thesis Snippet 1): carry upright near the surface, release at its distance point."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from care_kb.activity.args import ObjectArg, UprightArg, as_point
from care_kb.activity.context import ActivityContext, Skill
from care_kb.activity.functions.common import grip, hand_for
from care_kb.activity.model import ConstraintType
from care_kb.activity.registry import REGISTRY
from care_kb.activity.spot_reach import HEADING_BUCKET, Ring, ring_for, spot_bias, spot_frames_of
from care_kb.geometry import WORLD_UP, cross3, dot3, norm3, perpendicular, rodrigues, yaw_of
from care_kb.kb import CARE

Array = np.ndarray
_UP = (0.0, 0.0, 1.0)


def tilt_from_upright(T: Array, up_local: Array) -> tuple[float, Array]:
    """``(angle, axis)``: the rotation that brings the object's up axis (``R·up_local``) to
    world up; the axis is horizontal (any one when upside down, none needed when upright)."""
    up = (T[:3, :3] @ up_local).tolist()  # then floats: numpy's arithmetic, not its call cost
    n = norm3(up)
    up = [up[0] / n, up[1] / n, up[2] / n]
    k = cross3(up, _UP)
    nk = norm3(k)
    angle = math.atan2(nk, dot3(up, _UP))
    if nk < 1e-12:
        return angle, perpendicular(WORLD_UP)  # a unit vector already: k/‖k‖ leaves it as is
    return angle, np.array([k[0] / nk, k[1] / nk, k[2] / nk])


def uprighted(T: Array, up_local: Array, max_angle: float = math.inf) -> Array:
    """``T`` turned about its own origin towards upright, by at most ``max_angle`` (minimal
    rotation: the heading about world up is kept)."""
    angle, k = tilt_from_upright(T, up_local)
    step = min(angle, max_angle)
    out = np.array(T, dtype=float)
    if step > 0.0:
        out[:3, :3] = rodrigues(k, step) @ T[:3, :3]
    return out


@REGISTRY.geometric("keep_upright")
def keep_upright(ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array) -> Array:
    """The held object kept upright (its ODB ``upright`` orientation, heading free)."""
    obj, up = args
    assert isinstance(obj, ObjectArg) and isinstance(up, UprightArg)
    if ctx.held() != obj.name:
        return np.array(commanded, dtype=float)
    g = grip(ctx, obj.name, current)
    return hand_for(uprighted(commanded @ g, up.up_local), g)


@REGISTRY.phase_shift("tilt")
def tilt(ctx: ActivityContext, args: Sequence[Any]) -> float:
    """How far (rad) the object is from its upright orientation: a put-down lets go only of an
    object standing upright (one let go tilted falls over, and a bottle spills)."""
    obj, up = args
    assert isinstance(obj, ObjectArg) and isinstance(up, UprightArg)
    return tilt_from_upright(obj.world(ctx), up.up_local)[0]


@REGISTRY.phase_shift("support_gap")
def support_gap(ctx: ActivityContext, args: Sequence[Any]) -> float:
    """How far (m) the carried object is from resting on the support: the clearance between
    their shapes where the world knows them (the simulator: ≤ 0 once they touch), else the
    distance from the object's frame — at its base, by the ODB's convention — to the
    support's distance point, negative below it. A put-down lets go on contact, however it
    approaches (issue 18), not in a band above the surface that a slanted or fast approach
    passes through."""
    obj, support, point = args
    assert isinstance(obj, ObjectArg) and isinstance(support, ObjectArg)
    gap = ctx.gap(obj.name, support.name)
    if gap is not None:
        return gap
    base = obj.world(ctx)[:3, 3]
    on = as_point(point, ctx, base)
    d = float(np.linalg.norm(base - on))
    return d if base[2] >= on[2] else -d


@REGISTRY.geometric("rest_on")
def rest_on(ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array) -> Array:
    """The carried object comes down onto the support and stops there: a command that would
    press it in is cut at contact (height only). A put-down the posterior still holds (the
    sponge at the table: wipe or put it down?) rests on the surface instead of sinking into it."""
    obj = args[0]
    assert isinstance(obj, ObjectArg)
    out = np.array(commanded, dtype=float)
    if ctx.held() != obj.name:
        return out
    allowed = max(support_gap(ctx, args), 0.0)
    drop = float(ctx.pose(obj.name)[2, 3] - (commanded @ grip(ctx, obj.name, current))[2, 3])
    if drop > allowed:
        out[2, 3] += drop - allowed
    return out


def _arm_base(ctx: ActivityContext) -> Array:
    """The acting arm's base frame (the world's first manipulator), read once."""
    def read() -> Array:
        arms = ctx.kb.instances(CARE.Manipulator)
        return ctx.kb.pose(arms[0]) if arms else np.eye(4)
    base: Array = ctx.class_data("", "arm_base", read)
    return base


def preferred_ring(ctx: ActivityContext, obj: ObjectArg, point: Any, here: Array
                   ) -> tuple[Ring | None, Array]:
    """The ring of spots preferred for putting ``obj`` down (``care_kb.activity.spot_reach``)
    at the support's height under ``here``, and the arm's base; cached per height, heading and
    the next action the likely plan does with it (``ctx.next_use``, from the goal posterior)."""
    base = _arm_base(ctx)
    z = round(float(as_point(point, ctx, here)[2]), 3)
    use = ctx.next_use.get(obj.name)  # the likely plan's next action with it (None: no plan)
    frames = ctx.class_data(obj.name, f"spot_frames:{use}", lambda: spot_frames_of(ctx.kb, obj.name, use))
    heading = 0.0
    if not frames.symmetric:
        bearing = math.atan2(here[1] - base[1, 3], here[0] - base[0, 3])
        heading = round((yaw_of(ctx.pose(obj.name)) - bearing) / HEADING_BUCKET) * HEADING_BUCKET
    ring = ctx.class_data(obj.name, f"spot_ring:{z}:{heading:.3f}:{frames.tag}",
                          lambda: ring_for(frames, str(ctx.kb_class_of(obj.name)), base, z, heading))
    return ring, base


@REGISTRY.geometric("prefer_reachable_spot")
def prefer_reachable_spot(ctx: ActivityContext, args: Sequence[Any], commanded: Array,
                          current: Array) -> Array:
    """A put-down biased toward spots from which the next likely action on the object (grasp
    it again; pour into it) stays reachable (thesis 7: the pouring frame reachable): the
    carried object's commanded spot is shifted toward the ring of such spots, by at most half
    the commanded motion, never against the command (``spot_reach.spot_bias``)."""
    obj, point = args
    assert isinstance(obj, ObjectArg)
    out = np.array(commanded, dtype=float)
    if ctx.held() != obj.name:
        return out
    here = ctx.pose(obj.name)[:3, 3]
    there = (commanded @ grip(ctx, obj.name, current))[:3, 3]
    ring, base = preferred_ring(ctx, obj, point, here)
    out[:2, 3] += spot_bias(ring, base[:2, 3], here, there)
    return out


@REGISTRY.prepares(ConstraintType.GEOMETRIC, "prefer_reachable_spot")
def prepare_reachable_spot(ctx: ActivityContext, args: Sequence[Any]) -> None:
    """The ring for the object as it stands now (its support's height and, for an asymmetric
    object, its heading bucket): searched at start-up, not on the put-down's first step."""
    obj, point = args
    assert isinstance(obj, ObjectArg)
    preferred_ring(ctx, obj, point, ctx.pose(obj.name)[:3, 3])


@REGISTRY.end_effector("release")
def release(ctx: ActivityContext, args: Sequence[Any]) -> list[Skill]:
    """Open the hand (thesis 4.3.2: no args, reset the grasp); the executor releases."""
    return [Skill("release", ctx.held())]
