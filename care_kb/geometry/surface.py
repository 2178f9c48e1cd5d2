"""Surface (region-of-interest) geometry, thesis 4.5.3 (wiping) and Fig. 14 (distance
points): an ROI is three points ``p1, p2, p3`` spanning the parallelogram
``p1 + a·u + b·v``, ``a, b ∈ [0, 1]``, with ``u = p2 − p1``, ``v = p3 − p1`` (numpy only)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._util import Array, point, pose
from .projections import plane_from_points
from .se3 import make_pose

__all__ = [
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


def roi_coordinates(roi_points: npt.ArrayLike, x: npt.ArrayLike) -> tuple[float, float]:
    """The plane's 2-D coordinates ``(a, b)`` of ``x`` projected on the ROI plane, so that the
    projection is ``p1 + a·u + b·v`` (``u, v`` need not be orthogonal). ``x`` may be a pose."""
    p1, u, v, _ = roi_frame(roi_points)
    q = point(x, "x") - p1
    gram = np.array([[u @ u, u @ v], [u @ v, v @ v]])
    a, b = np.linalg.solve(gram, np.array([q @ u, q @ v]))
    return float(a), float(b)


def roi_point(roi_points: npt.ArrayLike, a: float, b: float) -> Array:
    """The plane point ``p1 + a·u + b·v``."""
    p1, u, v, _ = roi_frame(roi_points)
    return np.asarray(p1 + a * u + b * v, dtype=float)


def roi_contains(roi_points: npt.ArrayLike, x: npt.ArrayLike, tol: float = 1e-9) -> bool:
    """True if the projection of ``x`` on the ROI plane lies in the ROI (``tol`` in a, b)."""
    a, b = roi_coordinates(roi_points, x)
    return -tol <= a <= 1.0 + tol and -tol <= b <= 1.0 + tol


def roi_distance_point(roi_points: npt.ArrayLike, query_point: npt.ArrayLike) -> Array:
    """``get_distance_point`` of a surface (thesis Fig. 14): ``query_point`` projected on the
    ROI plane and clamped into the ROI — the ROI point closest to the query's projection
    along the ROI's own axes (for a rectangle, the closest ROI point to the query)."""
    a, b = roi_coordinates(roi_points, query_point)
    return roi_point(roi_points, float(np.clip(a, 0.0, 1.0)), float(np.clip(b, 0.0, 1.0)))


def correct_roi(
    tool_pose_now: npt.ArrayLike, tool_pose_cmd: npt.ArrayLike, roi_points: npt.ArrayLike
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
    a_now, b_now = roi_coordinates(roi_points, now)
    a_cmd, b_cmd = roi_coordinates(roi_points, cmd)
    a = min(max(a_cmd, min(0.0, a_now)), max(1.0, a_now))
    b = min(max(b_cmd, min(0.0, b_now)), max(1.0, b_now))
    return make_pose(cmd[:3, :3], roi_point(roi_points, a, b))
