"""The read-back's own numbers, checked in Python instead of by pyshacl.

Ten times a second the simulator's read-back writes poses into the KB, and while a bottle
pours, volumes (:mod:`care_kb.sim.world_facts`). Validating such a write with pyshacl cost the
writer beside the loop 9 ms (volumes alone) to 30 ms (with the poses of the moving bottle),
every 0.1 s: the worker's Python then contended with the control loop for the interpreter lock
(docs/decisions.md, "The read-back's numbers"). What those writes can break is small and fixed
— the constraints of ``ontology/shapes.ttl`` that read ``care:volume`` or a pose's values — so
they are checked here, directly:

* a pose: a finite 4×4 frame (``care:PoseShape`` asks one number for each of ``x y z qx qy
  qz qw`` and a quaternion of unit length: :meth:`~care_kb.kb.objects.ObjectAccess.set_poses`
  writes one float literal each, the quaternion normalised from the frame's rotation, so what
  can go wrong is a NaN or an infinity);
* a volume: one numeric literal (``xsd:double``, ``xsd:decimal`` or ``xsd:integer``), ≥ 0
  (``care:ContainerShape``, ``care:SpillShape``);
* a spill the read-back creates or grows (:func:`care_kb.sim.world_facts.observed_changes`: a
  ``care:Spill`` with its label, surface, content, volume and a ``care:Vector`` position) —
  ``care:SpillShape``, the only shape that targets it or reads those facts: one volume as
  above, at most one content that is a ``care:Content``, at most one position of one number
  each for ``x y z`` (``care:VectorShape``). The first spill's node was the read-back's one
  write that pyshacl still checked, 20–40 ms of the worker (its new type retargets the shapes,
  so every touched node's shapes ran whole) while the loop waited for the commit.

All three are stricter than the shapes in one way: an infinite number is refused (SHACL's
``sh:minInclusive 0`` lets ``INF`` through). A volume is not checked against its container's
capacity: the shapes do not state that bound and the liquid model does not keep it (a
received pour is added whole); a spill's position may not be infinite either. Every other
change — an activity's effects, the read-back's facts (``on``, ``bound``, ``filled``,
``empty``), a person's update — keeps the full SHACL check. ``tests/test_kb_observed.py`` and
``tests/test_kb_observed_spills.py`` hold the two to the same verdicts and fail when a shape
starts reading these values in a way this module does not check.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
from rdflib import RDF, RDFS, XSD, BNode, Graph, Literal

from care_kb.kb.namespaces import CARE, local_name

NUMERIC = frozenset({XSD.double, XSD.decimal, XSD.integer})
"""The datatypes the shapes accept for a number (``sh:or`` of ``sh:datatype``)."""

POSE_VALUES = frozenset({CARE.x, CARE.y, CARE.z, CARE.qx, CARE.qy, CARE.qz, CARE.qw})
"""What :func:`pose_problems` stands for in a read-back that also changes facts: the shapes
check the facts, not the moving bottle's pose again (pyshacl's pose constraints were most of a
30–90 ms check beside the loop; ``KnowledgeBase.prechecked``)."""
EXPECTED = "expected one volume >= 0 in cubic metres"
Triple = tuple[Any, Any, Any]


SPILL_FACTS = frozenset({RDF.type, RDFS.label, CARE.landedOn, CARE.content, CARE.position})
"""What the read-back writes of a new spill besides its volume (``world_facts._spill_changes``)."""
VECTOR_VALUES = frozenset({CARE.x, CARE.y, CARE.z})


def own_facts(add: Iterable[Triple], remove: Iterable[Triple]) -> bool:
    """Whether a change of observed facts only replaces volumes and writes spills: each added
    triple a literal ``care:volume``, a new ``care:Spill``'s facts (:data:`SPILL_FACTS`) or a
    new position of a subject given a new volume (a spill grows: its position is the mean of
    where the liquid landed), and that position's ``care:Vector`` values; each removed one a
    volume or a position (with its values) of a subject given a new volume (no volume taken
    away, no other fact, no other new node)."""
    added, removed = list(add), list(remove)
    written = {s for s, p, o in added if p == CARE.volume and isinstance(o, Literal)}
    spills = {s for s, p, o in added if p == RDF.type and o == CARE.Spill and not isinstance(s, BNode)}
    moved = written | spills
    new_points = {o for s, p, o in added if p == CARE.position and s in moved and isinstance(o, BNode)}
    old_points = {o for s, p, o in removed if p == CARE.position and s in written}

    def point(s: object, p: object, o: object, points: set[Any]) -> bool:
        return s in points and ((p == RDF.type and o == CARE.Vector)
                                or (p in VECTOR_VALUES and isinstance(o, Literal)))

    def added_ok(s: Any, p: Any, o: Any) -> bool:
        if p == CARE.volume:
            return isinstance(o, Literal)
        if p == CARE.position:
            return o in new_points
        if s in spills and p in SPILL_FACTS:
            return p != RDF.type or o == CARE.Spill
        return point(s, p, o, new_points)

    def removed_ok(s: Any, p: Any, o: Any) -> bool:
        if p in (CARE.volume, CARE.position):
            return s in written
        return point(s, p, o, old_points)

    return all(added_ok(*t) for t in added) and all(removed_ok(*t) for t in removed)


def facts_problems(graph: Graph, add: Iterable[Triple]) -> list[str]:
    """What :func:`own_facts` changes break, in ``graph`` as changed: the volumes written
    (:func:`volume_problems`) and the spills written (:func:`spill_problems`)."""
    added = list(add)
    volumes = [s for s, p, _ in added if p == CARE.volume]
    spills = [s for s in dict.fromkeys(s for s, p, _ in added if p in (CARE.volume, CARE.position))
              if (s, RDF.type, CARE.Spill) in graph]
    return volume_problems(graph, volumes) + spill_problems(graph, spills)


def pose_problems(poses: Iterable[tuple[str, Any]]) -> list[str]:
    """One line per pose of ``(name, 4×4)`` that is not finite numbers."""
    return [f"{name} care:pose: a read-back pose must be finite numbers"
            for name, T in poses if not bool(np.isfinite(np.asarray(T, dtype=float)).all())]


def volume_problems(graph: Graph, subjects: Iterable[Any]) -> list[str]:
    """One line per subject whose ``care:volume`` in ``graph`` is not one finite number ≥ 0."""
    problems = []
    for s in dict.fromkeys(subjects):
        values = list(graph.objects(s, CARE.volume))
        where = local_name(s)
        if len(values) != 1:
            problems.append(f"{where} volume: has {len(values)} values; {EXPECTED}")
            continue
        value = values[0]
        number = None
        if isinstance(value, Literal) and value.datatype in NUMERIC and value.value is not None:
            number = float(value.value)
        if number is None:
            problems.append(f"{where} volume: {value!r} is not a number; {EXPECTED}")
        elif not (math.isfinite(number) and number >= 0.0):
            problems.append(f"{where} volume: {value} is not a finite volume >= 0 in cubic metres")
    return problems


def spill_problems(graph: Graph, spills: Iterable[Any]) -> list[str]:
    """One line per violation of ``care:SpillShape`` by each spill in ``graph`` but its volume
    (:func:`volume_problems`): at most one content, a ``care:Content``; at most one position,
    with one finite number for each of ``x y z``."""
    problems = []
    for s in dict.fromkeys(spills):
        where = local_name(s)
        contents = list(graph.objects(s, CARE.content))
        if len(contents) > 1:
            problems.append(f"{where} content: a spill is of one care:Content at most")
        for c in contents:
            kinds = {k for t in graph.objects(c, RDF.type)
                     for k in graph.transitive_objects(t, RDFS.subClassOf)}
            if CARE.Content not in kinds:
                problems.append(f"{where} content: {c.n3()} is not a care:Content")
        positions = list(graph.objects(s, CARE.position))
        if len(positions) > 1:
            problems.append(f"{where} position: has {len(positions)} values; expected one at most")
        for node in positions:
            for axis in (CARE.x, CARE.y, CARE.z):
                values = list(graph.objects(node, axis))
                v = values[0] if len(values) == 1 else None
                if not (isinstance(v, Literal) and v.datatype in NUMERIC and v.value is not None
                        and math.isfinite(float(v.value))):
                    problems.append(f"{where} position {local_name(axis)}: expected one finite number")
    return problems
