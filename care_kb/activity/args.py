"""Constraint args: references in the ODB resolved to typed values once, evaluated per step.

An ODB constraint names its args as strings (``care:args ( "o" "o.grasp" "ee" )``):

* a PDDL parameter of the action (``o``, ``s``, ``src``, ``goal``, ``d``, ``t``, ``a``) — the
  bound object itself (:class:`ObjectArg`);
* ``param.attribute`` — class data of the bound object; ``attribute`` is the snake_case name
  of a ``care:`` property (``pouring_frame`` → ``care:pouringFrame``), typed by the property's
  ``rdfs:range``: a ``care:Pose`` gives a :class:`FrameArg` (relative to the object frame), a
  ``care:Vector`` a :class:`VectorArg`, a number a :class:`NumberArg`. Some attributes have
  their own types: ``grasp`` (:class:`GraspSetArg`), ``distance_point``
  (:class:`DistancePointArg`, the class's ``get_distance_point``), ``roi`` (:class:`RoiArg`),
  ``upright`` (:class:`UprightArg`, relative to the world). ``handle_open`` /
  ``handle_closed`` are relative to the object's frame *when closed* and are anchored in the
  world when the activity starts (the drawer moves while the fixture runs);
* ``ee``, ``thumb``, ``forefinger`` — robot frames (:class:`RobotFrameArg`).

Class data is read once when the activity starts (:func:`resolve_args`); the values'
``world``/``point`` methods read poses through the :class:`~care_kb.activity.context.ActivityContext`
every call, because objects move.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rdflib import RDFS

from care_kb.activity.context import ROBOT_FRAMES, ActivityContext
from care_kb.activity.model import Activity, Constraint
from care_kb.errors import UserError
from care_kb.geometry import RoiGeometry, translation
from care_kb.kb import CARE
from care_kb.kb.objects import Grasp
from care_kb.symbolic.domain import domain
from care_kb.symbolic.types import GroundAction

Array = np.ndarray

#: Attributes whose absence is not an error: the value resolves to None.
OPTIONAL_ATTRIBUTES = frozenset({"symmetry_axis"})
#: Frames relative to the object's frame when closed (thesis Fig. 29), anchored at the start.
CLOSED_FRAME_ATTRIBUTES = frozenset({"handle_open", "handle_closed"})


# ------------------------------------------------------------------ parameter bindings
def domain_parameters() -> dict[str, tuple[str, ...]]:
    """Action name → parameter names (without ``?``), from the shipped domain (parsed once
    per process by :func:`care_kb.symbolic.domain.domain`)."""
    return {a.name: a.parameter_names for a in domain()}


def bind_parameters(action: GroundAction, param_names: Sequence[str] | None = None) -> dict[str, str]:
    """The action's parameter names bound to its arguments: ``pick bottle desk robot_arm`` →
    ``{"o": "bottle", "s": "desk", "m": "robot_arm"}``. ``param_names`` default to the
    domain's (leading ``?`` allowed)."""
    if param_names is None:
        table = domain_parameters()
        if action.name not in table:
            raise UserError(f"no action {action.name!r} in the domain; known: {', '.join(sorted(table))}")
        param_names = table[action.name]
    names = [n.lstrip("?") for n in param_names]
    if len(names) != len(action.args):
        raise UserError(f"{action}: {len(action.args)} arguments for parameters {', '.join(names)}")
    return dict(zip(names, action.args, strict=True))


# ------------------------------------------------------------------------ arg values
@dataclass(frozen=True, eq=False)
class ObjectArg:
    """A bound object: its frame each step, its pose and ``care:open`` state at the start."""

    name: str
    start: Array
    was_open: bool = False

    def world(self, ctx: ActivityContext) -> Array:
        return ctx.pose(self.name)

    def point(self, ctx: ActivityContext, query: Array | None = None) -> Array:
        return self.world(ctx)[:3, 3]


