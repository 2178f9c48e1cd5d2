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
import math
import re
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from decimal import Decimal
from pathlib import Path
from typing import Any

import numpy as np
from rdflib import OWL, RDF, RDFS, BNode, Graph, Literal, URIRef

from care_kb import paths
from care_kb.errors import UserError, ValidationError
from care_kb.geometry import make_pose, rot_z, yaw_of
from care_kb.kb import fastshacl, loading
from care_kb.kb.events import Change
from care_kb.kb.knowledge_base import KnowledgeBase
from care_kb.kb.namespaces import CARE, PREFIXES, WORLD, is_valid_name, local_name
from care_kb.kb.objects import ObjectAccess, pose_triples

Array = np.ndarray

#: A portable object rests on its support when its frame is this close to the ROI plane (m).
REST_TOLERANCE = 0.01
#: Overlaps up to this much (m) count as touching, not colliding.
PENETRATION = 1e-3
#: The free-spot search keeps this gap (m) to other objects' footprints.
CLEARANCE = 0.02
#: Grid step (m) of the free-spot search; coarsened so a grid never exceeds MAX_CANDIDATES.
GRID_STEP = 0.01
MAX_CANDIDATES = 40_000


# ------------------------------------------------------------------------------ names
def short(node: Any) -> str:
    """``care:Cup``, ``world:bottle``, ``rdf:type``; other IRIs in full, literals as text."""
    if isinstance(node, URIRef):
        text = str(node)
        for prefix in ("care", "world", "rdf", "rdfs", "owl", "xsd"):
            ns = str(PREFIXES[prefix])
            if text.startswith(ns) and re.fullmatch(r"[A-Za-z_][\w.-]*", text[len(ns) :]):
                return f"{prefix}:{text[len(ns) :]}"
        return f"<{text}>"
    if isinstance(node, BNode):
        return f"_:{node}"
    if isinstance(node, Literal):
        return str(node)
    return str(node)


def resolve_class(kb: KnowledgeBase, text: str) -> URIRef:
    """A known class from ``Cup``, ``care:Cup``, a full IRI, or a unique case-insensitive name."""
    known = kb.known_classes()
    raw = text.strip().strip("<>")
    if raw.startswith("care:"):
        raw = raw[len("care:") :]
    candidates = [c for c in known if str(c) == raw or local_name(c) == raw]
    if not candidates:
        candidates = [c for c in known if local_name(c).lower() == raw.lower()]
    if len(candidates) == 1:
        return candidates[0]
    names = ", ".join(sorted(local_name(c) for c in known if _is_concrete(kb, c)))
    if not candidates:
        raise UserError(f"unknown class {text!r}; expected one of: {names}")
    raise UserError(f"ambiguous class {text!r}: {', '.join(str(c) for c in candidates)}")


def class_value(kb: KnowledgeBase, cls: URIRef, prop: URIRef) -> Any:
    """A class-level attribute from the nearest class that states it (``None`` if none does)."""
    for c in kb.class_chain(cls):
        value = kb.graph.value(c, prop)
        if value is not None:
            return value.toPython() if isinstance(value, Literal) else value
    return None


def _is_concrete(kb: KnowledgeBase, cls: URIRef) -> bool:
    """Classes one can instantiate: shaped objects, manipulators and contents."""
    if kb.is_subclass(cls, CARE.Content):
        return cls != CARE.Content
    if kb.is_subclass(cls, CARE.Manipulator):
        return True
    return kb.is_subclass(cls, CARE.Object) and class_value(kb, cls, CARE.shape) is not None


def pose_at(x: float, y: float, z: float, yaw: float = 0.0) -> Array:
    """The upright pose at ``(x, y, z)`` heading ``yaw`` (rad)."""
    return make_pose(rot_z(yaw), [x, y, z])


