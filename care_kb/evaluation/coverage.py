"""How much of a surface a tool's contact face has swept: a grid of cells over the surface's
region of interest, each marked once a face covered its centre.

The wipe judge (:mod:`care_kb.evaluation.outcomes`) scores wiping by this fraction instead of
counting strokes: two strokes can be counted while the wiper slides along its own edge and
cleans a strip a few millimetres wide, or sweeps the same line twice; coverage cannot. A step
marks the convex hull of the face where it was the step before and where it is now (the area a
translating face sweeps; exact for translation, a slight over-estimate for a turn within one
step), so a fast stroke leaves no gaps between the steps' footprints.

Coordinates are the region's own: ``a`` along its first side (0 … ``width``, m), ``b`` along the
second (0 … ``height``).
"""

from __future__ import annotations

import math

import numpy as np

Array = np.ndarray


def convex_hull(points: Array) -> Array:
    """The convex hull of 2-D ``points`` (N×2), counter-clockwise, without repeated points
    (Andrew's monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points, dtype=float)})
    if len(pts) <= 2:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def inside_convex(hull: Array, x: Array, y: Array, eps: float = 1e-9) -> Array:
    """Which points (``x``, ``y``, arrays of one shape) lie inside or on the convex polygon
    ``hull`` (counter-clockwise, as :func:`convex_hull` gives it). A hull of fewer than three
    points (a face seen edge-on) contains nothing."""
    inside = np.ones(np.shape(x), dtype=bool)
    if len(hull) < 3:
        return inside & False
    for (x0, y0), (x1, y1) in zip(hull, np.roll(hull, -1, axis=0), strict=True):
        inside &= (x1 - x0) * (y - y0) - (y1 - y0) * (x - x0) >= -eps
    return inside


class CoverageGrid:
    """Cells of side ``cell`` (m) over a ``width`` × ``height`` region; a cell counts as
    covered once a swept face contained its centre."""

    def __init__(self, width: float, height: float, cell: float) -> None:
        if not (width > 0.0 and height > 0.0 and cell > 0.0) or not all(
                math.isfinite(v) for v in (width, height, cell)):
            raise ValueError(f"a coverage grid needs a positive, finite size and cell, "
                             f"got {width} × {height} m in cells of {cell} m")
        self.cell = cell
        self.nx = max(1, round(width / cell))
        self.ny = max(1, round(height / cell))
        self.width, self.height = width, height
        self.covered = np.zeros((self.nx, self.ny), dtype=bool)
        self._cx = (np.arange(self.nx) + 0.5) * (width / self.nx)  # cell centres along a
        self._cy = (np.arange(self.ny) + 0.5) * (height / self.ny)  # … and along b

    @property
    def fraction(self) -> float:
        """The fraction of the region's cells covered so far (0–1)."""
        return float(self.covered.mean())

    def mark(self, corners: Array) -> int:
        """Mark every cell whose centre lies in the convex hull of ``corners`` (K×2, region
        coordinates: a face's corners, or two positions' corners for a sweep); returns how
        many cells were newly covered."""
        hull = convex_hull(corners)
        if len(hull) < 3:
            return 0
        lo, hi = hull.min(axis=0), hull.max(axis=0)
        ix = np.nonzero((self._cx >= lo[0] - 1e-9) & (self._cx <= hi[0] + 1e-9))[0]
        iy = np.nonzero((self._cy >= lo[1] - 1e-9) & (self._cy <= hi[1] + 1e-9))[0]
        if ix.size == 0 or iy.size == 0:
            return 0
        X, Y = np.meshgrid(self._cx[ix], self._cy[iy], indexing="ij")
        hit = inside_convex(hull, X, Y)
        block = self.covered[np.ix_(ix, iy)]
        new = int(np.count_nonzero(hit & ~block))
        self.covered[np.ix_(ix, iy)] = block | hit
        return new
