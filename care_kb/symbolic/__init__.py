"""The symbolic layer: PDDL domain, problems from the KB, grounding, effects, planning.

unified-planning is imported lazily (it costs seconds): importing this package does not.
The parsed domain is ``care_kb.symbolic.domain.domain()`` (not re-exported here: the name
would shadow the module).
"""

from care_kb.symbolic.domain import ActionSchema, Domain, Parameter
from care_kb.symbolic.facts import (
    apply_effects,
    fact_triples,
    facts_of_change,
    failing_preconditions,
    object_types,
    state,
)
from care_kb.symbolic.grounding import ground, ground_facts, ground_with_up
from care_kb.symbolic.planner import PlanResult, plan
from care_kb.symbolic.problem import make_problem, parse_action, parse_goal
from care_kb.symbolic.types import Condition, Fact, GroundAction

__all__ = [
    "ActionSchema",
    "Condition",
    "Domain",
    "Fact",
    "GroundAction",
    "Parameter",
    "PlanResult",
    "apply_effects",
    "fact_triples",
    "facts_of_change",
    "failing_preconditions",
    "ground",
    "ground_facts",
    "ground_with_up",
    "make_problem",
    "object_types",
    "parse_action",
    "parse_goal",
    "plan",
    "state",
]
