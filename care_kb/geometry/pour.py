"""Pouring geometry, thesis 4.5.2: the tilt axis, the two tilting phases as rotations about
world lines, and the return to upright (numpy only)."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from ._util import (
    EPS,
    Array,
    cross3,
    norm3,
    perpendicular,
    point,
    pose,
    reject,
    reject3,
    sub3,
    unit,
    unit3,
    vec3,
)
from .se3 import invert, make_pose, rodrigues, rotate_about_line

__all__ = [
    "WORLD_UP",
    "pour_axis",
    "pour_phase1",
    "pour_phase2",
    "tilt_angle",
    "upright",
]

WORLD_UP: Array = np.array([0.0, 0.0, 1.0])
_UP = (0.0, 0.0, 1.0)


def pour_axis(
    f_b: npt.ArrayLike,
    f_c: npt.ArrayLike,
    t_c: npt.ArrayLike,
    fallback: npt.ArrayLike | None = None,
) -> Array:
    """Unit tilt axis ``r̂ = (l1 × l2)/‖l1 × l2‖`` — thesis (35)–(37).

    ``l1 = t_c − f_c`` (35, the cup's axis), ``l2 = t_c − f_b`` (36, towards the cup's rim
    from the bottle point ``f_b``), ``r = l1 × l2`` (37): perpendicular to the plane of
    ``f_b, f_c, t_c``; a positive rotation about ``r̂`` tips the top of a bottle standing
    beside the cup towards the cup. Arguments may be poses or positions.

    Degenerate when the plane is undefined (``f_b`` on the cup's axis, e.g. the bottle straight
    above the cup, or ``f_b = t_c``): then ``fallback`` made ⟂ ``l1`` is used, or if it is None
    or ∥ ``l1``, a deterministic perpendicular of ``l1`` (world x made ⟂ ``l1``, else world
    y). A zero ``l1`` (cup frame = cup toolframe) is taken as world up.
    """
    tc = point(t_c, "t_c").tolist()
    l1 = sub3(tc, point(f_c, "f_c").tolist())
    if norm3(l1) < EPS:
        l1 = [0.0, 0.0, 1.0]
    l2 = sub3(tc, point(f_b, "f_b").tolist())
    r = cross3(l1, l2)
    nr = norm3(r)
    if nr > 1e-9 * norm3(l1) * norm3(l2) and nr >= EPS:
        return np.array([r[0] / nr, r[1] / nr, r[2] / nr])
    l1u = unit3(l1)
    if fallback is not None:
        fb = reject3(vec3(fallback, "fallback").tolist(), l1u)
        nf = norm3(fb)
        if nf >= 1e-6:
            return np.array([fb[0] / nf, fb[1] / nf, fb[2] / nf])
    return perpendicular(np.array(l1u))


def _tilt_fallback(bottle_pose: Array) -> Array | None:
    """The axis the bottle is currently tilted about (``up × z_b``), or None when upright."""
    k = cross3(_UP, bottle_pose[:3, 2].tolist())
    return np.array(k) if norm3(k) >= 1e-6 else None


def pour_phase1(
    bottle_pose: npt.ArrayLike, cup_pose: npt.ArrayLike, cup_toolframe: npt.ArrayLike, theta: float
) -> Array:
    """Phase 1 of pouring: tilt the bottle by ``theta`` about its frame (its base), (35)–(39).

    The axis is `pour_axis` ``(f_b, f_c, t_c)``, a world line through the bottle frame origin;
    (39) corrected: ``f'_b = Trans(p)·Rot(r̂, θ)·Trans(−p)·f_b`` with ``p = p(f_b)``. When the
    axis is degenerate the bottle's current tilt axis ``up × z_b`` is the fallback (so a
    sequence of steps keeps tilting about the same line).
    """
    F = pose(bottle_pose, "bottle_pose")
    r = pour_axis(F, cup_pose, cup_toolframe, fallback=_tilt_fallback(F))
    return rotate_about_line(F, F[:3, 3], r, theta)


def pour_phase2(
    bottle_pose: npt.ArrayLike,
    bottle_tool_rel: npt.ArrayLike,
    cup_pose: npt.ArrayLike,
    cup_toolframe: npt.ArrayLike,
    theta: float,
) -> Array:
    """Phase 2 of pouring: tilt the bottle by ``theta`` about its toolframe (the rim), (40)–(41).

    ``t_b = f_b·t̄_b`` (``bottle_tool_rel`` = ``t̄_b``, the toolframe in the bottle frame); the
    axis ``r̂'`` is `pour_axis` ``(t_b, f_c, t_c)`` (⟂ the plane of ``t_b, f_c, t_c``);
    ``t'_b`` is ``t_b`` rotated about the world line through ``p(t_b)`` ((40) corrected), and
    the new bottle frame is ``f'_b = t'_b · t̄_b⁻¹`` (41). Fallback as in `pour_phase1`.
    """
    F = pose(bottle_pose, "bottle_pose")
    tool_rel = pose(bottle_tool_rel, "bottle_tool_rel")
    t_b = F @ tool_rel
    r = pour_axis(t_b, cup_pose, cup_toolframe, fallback=_tilt_fallback(F))
    t_b_new = rotate_about_line(t_b, t_b[:3, 3], r, theta)
    return t_b_new @ invert(tool_rel)


def tilt_angle(bottle_pose: npt.ArrayLike) -> float:
    """Angle in [0, π] between the object's z axis and world up (0 = upright)."""
    R = pose(bottle_pose, "bottle_pose")[:3, :3]
    return math.atan2(math.hypot(R[0, 2], R[1, 2]), R[2, 2])


def upright(T: npt.ArrayLike) -> Array:
    """Same position, rotation replaced so the object's z axis is world up, keeping yaw.

    The rotation is the minimal one that brings z to up (about the horizontal axis
    ``z × up``): for a frame tilted about a horizontal axis — as pouring tilts a bottle —
    this restores the heading it had before the tilt (phase 3 of pouring; the thesis' reset
    to the identity would lose the yaw). An upside-down frame is turned about its own
    (horizontal) x axis. The result is exactly orthonormal.
    """
    Tm = pose(T, "T")
    R = Tm[:3, :3]
    z = R[:, 2]
    k = np.cross(z, WORLD_UP)
    if float(np.linalg.norm(k)) >= 1e-9:
        R1 = rodrigues(k, tilt_angle(Tm)) @ R
    elif float(z @ WORLD_UP) > 0.0:
        R1 = R
    else:
        R1 = rodrigues(reject(R[:, 0], WORLD_UP), math.pi) @ R
    x = unit(reject(R1[:, 0], WORLD_UP), "x axis")
    return make_pose(np.column_stack([x, np.cross(WORLD_UP, x), WORLD_UP]), Tm[:3, 3])
