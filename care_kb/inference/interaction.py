"""Where each candidate is engaged: its *interaction points*, and the progress a command makes.

The posterior (:mod:`.posterior`) scores a command by the progress it makes toward each
candidate. "Toward" is read from the ODB, not coded per action: an activity's phases start
when their ``distance`` phase-shift tests pass — ``distance(mover, target) < threshold`` — and
the args of its *last* such test, the one closest to where it acts, are the candidate's
interaction points:

=================  =====================  ==================================
action             mover (moves with us)  target (stays)
=================  =====================  ==================================
pick, grasp        ``ee``                 ``o.grasp`` (phase 2: the fixture)
place              ``o`` (its frame)      ``s.distance_point`` (ROI)
wipe               ``t.toolframe``        ``s.distance_point`` (ROI)
pour               ``src.toolframe``      ``goal.pouring_frame``
=================  =====================  ==================================

An arg is ``ee`` (or a finger: the hand), a parameter (that object's frame), or
``param.attribute``: ``distance_point`` (the class's ``get_distance_point``, seen from the
mover), ``grasp`` (the nearest grasp of the set; for an object with a ``care:symmetryAxis``,
the nearest point of each grasp's circle about it, as ``align_grasp`` turns the grasp to face
the hand) or any pose-valued class attribute
(``toolframe``, ``pouring_frame``, …; its first value). A mover that is the held object moves
with the hand; anything else stays where the KB says it is. A surface target is a floor: a
mover pressed past its plane is as far from it as its projection, and pressing on into it counts
as progress toward it: pushing an object down onto a table is putting it down (a sweep, below,
does not count it: pressing while wiping is neither). An action whose first phase has no
``distance`` test falls back to the ranking's geometry: the hand (or the held object's frame)
toward the focus's distance point.

**Sweeping activities.** ``care:sweepBand B`` on an activity (wiping: ``B`` m) says it is
performed by moving *along* its target: within ``B`` of the target, the progress it counts is
the displacement parallel to the surface (the ROI plane, else perpendicular to the line to the
target), less any motion out of it (toward the hand's side; pressing into the surface, as a
person wiping does, costs nothing) — the approach itself is complete there. This is
thesis 6.2.2's cue for telling wiping a table from putting something on it: "whether the user
is moving towards the table or parallel to it". Between ``B`` and ``(1 + SWEEP_FADE)·B`` the
progress is a blend, ``(1 − w)·approach + w·sweep`` with ``w`` falling linearly from 1 at ``B``
to 0 — no cliff at the band's edge. With the hard edge only the last centimetres before place
engages (8 cm) could tell wiping from putting down, and a person who glides in along the table
from 14 cm up arrived with no evidence for it (issue 8's noisiest operator: wipes put down);
straight down is now evidence for placing from 20 cm, gliding along for wiping.

Read once (one SPARQL query) when the model is created; per step only cached class data, the
KB poses the distance points cache and small numpy products are used.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from rdflib import URIRef

from care_kb.inference.points import DistancePoints
from care_kb.inference.ranking import Candidate
from care_kb.inference.roles import ActionRoles, fallback_roles
from care_kb.kb import CARE, KnowledgeBase
from care_kb.symbolic.types import GroundAction

Array = npt.NDArray[np.float64]

HAND_FRAMES = frozenset({"ee", "thumb", "forefinger"})

SWEEP_FADE = 1.0
"""Above a sweep band ``B`` the sweep's share of the progress falls linearly from 1 at ``B`` to
0 at ``(1 + SWEEP_FADE)·B`` (the approach's share rises): no cliff at the band's edge."""

INTERACTIONS_QUERY = """
SELECT DISTINCT ?action ?order ?mover ?target ?band WHERE {
  ?activity a care:Activity ; care:action ?action .
  OPTIONAL { ?activity care:sweepBand ?band }
  OPTIONAL {
    ?activity care:phase ?phase .
    ?phase care:order ?order ; care:constraint ?c .
    ?c care:constraintType care:PhaseShift ; care:function "distance" ; care:args ?args .
    ?args rdf:first ?mover ; rdf:rest/rdf:first ?target .
  }
}
"""


@dataclass(frozen=True)
class Point:
    """One interaction point: ``param`` an argument position (None: the hand), ``attribute``
    None (the object's frame), ``distance_point``, ``grasp`` or a pose-valued property."""

    param: int | None
    attribute: str | None = None


@dataclass(frozen=True)
class Interaction:
    """How one PDDL action is engaged: its mover, its target, its sweep band (None: not a
    sweeping activity)."""

    action: str
    mover: Point
    target: Point
    sweep_band: float | None = None


def _camel(attribute: str) -> URIRef:
    head, *rest = attribute.split("_")
    return CARE[head + "".join(w.capitalize() for w in rest)]


def parse_point(text: str, params: Sequence[str]) -> Point | None:
    """``"ee"`` / ``"o"`` / ``"o.toolframe"`` → :class:`Point`; None when it names no
    parameter of the action (then the fallback geometry is used)."""
    text = text.strip()
    if text in HAND_FRAMES:
        return Point(None)
    match = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_-]*)(?:\.([a-z_][a-z0-9_]*))?", text)
    if match is None or match.group(1) not in params:
        return None
    return Point(list(params).index(match.group(1)), match.group(2))


