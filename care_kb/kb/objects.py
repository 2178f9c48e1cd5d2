"""Typed access to instances and their classes' attributes, without SPARQL.

These are the reads the controller makes on the hot path, so they use direct triple lookups
and caches that every committed change invalidates. Attribute values come from the nearest
place that states any (the instance, its class, then superclasses nearest first), as the
ontology documents.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from rdflib import RDF, RDFS, XSD, BNode, Graph, Literal, URIRef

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


_POSE_VALUES = (CARE.x, CARE.y, CARE.z, CARE.qx, CARE.qy, CARE.qz, CARE.qw)
_POSE_VALUE_SET = frozenset(_POSE_VALUES)
_POSE, _POSE_CLASS, _DOUBLE = CARE.pose, CARE.Pose, XSD.double  # a Namespace lookup builds a URIRef


def pose_values(T: Array) -> list[float]:
    """``x y z qx qy qz qw`` of a pose as the KB stores them (rounded to 1e-9)."""
    p, q = pose_to_xyz_quat(T)
    return [round(float(v), 9) for v in (*p, *q)]


def pose_triples(node: BNode, T: Array) -> list[tuple[Any, Any, Any]]:
    triples: list[tuple[Any, Any, Any]] = [(node, RDF.type, CARE.Pose)]
    triples += [(node, prop, Literal(v)) for prop, v in zip(_POSE_VALUES, pose_values(T), strict=True)]
    return triples


def _rewrite_pose(graph: Graph, subject: Any, values: list[float]) -> bool:
    """Change the literals of ``subject``'s pose node in place to ``values`` (only those that
    differ); False, changing nothing, unless the node is a blank node of this subject alone
    holding exactly a type and the seven values (anything else is replaced whole)."""
    nodes = list(graph.objects(subject, _POSE))
    if len(nodes) != 1 or not isinstance(nodes[0], BNode):
        return False
    node = nodes[0]
    old: dict[Any, Any] = {}
    for p, o in graph.predicate_objects(node):
        if p in old or (p != RDF.type and p not in _POSE_VALUE_SET):
            return False
        old[p] = o
    if len(old) != 8 or old[RDF.type] != _POSE_CLASS:
        return False
    if any(s != subject for s in graph.subjects(_POSE, node)):  # shared: replace it
        return False
    for prop, v in zip(_POSE_VALUES, values, strict=True):
        o = old[prop]  # equal to Literal(v) (an xsd:double spelt repr(v)) is common: keep it
        if not (isinstance(o, Literal) and o.datatype == _DOUBLE and o.language is None
                and str.__eq__(o, repr(v))):
            graph.remove((node, prop, o))
            graph.add((node, prop, Literal(v)))
    return True


def add_pose(graph: Graph, subject: Any, T: Array) -> BNode:
    """State ``subject care:pose [ … ]`` for the 4×4 frame ``T``; the new pose node."""
    node = BNode()
    graph.add((subject, CARE.pose, node))
    for triple in pose_triples(node, np.asarray(T, dtype=float)):
        graph.add(triple)
    return node


POSE_PROPERTIES = frozenset({CARE.pose, CARE.x, CARE.y, CARE.z, CARE.qx, CARE.qy, CARE.qz, CARE.qw})
"""What a pose write (:meth:`ObjectAccess.set_poses`) touches, besides the pose node's type."""


def _pose_triple(triple: tuple[Any, Any, Any]) -> bool:
    s, p, o = triple
    return p in POSE_PROPERTIES or (p == RDF.type and o == _POSE_CLASS and isinstance(s, BNode))


def _instance_facts(change: Change) -> set[tuple[str, URIRef]] | None:
    """The (instance, property) pairs of a change's triples other than pose writes, when
    every one of them is a world instance's own (a fact, a type, or a triple of a blank value
    node the change links to one, such as a new spill's ``care:position``; None: some triple
    is not)."""
    triples = change.added | change.removed
    owners = {o: (s, p) for s, p, o in triples
              if isinstance(o, BNode) and isinstance(s, URIRef) and s.startswith(WORLD)}
    out: set[tuple[str, URIRef]] = set()
    for t in triples:
        if _pose_triple(t):
            continue
        s, p, _ = t
        if isinstance(s, BNode) and s in owners:
            s, p = owners[s]
        if not (isinstance(s, URIRef) and s.startswith(WORLD) and isinstance(p, URIRef)):
            return None
        out.add((local_name(s), p))
    return out


