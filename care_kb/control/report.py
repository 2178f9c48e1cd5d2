"""What one control step reports: to the teleop status line, to logs, to tests."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from care_kb.geometry import pose_to_xyz_quat

Array = np.ndarray


def pose_dict(T: Array) -> dict[str, list[float]]:
    p, q = pose_to_xyz_quat(T)
    return {"position": [round(float(v), 6) for v in p], "quaternion": [round(float(v), 6) for v in q]}


@dataclass(frozen=True)
class CandidateReport:
    action: str
    distance: float


@dataclass(frozen=True)
class IntentionReport:
    """One candidate of the command-history posterior and its probability."""

    action: str
    probability: float


@dataclass(frozen=True)
class GoalReport:
    """One goal hypothesis and its probability under goal recognition (:mod:`care_kb.control.goals`)."""

    goal: str
    probability: float


@dataclass(frozen=True, eq=False)
class StepReport:
    """One step: the hand's pose and joints, the active activity, its phase, the candidates.

    ``commanded`` is the user's frame ``e ⊕ u·dt`` after the safety filter, ``ee_pose`` the
    frame executed (after constraints, safety and IK). ``events`` are dicts with a ``kind``.
    ``candidates`` are the nearest feasible actions (the thesis's closest-object ranking),
    ``posterior`` the most probable ones under the command history
    (:mod:`care_kb.inference.posterior`), ``assistance`` the strength ``α`` (0–1) with which the
    active activity's constraints were blended into the command this step (0: none).
    ``out_of_reach`` names what the assistance yielded because its frame is out of the arm's
    reach (empty: nothing; :mod:`care_kb.control.engagement`). ``goals``: the most probable goal
    hypotheses of a session given some (:mod:`care_kb.control.goals`; empty otherwise).
    """

    t: float
    mode: str
    command: Array
    commanded: Array
    ee_pose: Array
    q: Array
    activity: str | None = None
    bindings: dict[str, str] = field(default_factory=dict)
    phase: int = 0
    phase_label: str = ""
    candidates: tuple[CandidateReport, ...] = ()
    events: tuple[dict[str, Any], ...] = ()
    held: str | None = None
    posterior: tuple[IntentionReport, ...] = ()
    assistance: float = 0.0
    out_of_reach: str = ""
    goals: tuple[GoalReport, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict (one line of a ``--log`` file)."""
        return {
            "t": round(self.t, 6),
            "mode": self.mode,
            "command": [float(v) for v in self.command],
            "commanded": pose_dict(self.commanded),
            "executed": pose_dict(self.ee_pose),
            "q": [round(float(v), 7) for v in self.q],
            "activity": self.activity,
            "bindings": self.bindings,
            "phase": self.phase,
            "phase_label": self.phase_label,
            "held": self.held,
            "candidates": [{"action": c.action, "distance": round(c.distance, 4)} for c in self.candidates],
            "posterior": [{"action": c.action, "p": round(c.probability, 4)} for c in self.posterior],
            "assistance": round(self.assistance, 4),
            "out_of_reach": self.out_of_reach,
            "goals": [{"goal": g.goal, "p": round(g.probability, 4)} for g in self.goals],
            "events": list(self.events),
        }
