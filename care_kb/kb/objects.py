"""Typed access to instances and their classes' attributes, without SPARQL.

These are the reads the controller makes on the hot path, so they use direct triple lookups
and caches that every committed change invalidates. Attribute values come from the nearest
place that states any (the instance, its class, then superclasses nearest first), as the
ontology documents.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from rdflib import RDF, RDFS, BNode, Graph, Literal, URIRef

from care_kb.errors import UserError
from care_kb.geometry.se3 import pose_from_xyz_quat, pose_to_xyz_quat
from care_kb.kb.events import Change
from care_kb.kb.namespaces import CARE, WORLD, local_name

Array = np.ndarray


@dataclass(frozen=True)
class Grasp:
    """One grasp of a grasp set: the palm frame relative to the object, and finger distances."""

    label: str
    frame: Array
    thumb_distance: float
    forefinger_distance: float


def read_pose(graph: Graph, node: Any) -> Array:
    """A care:Pose node as a 4×4 matrix (identity orientation when no quaternion is given)."""
    def num(prop: URIRef, default: float | None = None) -> float:
        value = graph.value(node, prop)
        if value is None:
            if default is None:
                raise UserError(f"pose {node} lacks care:{local_name(prop)}")
            return default
        return float(value)

    p = [num(CARE.x), num(CARE.y), num(CARE.z)]
    q = [num(CARE.qx, 0.0), num(CARE.qy, 0.0), num(CARE.qz, 0.0), num(CARE.qw, 1.0)]
    return pose_from_xyz_quat(p, q)


def read_vector(graph: Graph, node: Any) -> Array:
    return np.array([float(graph.value(node, p) or 0.0) for p in (CARE.x, CARE.y, CARE.z)])


def pose_triples(node: BNode, T: Array) -> list[tuple[Any, Any, Any]]:
    p, q = pose_to_xyz_quat(T)
    values = [*p, *q]
    props = (CARE.x, CARE.y, CARE.z, CARE.qx, CARE.qy, CARE.qz, CARE.qw)
    triples: list[tuple[Any, Any, Any]] = [(node, RDF.type, CARE.Pose)]
    triples += [(node, prop, Literal(round(float(v), 9))) for prop, v in zip(props, values, strict=True)]
    return triples


def add_pose(graph: Graph, subject: Any, T: Array) -> BNode:
    """State ``subject care:pose [ … ]`` for the 4×4 frame ``T``; the new pose node."""
    node = BNode()
    graph.add((subject, CARE.pose, node))
    for triple in pose_triples(node, np.asarray(T, dtype=float)):
        graph.add(triple)
    return node


class ObjectAccess:
    """Reads (and pose writes) on world instances; mixed into the KnowledgeBase."""

    def __init__(self, graph: Graph) -> None:
        self.graph = graph
        self._chains: dict[URIRef, tuple[URIRef, ...]] = {}
        self._poses: dict[str, Array] = {}
        self._instances: dict[URIRef | None, tuple[str, ...]] = {}

    def transaction(self, validate: bool = True) -> Any:  # provided by KnowledgeBase
        raise NotImplementedError

    def _invalidate_caches(self, change: Change | None) -> None:
        if change is None or any(t[1] in (RDFS.subClassOf, RDF.type) for t in change.added | change.removed):
            self._chains.clear()
            self._instances.clear()
        self._poses.clear()

    # ----------------------------------------------------------------- classes
    def class_chain(self, cls: URIRef) -> tuple[URIRef, ...]:
        """``cls`` and its superclasses, nearest first (breadth-first)."""
        chain = self._chains.get(cls)
        if chain is None:
            seen: list[URIRef] = []
            queue = deque([cls])
            while queue:
                c = queue.popleft()
                if c in seen:
                    continue
                seen.append(c)
                queue.extend(o for o in self.graph.objects(c, RDFS.subClassOf) if isinstance(o, URIRef))
            chain = self._chains[cls] = tuple(seen)
        return chain

    def is_subclass(self, cls: URIRef, ancestor: URIRef) -> bool:
        return ancestor in self.class_chain(cls)

    def known_classes(self) -> list[URIRef]:
        """Every class of the ontology and the ODB under care:Object or care:Content."""
        out = []
        for cls in set(self.graph.subjects(RDFS.subClassOf, None)) | {CARE.Object, CARE.Content}:
            if isinstance(cls, URIRef) and (
                self.is_subclass(cls, CARE.Object) or self.is_subclass(cls, CARE.Content)
            ):
                out.append(cls)
        return sorted(out)

    # --------------------------------------------------------------- instances
    def iri(self, name: str) -> URIRef:
        iri = WORLD[name]
        if (iri, RDF.type, None) not in self.graph:
            raise UserError(f"unknown object {name!r}; expected one of: {', '.join(self.instances())}")
        return iri

    def instances(self, cls: URIRef | None = None) -> list[str]:
        """Names of world instances (of ``cls`` and its subclasses when given), sorted.

        Cached per class until a transaction changes a type or a subclass axiom (the control
        loop asks every step which objects are containers or articulated); inside a
        transaction the graph is read as it stands."""
        in_transaction = bool(getattr(self, "_depth", 0))  # uncommitted changes: read the graph
        cached = None if in_transaction else self._instances.get(cls)
        if cached is None:
            names = []
            for s, o in self.graph.subject_objects(RDF.type):
                if not (isinstance(s, URIRef) and isinstance(o, URIRef) and s.startswith(WORLD)):
                    continue
                if cls is None or self.is_subclass(o, cls):
                    names.append(local_name(s))
            cached = tuple(sorted(set(names)))
            if not in_transaction:
                self._instances[cls] = cached
        return list(cached)

    def class_of(self, name: str) -> URIRef:
        """The instance's most specific class."""
        types = [o for o in self.graph.objects(self.iri(name), RDF.type) if isinstance(o, URIRef)]
        types.sort(key=lambda c: -len(self.class_chain(c)))
        return types[0]

    def is_a(self, name: str, cls: URIRef) -> bool:
        iri = WORLD[name]
        return any(
            isinstance(o, URIRef) and self.is_subclass(o, cls) for o in self.graph.objects(iri, RDF.type)
        )

    # -------------------------------------------------------------- attributes
    def values(self, name: str, prop: URIRef) -> list[Any]:
        """The attribute's values from the nearest place that states any (instance first)."""
        iri = self.iri(name)
        for subject in (iri, *self.class_chain(self.class_of(name))):
            found = list(self.graph.objects(subject, prop))
            if found:
                return found
        return []

    def value(self, name: str, prop: URIRef, default: Any = None) -> Any:
        found = self.values(name, prop)
        if not found:
            return default
        value = found[0]
        return value.toPython() if isinstance(value, Literal) else value

    def number(self, name: str, prop: URIRef, default: float | None = None) -> float:
        value = self.value(name, prop, default)
        if value is None:
            raise UserError(f"{name} has no care:{local_name(prop)}")
        return float(value)

    def relative_pose(self, name: str, prop: URIRef) -> Array | None:
        """A class-level frame (toolframe, pouring frame, handle frames) relative to the object."""
        node = self.value(name, prop)
        return None if node is None else read_pose(self.graph, node)

    def relative_vector(self, name: str, prop: URIRef) -> Array | None:
        node = self.value(name, prop)
        return None if node is None else read_vector(self.graph, node)

    def grasps(self, name: str) -> list[Grasp]:
        out = []
        for node in self.values(name, CARE.grasp):
            out.append(
                Grasp(
                    label=str(self.graph.value(node, RDFS.label) or "grasp"),
                    frame=read_pose(self.graph, self.graph.value(node, CARE.frame)),
                    thumb_distance=float(self.graph.value(node, CARE.thumbDistance)),
                    forefinger_distance=float(self.graph.value(node, CARE.forefingerDistance)),
                )
            )
        out.sort(key=lambda g: g.label)
        return out

    def roi(self, name: str) -> Array | None:
        """The ROI's three points p1, p2, p3 in the object frame (3×3, one point a row)."""
        points = [self.relative_vector(name, p) for p in (CARE.roiPoint1, CARE.roiPoint2, CARE.roiPoint3)]
        if any(p is None for p in points):
            return None
        return np.array(points)

    # ------------------------------------------------------------------- poses
    def pose(self, name: str) -> Array:
        """The instance's frame in the world (a copy: callers may change it freely)."""
        cached = self._poses.get(name)
        if cached is None:
            node = self.graph.value(self.iri(name), CARE.pose)
            if node is None:
                raise UserError(f"{name} has no care:pose")
            cached = self._poses[name] = read_pose(self.graph, node)
        return cached.copy()

    def world_frame(self, name: str, relative: Array) -> Array:
        return self.pose(name) @ relative

    def set_poses(self, poses: Iterable[tuple[str, Array]], validate: bool = False) -> None:
        """Write poses (e.g. read back from the simulator) as one transaction."""
        with self.transaction(validate=validate) as graph:
            for name, T in poses:
                iri = self.iri(name)
                for old in list(graph.objects(iri, CARE.pose)):
                    graph.remove((old, None, None))
                    graph.remove((iri, CARE.pose, old))
                add_pose(graph, iri, T)

    def set_pose(self, name: str, T: Array) -> None:
        self.set_poses([(name, T)])
