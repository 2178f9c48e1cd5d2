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


@dataclass(frozen=True, eq=False)
class StepReport:
    """One step: the hand's pose and joints, the active activity, its phase, the candidates.

    ``commanded`` is the user's frame ``e ⊕ u·dt`` after the safety filter, ``ee_pose`` the
    frame executed (after constraints, safety and IK). ``events`` are dicts with a ``kind``.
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
            "events": list(self.events),
        }
