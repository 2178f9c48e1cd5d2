"""A pour's falling stream (numpy only): where it leaves a tilted container and where it lands.

One model for the simulator's liquid (:mod:`care_kb.sim.liquid`, which moves the volumes) and
for the pour's aim (:mod:`care_kb.activity.functions.pour`, which predicts the landing before
the stream runs): the stream leaves the lowest point of the mouth's rim (the **lip**)
horizontally, the way the mouth faces, and falls freely. Both sharing this code is what lets
the aim put the landing where the simulator will put it.
"""

from __future__ import annotations

import math

import numpy as np

Array = np.ndarray

__all__ = ["GRAVITY", "landing_at", "lip_point", "stream_landing"]

GRAVITY = 9.81
"""m/s²"""


def _lip(T: Array, mouth: Array, radius: float) -> tuple[float, float, float, float, float]:
    """(x, y, z) of the lip and the unit facing (fx, fy), in plain floats: the pour's aim
    asks for them twice a control step, where numpy's small-array calls cost more than the
    arithmetic (``_util``'s rule)."""
    m = T.tolist()
    mx, my, mz = (float(v) for v in mouth)
    ax, ay, az = m[0][2], m[1][2], m[2][2]
    cx = m[0][0] * mx + m[0][1] * my + ax * mz + m[0][3]
    cy = m[1][0] * mx + m[1][1] * my + ay * mz + m[1][3]
    cz = m[2][0] * mx + m[2][1] * my + az * mz + m[2][3]
    dx, dy, dz = az * ax, az * ay, az * az - 1.0  # −up less its axial part
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if n < 1e-9:
        dx, dy, dz = m[0][0], m[1][0], m[2][0]
    else:
        dx, dy, dz = dx / n, dy / n, dz / n
    h = math.hypot(ax, ay)
    if h < 1e-9:
        fx, fy = m[0][0], m[1][0]
        h = math.hypot(fx, fy) or 1.0
    else:
        fx, fy = ax, ay
    return cx + radius * dx, cy + radius * dy, cz + radius * dz, fx / h, fy / h


def lip_point(T: Array, mouth: Array, radius: float) -> tuple[Array, Array]:
    """The lowest point of the mouth's rim of a container at ``T`` (mouth centre ``mouth`` in
    its frame, rim ``radius``), and the horizontal unit direction a stream leaves it in: the
    way the mouth faces (the container's axis, level). Upright the rim is level and the mouth
    faces up: the container's own x axis stands in (an overflow runs over some side)."""
    x, y, z, fx, fy = _lip(T, mouth, radius)
    return np.array([x, y, z]), np.array([fx, fy, 0.0])


def landing_at(start: Array, velocity: Array, z: float) -> Array | None:
    """Where a stream leaving ``start`` with horizontal ``velocity`` (m/s) crosses height
    ``z`` falling freely; None when ``z`` is above ``start``."""
    drop = float(start[2]) - z
    if drop < 0.0:
        return None
    t = math.sqrt(2.0 * drop / GRAVITY)
    return np.array([start[0] + velocity[0] * t, start[1] + velocity[1] * t, z])


def stream_landing(T: Array, mouth: Array, radius: float, speed: float,
                   z: float) -> tuple[Array, Array | None]:
    """(lip, landing): the lip of a container at ``T`` and where a stream leaving it at
    ``speed`` (m/s) crosses height ``z`` — None when the lip is below ``z``. The horizontal
    travel is ``speed · √(2 (z_lip − z) / g)``: a 1 cm head (Torricelli: 0.44 m/s) falling
    24 cm lands 9.8 cm out, more than a cup's radius."""
    x, y, lz, fx, fy = _lip(T, mouth, radius)
    lip = np.array([x, y, lz])
    drop = lz - z
    if drop < 0.0:
        return lip, None
    travel = speed * math.sqrt(2.0 * drop / GRAVITY)
    return lip, np.array([x + fx * travel, y + fy * travel, z])
