"""Pick (thesis 4.5.1, Fig. 19): orient to the grasp, the grasp-line fixture, bind, lift."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from care_kb.activity.args import GraspSetArg, NumberArg, ObjectArg, VectorArg
from care_kb.activity.context import ActivityContext, Skill
from care_kb.activity.functions.common import autonomous, target_grasp
from care_kb.activity.registry import REGISTRY
from care_kb.geometry import fixture_step, orient_like

Array = np.ndarray

#: How far the autonomous lift raises the hand per control step (metres).
LIFT_STEP = 0.005


def _axis(value: Any) -> Array | None:
    return value.local if isinstance(value, VectorArg) else None


@REGISTRY.geometric("align_grasp")
def align_grasp(ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array) -> Array:
    """Phase 1: the commanded hand at its own position with the target grasp's rotation,
    (16)–(17); for a symmetric object the grasp turned about its axis towards the hand."""
    obj, grasps, axis, _ee = args
    assert isinstance(obj, ObjectArg) and isinstance(grasps, GraspSetArg)
    _, G = target_grasp(obj.world(ctx), grasps, commanded, _axis(axis))
    return orient_like(commanded, G)


@REGISTRY.geometric("grasp_fixture")
def grasp_fixture(ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array) -> Array:
    """Phase 2: the virtual fixture on the line from the hand to the (interpolated) grasp
    point, (28)–(31) corrected: commands towards it projected, no overshoot, commands away pass."""
    obj, grasps, axis, _ee = args
    assert isinstance(obj, ObjectArg) and isinstance(grasps, GraspSetArg)
    _, G = target_grasp(obj.world(ctx), grasps, current, _axis(axis))
    out = np.array(commanded, dtype=float)
    # Once there, pushing on along the grasp's approach axis (palm z) holds the hand.
    out[:3, 3] = fixture_step(current, G, commanded[:3, 3] - current[:3, 3], approach=G[:3, 2])
    return out


def _lift_remaining(ctx: ActivityContext, args: Sequence[Any]) -> float:
    obj, support_point, clearance = args
    assert isinstance(obj, ObjectArg) and isinstance(clearance, NumberArg)
    p = obj.world(ctx)[:3, 3]
    below = support_point.point(ctx, p)
    return float(clearance.value - (p[2] - below[2]))


def _lift_finished(ctx: ActivityContext, args: Sequence[Any], current: Array) -> bool:
    return _lift_remaining(ctx, args) <= 1e-9


@REGISTRY.geometric("lift")
@autonomous(_lift_finished)
def lift(ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array) -> Array:
    """After the grasp: raise the object clear of its support, ``LIFT_STEP`` per step, until
    its frame is ``place_clearance`` above the support's distance point (Fig. 36's vertical
    segment). Only z is in the ODB range: the user keeps x and y."""
    remaining = _lift_remaining(ctx, args)
    out = np.array(commanded, dtype=float)
    if remaining > 0.0:
        out[2, 3] = current[2, 3] + min(LIFT_STEP, remaining)
    return out


@REGISTRY.end_effector("bind")
def bind(ctx: ActivityContext, args: Sequence[Any]) -> list[Skill]:
    """Close the hand on the object (thesis 4.3.2): the executor binds it."""
    (obj,) = args
    return [Skill("bind", obj.name)]
