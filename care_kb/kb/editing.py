"""Editing a world: adding and removing instances with their required facts, footprints,
collision and support checks, a deterministic free-spot search, and class-file checks.

This is the logic behind ``care-kb objects add|remove`` and ``care-kb classes add``, usable from
Python too::

    kb = KnowledgeBase.from_file("my_world.ttl")
    added = add_object(kb, "cup2", resolve_class(kb, "Cup"), on="desk")   # a free spot
    added = add_object(kb, "cup3", CARE.Cup, at=pose_at(0.6, 0.3, 0.72))  # support inferred
    remove_object(kb, "cup2")
    kb.save("my_world.ttl")

Every change is one KB transaction (validated against the SHACL shapes, rolled back on any
error); a refused change raises :class:`~care_kb.errors.UserError` naming what was wrong.

Geometry (documented approximations): objects stand upright and only their yaw counts; a
footprint is the class's shape seen from above — a circle of ``care:radius`` for a Cylinder,
a ``care:sizeX`` × ``care:sizeY`` rectangle for a Box or CompositeShape (about the frame, or
from its corner when ``care:frameAtCorner`` is true) — extruded over ``care:height`` /
``care:sizeZ`` from the frame up. Classes without dimensions (the manipulator) have no
footprint and are never obstacles. Two objects collide when their footprints overlap by more
than :data:`PENETRATION` and their height intervals overlap by more than :data:`PENETRATION`
(touching is fine). A portable object rests on its support when its frame is within
:data:`REST_TOLERANCE` of the support's region-of-interest plane and inside the ROI.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass
from decimal import Decimal
from typing import Any

import numpy as np
from rdflib import RDF, RDFS, BNode, Graph, Literal, URIRef

from care_kb.errors import UserError
from care_kb.geometry import yaw_of
from care_kb.kb.classfiles import (
    ClassFile,
    check_class_file,
    class_sources,
    domain_actions,
    install_class_file,
    known_functions,
    static_base,
)
from care_kb.kb.events import Change
from care_kb.kb.knowledge_base import KnowledgeBase
from care_kb.kb.namespaces import CARE, MAX_NAME_LENGTH, WORLD, is_valid_name, local_name
from care_kb.kb.objects import pose_triples
from care_kb.kb.placement import (
    CLEARANCE,
    GRID_STEP,
    MAX_CANDIDATES,
    PENETRATION,
    REST_TOLERANCE,
    Array,
    Footprint,
    RoiPlane,
    _footprints,
    _is_concrete,
    class_footprint,
    class_value,
    collisions,
    footprint,
    free_spot,
    parse_at,
    pose_at,
    resolve_class,
    rest_error,
    roi_plane,
    short,
    support_under,
)

__all__ = [
    "CLEARANCE", "GRID_STEP", "MAX_CANDIDATES", "PENETRATION", "REST_TOLERANCE",
    "Added", "ClassFile", "Footprint", "Removed", "RoiPlane",
    "add_object", "check_class_file", "class_footprint", "class_sources",
    "class_value", "collisions", "domain_actions", "footprint", "free_spot", "geometry_problems",
    "install_class_file", "known_functions", "object_summary", "parse_at", "pose_at",
    "remove_object", "resolve_class", "rest_error", "roi_plane", "short", "static_base",
    "support_under",
]

# -------------------------------------------------------------------- adding objects
@dataclass(frozen=True)
class Added:
    """What :func:`add_object` did."""

    name: str
    cls: URIRef
    pose: Array | None
    support: str | None
    chosen: bool  # the free-spot search chose the pose
    warnings: tuple[str, ...]
    change: Change


@contextlib.contextmanager
def _capture(kb: KnowledgeBase) -> Iterator[list[Change]]:
    captured: list[Change] = []
    kb.subscribe(captured.append)
    try:
        yield captured
    finally:
        kb.unsubscribe(captured.append)


def _check_new_name(kb: KnowledgeBase, name: str) -> URIRef:
    if not is_valid_name(name):
        shown = repr(name) if len(name) <= 80 else f"{name[:40]!r}... ({len(name)} characters)"
        raise UserError(
            f"invalid name {shown}: a letter or _, then letters, digits, _ or -, at most "
            f"{MAX_NAME_LENGTH} characters (it is also a PDDL name)"
        )
    iri = WORLD[name]
    if (iri, None, None) in kb.graph or (None, None, iri) in kb.graph:
        what = short(kb.class_of(name)) if kb.has_instance(name) else "a name in use"
        raise UserError(
            f"duplicate name {name!r}: the world already has {name} ({what}); choose another name"
        )
    return iri


def _content(kb: KnowledgeBase, text: str) -> URIRef:
    contents = kb.instances(CARE.Content)
    if text in contents:
        return WORLD[text]
    by_class = [c for c in contents if local_name(kb.class_of(c)).lower() == text.lower()]
    if len(by_class) == 1:
        return WORLD[by_class[0]]
    listing = ", ".join(contents) or "(none in this world)"
    raise UserError(f"unknown content {text!r}; expected one of: {listing}")


def _support(kb: KnowledgeBase, name: str) -> str:
    supports = kb.instances(CARE.Support)
    listing = ", ".join(supports) or "(none in this world)"
    if not kb.has_instance(name):
        raise UserError(f"--on {name!r}: unknown object; objects can be put on: {listing}")
    if not kb.is_a(name, CARE.Support):
        raise UserError(
            f"--on {name!r}: {name} is a {short(kb.class_of(name))}, not a support (care:Support); "
            f"objects can be put on: {listing}"
        )
    return name


def add_object(
    kb: KnowledgeBase,
    name: str,
    cls: URIRef,
    *,
    on: str | None = None,
    at: Array | None = None,
    filled_with: str | None = None,
) -> Added:
    """Add instance ``name`` of ``cls`` with the facts its shapes require, as one transaction.

    Required facts: a manipulator is ``care:free true``; a container ``care:empty true``, or
    ``care:filled`` ``filled_with`` and ``care:empty false``; a bottle ``care:opened true``; an
    articulated object ``care:open false``; a surface ``care:clean false``; a portable object
    ``care:on`` its support. A portable object goes ``on`` a support: at a free spot when ``at``
    is not given, else at ``at`` if it rests there (the support is inferred when ``on`` is not
    given). A pose that collides with another object or floats is refused. Content instances
    (``water``) take no pose. Filling a container with a content its class does not
    ``care:accepts`` is allowed (it is a fact about the world) and returned as a warning.
    """
    iri = _check_new_name(kb, name)
    if cls not in kb.known_classes():
        raise UserError(f"unknown class {short(cls)}")
    if not _is_concrete(kb, cls):
        concrete = sorted(
            local_name(c) for c in kb.known_classes() if _is_concrete(kb, c) and kb.is_subclass(c, cls)
        )
        raise UserError(
            f"{short(cls)} is abstract (no care:shape); expected a concrete class, "
            f"e.g. {', '.join(concrete) or 'Cup'}"
        )
    warnings: list[str] = []
    triples: list[tuple[Any, Any, Any]] = [(iri, RDF.type, cls)]

    def isa(ancestor: URIRef) -> bool:
        return kb.is_subclass(cls, ancestor)

    if isa(CARE.Content):
        if on or at is not None or filled_with:
            raise UserError(f"{short(cls)} is a content: it takes no --on, --at or --filled-with")
        return _commit(kb, name, cls, triples, None, None, False, warnings)

    if filled_with is not None and not isa(CARE.Container):
        raise UserError(f"--filled-with: a {short(cls)} is not a container (care:Container)")
    portable = isa(CARE.Portable)
    if on is not None and not portable:
        raise UserError(
            f"--on: a {short(cls)} is not portable, so it is not put on a support; "
            "give its pose with --at X,Y,Z[,YAW]"
        )
    support: str | None = None
    chosen = False
    if portable:
        if on is not None:
            support = _support(kb, on)
        if at is None:
            if support is None:
                raise UserError(
                    f"a {short(cls)} is portable: give --on SUPPORT (a free spot is chosen) "
                    "or --at X,Y,Z[,YAW]"
                )
            pose = free_spot(kb, cls, support)
            chosen = True
        else:
            pose = np.asarray(at, dtype=float)
            if support is None:
                support = support_under(kb, pose)
                if support is None:
                    raise UserError(f"{name} at {_xyz(pose)} {_nowhere(kb, pose)}")
            else:
                problem = rest_error(kb, support, pose)
                if problem:
                    raise UserError(f"{name} at {_xyz(pose)} {problem}")
        triples.append((iri, CARE.on, WORLD[support]))
    else:
        if at is None:
            raise UserError(f"a {short(cls)} needs its pose: --at X,Y,Z[,YAW]")
        pose = np.asarray(at, dtype=float)
    fp = class_footprint(kb, cls, pose, name)
    if fp is not None and not chosen:
        hit = collisions(kb, fp, exclude=[support] if support else [])
        if hit:
            raise UserError(
                f"{name} at {_xyz(pose)} collides with {', '.join(hit)} (their footprints overlap)"
            )

    node = BNode()
    triples.append((iri, CARE.pose, node))
    triples += pose_triples(node, pose)
    if isa(CARE.Manipulator):
        triples.append((iri, CARE.free, Literal(True)))
    if isa(CARE.Container):
        if filled_with is None:
            triples.append((iri, CARE.empty, Literal(True)))
        else:
            content = _content(kb, filled_with)
            triples += [(iri, CARE.filled, content), (iri, CARE.empty, Literal(False))]
            accepted = _accepted(kb, cls)
            content_cls = kb.class_of(local_name(content))
            if accepted and not any(kb.is_subclass(content_cls, a) for a in accepted):
                warnings.append(
                    f"a {short(cls)} does not accept {local_name(content)} (care:accepts "
                    f"{', '.join(short(a) for a in accepted)}); added anyway: "
                    "pouring into it will be impossible"
                )
    if isa(CARE.Bottle):
        triples.append((iri, CARE.opened, Literal(True)))
    if isa(CARE.Articulated):
        triples.append((iri, CARE.open, Literal(False)))
    if isa(CARE.Surface):
        triples.append((iri, CARE.clean, Literal(False)))
    return _commit(kb, name, cls, triples, pose, support, chosen, warnings)


def _nowhere(kb: KnowledgeBase, pose: Array) -> str:
    """Why a pose rests on no support: floating over the nearest one below, or over none."""
    below: list[tuple[float, str]] = []
    planes = []
    for s in kb.instances(CARE.Support):
        if kb.roi(s) is None or kb.graph.value(WORLD[s], CARE.pose) is None:
            continue
        plane = roi_plane(kb, s)
        planes.append(plane.describe())
        a, b, d = plane.coordinates(pose[:3, 3])
        if 0 <= a <= 1 and 0 <= b <= 1 and d > -REST_TOLERANCE:
            below.append((d, s))
    if below:
        return str(rest_error(kb, min(below)[1], pose))
    listing = "; ".join(planes) or "there are no supports in this world"
    return f"floats: it is over no support's region of interest ({listing})"


def _accepted(kb: KnowledgeBase, cls: URIRef) -> list[URIRef]:
    for c in kb.class_chain(cls):
        found = [o for o in kb.graph.objects(c, CARE.accepts) if isinstance(o, URIRef)]
        if found:
            return sorted(found)
    return []


def _commit(
    kb: KnowledgeBase,
    name: str,
    cls: URIRef,
    triples: list[tuple[Any, Any, Any]],
    pose: Array | None,
    support: str | None,
    chosen: bool,
    warnings: list[str],
) -> Added:
    with _capture(kb) as captured, kb.transaction() as graph:
        for triple in triples:
            graph.add(triple)
    change = captured[0] if captured else Change()
    return Added(name, cls, pose, support, chosen, tuple(warnings), change)


def _xyz(pose: Array) -> str:
    x, y, z = (float(v) for v in pose[:3, 3])
    return f"({x:.3f}, {y:.3f}, {z:.3f})"


# ------------------------------------------------------------------- removing objects
@dataclass(frozen=True)
class Removed:
    """What :func:`remove_object` did."""

    name: str
    freed: tuple[str, ...]  # manipulators that held the object and are free now
    change: Change


def _closure(graph: Graph, node: Any, seen: set[Any]) -> Iterator[tuple[Any, Any, Any]]:
    """The triples of ``node`` and of the blank nodes it owns (its pose, lists), recursively."""
    for triple in list(graph.triples((node, None, None))):
        yield triple
        o = triple[2]
        if isinstance(o, BNode) and o not in seen:
            seen.add(o)
            yield from _closure(graph, o, seen)


def remove_object(kb: KnowledgeBase, name: str) -> Removed:
    """Remove an instance, its pose node and every fact mentioning it, as one transaction.

    Refused (naming them) while other instances refer to it: objects ``on`` a support, things
    ``bound`` to a manipulator, containers ``filled`` with a content, parts ``partOf`` it.
    Removing an object held by a manipulator sets that manipulator ``care:free true``.
    """
    iri = kb.iri(name)
    referrers = sorted(
        (local_name(str(s)), short(p))
        for s, p, _ in kb.graph.triples((None, None, iri))
        if s != iri and not isinstance(s, BNode)
    )
    if referrers:
        listing = ", ".join(f"{s} {p} {name}" for s, p in referrers)
        raise UserError(
            f"cannot remove {name}: other objects refer to it ({listing}); remove or change them first"
        )
    holders = [local_name(m) for m in kb.graph.objects(iri, CARE.bound) if isinstance(m, URIRef)]
    doomed = list(_closure(kb.graph, iri, set()))
    with _capture(kb) as captured, kb.transaction() as graph:
        for triple in doomed:
            graph.remove(triple)
        for m in holders:
            still_held = any(s != iri for s in graph.subjects(CARE.bound, WORLD[m]))
            if not still_held:
                graph.set((WORLD[m], CARE.free, Literal(True)))
    change = captured[0] if captured else Change()
    return Removed(name, tuple(holders), change)


# -------------------------------------------------------------------------- listing
def object_summary(kb: KnowledgeBase, name: str) -> dict[str, Any]:
    """Name, class, pose (x y z yaw) and world facts of one instance, JSON-ready."""
    iri = kb.iri(name)
    out: dict[str, Any] = {"name": name, "class": short(kb.class_of(name))}
    if kb.graph.value(iri, CARE.pose) is not None:
        T = kb.pose(name)
        out["pose"] = {
            "x": round(float(T[0, 3]), 4),
            "y": round(float(T[1, 3]), 4),
            "z": round(float(T[2, 3]), 4),
            "yaw": round(float(yaw_of(T)), 4),
        }
    else:
        out["pose"] = None
    facts: dict[str, Any] = {}
    for _, p, o in sorted(kb.graph.triples((iri, None, None))):
        if p in (RDF.type, CARE.pose, RDFS.label):
            continue
        key = local_name(str(p)) if str(p).startswith(str(CARE)) else short(p)
        value: Any
        if isinstance(o, Literal):
            value = o.toPython()
            if isinstance(value, Decimal):
                value = float(value)
            elif not isinstance(value, bool | int | float | str):
                value = str(o)
        elif isinstance(o, URIRef) and str(o).startswith(str(WORLD)):
            value = local_name(o)
        else:
            value = short(o)
        if key in facts:
            previous = facts[key]
            facts[key] = [*previous, value] if isinstance(previous, list) else [previous, value]
        else:
            facts[key] = value
    out["facts"] = facts
    return out


# ------------------------------------------------------------------ world geometry
def geometry_problems(kb: KnowledgeBase) -> list[str]:
    """Portable objects ``on`` a support that do not rest on it, and colliding objects."""
    problems: list[str] = []
    for name in kb.instances(CARE.Portable):
        if kb.graph.value(WORLD[name], CARE.pose) is None:
            continue
        for s in kb.graph.objects(WORLD[name], CARE.on):
            support = local_name(str(s))
            if kb.has_instance(support) and kb.is_a(support, CARE.Support):
                problem = rest_error(kb, support, kb.pose(name))
                if problem:
                    problems.append(f"{name} (on {support}) {problem}")
    related: set[frozenset[str]] = set()
    for s, p, o in kb.graph.triples((None, None, None)):
        if p in (CARE.on, CARE.partOf) and isinstance(s, URIRef) and isinstance(o, URIRef):
            related.add(frozenset((local_name(s), local_name(o))))
    fps = sorted(_footprints(kb), key=lambda f: f.centre[0] - f.bound_radius)
    active: list[Footprint] = []
    for fp in fps:  # sweep along x: only neighbours whose x ranges overlap are compared
        left = fp.centre[0] - fp.bound_radius
        active = [a for a in active if a.centre[0] + a.bound_radius > left]
        for other in active:
            if frozenset((fp.name, other.name)) not in related and fp.overlaps(other):
                a, b = sorted((fp.name, other.name))
                problems.append(f"{a} and {b} collide (their footprints overlap)")
        active.append(fp)
    return sorted(problems)