def fallback_interaction(action: str, roles: ActionRoles, band: float | None = None) -> Interaction:
    """The ranking's geometry: the hand (the held object, when there is one) toward the focus."""
    return Interaction(action, Point(None, "reference"), Point(roles.focus, "distance_point"), band)


def read_interactions(
    kb: KnowledgeBase, params: Mapping[str, Sequence[str]], roles: Mapping[str, ActionRoles]
) -> dict[str, Interaction]:
    """Every action's interaction points from the ODB (one SPARQL query), fallbacks for the rest."""
    rows: dict[str, list[tuple[int, str, str]]] = {}
    bands: dict[str, float] = {}
    for row in kb.query(INTERACTIONS_QUERY):
        action, order, mover, target, band = row  # type: ignore[misc]
        name = str(action)
        rows.setdefault(name, [])
        if mover is not None and target is not None and order is not None:
            rows[name].append((-int(order), str(mover), str(target)))
        if band is not None:
            bands[name] = float(band)
    out: dict[str, Interaction] = {}
    for action, names in params.items():
        r = roles.get(action) or fallback_roles(action, names)
        band = bands.get(action)
        chosen = None
        for _, mover_text, target_text in sorted(rows.get(action, [])):  # the last phase first
            mover, target = parse_point(mover_text, names), parse_point(target_text, names)
            if mover is not None and target is not None and target.param is not None:
                chosen = Interaction(action, mover, target, band)
                break
        out[action] = chosen if chosen is not None else fallback_interaction(action, r, band)
    return out


Vec = tuple[float, float, float]


def _rows(T: Array) -> list[list[float]]:
    rows: list[list[float]] = T.tolist()
    return rows


def _apply(T: list[list[float]], p: Sequence[float]) -> Vec:
    """``T·p`` for a 4×4 pose given as nested lists and a 3-D point."""
    x, y, z = p
    r0, r1, r2 = T[0], T[1], T[2]
    return (r0[0] * x + r0[1] * y + r0[2] * z + r0[3],
            r1[0] * x + r1[1] * y + r1[2] * z + r1[3],
            r2[0] * x + r2[1] * y + r2[2] * z + r2[3])


def _vec(p: npt.ArrayLike) -> Vec:
    x, y, z = (float(c) for c in np.asarray(p, dtype=float).reshape(3))
    return (x, y, z)


def _sub(a: Sequence[float], b: Sequence[float]) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


class Motion:
    """The commanded hand motion of one step: the hand's frame now, the commanded frame, and
    the held object's name and frame now (None: the hand is empty). Plain floats inside: the
    posterior runs every control step, and numpy's per-call cost dominates on 3-vectors."""

    __slots__ = ("_carry", "commanded", "hand", "hand_next", "hand_now", "held", "held_pose")

    def __init__(self, hand: Array, commanded: Array, held: str | None = None,
                 held_pose: Array | None = None) -> None:
        self.hand = _rows(np.asarray(hand, dtype=float))
        self.commanded = _rows(np.asarray(commanded, dtype=float))
        self.hand_now: Vec = (self.hand[0][3], self.hand[1][3], self.hand[2][3])
        self.hand_next: Vec = (self.commanded[0][3], self.commanded[1][3], self.commanded[2][3])
        self.held = held
        self.held_pose = _rows(np.asarray(held_pose, dtype=float)) if held_pose is not None else None
        self._carry: list[list[float]] | None = None

    def carry(self, p: Sequence[float]) -> Vec:
        """Where a point rigidly attached to the hand goes under the commanded motion
        (``C·H⁻¹·p``)."""
        if self._carry is None:
            H, C = self.hand, self.commanded
            if all(H[i][:3] == C[i][:3] for i in range(3)):  # no turn (rotations off): a shift
                self._carry = [[1.0, 0.0, 0.0, C[0][3] - H[0][3]], [0.0, 1.0, 0.0, C[1][3] - H[1][3]],
                               [0.0, 0.0, 1.0, C[2][3] - H[2][3]]]
            else:
                R = [[C[i][0] * H[j][0] + C[i][1] * H[j][1] + C[i][2] * H[j][2] for j in range(3)]
                     for i in range(3)]
                t = [C[i][3] - (R[i][0] * H[0][3] + R[i][1] * H[1][3] + R[i][2] * H[2][3])
                     for i in range(3)]
                self._carry = [R[0] + [t[0]], R[1] + [t[1]], R[2] + [t[2]]]
        return _apply(self._carry, p)