@dataclass(frozen=True, eq=False)
class RobotFrameArg:
    """``ee``, ``thumb`` or ``forefinger``."""

    name: str

    def world(self, ctx: ActivityContext) -> Array:
        return ctx.frame(self.name)

    def point(self, ctx: ActivityContext, query: Array | None = None) -> Array:
        return self.world(ctx)[:3, 3]


@dataclass(frozen=True, eq=False)
class FrameArg:
    """A class frame (toolframe, pouring frame, handle frames) relative to its owner's frame,
    or to ``anchor`` (a fixed world frame) when given."""

    owner: str
    attribute: str
    relative: Array
    anchor: Array | None = None

    def world(self, ctx: ActivityContext) -> Array:
        base = self.anchor if self.anchor is not None else ctx.pose(self.owner)
        return np.asarray(base @ self.relative, dtype=float)

    def point(self, ctx: ActivityContext, query: Array | None = None) -> Array:
        return self.world(ctx)[:3, 3]


@dataclass(frozen=True, eq=False)
class VectorArg:
    """A class vector in the owner's frame: a point (``hinge_point``) or a direction (axes)."""

    owner: str
    attribute: str
    local: Array

    def world_point(self, ctx: ActivityContext) -> Array:
        T = ctx.pose(self.owner)
        return np.asarray(T[:3, :3] @ self.local + T[:3, 3], dtype=float)

    def world_direction(self, ctx: ActivityContext) -> Array:
        return np.asarray(ctx.pose(self.owner)[:3, :3] @ self.local, dtype=float)

    def point(self, ctx: ActivityContext, query: Array | None = None) -> Array:
        return self.world_point(ctx)


@dataclass(frozen=True, eq=False)
class NumberArg:
    owner: str
    attribute: str
    value: float


@dataclass(frozen=True, eq=False)
class GraspSetArg:
    """The owner's grasp set: palm frames relative to the object, with finger distances, and
    the owner's symmetry axis (object frame; None for an asymmetric object)."""

    owner: str
    grasps: tuple[Grasp, ...]
    axis: Array | None = None

    @property
    def frames(self) -> list[Array]:
        return [g.frame for g in self.grasps]


def _roi_geometry(local: Array, T: Array, cache: dict[str, Any]) -> RoiGeometry:
    """The ROI ``local`` (object frame) in the world for the owner at ``T``, as a
    :class:`RoiGeometry`; ``cache`` keeps the last one, keyed by ``T`` bit for bit (a surface
    at rest is asked about every control step)."""
    key = T.tobytes()
    if cache.get("key") != key:
        cache["geometry"] = RoiGeometry((T[:3, :3] @ local.T).T + T[:3, 3])
        cache["key"] = key
    geometry: RoiGeometry = cache["geometry"]
    return geometry


@dataclass(frozen=True, eq=False)
class RoiArg:
    """The owner's region of interest: p1, p2, p3 in the object frame (one a row)."""

    owner: str
    local: Array
    _cache: dict[str, Any] = field(default_factory=dict, repr=False)

    def world(self, ctx: ActivityContext) -> Array:
        T = ctx.pose(self.owner)
        return np.asarray((T[:3, :3] @ self.local.T).T + T[:3, 3], dtype=float)

    def geometry(self, ctx: ActivityContext) -> RoiGeometry:
        """The world ROI's frame (cached while the owner keeps its pose)."""
        return _roi_geometry(self.local, ctx.pose(self.owner), self._cache)


@dataclass(frozen=True, eq=False)
class UprightArg:
    """The owner's upright orientation relative to the world (only the rotation is used)."""

    owner: str
    rotation: Array

    @property
    def up_local(self) -> Array:
        """The object axis that points up when upright (``Rᵀ·z``)."""
        return np.asarray(self.rotation.T @ np.array([0.0, 0.0, 1.0]), dtype=float)