def parse_at(text: str) -> Array:
    """``X,Y,Z[,YAW]`` (metres, radians) as a pose; a clear error otherwise."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) not in (3, 4) or not all(math.isfinite(v) for v in values):
        raise UserError(f"--at {text!r}: expected X,Y,Z or X,Y,Z,YAW (metres, radians), e.g. 0.6,0.1,0.72")
    return pose_at(*values)


# ------------------------------------------------------------------------- footprints
@dataclass(frozen=True)
class Footprint:
    """An object's extent: a circle or rectangle in the world's xy-plane, over a z interval."""

    name: str
    kind: str  # "circle" or "box"
    centre: tuple[float, float]
    yaw: float
    half: tuple[float, float]  # circle: (r, r); box: half sizes along its own x and y
    z: tuple[float, float]  # bottom, top

    @property
    def bound_radius(self) -> float:
        return self.half[0] if self.kind == "circle" else math.hypot(*self.half)

    def corners(self) -> Array:
        """Boundary points (box corners; 16 points of a circle), world xy, one a row."""
        if self.kind == "circle":
            t = np.linspace(0.0, 2 * math.pi, 16, endpoint=False)
            pts = np.stack([np.cos(t), np.sin(t)], axis=1) * self.half[0]
        else:
            hx, hy = self.half
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
            pts = local @ np.array([[c, s], [-s, c]])
        return pts + np.asarray(self.centre)

    def overlaps(self, other: Footprint, margin: float = 0.0) -> bool:
        """True when the two collide: xy overlap (after growing by ``margin``) and z overlap."""
        if min(self.z[1], other.z[1]) - max(self.z[0], other.z[0]) <= PENETRATION:
            return False
        d = math.dist(self.centre, other.centre)
        if d >= self.bound_radius + other.bound_radius + margin - PENETRATION:
            return False
        if self.kind == "circle" and other.kind == "circle":
            return d < self.half[0] + other.half[0] + margin - PENETRATION
        if self.kind == "circle":
            return other._box_circle(self, margin)
        if other.kind == "circle":
            return self._box_circle(other, margin)
        return self._box_box(other, margin)

    def _box_circle(self, circle: Footprint, margin: float) -> bool:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = circle.centre[0] - self.centre[0], circle.centre[1] - self.centre[1]
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        qx = min(max(lx, -self.half[0]), self.half[0])
        qy = min(max(ly, -self.half[1]), self.half[1])
        return math.hypot(lx - qx, ly - qy) < circle.half[0] + margin - PENETRATION

    def _box_box(self, other: Footprint, margin: float) -> bool:
        a, b = self.corners(), other.corners()
        for yaw in (self.yaw, other.yaw):
            for axis in (np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])):
                pa, pb = a @ axis, b @ axis
                if min(pa.max(), pb.max()) - max(pa.min(), pb.min()) + margin <= PENETRATION:
                    return False
        return True


def class_footprint(kb: KnowledgeBase, cls: URIRef, pose: Array, name: str = "") -> Footprint | None:
    """The footprint an instance of ``cls`` at ``pose`` would have (``None``: no dimensions)."""
    shape = class_value(kb, cls, CARE.shape)
    p = pose[:3, 3]
    yaw = yaw_of(pose)
    if shape == CARE.Cylinder:
        r, h = class_value(kb, cls, CARE.radius), class_value(kb, cls, CARE.height)
        if r is None or h is None:
            return None
        return Footprint(
            name,
            "circle",
            (float(p[0]), float(p[1])),
            yaw,
            (float(r), float(r)),
            (float(p[2]), float(p[2]) + float(h)),
        )
    sizes = [class_value(kb, cls, prop) for prop in (CARE.sizeX, CARE.sizeY, CARE.sizeZ)]
    if shape is None or any(v is None for v in sizes):
        return None
    sx, sy, sz = (float(v) for v in sizes)
    centre = p[:2].copy()
    if class_value(kb, cls, CARE.frameAtCorner):
        centre = centre + rot_z(yaw)[:2, :2] @ np.array([sx / 2, sy / 2])
    return Footprint(
        name,
        "box",
        (float(centre[0]), float(centre[1])),
        yaw,
        (sx / 2, sy / 2),
        (float(p[2]), float(p[2]) + sz),
    )


def footprint(kb: KnowledgeBase, name: str) -> Footprint | None:
    """The footprint of an existing instance (``None`` for unposed or dimensionless ones)."""
    if kb.graph.value(WORLD[name], CARE.pose) is None:
        return None
    return class_footprint(kb, kb.class_of(name), kb.pose(name), name)


def _footprints(kb: KnowledgeBase, exclude: Iterable[str] = ()) -> list[Footprint]:
    skip = set(exclude)
    out = []
    for other in kb.instances(CARE.Object):
        if other not in skip:
            fp = footprint(kb, other)
            if fp is not None:
                out.append(fp)
    return out


def collisions(
    kb: KnowledgeBase, fp: Footprint, exclude: Iterable[str] = (), margin: float = 0.0
) -> list[str]:
    """Names of the objects ``fp`` collides with (``exclude``: its support, itself)."""
    return sorted(o.name for o in _footprints(kb, exclude) if fp.overlaps(o, margin))


# ------------------------------------------------------------------------- supports
@dataclass(frozen=True)
class RoiPlane:
    """A support's region of interest in world coordinates."""

    name: str
    p1: Array
    u: Array
    v: Array
    normal: Array

    def coordinates(self, x: Array) -> tuple[float, float, float]:
        """``(a, b, d)``: ROI coordinates of ``x``'s projection and its height above the plane."""
        q = np.asarray(x, dtype=float)[:3] - self.p1
        gram = np.array([[self.u @ self.u, self.u @ self.v], [self.u @ self.v, self.v @ self.v]])
        a, b = np.linalg.solve(gram, np.array([q @ self.u, q @ self.v]))
        return float(a), float(b), float(q @ self.normal)

    def point(self, a: float, b: float) -> Array:
        return np.asarray(self.p1 + a * self.u + b * self.v)

    def describe(self) -> str:
        corners = np.array([self.point(a, b) for a in (0, 1) for b in (0, 1)])
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        return (
            f"{self.name}'s top: z {corners[:, 2].mean():.3f}, x {lo[0]:.2f}..{hi[0]:.2f}, "
            f"y {lo[1]:.2f}..{hi[1]:.2f}"
        )


