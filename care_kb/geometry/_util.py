"""Small array helpers shared by the geometry modules (numpy only).

The constraint functions run these on 3-vectors some thirty times per control step, where a
numpy call's fixed cost (a few µs) dwarfs its arithmetic. The ``*3`` helpers therefore work
on plain floats — the same IEEE operations in the same order as numpy's ``norm``, ``dot`` and
``cross`` on 3-vectors, so the results are identical to the last bit — and the array helpers
below use them. Matrix products stay numpy's (BLAS rounds them differently).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
"""A float64 numpy array: a 3-vector, a 3×3 rotation or a 4×4 homogeneous pose."""

EPS = 1e-12
"""Below this length (metres, or unit-vector norm) a direction is treated as undefined."""


Floats3 = Sequence[float]


def norm3(v: Floats3) -> float:
    """``‖v‖`` of three floats (as ``np.linalg.norm``: ``sqrt(x² + y² + z²)``)."""
    x, y, z = v
    return math.sqrt(x * x + y * y + z * z)


def dot3(a: Floats3, b: Floats3) -> float:
    """``a·b`` of three floats each."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross3(a: Floats3, b: Floats3) -> list[float]:
    """``a × b`` of three floats each (as ``np.cross``)."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def sub3(a: Floats3, b: Floats3) -> list[float]:
    """``a − b`` of three floats each."""
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def reject3(v: Floats3, axis_unit: Floats3) -> list[float]:
    """`reject` on floats: the component of ``v`` perpendicular to ``axis_unit``."""
    d = dot3(v, axis_unit)
    return [v[0] - d * axis_unit[0], v[1] - d * axis_unit[1], v[2] - d * axis_unit[2]]


def unit3(v: Floats3, name: str = "vector") -> list[float]:
    """`unit` on floats: ``v / ‖v‖``; ``ValueError`` if ``‖v‖ < EPS``."""
    n = norm3(v)
    if not math.isfinite(n) or n < EPS:
        raise ValueError(f"{name}: cannot normalise a zero or non-finite vector {list(v)}")
    return [v[0] / n, v[1] / n, v[2] / n]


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
    return np.array(unit3(vec3(v, name).tolist(), name))


def reject(v: Array, axis_unit: Array) -> Array:
    """The component of ``v`` perpendicular to the unit vector ``axis_unit``."""
    return np.array(reject3(v.tolist(), axis_unit.tolist()))


def perpendicular(v: npt.ArrayLike) -> Array:
    """A deterministic unit vector ⟂ ``v``: world x made ⟂ ``v``, or world y if x ∥ ``v``."""
    n = unit3(vec3(v).tolist())
    for candidate in ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]):
        r = reject3(candidate, n)
        norm = norm3(r)
        if norm > 1e-6:
            return np.array([r[0] / norm, r[1] / norm, r[2] / norm])
    raise AssertionError("unreachable: x and y cannot both be parallel to one vector")
