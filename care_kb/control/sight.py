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
