"""What a simulated body is made of: primitive parts, links and joints (no PyBullet here).

A :class:`BodySpec` describes one PyBullet multibody: its base (a list of :class:`Part`\\ s, a
compound shape whose frame is the object's KB frame) and optional :class:`LinkSpec`\\ s (a
drawer on a prismatic joint, a door leaf on a revolute hinge, each again a list of parts).
Every part carries its own colour, so a window's frame bars and its glass are one rigid
compound. Part poses are 4×4 matrices in the frame of the link that holds them.

:func:`chord` intersects a line with a part; the hand's ``bind`` skill uses it to find where
each finger meets the object it closes on.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from care_kb.geometry import invert, make_pose

Array = np.ndarray
RGBA = tuple[float, float, float, float]
PartKind = Literal["box", "cylinder", "mesh"]
JointKind = Literal["fixed", "prismatic", "revolute"]

GREY: RGBA = (0.6, 0.6, 0.6, 1.0)


@dataclass(frozen=True)
class Part:
    """One primitive: a box (``size`` = full extents x, y, z), a cylinder along its local z
    (``size`` = radius, radius, length) or a mesh (``size`` = its scale, ``mesh`` the file),
    centred on ``pose`` (4×4, in the link frame)."""

    kind: PartKind
    size: tuple[float, float, float]
    pose: Array = field(repr=False)
    rgba: RGBA = GREY
    mesh: str | None = None
    collide: bool = True
    """False for a purely visual part."""
    visible: bool = True
    """False for a collision-only part (a box standing in for a round shape's contact)."""

    def hidden(self) -> Part:
        """The same part, for collisions only."""
        return replace(self, visible=False)

    def ghost(self) -> Part:
        """The same part, to be seen only."""
        return replace(self, collide=False)

    @staticmethod
    def box(size: Sequence[float], center: Sequence[float], rgba: RGBA = GREY,
            rotation: npt.ArrayLike | None = None) -> Part:
        sx, sy, sz = (float(v) for v in size)
        if min(sx, sy, sz) <= 0:
            raise ValueError(f"box size must be positive, got {(sx, sy, sz)}")
        rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        return Part("box", (sx, sy, sz), make_pose(rot, center), rgba)

    @staticmethod
    def cylinder(radius: float, length: float, center: Sequence[float], rgba: RGBA = GREY,
                 rotation: npt.ArrayLike | None = None) -> Part:
        if radius <= 0 or length <= 0:
            raise ValueError(f"cylinder radius and length must be positive, got {radius}, {length}")
        rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        return Part("cylinder", (float(radius), float(radius), float(length)),
                    make_pose(rot, center), rgba)

    def moved(self, T: npt.ArrayLike) -> Part:
        """The same part with its pose premultiplied by ``T`` (a change of link frame)."""
        return replace(self, pose=np.asarray(T, dtype=float) @ self.pose)

    def half_extents(self) -> Array:
        """Half extents of the part's local bounding box."""
        if self.kind == "cylinder":
            r, _, length = self.size
            return np.array([r, r, length / 2])
        return np.asarray(self.size, dtype=float) / 2


@dataclass(frozen=True)
class LinkSpec:
    """A child link: its parts, its frame relative to the parent link's frame at joint value
    0, and the joint (axis in the link's own frame, limits in m or rad)."""

    name: str
    parts: tuple[Part, ...]
    frame: Array = field(repr=False)
    joint: JointKind = "fixed"
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    lower: float = 0.0
    upper: float = 0.0
    mass: float = 0.0
    parent: int = 0
    """0 = the base, k = the k-th link of the body (PyBullet's ``linkParentIndices``)."""


@dataclass(frozen=True)
class BodySpec:
    """One multibody: base parts (in the object's frame), mass (0 = static), links."""

    parts: tuple[Part, ...]
    mass: float = 0.0
    links: tuple[LinkSpec, ...] = ()
    com: tuple[float, float, float] | None = None
    """The base's centre of mass in the object frame; ``None`` = the object frame's origin.
    PyBullet reports a base pose at its centre of mass, so the executor converts."""
    fixed_base: bool = False


def grip_parts(spec: BodySpec, link: int = -1) -> tuple[Part, ...]:
    """The parts a hand can close on: the base's (``link == -1``) or one link's."""
    return spec.parts if link < 0 else spec.links[link].parts


# ---------------------------------------------------------------------- line intersection
def chord(part: Part, origin: npt.ArrayLike, direction: npt.ArrayLike) -> tuple[float, float] | None:
    """Where the line ``origin + t·direction`` (``direction`` a unit vector, both in the
    part's link frame) is inside the part: ``(t_in, t_out)``, or ``None`` if it misses.

    Boxes by the slab method, cylinders by their circle and caps; a mesh by its box."""
    T_inv = invert(part.pose)
    o = T_inv[:3, :3] @ np.asarray(origin, dtype=float) + T_inv[:3, 3]
    d = T_inv[:3, :3] @ np.asarray(direction, dtype=float)
    h = part.half_extents()
    lo, hi = -np.inf, np.inf
    if part.kind == "cylinder":
        r = h[0]
        a = d[0] ** 2 + d[1] ** 2
        b = 2 * (o[0] * d[0] + o[1] * d[1])
        c = o[0] ** 2 + o[1] ** 2 - r * r
        if a < 1e-12:
            if c > 0:
                return None
        else:
            disc = b * b - 4 * a * c
            if disc < 0:
                return None
            s = np.sqrt(disc)
            lo, hi = (-b - s) / (2 * a), (-b + s) / (2 * a)
        axes: Sequence[int] = (2,)
    else:
        axes = (0, 1, 2)
    for i in axes:
        if abs(d[i]) < 1e-12:
            if abs(o[i]) > h[i]:
                return None
            continue
        t1, t2 = (-h[i] - o[i]) / d[i], (h[i] - o[i]) / d[i]
        lo, hi = max(lo, min(t1, t2)), min(hi, max(t1, t2))
    if lo > hi:
        return None
    return float(lo), float(hi)


def chords(parts: Sequence[Part], origin: npt.ArrayLike, direction: npt.ArrayLike
           ) -> list[tuple[float, float]]:
    """The intervals of a line inside each part (parts it misses are left out)."""
    out = []
    for part in parts:
        if not part.collide:
            continue
        hit = chord(part, origin, direction)
        if hit is not None:
            out.append(hit)
    return out
