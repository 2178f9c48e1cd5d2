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
target) *in the direction of the stroke so far* — the commanded motion of the last
:data:`STROKE_LENGTH` of path, parallel to the surface — less any motion out of it (toward the
hand's side; pressing into the surface, as a person wiping does, costs nothing); the approach
itself is complete there. Measured along the stroke, a tremor or a hand hovering over its spot
(steps to and fro, every way) adds up to nothing, where counting each step's sideways length
read it as wiping: a put-down held at the table drifted to "wipe" at 0.99 (issue 8). A stroke
that turns is followed within about ``STROKE_LENGTH·ln 2`` (1.4 cm). Only over the ROI:
beside it (a wiper lowered onto the table below the window's glass) the progress is the
approach to the ROI, so moving down past the glass's lower edge is moving away from wiping
it, not a stroke down the pane. This is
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
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from care_kb.inference.interaction_points import Interaction, Point, attribute_property
from care_kb.inference.motion import (
    Circles,
    Motion,
    Roi,
    Target,
    Vec,
    apply_pose,
    dot,
    in_plane,
    rows,
    sub,
    vec,
)
from care_kb.inference.points import DistancePoints
from care_kb.inference.ranking import Candidate
from care_kb.kb import CARE, KnowledgeBase
from care_kb.symbolic.types import GroundAction

Array = npt.NDArray[np.float64]

SWEEP_FADE = 1.0
"""Above a sweep band ``B`` the sweep's share of the progress falls linearly from 1 at ``B`` to
0 at ``(1 + SWEEP_FADE)·B`` (the approach's share rises): no cliff at the band's edge."""
BESIDE_TOLERANCE = 1e-3
"""A mover whose projection on an ROI's plane is farther than this (m) outside the ROI is
beside it: a sweep there is not a wipe of it."""
STROKE_LENGTH = 0.02
"""The stroke a sweep is measured along: the commanded motion of the last few centimetres, an
exponentially forgetting sum over this much path (m)."""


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
        self.stroke: Vec = (0.0, 0.0, 0.0)
        """The commanded hand motion of the last :data:`STROKE_LENGTH` of path, summed with
        forgetting (:meth:`advance`)."""

    def advance(self, motion: Motion) -> None:
        """Add this step's commanded motion to the stroke (after its progress is scored: a
        step is measured along the stroke before it, not along itself)."""
        d = sub(motion.hand_next, motion.hand_now)
        keep = math.exp(-math.sqrt(dot(d, d)) / STROKE_LENGTH)
        s = self.stroke
        self.stroke = (keep * s[0] + d[0], keep * s[1] + d[1], keep * s[2] + d[2])

    def reset(self) -> None:
        self.stroke = (0.0, 0.0, 0.0)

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
                    found = tuple(vec(g.frame[:3, 3]) for g in self.kb.grasps(name)) or None
                else:
                    rel = self.kb.relative_pose(name, attribute_property(attribute))
                    found = None if rel is None else (vec(rel[:3, 3]),)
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
                axis = vec(np.asarray(v, dtype=float) / float(np.linalg.norm(v)))
            self._axes[name] = axis
        return self._axes[name]

    def _grasp_circles(self, pose: Array, local: tuple[Vec, ...], axis: Vec) -> Circles:
        T = rows(pose)
        R = [row[:3] for row in T[:3]]
        a_world = (dot(R[0], axis), dot(R[1], axis), dot(R[2], axis))
        circles = []
        for g in local:
            h = dot(g, axis)
            radial = (g[0] - h * axis[0], g[1] - h * axis[1], g[2] - h * axis[2])
            centre = apply_pose(T, (h * axis[0], h * axis[1], h * axis[2]))
            circles.append((centre, a_world, math.sqrt(dot(radial, radial))))
        return Circles(tuple(circles))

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
            T = rows(pose)
            target = tuple(apply_pose(T, p) for p in local)
        else:  # the distance point
            spec = self.points.spec(name)
            if spec.kind == "roi" and spec.roi is not None:
                target = Roi.of(spec.roi @ pose[:3, :3].T + pose[:3, 3])
            else:
                point = self.points.point(name, pose[:3, 3])
                target = None if point is None else (vec(point),)
        self._world[key] = (pose, target)
        return target

    def normal(self, name: str) -> Vec | None:
        """The unit normal of the object's ROI plane in the world (None without an ROI)."""
        target = self._world_target(name, "distance_point")
        return target.normal if isinstance(target, Roi) else None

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
            T = rows(pose)
        assert T is not None
        local = self._local_points(name, point.attribute) if point.attribute else None
        p0 = apply_pose(T, local[0]) if local else (T[0][3], T[1][3], T[2][3])
        return (p0, motion.carry(p0)) if held else (p0, p0)

    def _target(self, point: Point, action: GroundAction, motion: Motion) -> tuple[Target | None, bool]:
        """The candidate's target and whether it moves with the hand (the held object)."""
        assert point.param is not None
        name = action.args[point.param]
        if name == motion.held and motion.held_pose is not None:
            H = motion.held_pose
            local = self._local_points(name, point.attribute) if point.attribute else None
            p = apply_pose(H, local[0]) if local else (H[0][3], H[1][3], H[2][3])
            return (p,), True
        return self._world_target(name, point.attribute), False

    @staticmethod
    def _nearest(target: Target, q: Vec) -> Vec:
        if isinstance(target, (Roi, Circles)):
            return target.point(q)
        if len(target) == 1:
            return target[0]
        return min(target, key=lambda p: dot(sub(p, q), sub(p, q)))

    def _offset(self, target: Target, q: Vec, motion: Motion) -> Vec:
        """``q`` minus its target point. A surface (ROI) is a floor, not a point: a mover past
        its plane — on the far side from the hand, pressed into it — is no farther from it than
        its projection; :meth:`progress` counts pressing on as going on down onto it."""
        a = sub(q, self._nearest(target, q))
        if isinstance(target, Roi):
            n = target.normal
            if dot(a, n) * dot(sub(motion.hand_now, target.p1), n) < 0.0:
                a = in_plane(a, n)
        return a

    @staticmethod
    def _pressed(target: Roi, q: Vec, motion: Motion) -> float:
        """How far ``q`` is past the surface's plane, on the far side from the hand (m; 0 on
        the hand's side)."""
        n = target.normal
        depth = dot(sub(q, target.p1), n)
        return abs(depth) if depth * dot(sub(motion.hand_now, target.p1), n) < 0.0 else 0.0

    def progress(self, action: GroundAction, motion: Motion) -> float:
        """How much nearer the commanded motion brings the candidate's mover to its target (m;
        negative: farther). Sweeping activities count motion along the target near it."""
        return self._score(action, motion)[0]

    def _score(self, action: GroundAction, motion: Motion) -> tuple[float, float | None]:
        """The progress and, for a candidate aimed at a *point* (a grasp, a pouring frame), the
        mover's distance to it now (None for a surface, a sweep, a target carried along)."""
        spec = self.interactions.get(action.name)
        if spec is None:
            return 0.0, None
        moved = self._mover(spec.mover, action, motion)
        if moved is None:
            return 0.0, None
        target, carried = self._target(spec.target, action, motion)
        if target is None or carried:
            return 0.0, None  # a target moving with the hand: no progress to be made by moving
        m0, m1 = moved
        a = self._offset(target, m0, motion)
        b = self._offset(target, m1, motion)
        d0 = math.sqrt(dot(a, a))
        gain = d0 - math.sqrt(dot(b, b))
        band = spec.sweep_band
        point = None if isinstance(target, Roi) or band is not None else d0
        if isinstance(target, Roi):  # pressing on into the surface: still going down onto it
            gain += self._pressed(target, m1, motion) - self._pressed(target, m0, motion)
            # beside the ROI and below its plane the press and the in-plane distance change
            # along orthogonal directions: their sum could exceed the step (√2 of it), and no
            # step brings the mover nearer, or farther, than its own length
            step = sub(m1, m0)
            length = math.sqrt(dot(step, step))
            gain = min(length, max(-length, gain))
        if band is None or d0 >= (1.0 + SWEEP_FADE) * band or self._beside(target, a):
            return gain, point
        sweep = self._sweep(target, a, d0, m0, m1, motion, self.stroke)
        if sweep is None:
            return gain, point
        if d0 < band:
            return sweep, point
        w = ((1.0 + SWEEP_FADE) * band - d0) / (SWEEP_FADE * band)  # 1 at the band, 0 a fade above
        return (1.0 - w) * gain + w * sweep, point

    @staticmethod
    def _beside(target: Target, offset: Vec) -> bool:
        """Whether the mover is beside the ROI (its projection on the plane outside it, by
        more than :data:`BESIDE_TOLERANCE`): no sweep there — the glass is wiped, not the
        frame or the table below it; moving there is an approach to the ROI, or away."""
        if not isinstance(target, Roi):
            return False
        lateral = in_plane(offset, target.normal)
        return dot(lateral, lateral) > BESIDE_TOLERANCE * BESIDE_TOLERANCE

    @staticmethod
    def _sweep(target: Target, a: Vec, d0: float, m0: Vec, m1: Vec, motion: Motion,
               stroke: Vec) -> float | None:
        """The sweep's progress: the motion along the surface *in the stroke's direction*, less
        the motion out of it (None: on a point target, no direction to sweep across)."""
        # Sweeping near the target: progress is the motion along the surface; the approach is
        # over, and only motion out of the surface — toward the side the hand is on — counts
        # against it (pressing into it, as a person wiping does, does not).
        if isinstance(target, Roi):
            n = target.normal
            side = dot(sub(motion.hand_now, target.p1), n)
            if side < 0.0:
                n = (-n[0], -n[1], -n[2])
        elif d0 > 1e-6:
            n = (a[0] / d0, a[1] / d0, a[2] / d0)
        else:
            return None
        delta = sub(m1, m0)
        trend = in_plane(stroke, n)
        size = math.sqrt(dot(trend, trend))
        along_stroke = dot(in_plane(delta, n), trend) / size if size > 1e-12 else 0.0
        return along_stroke - max(0.0, dot(delta, n))

    def progresses(self, candidates: Sequence[Candidate], motion: Motion) -> list[float]:
        """Every candidate's progress this step; then the step joins the stroke."""
        return self.scores(candidates, motion)[0]

    def scores(self, candidates: Sequence[Candidate], motion: Motion
               ) -> tuple[list[float], list[float | None]]:
        """Every candidate's progress this step and its distance to a point target (None: not
        aimed at a point); then the step joins the stroke."""
        out = [self._score(c.action, motion) for c in candidates]
        self.advance(motion)
        return [g for g, _ in out], [d for _, d in out]
