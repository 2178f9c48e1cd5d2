"""Activity, Phase, Constraint: thesis (11)-(13) as immutable values.

An activity is a list of phases, a phase a list of constraints ``(type, f, args, range)``.
They are loaded from the ODB's RDF (:mod:`care_kb.activity.loading`), never written in Python
per class; ``f`` names a function in :mod:`care_kb.activity.registry`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class ConstraintType(Enum):
    """How the controller uses a constraint (thesis 4.3)."""

    GEOMETRIC = "geometric"
    END_EFFECTOR = "end_effector"
    PHASE_SHIFT = "phase_shift"


ALL_AXES: tuple[int, ...] = (0, 1, 2, 3, 4, 5)


@dataclass(frozen=True)
class Constraint:
    """``(type, f, args, range)``; phase shifts also carry a threshold and its comparison."""

    type: ConstraintType
    function: str
    args: tuple[str, ...] = ()
    range: tuple[int, ...] = ()
    threshold: float | None = None
    comparison: str = "below"

    def passes(self, value: float) -> bool:
        """Whether a phase-shift test value satisfies the threshold."""
        if self.threshold is None:
            raise ValueError(f"{self.function}: not a phase-shift constraint")
        return value < self.threshold if self.comparison == "below" else value > self.threshold

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {
            "type": self.type.value,
            "function": self.function,
            "args": list(self.args),
        }
        if self.type is ConstraintType.PHASE_SHIFT:
            out["threshold"] = self.threshold
            out["comparison"] = self.comparison
        else:
            out["range"] = list(self.range)
        return out


@dataclass(frozen=True)
class Phase:
    order: int
    label: str
    constraints: tuple[Constraint, ...]

    def of_type(self, kind: ConstraintType) -> tuple[Constraint, ...]:
        return tuple(c for c in self.constraints if c.type is kind)

    @property
    def phase_shift(self) -> Constraint | None:
        shifts = self.of_type(ConstraintType.PHASE_SHIFT)
        return shifts[0] if shifts else None

    def as_dict(self) -> dict[str, object]:
        return {
            "order": self.order,
            "label": self.label,
            "constraints": [c.as_dict() for c in self.constraints],
        }


@dataclass(frozen=True)
class Activity:
    """What a class lets the arm do: the PDDL action, its parameter roles and its phases."""

    name: str  # the ODB resource's local name, e.g. "PickActivity"
    label: str
    action: str  # the PDDL action it implements
    subject: str  # parameter names (without "?")
    target: str
    focus: str
    phases: tuple[Phase, ...]
    defined_by: str  # the class that states it, e.g. "Portable"

    @property
    def functions(self) -> set[str]:
        return {c.function for p in self.phases for c in p.constraints}

    def as_dict(self) -> dict[str, object]:
        return {
            "activity": self.name,
            "label": self.label,
            "action": self.action,
            "defined_by": self.defined_by,
            "subject": self.subject,
            "target": self.target,
            "focus": self.focus,
            "phases": [p.as_dict() for p in self.phases],
        }
