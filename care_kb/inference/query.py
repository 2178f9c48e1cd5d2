"""Feasible actions: a depth-first search over enabled edges (thesis 4.4.2).

From each start object the search follows enabled edges until it reaches an object node (the
path's action is feasible) or runs out of enabled edges. Disabled edges are never looked at:
the search walks the graph's index of enabled out-edges. A geometric edge is evaluated when,
and only when, the search reaches it, by the ``check`` function (a
:class:`~care_kb.inference.geometric.GeometricRegistry` bound to the KB); its answer is
remembered for the rest of that one query, never across queries (poses change).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from care_kb.inference.graph import Edge, IntentionGraph
from care_kb.symbolic.types import Fact, GroundAction

Check = Callable[[Fact], bool]


def feasible(
    graph: IntentionGraph,
    check: Check | None = None,
    starts: Iterable[str] | None = None,
) -> list[GroundAction]:
    """The feasible grounded actions whose paths start at ``starts`` (default: every object).

    ``check(fact)`` answers geometric preconditions; without one, a geometric edge blocks its
    path (nothing unverified is offered as feasible).
    """
    out = graph.enabled_out
    objects = graph.objects
    found: set[int] = set()  # action ids: hashing a GroundAction is not cheap
    memo: dict[tuple[str, tuple[str, ...]], bool] = {}
    stack: list[Edge] = []
    for start in objects if starts is None else starts:
        first = out.get(start)
        if not first:
            continue
        stack.extend(first.values())
        while stack:
            edge = stack.pop()
            if edge.geometric:
                cond = edge.cond
                assert cond is not None
                fact = cond.fact
                key = (fact.predicate, fact.args)
                holds = memo.get(key)
                if holds is None:
                    holds = memo[key] = bool(check(fact)) if check is not None else not cond.positive
                if holds is not cond.positive:
                    continue
            if edge.v in objects:
                found.add(edge.aid)
            else:
                stack.extend(out[edge.v].values())
    actions = [graph.action_of(aid) for aid in found]
    actions.sort(key=_order)
    return actions


def _order(action: GroundAction) -> tuple[str, tuple[str, ...]]:
    """Name, then arguments: the dataclass order for actions of one domain, computed cheaply."""
    return action.name, action.args
