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
  (``care:ContainerShape``, ``care:SpillShape``).

Both are stricter than the shapes in one way: an infinite number is refused (SHACL's
``sh:minInclusive 0`` lets ``INF`` through). A volume is not checked against its container's
capacity: the shapes do not state that bound and the liquid model does not keep it (a
received pour is added whole). Every other change — an activity's effects, the read-back's
facts (``on``, ``bound``, ``filled``, ``empty``, a new spill), a person's update — keeps the
full SHACL check. ``tests/test_kb_observed.py`` holds the two to the same verdicts and fails
when a shape starts reading these values in a way this module does not check.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
from rdflib import XSD, Graph, Literal

from care_kb.kb.namespaces import CARE, local_name

NUMERIC = frozenset({XSD.double, XSD.decimal, XSD.integer})
"""The datatypes the shapes accept for a number (``sh:or`` of ``sh:datatype``)."""

POSE_VALUES = frozenset({CARE.x, CARE.y, CARE.z, CARE.qx, CARE.qy, CARE.qz, CARE.qw})
"""What :func:`pose_problems` stands for in a read-back that also changes facts: the shapes
check the facts, not the moving bottle's pose again (pyshacl's pose constraints were most of a
30–90 ms check beside the loop; ``KnowledgeBase.prechecked``)."""
EXPECTED = "expected one volume >= 0 in cubic metres"
Triple = tuple[Any, Any, Any]


def numbers_only(add: Iterable[Triple], remove: Iterable[Triple]) -> bool:
    """Whether a change of observed facts only replaces volumes: each added triple a literal
    ``care:volume``, each removed one a ``care:volume`` of a subject given a new one (no new
    node, no other fact, no volume taken away)."""
    added = list(add)
    written = {s for s, _, _ in added}
    return (all(p == CARE.volume and isinstance(o, Literal) for _, p, o in added)
            and all(p == CARE.volume and s in written for s, p, _ in remove))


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
