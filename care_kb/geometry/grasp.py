"""Pick activity geometry, thesis 4.5.1: grasp choice, symmetric grasps, the grasp-path
virtual fixture and the finger-distance check (numpy only)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ._util import EPS, Array, cross3, dot3, norm3, point, pose, reject, reject3, sub3, unit, unit3, vec3
from .se3 import invert, make_pose, rodrigues_rows, rotation_angle

__all__ = [
    "GRASP_ROTATION_WEIGHT",
    "SymmetricGrasp",
    "closest_grasp",
    "finger_distances",
    "finger_travel",
    "fixture_step",
    "interpolated_grasp_point",
    "orient_like",
    "symmetric_grasp",
]

GRASP_ROTATION_WEIGHT = 0.1
"""Metres of hand travel one radian of orientation difference weighs in `closest_grasp`.

A half turn (π rad) then counts as ≈ 0.31 m, about the distance at which a pick starts: grasps
on different sides of an object are told apart by position, and grasps at (nearly) the same
place — a handle offered from two directions — by the rotation the hand would need.
"""


def closest_grasp(
    object_pose: npt.ArrayLike,
    grasps: Sequence[npt.ArrayLike],
    ee_pose: npt.ArrayLike,
    rotation_weight: float = GRASP_ROTATION_WEIGHT,
) -> tuple[int, Array]:
    """``(index, world grasp frame)`` of the grasp of the graspset closest to the hand (4.5.1).

    ``grasps`` are poses relative to the object frame (thesis (14)); each is taken to the
    world, ``g' = f·g`` (16), and scored ``‖p(g') − p(e)‖ + rotation_weight · ∠(R(g'), R(e))``
    (metres + metres/radian · radians). Ties go to the lowest index.
    """
    F = pose(object_pose, "object_pose")
    E = pose(ee_pose, "ee_pose")
    if len(grasps) == 0:
        raise ValueError("closest_grasp: the graspset is empty")
    best_i, best_cost, best_T = -1, math.inf, None
    e = E[:3, 3].tolist()
    for i, g in enumerate(grasps):
        G = F @ pose(g, f"grasps[{i}]")
        travel = norm3(sub3(G[:3, 3].tolist(), e))
        cost = travel + rotation_weight * rotation_angle(G, E)
        if cost < best_cost:
            best_i, best_cost, best_T = i, cost, G
    return best_i, np.eye(4) if best_T is None else best_T


def orient_like(ee_pose: npt.ArrayLike, frame: npt.ArrayLike) -> Array:
    """Thesis (17): the end effector at its own position with the rotation of ``frame``
    (a world grasp frame ``g' = f·g`` (16)) — phase 1 of the pick."""
    E = pose(ee_pose, "ee_pose")
    return make_pose(pose(frame, "frame")[:3, :3], E[:3, 3])


def _azimuth(a_unit: Sequence[float], ref: Sequence[float], v: Sequence[float]) -> float:
    """Signed angle about ``a_unit`` from ``ref`` to ``v`` (both ⟂ ``a_unit``), via atan2."""
    return math.atan2(dot3(a_unit, cross3(ref, v)), dot3(ref, v))


class SymmetricGrasp:
    """`symmetric_grasp` for one object pose and grasp, with what does not depend on the hand
    computed once: callers that ask again for the same object pose (every control step, for
    an object at rest) keep one and call :meth:`toward`. Same results as the function."""

    def __init__(self, object_pose: npt.ArrayLike, grasp_rel: npt.ArrayLike,
                 axis_local: npt.ArrayLike = (0.0, 0.0, 1.0)) -> None:
        F = pose(object_pose, "object_pose")
        self.grasp = F @ pose(grasp_rel, "grasp_rel")
        self.origin = F[:3, 3].copy()
        self._o = self.origin.tolist()
        self._a = unit3((F[:3, :3] @ vec3(axis_local, "axis_local")).tolist(), "axis_local")
        self.axis = np.array(self._a)
        self._g_perp = reject3(sub3(self.grasp[:3, 3].tolist(), self._o), self._a)
        self._g_on_axis = norm3(self._g_perp) < EPS
        # rotate_about_line(grasp, origin, axis, angle), its constant parts done once
        self._turn_axis = unit3(self._a, "axis")
        self._grasp_columns = self.grasp[:3, :3].T.tolist()
        self._arm = sub3(self.grasp[:3, 3].tolist(), self._o)

    def toward(self, ee_pose: npt.ArrayLike) -> Array:
        """The grasp turned about the axis towards the hand at ``ee_pose`` (pose or position)."""
        e_perp = reject3(sub3(point(ee_pose, "ee_pose").tolist(), self._o), self._a)
        if self._g_on_axis or norm3(e_perp) < EPS:
            return self.grasp.copy()
        x, y, z = self._turn_axis
        R = rodrigues_rows(x, y, z, _azimuth(self._a, self._g_perp, e_perp))
        # [R·R_g | R·(g − o) + o] in floats: numpy's per-call cost is most of a 3×3 product
        c0, c1, c2 = self._grasp_columns
        ox, oy, oz = self._o
        r0, r1, r2 = R
        return np.array([
            [dot3(r0, c0), dot3(r0, c1), dot3(r0, c2), dot3(r0, self._arm) + ox],
            [dot3(r1, c0), dot3(r1, c1), dot3(r1, c2), dot3(r1, self._arm) + oy],
            [dot3(r2, c0), dot3(r2, c1), dot3(r2, c2), dot3(r2, self._arm) + oz],
            [0.0, 0.0, 0.0, 1.0],
        ])


def symmetric_grasp(
    object_pose: npt.ArrayLike,
    grasp_rel: npt.ArrayLike,
    ee_pose: npt.ArrayLike,
    axis_local: npt.ArrayLike = (0.0, 0.0, 1.0),
) -> Array:
    """World grasp frame for an object symmetric about ``axis_local`` — (18)–(21) corrected.

    The predefined grasp ``g = f·grasp_rel`` is rotated about the symmetry axis (the line
    through the object origin ``o`` along ``R_f·axis_local``) by the signed azimuth
    ``atan2`` from ``(g−o)_⊥`` to ``(e−o)_⊥`` (both projected on the plane ⟂ the axis). The
    result keeps the grasp's distance to the axis, its height along it and its orientation
    relative to the object, so it points at the object from the user's side.

    ``ee_pose`` may be a pose or a position. If the hand or the grasp is on the axis the
    azimuth is undefined and the predefined grasp is returned unchanged.
    """
    return SymmetricGrasp(object_pose, grasp_rel, axis_local).toward(ee_pose)


def interpolated_grasp_point(
    object_pose: npt.ArrayLike,
    grasp_world: npt.ArrayLike,
    ee_pos: npt.ArrayLike,
    axis: npt.ArrayLike = (0.0, 0.0, 1.0),
) -> Array:
    """The interpolated grasp point of a symmetric object — (22)–(27) corrected.

    ``p(g'') = o + h·â + d_gf · (e−o)_⊥ / ‖(e−o)_⊥‖``: on the line from the object towards the
    hand, at the grasp's distance ``d_gf = ‖(g−o)_⊥‖`` from the axis and at the grasp's height
    ``h = (g−o)·â`` (for an upright object, ``z = g_z``). ``axis`` is the symmetry axis in
    the *object* frame, like `symmetric_grasp`'s ``axis_local``. If the hand is on the axis
    the grasp's own direction ``(g−o)_⊥`` is kept (``p(g'') = p(g)``).
    """
    F = pose(object_pose, "object_pose")
    o = F[:3, 3]
    a = unit(F[:3, :3] @ vec3(axis, "axis"), "axis")
    gv = point(grasp_world, "grasp_world") - o
    h = float(gv @ a)
    g_perp = reject(gv, a)
    d_gf = float(np.linalg.norm(g_perp))
    e_perp = reject(point(ee_pos, "ee_pos") - o, a)
    ne = float(np.linalg.norm(e_perp))
    if ne >= EPS:
        direction = e_perp / ne
    elif d_gf >= EPS:
        direction = g_perp / d_gf
    else:
        direction = np.zeros(3)
    return np.asarray(o + h * a + d_gf * direction, dtype=float)


APPROACH_CAPTURE = 0.03
"""Within this distance (m) of its target, a fixture with an approach direction takes a push
along that direction as toward the target (see :func:`fixture_step`). Not farther: a hand
heading down to a bottle behind a bowl would be drawn into the bowl's top grasp."""
ARRIVED = 1e-4
"""Within this distance (m) of its target a fixture has arrived: the line's direction is
undefined there, so the approach direction decides what is a command away."""


def fixture_step(
    current: npt.ArrayLike,
    target: npt.ArrayLike,
    commanded_displacement: npt.ArrayLike,
    approach: npt.ArrayLike | None = None,
) -> Array:
    """One step of the virtual fixture on the line to ``target`` — (28)–(30) corrected.

    With ``û`` the unit direction from ``current`` to ``target`` and ``d`` the commanded
    displacement: if ``d·û ≥ 0`` the new position is ``p + min(d·û, ‖target − p‖)·û`` (the
    command projected on the line, never past the target); if ``d·û < 0`` (a command away
    from the target) it passes through unprojected, ``p + d``, so the user can cancel. Once
    arrived (within :data:`ARRIVED`) the line has no direction: with an ``approach``
    direction (the way the hand came in, e.g. a grasp's z axis) a command along it holds the
    hand at the target and one against it leaves; without one, every command leaves.

    With an ``approach`` direction ``â`` and the hand within :data:`APPROACH_CAPTURE` of the
    target, a command that pushes on along it (``d·â > 0``) also counts as toward the target
    and advances ``min(max(d·û, d·â), ‖target − p‖)`` along the line. Without this, a hand a
    few millimetres beside the grasp, pushed on into the object (a noisy ``d`` nearly
    perpendicular to ``û``, or ``û`` pointing back once a residual put the hand past the
    target), would count as "away" and pass through the object unprojected.
    ``current`` and ``target`` may be poses or positions; the new position is returned.
    """
    p = point(current, "current").tolist()
    delta = sub3(point(target, "target").tolist(), p)
    d = vec3(commanded_displacement, "commanded_displacement").tolist()
    dist = norm3(delta)
    if dist < ARRIVED:
        if approach is not None and dot3(d, vec3(approach, "approach").tolist()) >= 0.0:
            return point(target, "target")
        return np.array([p[0] + d[0], p[1] + d[1], p[2] + d[2]])
    u = [delta[0] / dist, delta[1] / dist, delta[2] / dist]
    s = dot3(d, u)
    if approach is not None and dist < APPROACH_CAPTURE:
        a = vec3(approach, "approach").tolist()
        norm_a = norm3(a)
        along = dot3(d, a) / norm_a if norm_a > 0.0 else 0.0
        if along > 0.0:
            s = max(s, along)
    if s < 0.0:
        return np.array([p[0] + d[0], p[1] + d[1], p[2] + d[2]])
    if s >= dist:
        return point(target, "target")
    return np.array([p[0] + s * u[0], p[1] + s * u[1], p[2] + s * u[2]])


def finger_distances(
    object_point: npt.ArrayLike,
    ee_pose_now: npt.ArrayLike,
    finger_frames_now: Sequence[npt.ArrayLike],
    ee_pose_candidate: npt.ArrayLike,
) -> Array:
    """Distances from ``object_point`` to each finger if the hand were at ``ee_pose_candidate``
    — thesis (32)–(34), the ``finger_distance`` end-effector constraint.

    For each finger frame ``t``: ``d_{e,t} = e⁻¹·t`` (32), ``t' = ė·d_{e,t}`` (33), and the
    Euclidean distance ``‖p(t') − f‖`` (34). Returned in the order of ``finger_frames_now``
    (e.g. thumb, forefinger). ``object_point`` may be a pose or a position.
    """
    f = point(object_point, "object_point").tolist()
    return _distances_to(ee_pose_now, finger_frames_now, ee_pose_candidate, [f] * len(finger_frames_now))


def finger_travel(
    ee_pose_now: npt.ArrayLike,
    finger_frames_now: Sequence[npt.ArrayLike],
    ee_pose_candidate: npt.ArrayLike,
) -> Array:
    """How far each finger would move if the hand went to ``ee_pose_candidate``: `finger_distances`
    with each finger's own position as the point (the ``finger_distance`` phase test, thesis
    (32)–(34)), ``e⁻¹`` computed once for all fingers."""
    points = [pose(t, f"finger_frames_now[{i}]")[:3, 3].tolist() for i, t in enumerate(finger_frames_now)]
    return _distances_to(ee_pose_now, finger_frames_now, ee_pose_candidate, points)


def _distances_to(ee_pose_now: npt.ArrayLike, finger_frames_now: Sequence[npt.ArrayLike],
                  ee_pose_candidate: npt.ArrayLike, points: Sequence[Sequence[float]]) -> Array:
    # t' = ė·(e⁻¹·t): only its position is used, so ė·e⁻¹ once and then a point per finger
    m0, m1, m2, _ = (pose(ee_pose_candidate, "ee_pose_candidate") @ invert(ee_pose_now)).tolist()
    out = np.empty(len(finger_frames_now))
    for i, (t, f) in enumerate(zip(finger_frames_now, points, strict=True)):
        p = pose(t, f"finger_frames_now[{i}]")[:3, 3].tolist()
        moved = [dot3(m0, p) + m0[3], dot3(m1, p) + m1[3], dot3(m2, p) + m2[3]]
        out[i] = norm3(sub3(moved, f))
    return out
