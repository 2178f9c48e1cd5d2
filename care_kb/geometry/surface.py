"""Surface (region-of-interest) geometry, thesis 4.5.3 (wiping) and Fig. 14 (distance
points): an ROI is three points ``p1, p2, p3`` spanning the parallelogram
``p1 + a·u + b·v``, ``a, b ∈ [0, 1]``, with ``u = p2 − p1``, ``v = p3 − p1`` (numpy only)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._util import Array, dot3, point, pose, sub3
from .projections import plane_from_points
from .se3 import make_pose

__all__ = [
    "RoiGeometry",
    "correct_roi",
    "roi_contains",
    "roi_coordinates",
    "roi_distance_point",
    "roi_frame",
    "roi_point",
]


def _roi(roi_points: npt.ArrayLike) -> Array:
    pts = np.asarray(roi_points, dtype=float)
    if pts.shape != (3, 3):
        raise ValueError(f"roi_points: expected three 3-D points p1, p2, p3, got {pts.shape}")
    return pts


def roi_frame(roi_points: npt.ArrayLike) -> tuple[Array, Array, Array, Array]:
    """``(p1, u, v, n̂)`` of an ROI: (42) ``u = p2 − p1``, (43) ``v = p3 − p1``, (44) ``n̂``
    the unit ``u × v``. ``ValueError`` if the points are collinear."""
    pts = _roi(roi_points)
    p1, n = plane_from_points(pts[0], pts[1], pts[2])
    return p1, pts[1] - p1, pts[2] - p1, n


class RoiGeometry:
    """One ROI's frame and Gram matrix, computed once: the functions below build one per call;
    a caller that asks about the same ROI every control step (a table at rest) keeps one.

    Plain floats throughout (see :mod:`._util`). The 2×2 solve is Gaussian elimination with
    partial pivoting exactly as LAPACK's ``dgesv`` performs it (the multiplier through the
    pivot's reciprocal, back substitution by division), so the coordinates are those of
    ``np.linalg.solve`` to the last bit.
    """

    def __init__(self, roi_points: npt.ArrayLike) -> None:
        self.p1, u, v, self.normal = roi_frame(roi_points)
        self._p1, self._u, self._v = self.p1.tolist(), u.tolist(), v.tolist()
        uu, uv, vv = dot3(self._u, self._u), dot3(self._u, self._v), dot3(self._v, self._v)
        self._swap = abs(uv) > abs(uu)  # the pivot: the larger entry of the first column
        self._a00, self._a01, self._a10, self._a11 = (uv, vv, uu, uv) if self._swap else (uu, uv, uv, vv)
        self._l = self._a10 * (1.0 / self._a00)
        self._u11 = self._a11 - self._l * self._a01

    def coordinates(self, x: npt.ArrayLike) -> tuple[float, float]:
        """`roi_coordinates` of ``x`` (a point or a pose)."""
        q = sub3(point(x, "x").tolist(), self._p1)
        b0, b1 = dot3(q, self._u), dot3(q, self._v)
        if self._swap:
            b0, b1 = b1, b0
        y1 = b1 - self._l * b0
        x1 = y1 / self._u11
        x0 = (b0 - self._a01 * x1) / self._a00
        return x0, x1

    def point(self, a: float, b: float) -> Array:
        """`roi_point`: ``p1 + a·u + b·v``."""
        p, u, v = self._p1, self._u, self._v
        return np.array([p[0] + a * u[0] + b * v[0], p[1] + a * u[1] + b * v[1],
                         p[2] + a * u[2] + b * v[2]])

    def distance_point(self, query_point: npt.ArrayLike) -> Array:
        """`roi_distance_point` of ``query_point``."""
        a, b = self.coordinates(query_point)
        return self.point(min(max(a, 0.0), 1.0), min(max(b, 0.0), 1.0))  # np.clip of floats


def roi_coordinates(roi_points: npt.ArrayLike, x: npt.ArrayLike) -> tuple[float, float]:
    """The plane's 2-D coordinates ``(a, b)`` of ``x`` projected on the ROI plane, so that the
    projection is ``p1 + a·u + b·v`` (``u, v`` need not be orthogonal). ``x`` may be a pose."""
    return RoiGeometry(roi_points).coordinates(x)


def roi_point(roi_points: npt.ArrayLike, a: float, b: float) -> Array:
    """The plane point ``p1 + a·u + b·v``."""
    return RoiGeometry(roi_points).point(a, b)


def roi_contains(roi_points: npt.ArrayLike, x: npt.ArrayLike, tol: float = 1e-9) -> bool:
    """True if the projection of ``x`` on the ROI plane lies in the ROI (``tol`` in a, b)."""
    a, b = roi_coordinates(roi_points, x)
    return -tol <= a <= 1.0 + tol and -tol <= b <= 1.0 + tol


def roi_distance_point(roi_points: npt.ArrayLike, query_point: npt.ArrayLike) -> Array:
    """``get_distance_point`` of a surface (thesis Fig. 14): ``query_point`` projected on the
    ROI plane and clamped into the ROI — the ROI point closest to the query's projection
    along the ROI's own axes (for a rectangle, the closest ROI point to the query)."""
    return RoiGeometry(roi_points).distance_point(query_point)


def correct_roi(
    tool_pose_now: npt.ArrayLike, tool_pose_cmd: npt.ArrayLike, roi_points: npt.ArrayLike | RoiGeometry
) -> Array:
    """The wiping constraint's ``correct_roi`` (thesis 4.5.3, Fig. 27): the commanded
    toolframe kept on the surface and inside its ROI.

    1. the commanded toolframe position is projected on the ROI plane, (45) corrected;
    2. it is expressed in the plane's 2-D coordinates ``(a, b)`` along ``u``, ``v``;
    3. each coordinate is clamped into the ROI's ``[0, 1]`` on its own, so a command that
       crosses one edge loses only the offending component and keeps the other (Fig. 27b);
       works for planes of any orientation (windows at any angle, tables).

    A coordinate of ``tool_pose_now`` that is already outside ``[0, 1]`` widens its interval
    to include it (never pushed further out, not yanked in either): the tool enters the ROI
    as the user moves it in, without a jump at activation. From an inside start the result
    is always inside. The rotation is the commanded one. Breaking contact (Fig. 27a) is the
    caller's decision, e.g. on `signed_distance_to_plane` of the commanded frame.
    """
    now = pose(tool_pose_now, "tool_pose_now")
    cmd = pose(tool_pose_cmd, "tool_pose_cmd")
    roi = roi_points if isinstance(roi_points, RoiGeometry) else RoiGeometry(roi_points)
    a_now, b_now = roi.coordinates(now)
    a_cmd, b_cmd = roi.coordinates(cmd)
    a = min(max(a_cmd, min(0.0, a_now)), max(1.0, a_now))
    b = min(max(b_cmd, min(0.0, b_now)), max(1.0, b_now))
    return make_pose(cmd[:3, :3], roi.point(a, b))
