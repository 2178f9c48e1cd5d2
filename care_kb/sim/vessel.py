"""A container as a liquid sees it: how much it holds at a tilt, and how fast it pours.

The model (docs/liquid.md has the derivation and the parameters):

* **Geometry.** A container is an upright cylinder of inner radius ``R`` and inner height
  ``H`` (from its class's capacity: ``H = capacity / (π R²)``), closed at the bottom, with a
  circular **mouth** of radius ``m ≤ R`` centred on its axis at the top (a bottle's neck:
  ``m < R``; a cup or a bowl: ``m = R``, an open top).
* **What it holds at a tilt.** The liquid's surface is horizontal. Tilted by ``θ`` (the
  angle between its axis and world up), the container holds, without spilling, the volume
  below the horizontal plane through the **lip** — the lowest point of the mouth's rim:
  :meth:`Vessel.held`. It is the full capacity upright and nothing upside down, and it falls
  monotonically in between.
* **The critical angle** for a fill volume ``V`` is the tilt at which the surface reaches the
  lip (:meth:`Vessel.critical_angle`): below it nothing flows. A half-full container's
  surface passes through the cylinder's centre at every tilt (the cylinder is symmetric
  about its centre), so its critical angle is ``atan(H / (2m))``.
* **The flow.** Past the critical angle the liquid stands above the lip by a head
  ``h = (V − held(θ)) / A(θ)`` (``A`` the surface's area at the lip) and runs over it as
  over a sharp-crested weir of the mouth's width, ``Q = C_d · (2/3) · √(2g) · 2m · h^{3/2}``
  (while ``h`` is below the mouth's diameter; above it the mouth is drowned and
  ``Q ∝ √(h − m)``, continuous at the switch). The more the tilt, the higher the head, the
  faster the flow; an emptying source flows slower.

The integrals are tabulated once per geometry over the tilt (:data:`TILT_SAMPLES` points), so
a step's questions are table look-ups.
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass

import numpy as np

from care_kb.geometry.stream import GRAVITY

DISCHARGE_COEFFICIENT = 0.6
"""``C_d`` of a sharp-crested weir (textbook 0.58–0.62)."""
TILT_SAMPLES = 1441
"""Tilt samples from 0 to π (1/8° apart) of the held volume and the surface area."""
X_SAMPLES = 600
"""Strips across the cylinder (along the downhill direction) for the integrals."""
MIN_HEAD = 2e-4
"""A head below this (m) does not flow: surface tension holds a film at the lip."""


@dataclass(frozen=True)
class Vessel:
    """A container's inner cylinder (m) and mouth, as the liquid model sees it."""

    radius: float
    height: float
    mouth_radius: float

    def __post_init__(self) -> None:
        if not (self.radius > 0 and self.height > 0 and 0 < self.mouth_radius <= self.radius + 1e-12):
            raise ValueError(f"a vessel needs radius > 0, height > 0 and 0 < mouth radius ≤ radius; "
                             f"got {self.radius}, {self.height}, {self.mouth_radius}")

    @classmethod
    def of_capacity(cls, radius: float, capacity: float, mouth_radius: float) -> Vessel:
        """The cylinder of inner ``radius`` that holds ``capacity`` (m³)."""
        return cls(radius, capacity / (math.pi * radius * radius), min(mouth_radius, radius))

    @property
    def capacity(self) -> float:
        return math.pi * self.radius * self.radius * self.height

    @property
    def _tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _tables(self.radius, self.height, self.mouth_radius)

    def held(self, tilt: float) -> float:
        """The volume (m³) the container holds at ``tilt`` (rad from upright) without spilling."""
        return _lookup(_lists(self.radius, self.height, self.mouth_radius)[0], tilt)

    def surface_area(self, tilt: float) -> float:
        """The area (m²) of a surface level with the lip at ``tilt``."""
        return _lookup(_lists(self.radius, self.height, self.mouth_radius)[1], tilt)

    def critical_angle(self, volume: float) -> float:
        """The tilt (rad) at which ``volume`` reaches the lip; π for an empty container,
        0 for one filled to the brim (or over)."""
        if volume <= 0.0:
            return math.pi
        held = _lists(self.radius, self.height, self.mouth_radius)[2]  # −held, rising with the tilt
        if volume >= -held[0]:
            return 0.0
        i = bisect.bisect_left(held, -volume)  # held[i-1] > volume ≥ held[i], in the table's sign
        if i <= 0:
            return 0.0
        if i >= TILT_SAMPLES:
            return math.pi
        lo, hi = -held[i - 1], -held[i]
        f = (lo - volume) / (lo - hi) if lo > hi else 0.0
        return (i - 1 + f) * _STEP

    def head(self, volume: float, tilt: float) -> float:
        """How high (m) the liquid stands above the lip (0 when it does not reach it)."""
        excess = volume - self.held(tilt)
        if excess <= 0.0:
            return 0.0
        return excess / max(self.surface_area(tilt), 1e-9)

    def outflow(self, volume: float, tilt: float) -> float:
        """The flow (m³/s) over the lip with ``volume`` inside at ``tilt``."""
        return weir_flow(self.head(volume, tilt), self.mouth_radius)


