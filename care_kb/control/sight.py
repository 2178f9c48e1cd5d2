"""Where a simulated person aims: points of an object's *visible* shape, in its own frame.

A person reaching for a bottle aims at the bottle — the middle of what they see — not at the
object database's grasp frame (where a palm must be for the controller's pick), nor at its
toolframe or pouring frame. These are the points the scripted person of
:mod:`care_kb.control.tasks` and :mod:`care_kb.evaluation.direct_goals` aims at, worked out
from the shape the simulator draws (``care:shape``, ``care:radius``, ``care:height``,
``care:sizeX/Y/Z``; frames at the bottom centre, z up) and nothing else:

* :func:`visible_centre` — the middle of the object (a cylinder's axis at half its height);
* :func:`visible_top` — the middle of its top (a bottle's mouth, a bowl's opening);
* :func:`far_end` / :func:`near_end` — a long box's two ends (the wiper's blade at +x, its
  handle at −x, as the ODB's class description draws them: a person sees which end is which).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from care_kb.errors import UserError
from care_kb.kb import CARE, KnowledgeBase

Array = np.ndarray


def _height(kb: KnowledgeBase, name: str) -> float:
    shape = kb.value(name, CARE.shape)
    if shape == CARE.Cylinder:
        return kb.number(name, CARE.height)
    if shape == CARE.Box:
        return kb.number(name, CARE.sizeZ)
    raise UserError(f"{name}: a person's aim needs a cylinder or a box shape, got {shape}")


def visible_centre(kb: KnowledgeBase, name: str) -> Array:
    """The middle of the object's shape (object frame)."""
    return np.array([0.0, 0.0, 0.5 * _height(kb, name)])


def visible_top(kb: KnowledgeBase, name: str) -> Array:
    """The middle of the object's top face: a container's opening (object frame)."""
    return np.array([0.0, 0.0, _height(kb, name)])


def far_end(kb: KnowledgeBase, name: str) -> Array:
    """The middle of a box's +x end face (object frame): a wiper's blade."""
    return np.array([0.5 * kb.number(name, CARE.sizeX), 0.0, 0.5 * _height(kb, name)])


def near_end(kb: KnowledgeBase, name: str) -> Array:
    """The middle of the top of a box's −x half (object frame): where a hand takes a wiper."""
    return np.array([-0.25 * kb.number(name, CARE.sizeX), 0.0, _height(kb, name)])


def footprint_radius(kb: KnowledgeBase, name: str) -> float:
    """The radius of the circle the object covers seen from above (a box: half its diagonal)."""
    shape = kb.value(name, CARE.shape)
    if shape == CARE.Cylinder:
        return kb.number(name, CARE.radius)
    if shape == CARE.Box:
        return 0.5 * float(np.hypot(kb.number(name, CARE.sizeX), kb.number(name, CARE.sizeY)))
    raise UserError(f"{name}: a person's aim needs a cylinder or a box shape, got {shape}")


LINE_UP_TURNS_DEG: tuple[float, ...] = (0.0, 20.0, 40.0, 60.0, 80.0)
"""How far a person turns the side they come in from away from their own side (either way) to
find one that is open, in the order they try them."""
HAND_CLEARANCE = 0.06
"""Half the open hand's width with a margin (m): a way in keeps this far from other objects."""
BEHIND_LINE_UP = 0.08
"""How far behind the line-up point the wrist and forearm reach (m): kept clear as well."""


def _segment_distance(c: Array, a: Array, b: Array) -> float:
    ab = b - a
    s = float(np.clip((c - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(c - (a + s * ab)))


def open_side(target: Array, own_radius: float, toward: Array, distance: float,
              obstacles: list[tuple[Array, float]]) -> Array:
    """The horizontal unit direction, from ``target``, a person lines up on before moving in:
    their own side (``toward``, the arm's base) unless something stands in the way — then the
    least turn away from it (:data:`LINE_UP_TURNS_DEG`; of the two sides the more open) whose
    way in, from the object's side out to where the wrist is, keeps :data:`HAND_CLEARANCE`
    from every obstacle's footprint (``(centre, radius)``, xy). None open: their own side."""
    t = np.asarray(target, dtype=float)[:2]
    base = np.asarray(toward, dtype=float)[:2]
    base = base / np.linalg.norm(base)
    for turn in LINE_UP_TURNS_DEG:
        sides: list[tuple[float, Array]] = []
        for sign in ((1.0,) if turn == 0.0 else (1.0, -1.0)):
            a = math.radians(sign * turn)
            d = np.array([math.cos(a) * base[0] - math.sin(a) * base[1],
                          math.sin(a) * base[0] + math.cos(a) * base[1]])
            start, end = t + own_radius * d, t + (distance + BEHIND_LINE_UP) * d
            room = min((_segment_distance(np.asarray(c, dtype=float)[:2], start, end) - r
                        for c, r in obstacles), default=math.inf)
            if room >= HAND_CLEARANCE:
                sides.append((room, d))
        if sides:
            return max(sides, key=lambda s: s[0])[1]
    return base


def line_up_point(kb: KnowledgeBase, name: str, positions: Mapping[str, Array], distance: float,
                  height: float) -> Array:
    """Where a person brings the open hand before moving in on ``name``: ``distance`` out from
    it on the open side (:func:`open_side`) toward the arm's base, ``height`` above its frame;
    ``positions`` are the objects' seen positions (world, metres)."""
    base = kb.pose(kb.instances(CARE.Manipulator)[0])[:3, 3]
    p = np.asarray(positions[name], dtype=float)[:3]
    others = [(np.asarray(positions[o], dtype=float), footprint_radius(kb, o))
              for o in kb.instances(CARE.Portable) if o != name and o in positions]
    side = open_side(p, footprint_radius(kb, name), base - p, distance, others)
    return p + distance * np.append(side, 0.0) + np.array([0.0, 0.0, height])
