"""The commanded motion of one step and the targets it moves toward, in plain floats.

The posterior scores every candidate on every control step, and numpy's per-call cost
dominates on 3-vectors: poses here are nested lists, points tuples of three floats.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

Vec = tuple[float, float, float]


def rows(T: Array) -> list[list[float]]:
    rows: list[list[float]] = T.tolist()
    return rows


def apply_pose(T: list[list[float]], p: Sequence[float]) -> Vec:
    """``T·p`` for a 4×4 pose given as nested lists and a 3-D point."""
    x, y, z = p
    r0, r1, r2 = T[0], T[1], T[2]
    return (r0[0] * x + r0[1] * y + r0[2] * z + r0[3],
            r1[0] * x + r1[1] * y + r1[2] * z + r1[3],
            r2[0] * x + r2[1] * y + r2[2] * z + r2[3])


def vec(p: npt.ArrayLike) -> Vec:
    x, y, z = (float(c) for c in np.asarray(p, dtype=float).reshape(3))
    return (x, y, z)


def sub(a: Sequence[float], b: Sequence[float]) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def in_plane(v: Sequence[float], n: Sequence[float]) -> Vec:
    """``v`` less its component along the unit normal ``n``: its part in the plane."""
    k = dot(v, n)
    return (v[0] - k * n[0], v[1] - k * n[1], v[2] - k * n[2])


class Motion:
    """The commanded hand motion of one step: the hand's frame now, the commanded frame, and
    the held object's name and frame now (None: the hand is empty). Plain floats inside: the
    posterior runs every control step, and numpy's per-call cost dominates on 3-vectors."""

    __slots__ = ("_carry", "commanded", "hand", "hand_next", "hand_now", "held", "held_pose")

    def __init__(self, hand: Array, commanded: Array, held: str | None = None,
                 held_pose: Array | None = None) -> None:
        self.hand = rows(np.asarray(hand, dtype=float))
        self.commanded = rows(np.asarray(commanded, dtype=float))
        self.hand_now: Vec = (self.hand[0][3], self.hand[1][3], self.hand[2][3])
        self.hand_next: Vec = (self.commanded[0][3], self.commanded[1][3], self.commanded[2][3])
        self.held = held
        self.held_pose = rows(np.asarray(held_pose, dtype=float)) if held_pose is not None else None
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
        return apply_pose(self._carry, p)


@dataclass(frozen=True)
class Roi:
    """An ROI in the world, ready for clamped projections: ``p1 + a·u + b·v``."""

    p1: Vec
    u: Vec
    v: Vec
    inv: tuple[float, float, float]  # the inverse Gram matrix (symmetric): g00, g01, g11
    normal: Vec

    @staticmethod
    def of(points: Array) -> Roi | None:
        p1, p2, p3 = (vec(row) for row in points)
        u, v = sub(p2, p1), sub(p3, p1)
        uu, uv, vv = dot(u, u), dot(u, v), dot(v, v)
        det = uu * vv - uv * uv
        n = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
        norm = math.sqrt(dot(n, n))
        if det <= 1e-18 or norm <= 1e-12:
            return None
        return Roi(p1, u, v, (vv / det, -uv / det, uu / det), (n[0] / norm, n[1] / norm, n[2] / norm))

    def point(self, q: Sequence[float]) -> Vec:
        """``get_distance_point``: ``q`` projected on the plane and clamped into the ROI
        (:func:`care_kb.geometry.roi_distance_point`)."""
        d = sub(q, self.p1)
        qu, qv = dot(d, self.u), dot(d, self.v)
        g00, g01, g11 = self.inv
        a = min(1.0, max(0.0, g00 * qu + g01 * qv))
        b = min(1.0, max(0.0, g01 * qu + g11 * qv))
        p1, u, v = self.p1, self.u, self.v
        return (p1[0] + a * u[0] + b * v[0], p1[1] + a * u[1] + b * v[1], p1[2] + a * u[2] + b * v[2])


@dataclass(frozen=True)
class Circles:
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
    k = dot(other, a)
    v = (other[0] - k * a[0], other[1] - k * a[1], other[2] - k * a[2])
    n = math.sqrt(dot(v, v))
    return (v[0] / n, v[1] / n, v[2] / n)


Target = tuple[Vec, ...] | Roi | Circles
"""A target in the world: fixed points (the nearest is used), an ROI, or grasp circles."""
