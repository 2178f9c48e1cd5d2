"""Constraint-based activities (thesis 4.2-4.5): representation, loading, function registry."""

from care_kb.activity.loading import activities_of_class, activity_for, all_activities
from care_kb.activity.model import Activity, Constraint, ConstraintType, Phase
from care_kb.activity.registry import REGISTRY, ConstraintRegistry

__all__ = [
    "REGISTRY",
    "Activity",
    "Constraint",
    "ConstraintRegistry",
    "ConstraintType",
    "Phase",
    "activities_of_class",
    "activity_for",
    "all_activities",
]
