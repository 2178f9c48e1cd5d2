"""Distance points (thesis Fig. 14): where an object is, as seen from a query point.

Each class names its ``get_distance_point`` in the ODB as ``care:distancePoint``:

* ``frame`` — the object frame's origin (the manipulator: its base);
* ``toolframe`` — the toolframe's origin (a drawer's handle); the frame if it has none;
* ``centre`` — the middle of its shape from the class dimensions (box: half its size, from
  the corner when ``care:frameAtCorner``, else above the bottom centre; cylinder: half its
  height above the bottom centre); the frame if it has no dimensions;
* ``roi`` — the query point projected on the region of interest's plane and clamped into it
  (a table's top: an object above the middle of a table is near it, although the table's
  frame is at a corner).

The class data are read once per object (typed accessors, no SPARQL); the world points are
cached per object and dropped when its pose changes (:meth:`DistancePoints.moved`, called by
the sync layer on the KB's change events), so ranking and reach tests touch no RDF.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from rdflib import URIRef

from care_kb.geometry import RoiGeometry, pose_from_xyz_quat
from care_kb.kb import CARE, WORLD, KnowledgeBase

Array = npt.NDArray[np.float64]

KINDS = ("frame", "toolframe", "centre", "roi")


@dataclass(frozen=True)
class PointSpec:
    """An object's distance-point rule: ``kind`` and its data in the object frame."""

    kind: str
    local: Array | None = None  # toolframe / centre offset (3,)
    roi: Array | None = None  # roi: p1, p2, p3 (3×3, a point a row)


def point_spec(kb: KnowledgeBase, name: str) -> PointSpec:
    """Read an object's distance-point rule from the ODB (class data, nearest first)."""
    kind = str(kb.value(name, CARE.distancePoint, "frame"))
    if kind == "roi":
        roi = kb.roi(name)
        if roi is not None:
            return PointSpec("roi", roi=roi)
        kind = "centre"  # a surface without an ROI: its middle
    if kind == "toolframe":
        tool = kb.relative_pose(name, CARE.toolframe)
        if tool is not None:
            return PointSpec("toolframe", local=tool[:3, 3].copy())
        return PointSpec("frame")
    if kind == "centre":
        centre = shape_centre(kb, name)
        return PointSpec("centre", local=centre) if centre is not None else PointSpec("frame")
    return PointSpec("frame")


def shape_centre(kb: KnowledgeBase, name: str) -> Array | None:
    """The middle of the object's shape in its frame, from the class dimensions."""
    shape = kb.value(name, CARE.shape)
    if shape == CARE.Cylinder:
        height = kb.value(name, CARE.height)
        return None if height is None else np.array([0.0, 0.0, float(height) / 2])
    sizes = [kb.value(name, p) for p in (CARE.sizeX, CARE.sizeY, CARE.sizeZ)]
    if any(s is None for s in sizes):
        return None
    sx, sy, sz = (float(s) for s in sizes)
    if kb.value(name, CARE.frameAtCorner, False):
        return np.array([sx / 2, sy / 2, sz / 2])
    return np.array([0.0, 0.0, sz / 2])


#: properties an instance may state itself to override its class's distance point
POINT_PROPERTIES = (
    CARE.distancePoint, CARE.shape, CARE.sizeX, CARE.sizeY, CARE.sizeZ, CARE.height,
    CARE.frameAtCorner, CARE.toolframe, CARE.roiPoint1, CARE.roiPoint2, CARE.roiPoint3,
)

_OVERRIDES = frozenset(POINT_PROPERTIES)
_POSE_KEYS = {CARE.x: 0, CARE.y: 1, CARE.z: 2, CARE.qx: 3, CARE.qy: 4, CARE.qz: 5, CARE.qw: 6}


def read_world_pose(kb: KnowledgeBase, name: str) -> Array | None:
    """The instance's pose by two triple lookups (None without one): cheaper than eight."""
    node = kb.graph.value(WORLD[name], CARE.pose)
    if node is None:
        return None
    return _pose_of_node(kb, node)


def _pose_of_node(kb: KnowledgeBase, node: object) -> Array:
    values = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    for p, o in kb.graph.predicate_objects(node):  # type: ignore[arg-type]
        i = _POSE_KEYS.get(p)  # type: ignore[call-overload]
        if i is not None:
            values[i] = float(o)  # type: ignore[arg-type]
    return pose_from_xyz_quat(values[:3], values[3:])