@dataclass(frozen=True, eq=False)
class DistancePointArg:
    """The owner's ``get_distance_point`` (thesis Fig. 14), by its class's ``care:distancePoint``:

    ``frame`` the object frame; ``toolframe`` / ``centre`` a fixed point in the object frame
    (``offset``); ``roi`` the query point projected into the region of interest.
    """

    owner: str
    kind: str
    offset: Array | None = None
    roi: Array | None = None
    _cache: dict[str, Any] = field(default_factory=dict, repr=False)

    def point(self, ctx: ActivityContext, query: Array | None = None) -> Array:
        T = ctx.pose(self.owner)
        if self.kind == "roi" and self.roi is not None:
            q = T[:3, 3] if query is None else query
            return _roi_geometry(self.roi, T, self._cache).distance_point(q)
        if self.offset is not None:
            return np.asarray(T[:3, :3] @ self.offset + T[:3, 3], dtype=float)
        return T[:3, 3].copy()


ArgValue = (
    ObjectArg
    | RobotFrameArg
    | FrameArg
    | VectorArg
    | NumberArg
    | GraspSetArg
    | RoiArg
    | UprightArg
    | DistancePointArg
    | None
)


# ------------------------------------------------------------------------- resolution
def _camel(snake: str) -> str:
    head, *rest = snake.split("_")
    return head + "".join(w[:1].upper() + w[1:] for w in rest)


_REF = re.compile(r"^([A-Za-z][\w-]*)(?:\.([a-z][a-z0-9_]*))?$")


def _centre_offset(ctx: ActivityContext, name: str) -> Array:
    kb = ctx.kb
    shape = ctx.value(name, CARE.shape)
    if shape == CARE.Cylinder:
        return np.array([0.0, 0.0, 0.5 * kb.number(name, CARE.height, 0.0)])
    sx, sy, sz = (kb.number(name, p, 0.0) for p in (CARE.sizeX, CARE.sizeY, CARE.sizeZ))
    if bool(ctx.value(name, CARE.frameAtCorner)):
        return np.array([0.5 * sx, 0.5 * sy, 0.5 * sz])
    return np.array([0.0, 0.0, 0.5 * sz])


def _distance_point(ctx: ActivityContext, name: str) -> DistancePointArg:
    kind = str(ctx.value(name, CARE.distancePoint) or "frame")
    if kind == "roi":
        roi = ctx.roi(name)
        if roi is None:
            raise UserError(f"{name}: care:distancePoint 'roi' but no ROI points")
        return DistancePointArg(name, kind, roi=roi)
    if kind == "toolframe":
        tool = ctx.relative_pose(name, CARE.toolframe)
        return DistancePointArg(name, kind, offset=None if tool is None else tool[:3, 3])
    if kind == "centre":
        return DistancePointArg(name, kind, offset=_centre_offset(ctx, name))
    if kind != "frame":
        raise UserError(f"{name}: unknown care:distancePoint {kind!r} (frame, toolframe, centre, roi)")
    return DistancePointArg(name, kind)


def _closed_anchor(ctx: ActivityContext, obj: ObjectArg) -> Array:
    """The owner's frame when closed: the start pose, moved back along the rail if open."""
    if not obj.was_open:
        return obj.start
    closed = ctx.relative_pose(obj.name, CARE.handleClosed)
    opened = ctx.relative_pose(obj.name, CARE.handleOpen)
    if closed is None or opened is None:
        return obj.start
    return np.asarray(obj.start @ translation(closed[:3, 3] - opened[:3, 3]), dtype=float)


