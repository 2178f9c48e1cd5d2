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


def lip_point(T: Array, mouth: Array, radius: float) -> tuple[Array, Array]:
    """The lowest point of the mouth's rim of a container at ``T`` (mouth centre ``mouth`` in
    its frame, rim ``radius``), and the horizontal unit direction a stream leaves it in: the
    way the mouth faces (the container's axis, level). Upright the rim is level and the mouth
    faces up: the container's own x axis stands in (an overflow runs over some side)."""
    axis = T[:3, 2]
    centre = (T @ np.append(mouth, 1.0))[:3]
    down = np.array([0.0, 0.0, -1.0]) + float(axis[2]) * axis  # −up less its axial part
    n = float(np.linalg.norm(down))
    down = T[:3, 0].copy() if n < 1e-9 else down / n
    facing = np.array([axis[0], axis[1], 0.0])
    h = float(np.linalg.norm(facing))
    if h < 1e-9:
        facing = np.array([T[0, 0], T[1, 0], 0.0])
        h = float(np.linalg.norm(facing)) or 1.0
    return centre + radius * down, facing / h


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
    lip, facing = lip_point(T, mouth, radius)
    return lip, landing_at(lip, speed * facing, z)