@dataclass(frozen=True)
class _Roi:
    """An ROI in the world, ready for clamped projections: ``p1 + a·u + b·v``."""

    p1: Vec
    u: Vec
    v: Vec
    inv: tuple[float, float, float]  # the inverse Gram matrix (symmetric): g00, g01, g11
    normal: Vec

    @staticmethod
    def of(points: Array) -> _Roi | None:
        p1, p2, p3 = (_vec(row) for row in points)
        u, v = _sub(p2, p1), _sub(p3, p1)
        uu, uv, vv = _dot(u, u), _dot(u, v), _dot(v, v)
        det = uu * vv - uv * uv
        n = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
        norm = math.sqrt(_dot(n, n))
        if det <= 1e-18 or norm <= 1e-12:
            return None
        return _Roi(p1, u, v, (vv / det, -uv / det, uu / det), (n[0] / norm, n[1] / norm, n[2] / norm))

    def point(self, q: Sequence[float]) -> Vec:
        """``get_distance_point``: ``q`` projected on the plane and clamped into the ROI
        (:func:`care_kb.geometry.roi_distance_point`)."""
        d = _sub(q, self.p1)
        qu, qv = _dot(d, self.u), _dot(d, self.v)
        g00, g01, g11 = self.inv
        a = min(1.0, max(0.0, g00 * qu + g01 * qv))
        b = min(1.0, max(0.0, g01 * qu + g11 * qv))
        p1, u, v = self.p1, self.u, self.v
        return (p1[0] + a * u[0] + b * v[0], p1[1] + a * u[1] + b * v[1], p1[2] + a * u[2] + b * v[2])


