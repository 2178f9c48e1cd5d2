"""SE(3) basics: poses as 4×4 homogeneous matrices, quaternions ``[x, y, z, w]``.

Conventions (docs/architecture.md): metres, radians; a pose ``T`` maps points of its frame into the
world, ``x_world = T · x_local``; ``T[:3, :3]`` is the rotation, ``T[:3, 3]`` the position.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from ._util import EPS, Array, norm3, pose, unit3, vec3

__all__ = [
    "apply_twist",
    "axis_angle_pose",
    "invert",
    "is_rigid",
    "make_pose",
    "matrix_to_quat",
    "matrix_to_rpy",
    "orthonormalize",
    "pose_from_xyz_quat",
    "pose_to_xyz_quat",
    "quat_to_matrix",
    "rodrigues",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotate_about_line",
    "rotation_angle",
    "rpy_to_matrix",
    "transform_point",
    "translation",
    "with_yaw",
    "yaw_of",
]


_EYE4 = np.eye(4)
_EYE4.flags.writeable = False


def make_pose(R: npt.ArrayLike, p: npt.ArrayLike) -> Array:
    """The 4×4 pose with rotation ``R`` (3×3) and position ``p`` (3-vector)."""
    Rm = np.asarray(R, dtype=float)
    if Rm.shape != (3, 3):
        raise ValueError(f"R: expected a 3x3 rotation, got shape {Rm.shape}")
    T = _EYE4.copy()
    T[:3, :3] = Rm
    T[:3, 3] = vec3(p, "p")
    return T


def translation(p: npt.ArrayLike) -> Array:
    """``Trans(p)``: the pure translation pose."""
    return make_pose(np.eye(3), p)


def quat_to_matrix(q_xyzw: npt.ArrayLike) -> Array:
    """The 3×3 rotation of quaternion ``[x, y, z, w]`` (normalised first)."""
    q = np.asarray(q_xyzw, dtype=float)
    if q.shape != (4,):
        raise ValueError(f"quaternion: expected [x, y, z, w], got shape {q.shape}")
    a, b, c, d = q.tolist()  # floats from here: the same arithmetic as numpy's, less call cost
    n = math.sqrt(a * a + b * b + c * c + d * d)
    if not math.isfinite(n) or n < EPS:
        raise ValueError(f"quaternion: cannot normalise {q.tolist()}")
    x, y, z, w = a / n, b / n, c / n, d / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: npt.ArrayLike) -> Array:
    """Quaternion ``[x, y, z, w]`` of a 3×3 rotation (or a 4×4 pose's rotation), ``w ≥ 0``.

    Shepperd's method (branch on the largest diagonal term), so it is accurate for every
    rotation including half-turns.
    """
    m = np.asarray(R, dtype=float)
    if m.shape == (4, 4):
        m = m[:3, :3]
    if m.shape != (3, 3):
        raise ValueError(f"R: expected a 3x3 rotation or a 4x4 pose, got shape {m.shape}")
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m.tolist()
    tr = m00 + m11 + m22
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, s / 4]
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = [s / 4, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s]
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = [(m01 + m10) / s, s / 4, (m12 + m21) / s, (m02 - m20) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = [(m02 + m20) / s, (m12 + m21) / s, s / 4, (m10 - m01) / s]
    a, b, c, d = q
    n = math.sqrt(a * a + b * b + c * c + d * d)  # np.linalg.norm's sum, in its order
    q = [a / n, b / n, c / n, d / n]
    return np.array([-v for v in q] if q[3] < 0 else q)


def pose_from_xyz_quat(p: npt.ArrayLike, q_xyzw: npt.ArrayLike) -> Array:
    """The pose at position ``p`` with orientation quaternion ``[x, y, z, w]``."""
    return make_pose(quat_to_matrix(q_xyzw), p)


def pose_to_xyz_quat(T: npt.ArrayLike) -> tuple[Array, Array]:
    """``(position, quaternion [x, y, z, w])`` of a pose; the inverse of `pose_from_xyz_quat`."""
    Tm = pose(T, "T")
    return Tm[:3, 3].copy(), matrix_to_quat(Tm[:3, :3])


def rot_x(angle: float) -> Array:
    """3×3 rotation about world x by ``angle``."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> Array:
    """3×3 rotation about world y by ``angle``."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> Array:
    """3×3 rotation about world z by ``angle``."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> Array:
    """``Rz(yaw)·Ry(pitch)·Rx(roll)`` (fixed-axis x-y-z, PyBullet's Euler convention)."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def matrix_to_rpy(R: npt.ArrayLike) -> tuple[float, float, float]:
    """``(roll, pitch, yaw)`` with ``R = Rz(yaw)·Ry(pitch)·Rx(roll)``, pitch in [−π/2, π/2].

    At gimbal lock (pitch = ±π/2) yaw is set to 0 and the rotation is carried by roll.
    """
    m = np.asarray(R, dtype=float)
    if m.shape == (4, 4):
        m = m[:3, :3]
    cp = math.hypot(m[0, 0], m[1, 0])
    pitch = math.atan2(-m[2, 0], cp)
    if cp > 1e-9:
        return math.atan2(m[2, 1], m[2, 2]), pitch, math.atan2(m[1, 0], m[0, 0])
    return math.atan2(-m[1, 2], m[1, 1]), pitch, 0.0


def yaw_of(T: npt.ArrayLike) -> float:
    """Heading of a pose: the yaw of `matrix_to_rpy` (azimuth of the frame's x axis)."""
    return matrix_to_rpy(T)[2]


def with_yaw(T: npt.ArrayLike, yaw: float) -> Array:
    """The pose at ``T``'s position with rotation ``Rz(yaw)`` (upright, heading ``yaw``)."""
    return make_pose(rot_z(yaw), pose(T, "T")[:3, 3])


def invert(T: npt.ArrayLike) -> Array:
    """``T⁻¹`` of a rigid transform: ``[Rᵀ, −Rᵀp]`` (exact, no general matrix inverse)."""
    Tm = pose(T, "T")
    Rt = Tm[:3, :3].T
    out = _EYE4.copy()
    out[:3, :3] = Rt
    out[:3, 3] = -Rt @ Tm[:3, 3]
    return out


def is_rigid(T: npt.ArrayLike, tol: float = 1e-9) -> bool:
    """True if ``T`` is a 4×4 rigid transform: finite, ``RᵀR = I``, ``det R = 1``, last row
    ``0 0 0 1``, each within ``tol``."""
    Tm = np.asarray(T, dtype=float)
    if Tm.shape != (4, 4) or not np.all(np.isfinite(Tm)):
        return False
    R = Tm[:3, :3]
    return bool(
        np.max(np.abs(R.T @ R - np.eye(3))) <= tol
        and abs(np.linalg.det(R) - 1.0) <= tol
        and np.max(np.abs(Tm[3] - np.array([0.0, 0.0, 0.0, 1.0]))) <= tol
    )


def orthonormalize(R: npt.ArrayLike) -> Array:
    """The rotation nearest to ``R`` (Frobenius norm); use against drift.

    A matrix within :data:`POLAR_NEAR` of a rotation (the control loop's case: products of
    rotations that drifted by rounding) takes Newton's iteration for the polar factor,
    ``R ← (R + R⁻ᵀ)/2`` (Higham, *Functions of Matrices*, 2008, §8.3), in floats: it converges
    quadratically to the orthogonal factor, which is the nearest rotation when ``det R > 0``,
    and costs a fifth of LAPACK's SVD on a 3×3. Anything else goes through the SVD.
    """
    m = np.asarray(R, dtype=float)
    rows = m.tolist()
    if len(rows) == 3 and all(len(r) == 3 for r in rows):
        polar = _polar_near(rows)
        if polar is not None:
            return np.array(polar)
    U, _, Vt = np.linalg.svd(m)
    # det(U·Vt) is ±1 up to rounding: its sign by the rule of Sarrus, not a LAPACK call
    (a, b, c), (d, e, f), (g, h, i) = (U @ Vt).tolist()
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    D = _EYE3 if det > 0.0 else _FLIP_Z
    return np.asarray(U @ D @ Vt, dtype=float)


POLAR_NEAR = 1e-6
"""Largest entry of ``RᵀR − I`` for which `orthonormalize` takes Newton's polar iteration."""


def _polar_near(rows: list[list[float]]) -> list[list[float]] | None:
    """Newton's polar iteration on a 3×3 (rows of floats) within :data:`POLAR_NEAR` of a
    rotation, else None. From there, two iterations reach the rounding level (the error
    squares each time); a third is spare."""
    (a, b, c), (d, e, f), (g, h, i) = rows
    for _ in range(3):
        # the cofactor matrix C; R⁻ᵀ = C / det R
        c00, c01, c02 = e * i - f * h, f * g - d * i, d * h - e * g
        c10, c11, c12 = c * h - b * i, a * i - c * g, b * g - a * h
        c20, c21, c22 = b * f - c * e, c * d - a * f, a * e - b * d
        det = a * c00 + b * c01 + c * c02
        if not 1.0 - 3 * POLAR_NEAR < det < 1.0 + 3 * POLAR_NEAR:
            return None
        k = 0.5 / det
        n = (0.5 * a + k * c00, 0.5 * b + k * c01, 0.5 * c + k * c02,
             0.5 * d + k * c10, 0.5 * e + k * c11, 0.5 * f + k * c12,
             0.5 * g + k * c20, 0.5 * h + k * c21, 0.5 * i + k * c22)
        change = max(abs(n[0] - a), abs(n[1] - b), abs(n[2] - c), abs(n[3] - d), abs(n[4] - e),
                     abs(n[5] - f), abs(n[6] - g), abs(n[7] - h), abs(n[8] - i))
        a, b, c, d, e, f, g, h, i = n
        if change <= 1e-15:
            break
    if change > POLAR_NEAR:
        return None
    return [[a, b, c], [d, e, f], [g, h, i]]


_EYE3 = np.eye(3)
_FLIP_Z = np.diag([1.0, 1.0, -1.0])
_EYE3.flags.writeable = _FLIP_Z.flags.writeable = False


def rodrigues(axis: npt.ArrayLike, theta: float) -> Array:
    """3×3 rotation about ``axis`` by ``theta`` — thesis (38), corrected (docs/thesis-corrections.md).

    The axis is normalised first, and entry (2,3) is ``y·z·(1−cθ) − x·sθ`` (the thesis
    prints ``− z·sθ``, which is not a rotation). `axis_angle_pose` is the 4×4 form ``m``.
    """
    x, y, z = unit3(vec3(axis, "axis").tolist(), "axis")
    return rodrigues_unit(x, y, z, theta)


def rodrigues_unit(x: float, y: float, z: float, theta: float) -> Array:
    """`rodrigues` about an axis ``(x, y, z)`` already normalised (by :func:`unit3`), for
    callers that turn about one axis many times."""
    return np.array(rodrigues_rows(x, y, z, theta))


def rodrigues_rows(x: float, y: float, z: float, theta: float) -> list[list[float]]:
    """`rodrigues_unit` as rows of floats, for float arithmetic that follows."""
    c, s = math.cos(theta), math.sin(theta)
    C = 1.0 - c
    return [
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
        [x * y * C + z * s, c + y * y * C, y * z * C - x * s],
        [x * z * C - y * s, y * z * C + x * s, c + z * z * C],
    ]


def axis_angle_pose(axis: npt.ArrayLike, theta: float) -> Array:
    """The thesis' ``m(θ, r)`` of (38): `rodrigues` as a 4×4 pose with zero translation."""
    return make_pose(rodrigues(axis, theta), np.zeros(3))


def rotate_about_line(
    T: npt.ArrayLike, point: npt.ArrayLike, axis: npt.ArrayLike, theta: float
) -> Array:
    """Rotate pose ``T`` by ``theta`` about the world line through ``point`` along ``axis``.

    ``T' = Trans(p)·Rot(r, θ)·Trans(−p)·T`` — (39)–(41) corrected: the thesis' ``T·m(θ, r)``
    would rotate about the frame's *local* axes instead of the world line.
    """
    Tm = pose(T, "T")
    p = vec3(point, "point")
    R = rodrigues(axis, theta)
    out = _EYE4.copy()
    out[:3, :3] = R @ Tm[:3, :3]
    out[:3, 3] = R @ (Tm[:3, 3] - p) + p
    return out


def transform_point(T: npt.ArrayLike, x: npt.ArrayLike) -> Array:
    """``T · x`` for a 3-D point ``x`` (local → world)."""
    Tm = pose(T, "T")
    return np.asarray(Tm[:3, :3] @ vec3(x, "x") + Tm[:3, 3], dtype=float)


def rotation_angle(R_a: npt.ArrayLike, R_b: npt.ArrayLike) -> float:
    """The angle in [0, π] of the relative rotation ``R_aᵀ·R_b`` (3×3 or 4×4 inputs).

    Uses ``atan2(‖vee(Δ−Δᵀ)‖/2, (tr Δ − 1)/2)``, accurate near 0 and near π.
    """
    A = np.asarray(R_a, dtype=float)
    B = np.asarray(R_b, dtype=float)
    A = A[:3, :3] if A.shape == (4, 4) else A
    B = B[:3, :3] if B.shape == (4, 4) else B
    (d00, d01, d02), (d10, d11, d12), (d20, d21, d22) = (A.T @ B).tolist()
    sin_part = 0.5 * math.sqrt((d21 - d12) ** 2 + (d02 - d20) ** 2 + (d10 - d01) ** 2)
    cos_part = 0.5 * (d00 + d11 + d22 - 1.0)
    return math.atan2(sin_part, cos_part)


def apply_twist(T: npt.ArrayLike, twist: npt.ArrayLike, dt: float) -> Array:
    """Apply a world-frame twist ``[vx, vy, vz, wx, wy, wz]`` for ``dt`` seconds to pose ``T``.

    The commanded frame ``e' = e ⊕ u·dt`` of docs/architecture.md: the translation ``v·dt`` is added to
    the position, and the rotation ``Rot(ω̂, ‖ω‖·dt)`` is pre-multiplied (world axes) about
    the frame's own origin, so a pure rotation leaves the position unchanged. A zero twist
    returns an exact copy of ``T``.
    """
    Tm = pose(T, "T")
    u = np.asarray(twist, dtype=float)
    if u.shape != (6,):
        raise ValueError(f"twist: expected [vx, vy, vz, wx, wy, wz], got shape {u.shape}")
    out = Tm.copy()
    vx, vy, vz, *w = u.tolist()  # floats: numpy's arithmetic, without its per-call cost
    x, y, z = Tm[:3, 3].tolist()
    out[:3, 3] = [x + vx * dt, y + vy * dt, z + vz * dt]
    speed = norm3(w)
    if speed >= EPS and dt != 0.0:
        ux, uy, uz = unit3(w, "axis")
        out[:3, :3] = rodrigues_unit(ux, uy, uz, speed * dt) @ Tm[:3, :3]
    return out


def rotation_vector(R: npt.ArrayLike) -> Array:
    """Axis·angle (the log map) of a rotation matrix or pose, angle in [0, π].

    Near π the antisymmetric part vanishes, so the axis comes from the symmetric part, signed
    to agree with what is left of the antisymmetric part. The angle is ``atan2(2 sin θ,
    2 cos θ)`` from the antisymmetric part and the trace, not ``acos`` of the trace: near the
    identity ``acos`` loses half the digits (a matrix 1e-16 off the identity gave 1.5e-8 rad,
    and a pour in phase 2 drifted under a zero command).
    """
    M = np.asarray(R, dtype=float)[:3, :3]
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = M.tolist()
    ax, ay, az = m21 - m12, m02 - m20, m10 - m01
    s = math.sqrt(ax * ax + ay * ay + az * az)
    angle = math.atan2(s, (m00 + m11 + m22) - 1.0)
    if angle < 1e-12:
        return np.zeros(3)
    if angle <= math.pi - 1e-6 and s >= 1e-9:
        return np.array([ax / s * angle, ay / s * angle, az / s * angle])
    axis = np.array([ax, ay, az])  # near a half turn: the axis from the symmetric part
    S = 0.5 * (M + np.eye(3))
    k = int(np.argmax(np.diag(S)))
    a = S[:, k] / math.sqrt(max(float(S[k, k]), 1e-300))
    a = a / np.linalg.norm(a)
    if s > 1e-12 and float(np.dot(a, axis)) < 0.0:
        a = -a
    return np.asarray(a * angle, dtype=float)

