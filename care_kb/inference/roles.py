"""Which argument of a grounded action a path starts at, ends at, and is ranked by.

The ODB gives each activity ``care:action`` (the PDDL action), ``care:subject`` (the parameter
the intention graph's path starts at), ``care:target`` (where it ends) and ``care:focus`` (the
parameter the hand approaches: candidates are ranked by the distance to it), as parameter names
without ``?``. They are read once, by SPARQL, when the graph is created, and turned into argument
*positions* so that nothing on the hot path looks at names or RDF again.

An action no activity names falls back to: subject = first parameter, target = the second (the
first when it has one), focus = target (docs/decisions-inference.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.symbolic.types import GroundAction

ROLES_QUERY = """
SELECT DISTINCT ?action ?subject ?target ?focus WHERE {
  ?activity a care:Activity ;
            care:action ?action ;
            care:subject ?subject ;
            care:target ?target ;
            care:focus ?focus .
}
"""


@dataclass(frozen=True)
class ActionRoles:
    """Argument positions of one PDDL action's subject, target and focus parameters."""

    action: str
    params: tuple[str, ...]
    subject: int
    target: int
    focus: int

    def subject_of(self, action: GroundAction) -> str:
        return action.args[self.subject]

    def target_of(self, action: GroundAction) -> str:
        return action.args[self.target]

    def focus_of(self, action: GroundAction) -> str:
        return action.args[self.focus]


def fallback_roles(action: str, params: Sequence[str]) -> ActionRoles:
    """Roles of an action no activity describes (documented default)."""
    if not params:
        raise UserError(f"action {action!r} has no parameters: it cannot be a path between objects")
    target = 1 if len(params) > 1 else 0
    return ActionRoles(action, tuple(params), 0, target, target)


def read_roles(kb: KnowledgeBase, params: Mapping[str, Sequence[str]]) -> dict[str, ActionRoles]:
    """Every action's roles: the ODB's activities (one SPARQL query), fallbacks for the rest.

    ``params`` maps each PDDL action name to its parameter names (without ``?``), in order.
    """
    found: dict[str, tuple[str, str, str]] = {}
    for row in kb.query(ROLES_QUERY):
        action, subject, target, focus = (str(v) for v in row)  # type: ignore[union-attr]
        previous = found.get(action)
        if previous is not None and previous != (subject, target, focus):
            raise UserError(
                f"activities disagree on the roles of action {action!r}: "
                f"{previous} and {(subject, target, focus)} (subject, target, focus)"
            )
        found[action] = (subject, target, focus)
    roles: dict[str, ActionRoles] = {}
    for action, names in params.items():
        names = tuple(names)
        if action not in found:
            roles[action] = fallback_roles(action, names)
            continue
        positions = []
        for role, name in zip(("subject", "target", "focus"), found[action], strict=True):
            if name not in names:
                raise UserError(
                    f"the ODB's activity for {action!r} names care:{role} {name!r}, "
                    f"not a parameter of the action; expected one of: {', '.join(names)}"
                )
            positions.append(names.index(name))
        roles[action] = ActionRoles(action, names, *positions)
    return roles