class DistancePoints:
    """Per-object distance-point rules and cached world geometry.

    Rules are cached per class (an instance that overrides one of :data:`POINT_PROPERTIES`
    gets its own); poses are cached per object until :meth:`moved` drops them.
    """

    def __init__(self, kb: KnowledgeBase) -> None:
        self.kb = kb
        self._specs: dict[str, PointSpec] = {}
        self._class_specs: dict[URIRef, PointSpec] = {}
        self._poses: dict[str, Array | None] = {}
        self._world: dict[str, Array | RoiGeometry | None] = {}  # world point, or world ROI

    def learn(self, names: Iterable[str]) -> None:
        """Read the rules and poses of these objects now (at creation / when added)."""
        names = list(names)
        for name in names:
            self._specs[name] = self._read_spec(name)
            self._world.pop(name, None)
        self.preload(names)

    def preload(self, names: Iterable[str]) -> None:
        """Read the poses of these objects (many: in one pass over the pose triples)."""
        wanted = set(names)
        for name in wanted:
            self._poses[name] = None
            self._world.pop(name, None)
        if len(wanted) <= 64:  # a few: look each up
            for name in wanted:
                self._poses[name] = read_world_pose(self.kb, name)
            return
        prefix = str(WORLD)
        for s, _, node in self.kb.graph.triples((None, CARE.pose, None)):
            text = str(s)
            if text.startswith(prefix) and text[len(prefix) :] in wanted:
                self._poses[text[len(prefix) :]] = _pose_of_node(self.kb, node)

    def _read_spec(self, name: str) -> PointSpec:
        if _OVERRIDES.intersection(self.kb.graph.predicates(WORLD[name])):
            return point_spec(self.kb, name)
        cls = self.kb.class_of(name)
        spec = self._class_specs.get(cls)
        if spec is None:
            spec = self._class_specs[cls] = point_spec(self.kb, name)
        return spec

    def reset(self) -> None:
        """Forget every rule and pose (an ODB class changed)."""
        self._specs.clear()
        self._class_specs.clear()
        self._poses.clear()
        self._world.clear()

    def forget(self, name: str) -> None:
        self._specs.pop(name, None)
        self._world.pop(name, None)
        self._poses.pop(name, None)

    def moved(self, names: Iterable[str]) -> None:
        """These objects' poses changed: drop their cached world geometry."""
        for name in names:
            self._world.pop(name, None)
            self._poses.pop(name, None)

    def spec(self, name: str) -> PointSpec:
        spec = self._specs.get(name)
        if spec is None:
            spec = self._specs[name] = self._read_spec(name)
        return spec

    def pose(self, name: str) -> Array | None:
        """The object's pose (cached; None if it has no pose). Do not modify it."""
        if name in self._poses:
            return self._poses[name]
        T = read_world_pose(self.kb, name)
        self._poses[name] = T
        return T

    def frame(self, name: str) -> Array | None:
        """The object's frame origin in the world (None if it has no pose)."""
        T = self.pose(name)
        return None if T is None else T[:3, 3]

    def _world_data(self, name: str) -> Array | RoiGeometry | None:
        if name in self._world:
            return self._world[name]
        spec = self.spec(name)
        T = self.pose(name)
        data: Array | RoiGeometry | None
        if T is None:
            data = None
        elif spec.kind == "roi":
            assert spec.roi is not None
            data = RoiGeometry(spec.roi @ T[:3, :3].T + T[:3, 3])
        elif spec.local is not None:
            data = T[:3, :3] @ spec.local + T[:3, 3]
        else:
            data = T[:3, 3].copy()
        self._world[name] = data
        return data

    def point(self, name: str, query: npt.ArrayLike) -> Array | None:
        """``get_distance_point`` of ``name`` for a query point (None if it has no pose)."""
        data = self._world_data(name)
        if data is None:
            return None
        if isinstance(data, RoiGeometry):
            return data.distance_point(np.asarray(query, dtype=float))
        return data

    def distance(self, name: str, query: npt.ArrayLike) -> float:
        """Distance from ``query`` to the object's distance point (inf if it has no pose)."""
        q = np.asarray(query, dtype=float)
        p = self.point(name, q)
        if p is None:
            return float("inf")
        (x, y, z), (a, b, c) = q.tolist(), p.tolist()
        dx, dy, dz = x - a, y - b, z - c
        return math.sqrt(dx * dx + dy * dy + dz * dz)  # np.linalg.norm's arithmetic, cheaper
