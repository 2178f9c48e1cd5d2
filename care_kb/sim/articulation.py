"""Joints of articulated objects (a drawer's slide, a door's hinge), as pure geometry.

An :class:`Articulation` knows the object's KB frame at joint value 0 (``closed``), the joint
axis (and, for a hinge, a point on it) in that frame, and the joint limits. It gives the
object's frame at any joint value — what the simulator writes back to the KB (a drawer's
pose is its joint-displaced frame) — and the joint value a bound hand drives:

* prismatic: the hand's displacement since the bind, projected on the axis, added to the
  joint value at the bind, clamped to the travel;
* revolute: the signed angle the hand has turned about the hinge line since the bind (both
  positions projected on the plane ⟂ the axis), added likewise, clamped to the limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from care_kb.geometry import invert, make_pose, rodrigues, translation

Array = np.ndarray


@dataclass(frozen=True)
class Articulation:
    kind: Literal["prismatic", "revolute"]
    closed: Array = field(repr=False)
    """The object's KB frame (world) at joint value 0."""
    axis: Array = field(repr=False)
    """Unit joint axis in the object frame."""
    point: Array = field(repr=False)
    """A point on the axis in the object frame (the hinge; the origin for a slide)."""
    lower: float
    upper: float

    def clamp(self, q: float) -> float:
        return float(min(max(q, self.lower), self.upper))

    def local_motion(self, q: float) -> Array:
        """The motion at joint value ``q``, in the closed object frame."""
        if self.kind == "prismatic":
            return translation(self.axis * q)
        h = self.point
        return translation(h) @ make_pose(rodrigues(self.axis, q), np.zeros(3)) @ translation(-h)

    def frame_at(self, q: float) -> Array:
        """The object's KB frame (world) at joint value ``q``."""
        return np.asarray(self.closed @ self.local_motion(q), dtype=float)

    def value_of(self, frame: npt.ArrayLike) -> float:
        """The joint value that puts the object's frame at ``frame`` (the inverse of
        :meth:`frame_at`, projected on the joint; not clamped)."""
        rel = invert(self.closed) @ np.asarray(frame, dtype=float)
        if self.kind == "prismatic":
            return float(rel[:3, 3] @ self.axis)
        R = rel[:3, :3]
        # The angle of R about the axis: from the rotated image of a vector ⟂ axis.
        u = _perpendicular(self.axis)
        return _signed_angle(u, R @ u, self.axis)

    def world_axis(self) -> Array:
        return np.asarray(self.closed[:3, :3] @ self.axis, dtype=float)

    def world_point(self) -> Array:
        return np.asarray(self.closed[:3, :3] @ self.point + self.closed[:3, 3], dtype=float)

    def follow(self, q_bind: float, hand_at_bind: npt.ArrayLike, hand_now: npt.ArrayLike) -> float:
        """The joint value a hand bound at ``hand_at_bind`` (a world point, with joint value
        ``q_bind``) drives now that it is at ``hand_now``."""
        p0 = np.asarray(hand_at_bind, dtype=float)
        p1 = np.asarray(hand_now, dtype=float)
        a = self.world_axis()
        if self.kind == "prismatic":
            return self.clamp(q_bind + float((p1 - p0) @ a))
        c = self.world_point()
        u0 = (p0 - c) - ((p0 - c) @ a) * a
        u1 = (p1 - c) - ((p1 - c) @ a) * a
        if np.linalg.norm(u0) < 1e-6 or np.linalg.norm(u1) < 1e-6:
            return self.clamp(q_bind)  # on the hinge line: no defined angle
        return self.clamp(q_bind + _signed_angle(u0, u1, a))


def _perpendicular(a: Array) -> Array:
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, helper)
    return np.asarray(u / np.linalg.norm(u), dtype=float)


def _signed_angle(u: Array, v: Array, axis: Array) -> float:
    """The angle from ``u`` to ``v`` about ``axis`` (right hand), in (−π, π]."""
    return math.atan2(float(axis @ np.cross(u, v)), float(u @ v))
