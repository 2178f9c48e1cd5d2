"""Choice among feasible actions: rank them by distance to their focus object (thesis 4.4).

The reference point is the object the hand holds (its frame: it is what approaches the focus,
e.g. the cup to be placed or the bottle to pour from) or, with the hand free, the end effector.
The KB does not know where the end effector is; callers pass it (the controller knows it), and
without one :data:`DEFAULT_EE_OFFSET` from the manipulator's base stands in for it.

Each action's focus is the ODB activity's ``care:focus`` parameter (``pick``: the object,
``place``: the surface, ``pour``: the goal container, ``grasp``/``open-drawer``: the handle);
its distance point follows the class's ``care:distancePoint`` rule (:mod:`.points`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from care_kb.inference.points import DistancePoints
from care_kb.inference.roles import ActionRoles, fallback_roles
from care_kb.symbolic.types import GroundAction

Array = npt.NDArray[np.float64]

DEFAULT_EE_OFFSET = np.array([0.4, 0.0, 0.3])
"""Where the end effector is assumed to be when nobody says, in the manipulator's base frame:
40 cm in front of the base, 30 cm above it (over the desk in the built-in scenes)."""


@dataclass(frozen=True)
class Candidate:
    """A feasible action and the distance (m) from the reference point to its focus."""

    action: GroundAction
    distance: float
    focus: str = ""

    def as_dict(self) -> dict[str, object]:
        return {
            "action": str(self.action),
            "name": self.action.name,
            "args": list(self.action.args),
            "focus": self.focus,
            "distance": round(self.distance, 6),
        }


def rank(
    actions: Iterable[GroundAction],
    points: DistancePoints,
    roles: Mapping[str, ActionRoles],
    reference: npt.ArrayLike,
) -> list[Candidate]:
    """Candidates nearest first (ties: by action) with their distances from ``reference``."""
    q = np.asarray(reference, dtype=float)
    if q.shape == (4, 4):
        q = q[:3, 3]
    out = []
    for action in actions:
        r = roles.get(action.name) or fallback_roles(action.name, action.args)
        focus = r.focus_of(action)
        out.append(Candidate(action, points.distance(focus, q), focus))
    out.sort(key=lambda c: (c.distance, c.action))
    return out


def default_ee(base: Array) -> Array:
    """The stand-in end-effector position: :data:`DEFAULT_EE_OFFSET` in the base frame."""
    return np.asarray(base[:3, :3] @ DEFAULT_EE_OFFSET + base[:3, 3], dtype=float)
