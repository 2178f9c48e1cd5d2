"""Motion of the hand frame between two steps: its twist, a fraction of it along its screw, and
its speed limited as a whole.

Where the command is a *frame* (after the activity constraints, docs/architecture.md's hot path),
``limit_frame_speed(e, e'', dt, limits)`` scales the whole motion ``e → e''`` by one factor
*along its screw* (:func:`screw_fraction`), so a turn about the bottle's frame or the wiper's
edge stays a turn about that point, slower, when a speed limit binds — limiting translation
and rotation each on its own would turn it into a turn about the hand. ``frame_twist(e, e'',
dt)`` is the twist of that motion as ``care_kb.geometry.apply_twist`` reads it;
``clamp_joint_step`` bounds a per-step joint motion (the reach study's).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from care_kb.control.safety import SafetyLimits
from care_kb.geometry import rotation_angle, rotation_vector

Array = npt.NDArray[np.float64]


def frame_twist(T_from: npt.ArrayLike, T_to: npt.ArrayLike, dt: float) -> Array:
    """The world-frame twist that takes pose ``T_from`` to ``T_to`` in ``dt`` seconds.

    The inverse of ``care_kb.geometry.apply_twist``: ``v = Δp / dt`` and ``ω = θ·k / dt`` for
    the rotation ``R_to · R_fromᵀ = Rot(k, θ)``, θ in [0, π]. ``ValueError`` for ``dt <= 0``;
    non-finite poses give a non-finite twist (which the filter rejects).
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt: expected a finite number > 0, got {dt!r}")
    A = np.asarray(T_from, dtype=float)
    B = np.asarray(T_to, dtype=float)
    if A.shape != (4, 4) or B.shape != (4, 4):
        raise ValueError(f"frame_twist: expected two 4x4 poses, got shapes {A.shape} and {B.shape}")
    (ax, ay, az), (bx, by, bz) = A[:3, 3].tolist(), B[:3, 3].tolist()  # floats: numpy's arithmetic
    v = [(bx - ax) / dt, (by - ay) / dt, (bz - az) / dt]
    if not (np.isfinite(A).all() and np.isfinite(B).all()):
        return np.array([*v, math.nan, math.nan, math.nan])
    wx, wy, wz = rotation_vector(B[:3, :3] @ A[:3, :3].T).tolist()
    return np.array([*v, wx / dt, wy / dt, wz / dt])


def clamp_joint_step(q_now: npt.ArrayLike, q_target: npt.ArrayLike, max_step: float | npt.ArrayLike) -> Array:
    """``q_target`` moved towards ``q_now`` so no joint moves more than ``max_step`` (rad).

    The whole step is scaled by one factor, so the joint-space direction is kept.
    ``max_step`` is a scalar or one value per joint (each ``> 0``). A non-finite target
    returns ``q_now`` (hold). ``ValueError`` on mismatched shapes or a bad ``max_step``.
    (Plain floats for the seven joints: the same operations, a tenth of numpy's call cost.)
    """
    q0 = np.asarray(q_now, dtype=float).reshape(-1)
    q1 = np.asarray(q_target, dtype=float).reshape(-1)
    if q0.shape != q1.shape:
        raise ValueError(f"q_target: expected shape {q0.shape} like q_now, got {q1.shape}")
    if np.ndim(max_step) == 0:
        m = [float(max_step)] * q0.size  # type: ignore[arg-type]
    else:
        m = np.broadcast_to(np.asarray(max_step, dtype=float), q0.shape).tolist()
    if not all(math.isfinite(x) and x > 0.0 for x in m):
        raise ValueError(f"max_step: expected finite values > 0, got {max_step!r}")
    a, b = q0.tolist(), q1.tolist()
    if not all(map(math.isfinite, a)):
        raise ValueError("q_now: expected finite joint values")
    if not all(map(math.isfinite, b)):
        return q0.copy()
    step = [y - x for x, y in zip(a, b, strict=True)]
    ratio = max((abs(d) / k for d, k in zip(step, m, strict=True)), default=0.0)
    if ratio <= 1.0:
        return q1.copy()
    return np.array([x + d / ratio for x, d in zip(a, step, strict=True)])