def weir_flow(head: float, mouth_radius: float) -> float:
    """The flow (m³/s) over a lip of width ``2·mouth_radius`` at ``head`` (module docstring)."""
    if head < MIN_HEAD:
        return 0.0
    width = 2.0 * mouth_radius
    k = DISCHARGE_COEFFICIENT * (2.0 / 3.0) * math.sqrt(2.0 * GRAVITY) * width
    if head <= width:
        return k * head ** 1.5
    # drowned mouth: an orifice flow, matched to the weir at head = width
    return k * width ** 1.5 * math.sqrt((head - mouth_radius) / mouth_radius)


def exit_speed(head: float) -> float:
    """The speed (m/s) the stream leaves the lip with: Torricelli's ``√(2 g h)``."""
    return math.sqrt(2.0 * GRAVITY * max(head, 0.0))


_STEP = math.pi / (TILT_SAMPLES - 1)


def _lookup(table: list[float], tilt: float) -> float:
    """Linear interpolation in a table over the uniform tilt grid (plain floats: a step asks
    several times, and numpy's interp on a scalar costs microseconds)."""
    x = _fold(tilt) / _STEP
    i = min(int(x), TILT_SAMPLES - 2)
    f = x - i
    return table[i] + f * (table[i + 1] - table[i])


@functools.lru_cache(maxsize=64)
def _lists(R: float, H: float, m: float) -> tuple[list[float], list[float], list[float]]:
    """The tables as plain floats: held, area, and −held (ascending, for bisection)."""
    _, held, area = _tables(R, H, m)
    return held.tolist(), area.tolist(), (-held).tolist()


def _fold(tilt: float) -> float:
    """A tilt in [0, π] (the angle between the axis and world up)."""
    t = abs(float(tilt)) % (2.0 * math.pi)
    return 2.0 * math.pi - t if t > math.pi else t


@functools.lru_cache(maxsize=64)
def _tables(R: float, H: float, m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tilts, held volume, surface area at the lip) over [0, π].

    In the container's frame, tilted toward +x by ``θ``, world up is ``u = (−sin θ, 0, cos θ)``
    and the lip is ``(m, 0, H)``. The liquid is ``{p : u·p ≤ u·lip}``: for each strip at ``x``
    (width ``2√(R² − x²)``) the column of the cylinder below that plane is a z-interval,
    integrated in x by the midpoint rule. The surface's area is the derivative of the volume
    with respect to the plane's height, taken by a central difference."""
    tilts = np.linspace(0.0, math.pi, TILT_SAMPLES)
    edges = np.linspace(-R, R, X_SAMPLES + 1)
    x = 0.5 * (edges[:-1] + edges[1:])
    chord = 2.0 * np.sqrt(np.maximum(R * R - x * x, 0.0)) * (edges[1] - edges[0])
    s, c = np.sin(tilts)[:, None], np.cos(tilts)[:, None]
    level = -m * s + H * c  # u · lip

    def volume(offset: float) -> np.ndarray:
        # z·c ≤ level + offset + x·s, for z in [0, H]
        rhs = level + offset + x[None, :] * s
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = rhs / c
        up = c > 1e-12
        down = c < -1e-12
        col = np.where(up, np.clip(bound, 0.0, H),
                       np.where(down, H - np.clip(bound, 0.0, H), np.where(rhs >= 0.0, H, 0.0)))
        return np.asarray((col * chord[None, :]).sum(axis=1))

    held = volume(0.0)
    held[0] = math.pi * R * R * H  # upright: full to the brim (the strips' sum is 1e-5 short)
    held[-1] = 0.0
    held = np.minimum.accumulate(held)  # monotone despite the strips' rounding
    delta = 1e-4
    area = (volume(delta) - volume(-delta)) / (2.0 * delta)
    area = np.maximum(area, 1e-6)
    return tilts, held, area
