"""Small array helpers shared by the geometry modules (numpy only)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
"""A float64 numpy array: a 3-vector, a 3×3 rotation or a 4×4 homogeneous pose."""

EPS = 1e-12
"""Below this length (metres, or unit-vector norm) a direction is treated as undefined."""


def vec3(x: npt.ArrayLike, name: str = "vector") -> Array:
    """``x`` as a float 3-vector; ``ValueError`` naming ``name`` otherwise."""
    a = np.asarray(x, dtype=float)
    if a.shape != (3,):
        raise ValueError(f"{name}: expected a 3-vector, got shape {a.shape}")
    return a


def pose(x: npt.ArrayLike, name: str = "pose") -> Array:
    """``x`` as a float 4×4 matrix; ``ValueError`` naming ``name`` otherwise."""
    a = np.asarray(x, dtype=float)
    if a.shape != (4, 4):
        raise ValueError(f"{name}: expected a 4x4 homogeneous matrix, got shape {a.shape}")
    return a


def point(x: npt.ArrayLike, name: str = "point") -> Array:
    """The position of ``x``: a 3-vector as is, or the translation of a 4×4 pose."""
    a = np.asarray(x, dtype=float)
    if a.shape == (4, 4):
        return a[:3, 3].copy()
    if a.shape != (3,):
        raise ValueError(f"{name}: expected a 3-vector or a 4x4 pose, got shape {a.shape}")
    return a


def unit(v: npt.ArrayLike, name: str = "vector") -> Array:
    """``v / ‖v‖``; ``ValueError`` if ``‖v‖ < EPS`` (the direction is undefined)."""
    a = vec3(v, name)
    n = float(np.linalg.norm(a))
    if not np.isfinite(n) or n < EPS:
        raise ValueError(f"{name}: cannot normalise a zero or non-finite vector {a.tolist()}")
    return a / n


def reject(v: Array, axis_unit: Array) -> Array:
    """The component of ``v`` perpendicular to the unit vector ``axis_unit``."""
    return v - float(v @ axis_unit) * axis_unit


def perpendicular(v: npt.ArrayLike) -> Array:
    """A deterministic unit vector ⟂ ``v``: world x made ⟂ ``v``, or world y if x ∥ ``v``."""
    n = unit(v)
    for candidate in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        r = reject(candidate, n)
        norm = float(np.linalg.norm(r))
        if norm > 1e-6:
            return r / norm
    raise AssertionError("unreachable: x and y cannot both be parallel to one vector")
