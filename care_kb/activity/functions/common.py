"""Shared constraint functions and helpers: ``distance`` (phase shift), ``finger_distance``
(phase shift, thesis (32)–(34)), the held-object helpers and the target grasp of a grasp set."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any
from weakref import WeakKeyDictionary

import numpy as np

from care_kb.activity.args import DistancePointArg, GraspSetArg, ObjectArg, as_point
from care_kb.activity.context import ActivityContext
from care_kb.activity.registry import REGISTRY
from care_kb.geometry import SymmetricGrasp, closest_grasp, finger_travel, invert, norm3, sub3

Array = np.ndarray
Finished = Callable[[ActivityContext, Sequence[Any], Array], bool]


def autonomous(finished: Finished) -> Callable[[Callable[..., Array]], Callable[..., Array]]:
    """Mark a geometric function as an autonomous segment that ends when ``finished`` holds."""
    return _marked("finished", finished)


def _marked(attribute: str, predicate: Any) -> Callable[[Callable[..., Array]], Callable[..., Array]]:
    """A decorator that sets ``attribute`` of the function to ``predicate`` (read back with
    ``getattr``: :func:`finished_predicate`, :func:`changed_predicate`)."""

    def mark(fn: Callable[..., Array]) -> Callable[..., Array]:
        setattr(fn, attribute, predicate)
        return fn

    return mark


def finished_predicate(fn: Callable[..., Any]) -> Finished | None:
    """The ``finished`` predicate of an autonomous geometric function, None for the others."""
    return getattr(fn, "finished", None)


Changed = Callable[[ActivityContext, Sequence[Any]], bool]


def changes_world(changed: Changed) -> Callable[[Callable[..., Array]], Callable[..., Array]]:
    """Mark a geometric function whose phase changes the world without a skill: once
    ``changed(ctx, args)`` holds the activity is latched, as after a completed skill (it
    runs to its end, not cancelled for another candidate) — a pour under way has moved
    liquid (issue 20: a cup's pour taken for the bowl's mid-stream poured into both)."""
    return _marked("changed", changed)


def changed_predicate(fn: Callable[..., Any]) -> Changed | None:
    """The ``changed`` predicate of a :func:`changes_world` function, None for the others."""
    return getattr(fn, "changed", None)


# ------------------------------------------------------------------ held objects
def grip(ctx: ActivityContext, name: str, current: Array) -> Array:
    """``e⁻¹·f``: the object's frame relative to the hand (constant while it is bound)."""
    return np.asarray(invert(current) @ ctx.pose(name), dtype=float)


def hand_for(object_pose: Array, grip_T: Array) -> Array:
    """The hand frame that puts the held object at ``object_pose``: ``f'·grip⁻¹``."""
    return np.asarray(object_pose @ invert(grip_T), dtype=float)


# ------------------------------------------------------------------------ grasps
def target_grasp(
    object_pose: Array, grasps: GraspSetArg, ee: Array, axis: Array | None = None
) -> tuple[int, Array]:
    """``(index, world frame)`` of the grasp to take from hand frame ``ee`` (thesis 4.5.1).

    Asymmetric objects: the closest grasp of the set (``closest_grasp``, (14)–(16)). An
    object symmetric about ``axis`` (object frame): every grasp is first turned about the axis
    towards the hand (``symmetric_grasp``, corrected (18)–(21)); its position is then the
    interpolated grasp point (corrected (22)–(27), docs/thesis-corrections.md); the closest
    of those is taken.
    """
    axis = grasps.axis if axis is None else axis
    if axis is None:
        return closest_grasp(object_pose, grasps.frames, ee)
    prepared = _prepared(object_pose, grasps, axis)
    key = np.asarray(ee, dtype=float).tobytes()
    found = prepared.answers.get(key)
    if found is None:
        if len(prepared.answers) >= 4:
            prepared.answers.clear()
        turned = [s.toward(ee) for s in prepared.grasps]
        # one grasp (a bottle's): it is the closest, as closest_grasp would say at a cost
        found = prepared.answers[key] = (0, turned[0]) if len(turned) == 1 \
            else closest_grasp(_IDENTITY, turned, ee)
    return found[0], found[1].copy()


