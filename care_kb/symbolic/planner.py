"""Planning for a goal with up-pyperplan, on the problem generated from the KB.

pyperplan has no negative preconditions: the problem goes through unified-planning's
``NEGATIVE_CONDITIONS_REMOVING`` compiler first, and the plan is mapped back to the domain's
own actions (:class:`~care_kb.symbolic.types.GroundAction`). The default search is A* with
the LM-cut heuristic (optimal: the shortest plan); ``bfs`` (breadth-first, optimal) and the
other pyperplan searches (``wastar``, ``gbf``, ``ehs``, ``ids``, ``sat``) and heuristics
(``hadd``, ``hmax``, ``hsa``, ``hff``, ``blind``, ``landmark``) can be chosen.

Geometric preconditions are assumed to hold (see :mod:`care_kb.symbolic.problem`).

No plan is a result, not an exception: :attr:`PlanResult.status` is ``"solved"``,
``"unsolvable"`` (the search proved no plan exists) or ``"no plan found"`` (an incomplete
search gave up).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.symbolic.domain import domain
from care_kb.symbolic.facts import object_types, state
from care_kb.symbolic.problem import make_problem, parse_goal
from care_kb.symbolic.types import Condition, GroundAction

SEARCHES = ("astar", "bfs", "wastar", "gbf", "ehs", "ids", "sat")
HEURISTICS = ("lmcut", "hmax", "hadd", "hsa", "hff", "blind", "landmark")
#: Searches that explore the whole (finite) reachable state space before giving up: when they
#: find no plan, none exists. up-pyperplan means to report UNSOLVABLE_PROVEN for these, but it
#: compares the search *function* with their names, so it always reports
#: UNSOLVABLE_INCOMPLETELY; we map it back by the search name.
_COMPLETE_SEARCHES = ("bfs", "ids", "astar", "wastar", "gbf")
#: Searches that ignore the heuristic; A* is optimal with these heuristics (admissible).
_BLIND_SEARCHES = ("bfs", "ids", "sat")
_ADMISSIBLE = ("lmcut", "hmax", "blind")

SOLVED = "solved"
UNSOLVABLE = "unsolvable"
NO_PLAN_FOUND = "no plan found"


@dataclass(frozen=True)
class PlanResult:
    """A plan (or its absence) for a goal, with the planner that made it."""

    goal: tuple[Condition, ...]
    status: str
    plan: tuple[GroundAction, ...]
    planner: str
    optimal: bool
    seconds: float

    @property
    def found(self) -> bool:
        return self.status == SOLVED

    @property
    def length(self) -> int | None:
        """The number of actions, None when there is no plan."""
        return len(self.plan) if self.found else None

    @property
    def goal_text(self) -> str:
        if len(self.goal) == 1:
            return str(self.goal[0])
        return "(and " + " ".join(str(c) for c in self.goal) + ")"

    def to_json(self) -> dict[str, Any]:
        return {
            "goal": self.goal_text,
            "status": self.status,
            "plan": [str(a) for a in self.plan] if self.found else None,
            "length": self.length,
            "planner": self.planner,
            "optimal": self.optimal,
            "seconds": round(self.seconds, 4),
        }

    def __str__(self) -> str:
        if not self.found:
            why = (
                "the goal is unsolvable: no sequence of actions reaches it from this world"
                if self.status == UNSOLVABLE
                else "the search gave up without proving the goal unsolvable"
            )
            return f"no plan for {self.goal_text}: {why} (planner: {self.planner})"
        lines = [
            f"plan for {self.goal_text}: {self.length} action(s), "
            f"{'optimal' if self.optimal else 'not proven optimal'} (planner: {self.planner})"
        ]
        lines += [f"  {i}. {a}" for i, a in enumerate(self.plan, start=1)]
        return "\n".join(lines)


def planner_name(search: str = "astar", heuristic: str = "lmcut") -> str:
    if search in _BLIND_SEARCHES:
        return f"pyperplan ({search})"
    return f"pyperplan ({search} + {heuristic})"


def is_optimal(search: str, heuristic: str) -> bool:
    return search in _BLIND_SEARCHES or (search == "astar" and heuristic in _ADMISSIBLE)


def plan(
    kb: KnowledgeBase,
    goal: str | Sequence[Condition],
    search: str = "astar",
    heuristic: str = "lmcut",
) -> PlanResult:
    """Plan for ``goal`` (PDDL text, checked: UserError; or literals) from the KB's state."""
    if search not in SEARCHES:
        raise UserError(f"unknown search {search!r}; expected one of: {', '.join(SEARCHES)}")
    if heuristic not in HEURISTICS:
        raise UserError(f"unknown heuristic {heuristic!r}; expected one of: {', '.join(HEURISTICS)}")
    dom = domain()
    objects = object_types(kb)
    literals = parse_goal(goal, objects, dom) if isinstance(goal, str) else tuple(goal)
    name = planner_name(search, heuristic)
    optimal = is_optimal(search, heuristic)
    start = time.perf_counter()
    status, found = solve(make_problem(kb, literals, facts=state(kb)), search, heuristic)
    seconds = time.perf_counter() - start
    steps = tuple(dom.action(action).ground(args) for action, args in found)
    return PlanResult(literals, status, steps if status == SOLVED else (), name, optimal, seconds)


def solve(problem: Any, search: str = "astar", heuristic: str = "lmcut"
          ) -> tuple[str, list[tuple[str, tuple[str, ...]]]]:
    """Solve a unified-planning problem with pyperplan (negative conditions compiled away
    first when it has any): the status (:data:`SOLVED`, :data:`UNSOLVABLE`,
    :data:`NO_PLAN_FOUND`) and the plan as ``(action name, object names)`` of ``problem``'s own
    actions. The KB's planner and goal recognition share it."""
    from unified_planning.engines import CompilationKind, PlanGenerationResultStatus

    factory = problem.environment.factory
    compiled = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        if problem.kind.has_negative_conditions():
            kind = CompilationKind.NEGATIVE_CONDITIONS_REMOVING
            with factory.Compiler(problem_kind=problem.kind, compilation_kind=kind) as compiler:
                compiled = compiler.compile(problem, kind)
        with factory.OneshotPlanner(
            name="pyperplan", params={"search": search, "heuristic": heuristic}
        ) as planner:
            result = planner.solve(problem if compiled is None else compiled.problem)
    status = result.status
    if status in (PlanGenerationResultStatus.SOLVED_SATISFICING, PlanGenerationResultStatus.SOLVED_OPTIMALLY):
        lifted = result.plan if compiled is None else result.plan.replace_action_instances(
            compiled.map_back_action_instance)
        return SOLVED, [(ai.action.name, tuple(str(p.object().name) for p in ai.actual_parameters))
                        for ai in lifted.actions]
    if status == PlanGenerationResultStatus.UNSOLVABLE_PROVEN or (
        status == PlanGenerationResultStatus.UNSOLVABLE_INCOMPLETELY and search in _COMPLETE_SEARCHES
    ):
        return UNSOLVABLE, []
    return NO_PLAN_FOUND, []
