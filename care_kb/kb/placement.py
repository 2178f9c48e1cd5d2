"""Where an object can stand: names and classes, footprints, supports and free spots.

Split out of :mod:`care_kb.kb.editing`, which adds and removes objects with these checks.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from rdflib import BNode, Literal, URIRef

from care_kb.errors import UserError
from care_kb.geometry import make_pose, rot_z, yaw_of
from care_kb.kb.knowledge_base import KnowledgeBase
from care_kb.kb.namespaces import CARE, PREFIXES, WORLD, local_name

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