class ObjectAccess:
    """Reads (and pose writes) on world instances; mixed into the KnowledgeBase."""

    _depth = 0  # the KnowledgeBase's transaction depth: inside one, caches are not used

    def __init__(self, graph: Graph) -> None:
        self.graph = graph
        self._chains: dict[URIRef, tuple[URIRef, ...]] = {}
        self._poses: dict[str, Array] = {}
        self._instances: dict[URIRef | None, tuple[str, ...]] = {}
        self._named: frozenset[str] | None = None  # names with an rdf:type (``iri``)
        self._classes: dict[str, URIRef] = {}
        self._values: dict[tuple[str, URIRef], tuple[Any, ...]] = {}
        self._memo: dict[Any, Any] = {}

    def transaction(self, validate: bool = True) -> Any:  # provided by KnowledgeBase
        raise NotImplementedError

    def _invalidate_caches(self, change: Change | None) -> None:
        """Drop what a committed change (None: a rollback) may have made stale.

        Class chains follow the subclass axioms; instance lists, names and classes also the
        types of named subjects — not the ``care:Pose`` type of a pose's blank node, so the
        simulator's pose writes (ten a second) keep them; attribute values follow every change
        but a pose write (:data:`POSE_PROPERTIES` are never cached); poses follow every change,
        a pose write only for the instances it wrote. A change of world instances' own facts
        (no type, subjects in the world's namespace: the read-back's volumes) drops only the
        (instance, property) values it changed, and only the poses it wrote: an instance's
        value is its own statement before its class's, and world files state no classes.
        """
        if change is None:
            subclass = typed = other = True
        else:
            triples = change.added | change.removed
            subclass = any(p == RDFS.subClassOf for _, p, _ in triples)
            typed = subclass or any(p == RDF.type and isinstance(s, URIRef) for s, p, _ in triples)
            other = typed or not all(_pose_triple(t) for t in triples)
        if subclass:
            self._chains.clear()
        if typed:
            self._instances.clear()
            self._named = None
            self._classes.clear()
        own = None if change is None else _instance_facts(change)
        if own is None:
            self._memo.clear()  # class data changed (or a rollback)
        facts = None if typed else own
        if other and facts is None:
            self._values.clear()
            self._poses.clear()
        else:  # a pose write, instances' own facts: only the poses and the values it wrote
            assert change is not None
            for key in facts or ():
                self._values.pop(key, None)
            for name in self._posed(change):
                self._poses.pop(name, None)

    def class_memo(self, key: Any, compute: Callable[[], Any]) -> Any:
        """``compute()``, remembered under ``key`` until a committed change of anything but
        world instances' own triples (their facts, types, poses, value nodes): for what a higher layer
        derives from class data alone (a class's activities, loaded from the ODB's RDF in ~5
        ms: on the control step that first engages one, without this). Not inside a
        transaction, which reads the graph as it stands."""
        if self._depth:
            return compute()
        if key not in self._memo:
            self._memo[key] = compute()
        return self._memo[key]

    def _posed(self, change: Change) -> set[str]:
        """The instances whose pose a pose-only change touched (their pose link or node)."""
        names: set[str] = set()
        nodes: set[Any] = set()
        for s, p, _ in change.added | change.removed:
            if p == _POSE and isinstance(s, URIRef) and s.startswith(WORLD):
                names.add(local_name(s))
            elif isinstance(s, BNode):
                nodes.add(s)
        for node in nodes:  # edited in place, or removed with its link (then named above)
            for owner in self.graph.subjects(_POSE, node):
                if isinstance(owner, URIRef) and owner.startswith(WORLD):
                    names.add(local_name(owner))
        return names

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
        if self._depth:  # uncommitted changes: read the graph
            known = (iri, RDF.type, None) in self.graph
        else:
            if self._named is None:  # cached until a committed type change
                prefix = len(WORLD)
                self._named = frozenset(str(s)[prefix:] for s in self.graph.subjects(RDF.type, None)
                                        if isinstance(s, URIRef) and s.startswith(WORLD))
            known = name in self._named
        if not known:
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
        """The instance's most specific class (cached until a committed type change)."""
        cls = None if self._depth else self._classes.get(name)
        if cls is None:
            types = [o for o in self.graph.objects(self.iri(name), RDF.type) if isinstance(o, URIRef)]
            types.sort(key=lambda c: -len(self.class_chain(c)))
            cls = types[0]
            if not self._depth:
                self._classes[name] = cls
        return cls

    def is_a(self, name: str, cls: URIRef) -> bool:
        iri = WORLD[name]
        return any(
            isinstance(o, URIRef) and self.is_subclass(o, cls) for o in self.graph.objects(iri, RDF.type)
        )

    # -------------------------------------------------------------- attributes
    def values(self, name: str, prop: URIRef) -> list[Any]:
        """The attribute's values from the nearest place that states any (instance first).

        Cached per (instance, property) until a committed change other than a pose write
        (facts such as ``care:filled`` are asked every control step)."""
        cacheable = not self._depth and prop not in POSE_PROPERTIES
        if cacheable:
            cached = self._values.get((name, prop))
            if cached is not None:
                return list(cached)
        iri = self.iri(name)
        found: list[Any] = []
        for subject in (iri, *self.class_chain(self.class_of(name))):
            found = list(self.graph.objects(subject, prop))
            if found:
                break
        if cacheable:
            self._values[(name, prop)] = tuple(found)
        return found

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
        """Write poses (e.g. read back from the simulator) as one transaction.

        An instance's own blank pose node is rewritten in place, only the values that changed
        (the simulator writes the moving objects ten times a second, and each triple costs
        rdflib tens of µs); any other pose is replaced by a new node. The written poses are
        then cached as :meth:`pose` would read them back."""
        written: list[tuple[str, list[float]]] = []
        with self.transaction(validate=validate) as graph:
            for name, T in poses:
                iri = self.iri(name)
                values = pose_values(np.asarray(T, dtype=float))
                if not _rewrite_pose(graph, iri, values):
                    for old in list(graph.objects(iri, CARE.pose)):
                        graph.remove((old, None, None))
                        graph.remove((iri, CARE.pose, old))
                    add_pose(graph, iri, T)
                written.append((name, values))
        for name, values in written:
            self._poses[name] = pose_from_xyz_quat(values[:3], values[3:])

    def set_pose(self, name: str, T: Array) -> None:
        self.set_poses([(name, T)])