def screw_fraction(T_from: Array, T_to: Array, s: float) -> Array:
    """The pose a fraction ``s`` of the way from ``T_from`` to ``T_to`` along the screw motion
    between them: the rotation ``Rot(k, s·θ)`` about the same axis line, through the same point,
    and ``s`` of the translation along it. ``s = 1`` gives ``T_to`` (up to rounding).

    With ``Δ = T_to ⊖ T_from`` written about the hand's point (``R = R_to·R_fromᵀ``, ``t = p_to −
    p_from``), the axis passes through ``c`` (relative to the hand) with ``(I − R)·c = t⊥``:
    ``c = ½·t⊥ + ½·cot(θ/2)·(k × t⊥)``; then ``t_s = (I − R_s)·c + s·t∥``.
    """
    R = T_to[:3, :3] @ T_from[:3, :3].T
    t = T_to[:3, 3] - T_from[:3, 3]
    w = rotation_vector(R)
    theta = float(np.linalg.norm(w))
    out = np.array(T_from, dtype=float)
    if theta < 1e-9:
        out[:3, 3] = T_from[:3, 3] + s * t
        out[:3, :3] = T_to[:3, :3] if s == 1.0 else T_from[:3, :3]
        return out
    k = w / theta
    t_par = float(t @ k) * k
    t_perp = t - t_par
    c = 0.5 * t_perp + 0.5 / math.tan(0.5 * theta) * np.cross(k, t_perp)
    Rs = _rotation(k, s * theta)
    out[:3, :3] = Rs @ T_from[:3, :3]
    out[:3, 3] = T_from[:3, 3] + (c - Rs @ c) + s * t_par
    return out


def _rotation(k: Array, angle: float) -> Array:
    x, y, z = k.tolist()
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def step_speeds(T_from: Array, T_to: Array, dt: float) -> tuple[float, float]:
    """The hand's linear (m/s, its origin's chord) and angular (rad/s) speed over one step.
    (Plain floats: this runs several times a step, and numpy's per-call cost was most of it.)"""
    (ax, ay, az), (bx, by, bz) = T_from[:3, 3].tolist(), T_to[:3, 3].tolist()
    dx, dy, dz = bx - ax, by - ay, bz - az
    return math.sqrt(dx * dx + dy * dy + dz * dz) / dt, rotation_angle(T_from, T_to) / dt


def limit_frame_speed(T_from: Array, T_to: Array, dt: float,
                      limits: SafetyLimits) -> tuple[Array, float]:
    """``T_to`` moved back along the screw from ``T_from`` (:func:`screw_fraction`) until the
    hand's linear and angular speeds are within ``limits``; the frame and the fraction kept.

    The chord of a fraction of an arc is more than that fraction of the chord, so the first
    estimate is refined (a few iterations, then a last shrink that makes it exact)."""
    v, w = step_speeds(T_from, T_to, dt)
    vmax, wmax = limits.max_linear_velocity, limits.max_angular_velocity
    if v <= vmax and w <= wmax:
        return T_to, 1.0
    s = min(1.0, vmax / v if v > 0 else 1.0, wmax / w if w > 0 else 1.0)
    frame = screw_fraction(T_from, T_to, s)
    for _ in range(8):
        v, w = step_speeds(T_from, frame, dt)
        ratio = max(v / vmax, w / wmax)
        if ratio <= 1.0:
            break
        s /= ratio * (1.0 + 1e-9)
        frame = screw_fraction(T_from, T_to, s)
    else:  # pragma: no cover - the iteration converges in two or three rounds
        s, frame = 0.0, np.array(T_from, dtype=float)
    return frame, s