_IDENTITY = np.eye(4)
_IDENTITY.flags.writeable = False


@dataclass
class _Prepared:
    grasps: list[SymmetricGrasp]
    answers: dict[bytes, tuple[int, Array]] = field(default_factory=dict)  # by hand frame


_PREPARED: dict[bytes, _Prepared] = {}
"""Grasp sets prepared for an object pose and axis, keyed by the grasp frames, the pose and the
axis bit for bit, with the last few answers by hand frame. Several constraints of one pick
(each with its own grasp-set arg) ask about the same object every step, an object at rest
keeps its pose, and two of the phase tests ask about the same hand frame: any motion of the
object prepares it anew, any motion of the hand asks anew. Bounded: cleared at 64 entries."""


_SET_KEYS: WeakKeyDictionary[GraspSetArg, bytes] = WeakKeyDictionary()
"""Each grasp-set arg's grasp frames and axis as bytes, computed at its first use: an arg
lives as long as its activity runner and its frames do not change."""


def _prepared(object_pose: Array, grasps: GraspSetArg, axis: Any) -> _Prepared:
    set_key = _SET_KEYS.get(grasps)
    if set_key is None:
        own = b"-" if grasps.axis is None else np.asarray(grasps.axis, dtype=float).tobytes()
        set_key = _SET_KEYS[grasps] = b"".join(
            [own, *(np.asarray(g, dtype=float).tobytes() for g in grasps.frames)])
    if axis is not grasps.axis:  # an axis given apart from the set's own
        set_key += b"axis" + np.asarray(axis, dtype=float).tobytes()
    key = np.asarray(object_pose, dtype=float).tobytes() + set_key
    entry = _PREPARED.get(key)
    if entry is None:
        if len(_PREPARED) >= 64:
            _PREPARED.clear()
        entry = _PREPARED[key] = _Prepared([SymmetricGrasp(object_pose, g, axis) for g in grasps.frames])
    return entry


# --------------------------------------------------------------- phase shifts
def _located(ctx: ActivityContext, value: Any, query: Array | None) -> Array:
    if isinstance(value, GraspSetArg):
        ee = ctx.frame("ee")
        if query is not None:
            ee = ee.copy()
            ee[:3, 3] = query
        return target_grasp(ctx.pose(value.owner), value, ee)[1][:3, 3]
    return as_point(value, ctx, query)


def _needs_query(value: Any) -> bool:
    return isinstance(value, GraspSetArg | DistancePointArg)


@REGISTRY.phase_shift("distance")
def distance(ctx: ActivityContext, args: Sequence[Any]) -> float:
    """Euclidean distance between two args' points (metres). A distance point or a grasp set
    is located relative to the other arg (thesis Fig. 14: ``get_distance_point`` takes the
    other object)."""
    a, b = args
    if _needs_query(a) and not _needs_query(b):
        a, b = b, a
    pa = _located(ctx, a, None)
    pb = _located(ctx, b, pa)
    return norm3(sub3(pa.tolist(), pb.tolist()))  # np.linalg.norm(pa − pb), in floats


@REGISTRY.phase_shift("finger_distance")
def finger_distance(ctx: ActivityContext, args: Sequence[Any]) -> float:
    """Thesis (32)–(34): how far the fingers are from where the target grasp puts them (metres,
    the larger of thumb and forefinger).

    For each finger ``t``: ``d_{e,t} = e⁻¹·t`` (32), its location with the hand at the target
    grasp ``ė = g'`` is ``t' = ė·d_{e,t}`` (33), and (34) the Euclidean distance between the
    finger now and ``t'``. Comparing positions, not the fingers' distances to the object frame
    (the ODB's ``thumbDistance``/``forefingerDistance``), keeps the test sharp along the
    approach direction, where a distance to the object frame changes only to second order.
    """
    obj, grasps, thumb, forefinger = args
    assert isinstance(obj, ObjectArg) and isinstance(grasps, GraspSetArg)
    ee = ctx.frame("ee")
    _, G = target_grasp(obj.world(ctx), grasps, ee)
    worst = 0.0
    for d in finger_travel(ee, [thumb.world(ctx), forefinger.world(ctx)], G).tolist():
        worst = max(worst, d)
    return worst
