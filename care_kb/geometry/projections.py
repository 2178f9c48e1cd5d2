"""Projections of points on lines, segments, planes and circles (numpy only)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._util import EPS, Array, cross3, dot3, norm3, perpendicular, point, reject, sub3, unit, vec3

__all__ = [
    "door_circle",
    "plane_from_points",
    "project_point_on_circle",
    "project_point_on_line",
    "project_point_on_plane",
    "project_point_on_segment",
    "signed_distance_to_plane",
]


def project_point_on_line(
    x: npt.ArrayLike, line_point: npt.ArrayLike, direction: npt.ArrayLike
) -> Array:
    """The point of the infinite line ``line_point + s·direction`` closest to ``x``."""
    p = vec3(line_point, "line_point")
    d = unit(direction, "direction")
    q = point(x, "x")
    return np.asarray(p + float((q - p) @ d) * d, dtype=float)


def project_point_on_segment(x: npt.ArrayLike, a: npt.ArrayLike, b: npt.ArrayLike) -> Array:
    """The point of segment ``[a, b]`` closest to ``x`` (``a`` if the segment is a point)."""
    pa = vec3(a, "a")
    p = pa.tolist()
    ab = sub3(vec3(b, "b").tolist(), p)
    L2 = dot3(ab, ab)
    if L2 < EPS * EPS:
        return pa.copy()
    s = min(max(dot3(sub3(point(x, "x").tolist(), p), ab) / L2, 0.0), 1.0)  # np.clip of a float
    return np.array([p[0] + s * ab[0], p[1] + s * ab[1], p[2] + s * ab[2]])


def plane_from_points(
    p1: npt.ArrayLike, p2: npt.ArrayLike, p3: npt.ArrayLike
) -> tuple[Array, Array]:
    """``(p1, n̂)``: the plane through three points, thesis (42)–(44).

    ``u = p2 − p1`` (42), ``v = p3 − p1`` (43), ``n = u × v`` (44), returned normalised so
    the plane's positive side is the one ``u × v`` points to. ``ValueError`` if the points
    are (nearly) collinear.
    """
    a = vec3(p1, "p1")
    origin = a.tolist()
    u = sub3(vec3(p2, "p2").tolist(), origin)
    v = sub3(vec3(p3, "p3").tolist(), origin)
    n = cross3(u, v)
    nu, nv, nn = norm3(u), norm3(v), norm3(n)
    if nu < EPS or nv < EPS or nn <= 1e-9 * nu * nv:
        raise ValueError(f"plane_from_points: collinear points {origin}, p2, p3")
    return a.copy(), np.array([n[0] / nn, n[1] / nn, n[2] / nn])


def signed_distance_to_plane(
    x: npt.ArrayLike, plane_point: npt.ArrayLike, normal: npt.ArrayLike
) -> float:
    """``(x − p1)·n̂``: positive on the side the normal points to (metres)."""
    n = unit(normal, "normal").tolist()
    return dot3(sub3(point(x, "x").tolist(), vec3(plane_point, "plane_point").tolist()), n)


def project_point_on_plane(
    t: npt.ArrayLike, plane_point: npt.ArrayLike, normal: npt.ArrayLike
) -> Array:
    """``t' = t − ((t − p1)·n̂)·n̂`` — thesis (45) corrected (docs/thesis-corrections.md; the printed
    ``t − (t − p1·n)·n`` misplaces the parenthesis and uses an unnormalised ``n``)."""
    n = unit(normal, "normal")
    q = point(t, "t")
    return np.asarray(q - float((q - vec3(plane_point, "plane_point")) @ n) * n, dtype=float)


def door_circle(
    hinge_point: npt.ArrayLike, hinge_axis: npt.ArrayLike, knob: npt.ArrayLike
) -> tuple[Array, Array, float]:
    """``(centre, â, radius)`` of the circle a rotating door's knob travels on (4.5.4).

    The centre is on the hinge axis at the knob's height (the knob projected on the axis),
    the circle lies in the plane ⟂ the axis through the knob, and the radius is the knob's
    distance from the hinge axis. ``ValueError`` if the knob is on the axis.
    """
    a = unit(hinge_axis, "hinge_axis")
    h = vec3(hinge_point, "hinge_point")
    k = point(knob, "knob")
    centre = h + float((k - h) @ a) * a
    radius = float(np.linalg.norm(k - centre))
    if radius < EPS:
        raise ValueError("door_circle: the knob lies on the hinge axis")
    return centre, a, radius


def project_point_on_circle(
    x: npt.ArrayLike,
    centre: npt.ArrayLike,
    axis: npt.ArrayLike,
    radius: float,
    fallback: npt.ArrayLike | None = None,
) -> Array:
    """The point of the circle (``centre``, normal ``axis``, ``radius``) closest to ``x``.

    ``x`` is projected on the circle's plane and pushed radially onto the circle. If ``x`` is
    on the axis every circle point is equally close: the direction ``fallback`` (made ⟂ the
    axis) is used, or a deterministic perpendicular of the axis when it is None or ∥ axis.
    """
    c = vec3(centre, "centre")
    a = unit(axis, "axis")
    r = reject(point(x, "x") - c, a)
    n = float(np.linalg.norm(r))
    if n < EPS and fallback is not None:
        r = reject(vec3(fallback, "fallback"), a)
        n = float(np.linalg.norm(r))
    direction = r / n if n >= EPS else perpendicular(a)
    return np.asarray(c + float(radius) * direction, dtype=float)
