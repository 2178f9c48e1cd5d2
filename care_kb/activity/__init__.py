"""Constraint-based activities (thesis 4.2-4.5): representation, loading, function registry,
arg resolution, the per-step runner. Importing this package registers the shipped functions."""

from care_kb.activity import functions as functions
from care_kb.activity.args import bind_parameters, resolve_args
from care_kb.activity.context import ActivityContext, KBWorldView, Skill, WorldView, kinematic_view
from care_kb.activity.executor import ActivityRunner, StepResult
from care_kb.activity.loading import activities_of_class, activity_for, all_activities
from care_kb.activity.model import Activity, Constraint, ConstraintType, Phase
from care_kb.activity.registry import REGISTRY, ConstraintRegistry

__all__ = [
    "REGISTRY",
    "Activity",
    "ActivityContext",
    "ActivityRunner",
    "Constraint",
    "ConstraintRegistry",
    "ConstraintType",
    "KBWorldView",
    "Phase",
    "Skill",
    "StepResult",
    "WorldView",
    "activities_of_class",
    "activity_for",
    "all_activities",
    "bind_parameters",
    "kinematic_view",
    "resolve_args",
]