def roi_plane(kb: KnowledgeBase, support: str) -> RoiPlane:
    local = kb.roi(support)
    if local is None:
        raise UserError(
            f"{support} ({short(kb.class_of(support))}) has no region of interest (care:roiPoint1-3)"
        )
    T = kb.pose(support)
    pts = (T[:3, :3] @ local.T).T + T[:3, 3]
    u, v = pts[1] - pts[0], pts[2] - pts[0]
    n = np.cross(u, v)
    norm = float(np.linalg.norm(n))
    if norm < 1e-12:
        raise UserError(f"{support}'s region of interest is degenerate (collinear points)")
    n = n / norm
    if n[2] < 0:  # the side objects stand on faces up
        n = -n
    return RoiPlane(support, pts[0], u, v, n)


def rest_error(kb: KnowledgeBase, support: str, pose: Array) -> str | None:
    """Why a portable object at ``pose`` does not rest on ``support`` (``None``: it does)."""
    plane = roi_plane(kb, support)
    a, b, d = plane.coordinates(pose[:3, 3])
    if abs(d) > REST_TOLERANCE:
        where = "above" if d > 0 else "below"
        return (
            f"floats {abs(d):.3f} m {where} {plane.describe()} (it must rest on it within {REST_TOLERANCE} m)"
        )
    if not (-1e-9 <= a <= 1 + 1e-9 and -1e-9 <= b <= 1 + 1e-9):
        return f"is outside the region of interest of {plane.describe()}"
    return None


