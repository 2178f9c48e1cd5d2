"""Place (thesis Snippet 1): carry upright near the surface, release at its distance point."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from care_kb.activity.args import ObjectArg, UprightArg
from care_kb.activity.context import ActivityContext, Skill
from care_kb.activity.functions.common import grip, hand_for
from care_kb.activity.registry import REGISTRY
from care_kb.geometry import WORLD_UP, perpendicular, rodrigues

Array = np.ndarray


def tilt_from_upright(T: Array, up_local: Array) -> tuple[float, Array]:
    """``(angle, axis)``: the rotation that brings the object's up axis (``R·up_local``) to
    world up; the axis is horizontal (any one when upside down, none needed when upright)."""
    up_now = T[:3, :3] @ up_local
    up_now = up_now / np.linalg.norm(up_now)
    k = np.cross(up_now, WORLD_UP)
    angle = math.atan2(float(np.linalg.norm(k)), float(up_now @ WORLD_UP))
    if float(np.linalg.norm(k)) < 1e-12:
        k = perpendicular(WORLD_UP)
    return angle, k / np.linalg.norm(k)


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


@REGISTRY.end_effector("release")
def release(ctx: ActivityContext, args: Sequence[Any]) -> list[Skill]:
    """Open the hand (thesis 4.3.2: no args, reset the grasp); the executor releases."""
    return [Skill("release", ctx.held())]
