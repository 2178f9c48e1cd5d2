"""The symbolic layer: PDDL domain, problems from the KB, grounding, effects, planning."""

from care_kb.symbolic.types import Condition, Fact, GroundAction

__all__ = ["Condition", "Fact", "GroundAction"]