def support_under(kb: KnowledgeBase, pose: Array) -> str | None:
    """The support whose ROI the pose rests on (the nearest plane if several), else ``None``."""
    best: tuple[float, str] | None = None
    for s in kb.instances(CARE.Support):
        if kb.roi(s) is None or kb.graph.value(WORLD[s], CARE.pose) is None:
            continue
        if rest_error(kb, s, pose) is None:
            d = abs(roi_plane(kb, s).coordinates(pose[:3, 3])[2])
            if best is None or d < best[0]:
                best = (d, s)
    return None if best is None else best[1]


def free_spot(
    kb: KnowledgeBase,
    cls: URIRef,
    support: str,
    yaw: float | None = None,
    clearance: float = CLEARANCE,
    step: float = GRID_STEP,
) -> Array:
    """A pose for a new ``cls`` on ``support``: deterministic, clear of other objects.

    Candidates lie on a grid over the support's ROI (``step`` apart, coarsened when the ROI is
    large) where the whole footprint stays inside the ROI; they are tried nearest the ROI's
    centre first (ties broken by grid order), and the first whose footprint keeps ``clearance``
    to every other object is returned. The heading is the support's unless ``yaw`` is given.
    """
    plane = roi_plane(kb, support)
    heading = yaw_of(kb.pose(support)) if yaw is None else yaw
    probe = class_footprint(kb, cls, pose_at(0.0, 0.0, 0.0, heading))
    if probe is None:
        raise UserError(f"{short(cls)} has no dimensions (care:shape with radius/height or sizes): pass --at")
    # The footprint's extent in ROI coordinates, relative to the frame.
    origin = plane.p1 + np.array([0.0, 0.0, 0.0])
    offsets = []
    for corner in probe.corners():
        a, b, _ = plane.coordinates(origin + np.array([corner[0], corner[1], 0.0]))
        offsets.append((a, b))
    off = np.array(offsets)
    a_lo, a_hi = -off[:, 0].min(), 1 - off[:, 0].max()
    b_lo, b_hi = -off[:, 1].min(), 1 - off[:, 1].max()
    if a_lo > a_hi or b_lo > b_hi:
        raise UserError(f"a {short(cls)} does not fit on {plane.describe()}")
    lu, lv = float(np.linalg.norm(plane.u)), float(np.linalg.norm(plane.v))
    while ((a_hi - a_lo) * lu / step + 1) * ((b_hi - b_lo) * lv / step + 1) > MAX_CANDIDATES:
        step *= 1.5
    grid_a = _centred_grid(a_lo, a_hi, step / lu)
    grid_b = _centred_grid(b_lo, b_hi, step / lv)
    aa, bb = np.meshgrid(grid_a, grid_b, indexing="ij")
    aa, bb = aa.ravel(), bb.ravel()
    dist = np.hypot((aa - 0.5) * lu, (bb - 0.5) * lv)
    order = np.lexsort((bb, aa, np.round(dist, 9)))
    obstacles = _footprints(kb, exclude=[support])
    for i in order:
        p = plane.point(float(aa[i]), float(bb[i]))
        pose = pose_at(float(p[0]), float(p[1]), float(p[2]), heading)
        fp = class_footprint(kb, cls, pose)
        assert fp is not None
        if not any(fp.overlaps(o, clearance) for o in obstacles):
            return pose
    raise UserError(
        f"no free spot for a {short(cls)} on {plane.describe()} "
        f"(keeping {clearance} m from other objects); pass --at X,Y,Z"
    )