@dataclass(frozen=True)
class _Circles:
    """Grasps of a symmetric object in the world: circles (centre, unit axis, radius) about
    its axis, one per grasp; the target is the nearest point of the nearest circle."""

    circles: tuple[tuple[Vec, Vec, float], ...]

    def point(self, q: Sequence[float]) -> Vec:
        qx, qy, qz = q
        best: Vec | None = None
        best_d = math.inf
        for (cx, cy, cz), a, r in self.circles:  # plain float arithmetic: it runs every step
            dx, dy, dz = qx - cx, qy - cy, qz - cz
            k = dx * a[0] + dy * a[1] + dz * a[2]
            vx, vy, vz = dx - k * a[0], dy - k * a[1], dz - k * a[2]
            n = math.sqrt(vx * vx + vy * vy + vz * vz)
            if n < 1e-9:  # on the axis: every point of the circle is as near
                (vx, vy, vz), n = _perpendicular(a), 1.0
            s = r / n
            px, py, pz = cx + s * vx, cy + s * vy, cz + s * vz
            d = (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2
            if d < best_d:
                best, best_d = (px, py, pz), d
        assert best is not None
        return best


def _perpendicular(a: Vec) -> Vec:
    other = (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0)
    k = _dot(other, a)
    v = (other[0] - k * a[0], other[1] - k * a[1], other[2] - k * a[2])
    n = math.sqrt(_dot(v, v))
    return (v[0] / n, v[1] / n, v[2] / n)


Target = tuple[Vec, ...] | _Roi | _Circles
"""A target in the world: fixed points (the nearest is used), an ROI, or grasp circles."""


class InteractionModel:
    """Progress of a commanded motion toward each candidate's interaction target (metres)."""

    def __init__(self, kb: KnowledgeBase, points: DistancePoints,
                 interactions: Mapping[str, Interaction]) -> None:
        self.kb = kb
        self.points = points
        self.interactions = dict(interactions)
        self._local: dict[tuple[str, str], tuple[Vec, ...] | None] = {}
        self._axes: dict[str, Vec | None] = {}
        # world targets per (object, attribute), valid while the object's cached pose is the same
        self._world: dict[tuple[str, str], tuple[object, Target | None]] = {}

    def forget(self, names: Iterable[str]) -> None:
        """Class data of these objects may have changed (added, removed, retyped, edited)."""
        names = set(names)
        self._local = {k: v for k, v in self._local.items() if k[0] not in names}
        self._world = {k: v for k, v in self._world.items() if k[0] not in names}
        for name in names:
            self._axes.pop(name, None)

    # ------------------------------------------------------------------ class data
    def _local_points(self, name: str, attribute: str) -> tuple[Vec, ...] | None:
        """Class points of ``attribute`` in the object frame: a pose-valued attribute's origin,
        the grasp set's frame origins; None when the object has no such attribute."""
        key = (name, attribute)
        if key not in self._local:
            found: tuple[Vec, ...] | None = None
            try:
                if attribute == "grasp":
                    found = tuple(_vec(g.frame[:3, 3]) for g in self.kb.grasps(name)) or None
                else:
                    rel = self.kb.relative_pose(name, _camel(attribute))
                    found = None if rel is None else (_vec(rel[:3, 3]),)
            except Exception:  # not a pose-valued attribute: the frame (or distance point) instead
                found = None
            self._local[key] = found
        return self._local[key]

    def _axis(self, name: str) -> Vec | None:
        """The object's unit symmetry axis in its frame (None: not symmetric)."""
        if name not in self._axes:
            axis = None
            try:
                v = self.kb.relative_vector(name, CARE.symmetryAxis)
            except Exception:
                v = None
            if v is not None and float(np.linalg.norm(v)) > 1e-9:
                axis = _vec(np.asarray(v, dtype=float) / float(np.linalg.norm(v)))
            self._axes[name] = axis
        return self._axes[name]

    def _grasp_circles(self, pose: Array, local: tuple[Vec, ...], axis: Vec) -> _Circles:
        T = _rows(pose)
        R = [row[:3] for row in T[:3]]
        a_world = (_dot(R[0], axis), _dot(R[1], axis), _dot(R[2], axis))
        circles = []
        for g in local:
            h = _dot(g, axis)
            radial = (g[0] - h * axis[0], g[1] - h * axis[1], g[2] - h * axis[2])
            centre = _apply(T, (h * axis[0], h * axis[1], h * axis[2]))
            circles.append((centre, a_world, math.sqrt(_dot(radial, radial))))
        return _Circles(tuple(circles))

    def _world_target(self, name: str, attribute: str | None) -> Target | None:
        """The target in the world for a still object (cached until it moves)."""
        pose = self.points.pose(name)
        if pose is None:
            return None
        key = (name, attribute or "")
        cached = self._world.get(key)
        if cached is not None and cached[0] is pose:
            return cached[1]
        target: Target | None
        local = self._local_points(name, attribute) if attribute not in (None, "distance_point") else None
        axis = self._axis(name) if attribute == "grasp" else None
        if local is not None and axis is not None:
            target = self._grasp_circles(pose, local, axis)
        elif local is not None:
            T = _rows(pose)
            target = tuple(_apply(T, p) for p in local)
        else:  # the distance point
            spec = self.points.spec(name)
            if spec.kind == "roi" and spec.roi is not None:
                target = _Roi.of(spec.roi @ pose[:3, :3].T + pose[:3, 3])
            else:
                point = self.points.point(name, pose[:3, 3])
                target = None if point is None else (_vec(point),)
        self._world[key] = (pose, target)
        return target

    def normal(self, name: str) -> Vec | None:
        """The unit normal of the object's ROI plane in the world (None without an ROI)."""
        target = self._world_target(name, "distance_point")
        return target.normal if isinstance(target, _Roi) else None

    # ---------------------------------------------------------------------- points
    def _mover(self, point: Point, action: GroundAction, motion: Motion) -> tuple[Vec, Vec] | None:
        """The mover's position now and after the commanded motion."""
        if point.param is None:
            if point.attribute == "reference" and motion.held_pose is not None:
                H = motion.held_pose
                p0 = (H[0][3], H[1][3], H[2][3])
                return p0, motion.carry(p0)
            return motion.hand_now, motion.hand_next
        name = action.args[point.param]
        held = name == motion.held and motion.held_pose is not None
        if held:
            T = motion.held_pose
        else:
            pose = self.points.pose(name)
            if pose is None:
                return None
            T = _rows(pose)
        assert T is not None
        local = self._local_points(name, point.attribute) if point.attribute else None
        p0 = _apply(T, local[0]) if local else (T[0][3], T[1][3], T[2][3])
        return (p0, motion.carry(p0)) if held else (p0, p0)

    def _target(self, point: Point, action: GroundAction, motion: Motion) -> tuple[Target | None, bool]:
        """The candidate's target and whether it moves with the hand (the held object)."""
        assert point.param is not None
        name = action.args[point.param]
        if name == motion.held and motion.held_pose is not None:
            H = motion.held_pose
            local = self._local_points(name, point.attribute) if point.attribute else None
            p = _apply(H, local[0]) if local else (H[0][3], H[1][3], H[2][3])
            return (p,), True
        return self._world_target(name, point.attribute), False

    @staticmethod
    def _nearest(target: Target, q: Vec) -> Vec:
        if isinstance(target, (_Roi, _Circles)):
            return target.point(q)
        if len(target) == 1:
            return target[0]
        return min(target, key=lambda p: _dot(_sub(p, q), _sub(p, q)))

    def _offset(self, target: Target, q: Vec, motion: Motion) -> Vec:
        """``q`` minus its target point. A surface (ROI) is a floor, not a point: a mover past
        its plane — on the far side from the hand, pressed into it — is no farther from it than
        its projection; :meth:`progress` counts pressing on as going on down onto it."""
        a = _sub(q, self._nearest(target, q))
        if isinstance(target, _Roi):
            n = target.normal
            depth = _dot(a, n)
            if depth * _dot(_sub(motion.hand_now, target.p1), n) < 0.0:
                a = (a[0] - depth * n[0], a[1] - depth * n[1], a[2] - depth * n[2])
        return a

    @staticmethod
    def _pressed(target: _Roi, q: Vec, motion: Motion) -> float:
        """How far ``q`` is past the surface's plane, on the far side from the hand (m; 0 on
        the hand's side)."""
        n = target.normal
        depth = _dot(_sub(q, target.p1), n)
        return abs(depth) if depth * _dot(_sub(motion.hand_now, target.p1), n) < 0.0 else 0.0

    def progress(self, action: GroundAction, motion: Motion) -> float:
        """How much nearer the commanded motion brings the candidate's mover to its target (m;
        negative: farther). Sweeping activities count motion along the target near it."""
        spec = self.interactions.get(action.name)
        if spec is None:
            return 0.0
        moved = self._mover(spec.mover, action, motion)
        if moved is None:
            return 0.0
        target, carried = self._target(spec.target, action, motion)
        if target is None or carried:
            return 0.0  # a target moving with the hand: no progress to be made by moving
        m0, m1 = moved
        a = self._offset(target, m0, motion)
        b = self._offset(target, m1, motion)
        d0 = math.sqrt(_dot(a, a))
        gain = d0 - math.sqrt(_dot(b, b))
        if isinstance(target, _Roi):  # pressing on into the surface: still going down onto it
            gain += self._pressed(target, m1, motion) - self._pressed(target, m0, motion)
        band = spec.sweep_band
        if band is None or d0 >= (1.0 + SWEEP_FADE) * band:
            return gain
        sweep = self._sweep(target, a, d0, m0, m1, motion)
        if sweep is None:
            return gain
        if d0 < band:
            return sweep
        w = ((1.0 + SWEEP_FADE) * band - d0) / (SWEEP_FADE * band)  # 1 at the band, 0 a fade above
        return (1.0 - w) * gain + w * sweep

    @staticmethod
    def _sweep(target: Target, a: Vec, d0: float, m0: Vec, m1: Vec, motion: Motion) -> float | None:
        """The sweep's progress: the motion along the surface, less the motion out of it (None:
        on a point target, no direction to sweep across)."""
        # Sweeping near the target: progress is the motion along the surface; the approach is
        # over, and only motion out of the surface — toward the side the hand is on — counts
        # against it (pressing into it, as a person wiping does, does not).
        if isinstance(target, _Roi):
            n = target.normal
            side = _dot(_sub(motion.hand_now, target.p1), n)
            if side < 0.0:
                n = (-n[0], -n[1], -n[2])
        elif d0 > 1e-6:
            n = (a[0] / d0, a[1] / d0, a[2] / d0)
        else:
            return None
        delta = _sub(m1, m0)
        k = _dot(delta, n)
        along = (delta[0] - k * n[0], delta[1] - k * n[1], delta[2] - k * n[2])
        return math.sqrt(_dot(along, along)) - max(0.0, k)

    def progresses(self, candidates: Sequence[Candidate], motion: Motion) -> list[float]:
        return [self.progress(c.action, motion) for c in candidates]