def _attribute(ctx: ActivityContext, obj: ObjectArg, attribute: str) -> ArgValue:
    name = obj.name
    if attribute == "grasp":
        grasps = ctx.grasps(name)
        if not grasps:
            raise UserError(f"{name} has no care:grasp")
        return GraspSetArg(name, grasps, ctx.relative_vector(name, CARE.symmetryAxis))
    if attribute == "distance_point":
        return _distance_point(ctx, name)
    if attribute == "roi":
        roi = ctx.roi(name)
        if roi is None:
            raise UserError(f"{name} has no ROI (care:roiPoint1..3)")
        return RoiArg(name, roi)
    prop = CARE[_camel(attribute)]
    kind = ctx.class_data("", f"range:{prop}", lambda: ctx.kb.graph.value(prop, RDFS.range))
    value = ctx.value(name, prop)
    if value is None:
        if attribute in OPTIONAL_ATTRIBUTES:
            return None
        raise UserError(f"{name} ({ctx.kb_class_of(name).split('#')[-1]}) has no care:{_camel(attribute)}")
    if attribute == "upright":
        rel = ctx.relative_pose(name, prop)
        assert rel is not None
        return UprightArg(name, rel[:3, :3])
    if kind == CARE.Pose:
        rel = ctx.relative_pose(name, prop)
        assert rel is not None
        anchor = _closed_anchor(ctx, obj) if attribute in CLOSED_FRAME_ATTRIBUTES else None
        return FrameArg(name, attribute, rel, anchor)
    if kind == CARE.Vector:
        vec = ctx.relative_vector(name, prop)
        assert vec is not None
        return VectorArg(name, attribute, vec)
    try:
        return NumberArg(name, attribute, float(value))
    except (TypeError, ValueError):
        raise UserError(f"{name}.{attribute}: cannot use {value!r} as a constraint arg") from None


def resolve_ref(ctx: ActivityContext, ref: str, bindings: Mapping[str, str]) -> ArgValue:
    """One ODB arg reference as a typed value (class data read now, poses later)."""
    if ref in ROBOT_FRAMES:
        return RobotFrameArg(ref)
    m = _REF.match(ref)
    if m is None:
        raise UserError(f"malformed constraint arg {ref!r}")
    param, attribute = m.group(1), m.group(2)
    if param not in bindings:
        raise UserError(f"constraint arg {ref!r}: {param!r} is not a parameter ({', '.join(bindings)})")
    name = bindings[param]
    obj = ObjectArg(name, ctx.pose(name), bool(ctx.value(name, CARE.open)))
    if attribute is None:
        return obj
    return _attribute(ctx, obj, attribute)


@dataclass(frozen=True)
class BoundConstraint:
    """A constraint with its args resolved for one activity run."""

    constraint: Constraint
    args: tuple[ArgValue, ...]


def resolve_args(
    ctx: ActivityContext, activity: Activity, bindings: Mapping[str, str]
) -> tuple[tuple[BoundConstraint, ...], ...]:
    """Every constraint of every phase with its args resolved (class data read once, here)."""
    objects: dict[str, ObjectArg] = {}
    phases = []
    for phase in activity.phases:
        bound = []
        for c in phase.constraints:
            values = []
            for ref in c.args:
                value = resolve_ref(ctx, ref, bindings)
                if isinstance(value, ObjectArg):  # one start snapshot per object
                    value = objects.setdefault(value.name, value)
                values.append(value)
            bound.append(BoundConstraint(c, tuple(values)))
        phases.append(tuple(bound))
    return tuple(phases)


def as_pose(value: Any, ctx: ActivityContext) -> Array:
    """The world frame of an arg that has one (objects, robot frames, class frames)."""
    if isinstance(value, ObjectArg | RobotFrameArg | FrameArg):
        return value.world(ctx)
    raise TypeError(f"{type(value).__name__} has no frame")


def as_point(value: Any, ctx: ActivityContext, query: Array | None = None) -> Array:
    """The world point of an arg (for a distance point, relative to ``query``)."""
    if hasattr(value, "point"):
        return np.asarray(value.point(ctx, query), dtype=float)
    raise TypeError(f"{type(value).__name__} has no point")


__all__ = [
    "ArgValue",
    "BoundConstraint",
    "DistancePointArg",
    "FrameArg",
    "GraspSetArg",
    "NumberArg",
    "ObjectArg",
    "RobotFrameArg",
    "RoiArg",
    "UprightArg",
    "VectorArg",
    "as_point",
    "as_pose",
    "bind_parameters",
    "domain_parameters",
    "resolve_args",
    "resolve_ref",
]