def _centred_grid(lo: float, hi: float, step: float) -> Array:
    """Points ``0.5 + k·step`` (the ROI centre and whole steps from it) within ``[lo, hi]``."""
    k = np.arange(math.ceil((lo - 0.5) / step - 1e-9), math.floor((hi - 0.5) / step + 1e-9) + 1)
    grid = 0.5 + k * step
    return grid if grid.size else np.array([(lo + hi) / 2])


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
        raise UserError(
            f"invalid name {name!r}: a letter or _, then letters, digits, _ or - (it is also a PDDL name)"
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


# ------------------------------------------------------------------ checking a change
def touched_nodes(kb: KnowledgeBase, change: Change) -> list[URIRef]:
    """The named nodes a change touches: its subjects and world objects (a blank node counts
    as the IRIs that own it); vocabulary objects (``rdf:type care:Cup``) are not re-checked."""
    found: set[URIRef] = set()
    removed_parents: dict[Any, set[Any]] = {}
    for s, _, o in change.removed:
        removed_parents.setdefault(o, set()).add(s)

    def owners(node: Any, depth: int) -> None:
        if isinstance(node, URIRef):
            found.add(node)
        elif isinstance(node, BNode) and depth < 5:
            parents = set(kb.graph.subjects(None, node)) | removed_parents.get(node, set())
            for parent in parents:
                owners(parent, depth + 1)

    for s, _, o in change.added | change.removed:
        owners(s, 0)
        if not isinstance(o, URIRef) or str(o).startswith(str(WORLD)):
            owners(o, 0)  # world objects: shapes may count incoming edges (care:bound)
    return sorted(found)


def change_violations(kb: KnowledgeBase, change: Change) -> list[str]:
    """SHACL violations on what a committed change touched, nested blank nodes included.

    The KB's transaction check uses pyshacl's focus mode, which skips blank nodes reached
    through ``sh:node`` (a pose that lost its ``care:z``); :mod:`fastshacl` does not.
    """
    if not change:
        return []
    return fastshacl.describe(fastshacl.violations(kb.graph, touched_nodes(kb, change)))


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


# ------------------------------------------------------------------------ class files
@dataclass
class ClassFile:
    """A checked class file: its graph, the classes it adds, and where it would be kept."""

    source: Path
    text: str
    graph: Graph
    classes: list[URIRef] = field(default_factory=list)

    @property
    def target(self) -> Path:
        return loading.user_classes_dir() / self.source.name


def domain_actions() -> set[str]:
    """The action names of ``domains/pddl/care.pddl`` (read textually: cheap, no planner)."""
    text = paths.pddl_domain().read_text(encoding="utf-8")
    return {m.lower() for m in re.findall(r"\(:action\s+([^\s()]+)", text)}


def known_functions(graph: Graph) -> set[tuple[Any, str]]:
    """``(constraint type, function name)`` pairs the ODB's constraints already use."""
    out = set()
    for c in set(graph.subjects(CARE.function, None)):
        out.add((graph.value(c, CARE.constraintType), str(graph.value(c, CARE.function))))
    return out


def static_base(exclude: Path | None = None) -> Graph:
    """The ontology, the ODB and the user classes, parsed afresh (without ``exclude``)."""
    graph = Graph()
    for path in loading.static_files():
        if exclude is None or path.resolve() != exclude.resolve():
            loading.parse_turtle(path, graph)
    return graph


def check_class_file(
    path: Path,
    *,
    replace: bool = False,
    functions: Iterable[tuple[Any, str]] = (),
) -> ClassFile:
    """Parse and check a class file against the ontology and ODB; raise a clear error if bad.

    A class file may only *add*: new classes under known ones (care:Object or care:Content
    descendants), their activities reusing constraint functions the ODB already uses (or that
    ``functions`` lists as ``(care:Geometric, "name")`` pairs) and actions of the PDDL domain;
    it may not change existing classes, declare PDDL types, or hold world instances. Then the
    SHACL shapes check the ontology, the ODB and the file together (the whole graph, so that
    nothing the file adds escapes), and the violations on the file's nodes are listed.
    ``replace`` allows replacing an installed class file of the same name.
    """
    path = Path(path)
    graph = loading.parse_turtle(path)
    text = path.read_text(encoding="utf-8")
    target = loading.user_classes_dir() / path.name
    if target.exists() and not replace:
        raise UserError(
            f"a class file {path.name} is already installed ({target}); pass --replace to replace it"
        )
    base = static_base(exclude=target if target.exists() else None)
    access = ObjectAccess(base)
    problems: list[str] = []
    existing = {s for s in base.subjects() if isinstance(s, URIRef)}
    new_classes = sorted({s for s in graph.subjects(RDFS.subClassOf, None) if isinstance(s, URIRef)})
    if not new_classes:
        problems.append("it defines no class (expected e.g. `care:Mug rdfs:subClassOf care:Cup`)")
    for s in sorted({s for s in graph.subjects() if isinstance(s, URIRef)}):
        if str(s).startswith(str(WORLD)):
            problems.append(
                f"{short(s)} is a world instance: class files hold classes "
                "(add instances with `care-kb objects add`)"
            )
        elif s in existing:
            problems.append(
                f"{short(s)} already exists: a class file may only add new classes, not change existing ones"
            )
    known = set(access.known_classes())
    for cls in new_classes:
        for parent in graph.objects(cls, RDFS.subClassOf):
            if parent not in known and parent not in new_classes:
                problems.append(
                    f"{short(cls)} rdfs:subClassOf {short(parent)}: unknown parent class; expected one of: "
                    + ", ".join(sorted(local_name(c) for c in known))
                )
    for typed in graph.subjects(CARE.pddlType, None):
        problems.append(
            f"{short(typed)} declares care:pddlType: only the shipped ontology mirrors PDDL types "
            "(a new class plans as its nearest ancestor's type)"
        )
    allowed = known_functions(base) | set(functions)
    allowed_names = sorted({n for _, n in allowed})
    for c in set(graph.subjects(CARE.function, None)):
        kind, fname = graph.value(c, CARE.constraintType), str(graph.value(c, CARE.function))
        if (kind, fname) not in allowed:
            kinds = sorted({n for k, n in allowed if k == kind})
            problems.append(
                f"constraint function {fname!r} ({short(kind)}) is not a known function; "
                f"expected one of: {', '.join(kinds or allowed_names)}"
            )
    actions = domain_actions()
    for _, _, action in graph.triples((None, CARE.action, None)):
        if str(action).lower() not in actions:
            problems.append(
                f"care:action {str(action)!r} is not an action of the PDDL domain "
                f"({', '.join(sorted(actions))})"
            )
    if problems:
        raise ValidationError(f"{path} was rejected; nothing was installed:", sorted(set(problems)))
    for triple in graph:
        base.add(triple)
    mine = fastshacl.nodes_of(graph)
    found = [v for v in fastshacl.violations(base) if v.focus in mine]
    if found:
        raise ValidationError(
            f"{path} violates the shapes; nothing was installed:", fastshacl.describe(found)
        )
    return ClassFile(path, text, graph, new_classes)


def install_class_file(checked: ClassFile) -> Path:
    """Copy a checked class file into the user classes directory (atomically) and reload."""
    target = checked.target
    loading.write_atomically(target, checked.text)
    loading.reset_static()
    return target


def class_sources() -> Mapping[URIRef, Path]:
    """Where each class is defined: its user class file, else the ODB file stating its
    attributes, else the ontology file declaring it."""
    declared: dict[URIRef, Path] = {}
    described: dict[URIRef, Path] = {}
    user: dict[URIRef, Path] = {}
    user_dir = loading.user_classes_dir().resolve()
    bookkeeping = {RDF.type, RDFS.subClassOf, RDFS.label, RDFS.comment, CARE.pddlType}
    for path in loading.static_files():
        graph = loading.parse_turtle(path)
        classes = set(graph.subjects(RDFS.subClassOf, None)) | set(graph.subjects(RDF.type, OWL.Class))
        for s in {s for s in graph.subjects() if isinstance(s, URIRef)}:
            if path.resolve().parent == user_dir and s in classes:
                user.setdefault(s, path)
            elif s in classes:
                declared.setdefault(s, path)
            if any(p not in bookkeeping for p in graph.predicates(s, None)):
                described.setdefault(s, path)
    return {**declared, **{k: v for k, v in described.items() if k in declared}, **user}
