"""Goal recognition as planning: a posterior over goal hypotheses from the actions seen so far.

The thesis's next milestone (6.2.2) is multi-step plan recognition on the symbolic world, after
Ramírez and Geffner. For each hypothesis ``G`` (a conjunction of literals) two optimal plan
costs are compared: ``c(G)``, the cheapest plan for ``G`` from the initial state, and
``c(G, O)``, the cheapest one that embeds the observed actions ``O`` in their order (not
necessarily consecutively). A goal whose cheapest plans pass through what was observed costs
nothing extra; one the observations lead away from costs more. The posterior is

    P(G | O) ∝ P(G) · exp(−β · (c(G, O) − c(G)))

— Ramírez & Geffner's cost-difference likelihood (AAAI 2010) with ``c(G)`` in place of
``c(G, ¬O)``, as Masters & Sardiña (IJCAI 2017) showed it may be: the compiled domain keeps
every original action, so a plan for ``G ∧ ¬O`` may perform ``O`` through them and
``c(G, ¬O) = c(G)`` anyway; and it needs no negated goal, which pyperplan cannot plan for.
A hypothesis that cannot be reached with the observations gets probability 0; if none can,
the posterior is the prior over the reachable ones and :attr:`Recognition.explained` is False.

The observations are compiled into the problem (Ramírez & Geffner 2009): for the i-th observed
ground action a new action, the ground copy of its schema, with the precondition
``observed_{i-1}`` and the effect ``observed_i``; the goal becomes ``G ∧ observed_n``. Costs
are plan lengths (unit action costs, the field's benchmark domains'), found by up-pyperplan's A*
with LM-cut (optimal), through unified-planning. Each cost is cached by hypothesis and
observation prefix, so adding an observation costs one search per hypothesis and re-asking
costs none. The searches of one :meth:`Recognizer.recognize` call share ``time_limit`` (seconds,
on the main thread: SIGALRM); hitting it is a :class:`~care_kb.errors.UserError` naming the
hypothesis being planned for.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from care_kb.errors import UserError

DEFAULT_BETA = 1.0
"""How sharply a plan's extra cost lowers its goal's probability (per action)."""


@dataclass(frozen=True)
class Observation:
    """One observed ground action: its name and its objects' names."""

    action: str
    args: tuple[str, ...]

    def __str__(self) -> str:
        return f"({' '.join((self.action, *self.args))})"


@dataclass(frozen=True)
class Hypothesis:
    """A goal hypothesis: its text (as given) and its literals (unified-planning expressions)."""

    text: str
    goals: tuple[Any, ...]


@dataclass(frozen=True)
class GoalBelief:
    goal: str
    probability: float
    cost: float
    """c(G): the optimal plan's length (inf: unreachable)."""
    cost_observed: float
    """c(G, O): the optimal length of a plan that embeds the observations (inf: none)."""


@dataclass(frozen=True)
class Recognition:
    """The posterior over the hypotheses, most probable first, for these observations."""

    goals: tuple[GoalBelief, ...]
    observations: tuple[Observation, ...]
    explained: bool
    """Whether some hypothesis can be reached with the observations."""
    seconds: float

    @property
    def best(self) -> tuple[str, ...]:
        """The hypotheses tied for the highest probability."""
        if not self.goals:
            return ()
        top = self.goals[0].probability
        return tuple(g.goal for g in self.goals if g.probability >= top - 1e-12)

    def to_json(self) -> dict[str, Any]:
        return {
            "observations": [str(o) for o in self.observations],
            "explained": self.explained,
            "best": list(self.best),
            "goals": [{"goal": g.goal, "probability": round(g.probability, 6),
                       "cost": _finite(g.cost), "cost_observed": _finite(g.cost_observed)}
                      for g in self.goals],
            "seconds": round(self.seconds, 4),
        }


def _finite(x: float) -> float | None:
    return None if math.isinf(x) else x


class Recognizer:
    """Goal recognition on one planning problem (its objects and initial state; its goal is
    ignored) over fixed hypotheses; costs cached across calls."""

    def __init__(self, problem: Any, hypotheses: Sequence[Hypothesis], beta: float = DEFAULT_BETA,
                 priors: Sequence[float] | None = None, time_limit: float | None = None) -> None:
        if not hypotheses:
            raise UserError("goal recognition needs at least one goal hypothesis")
        if priors is not None and (len(priors) != len(hypotheses) or any(p < 0 for p in priors)
                                   or not sum(priors) > 0):
            raise UserError(f"priors: expected {len(hypotheses)} non-negative numbers, not all zero")
        self.problem = problem
        self.hypotheses = tuple(hypotheses)
        self.beta = beta
        self.priors = tuple(priors) if priors is not None else (1.0,) * len(hypotheses)
        self.time_limit = time_limit
        self._costs: dict[tuple[int, tuple[Observation, ...]], float] = {}
        self._plans: dict[tuple[int, tuple[Observation, ...]], list[Observation]] = {}
        self._compiled: dict[tuple[Observation, ...], tuple[Any, Any]] = {}
        self._deadline: float | None = None
        self.searches = 0
        """Planner calls made so far (the cache's misses)."""

    def observation(self, action: str, args: Sequence[str]) -> Observation:
        """An observation checked against the problem: a known action, its arity, known objects
        of its parameters' types."""
        names = {a.name for a in self.problem.actions}
        if action not in names:
            raise UserError(f"observed action {action!r} is not in the domain; its actions: "
                            f"{', '.join(sorted(names))}")
        schema = self.problem.action(action)
        if len(args) != len(schema.parameters):
            raise UserError(f"observed ({action} {' '.join(args)}): {action} takes "
                            f"{len(schema.parameters)} argument(s), got {len(args)}")
        for name, par in zip(args, schema.parameters, strict=True):
            if not self.problem.has_object(name):
                raise UserError(f"observed ({action} {' '.join(args)}): unknown object {name!r}")
            if not self.problem.object(name).type.is_compatible(par.type):
                raise UserError(f"observed ({action} {' '.join(args)}): {name} is a "
                                f"{self.problem.object(name).type}, {par.name} needs a {par.type}")
        return Observation(action, tuple(args))

    def recognize(self, observations: Sequence[Observation]) -> Recognition:
        """The posterior over the hypotheses given ``observations`` (in the order seen)."""
        started = time.perf_counter()
        obs = tuple(observations)
        self._deadline = None if self.time_limit is None else started + self.time_limit
        try:
            costs = [self.cost(i, ()) for i in range(len(self.hypotheses))]
            observed = [self.cost(i, obs) if not math.isinf(costs[i]) else math.inf
                        for i in range(len(self.hypotheses))]
        finally:
            self._deadline = None
        explained = any(not math.isinf(c) for c in observed)
        weights = []
        for prior, c, co in zip(self.priors, costs, observed, strict=True):
            if math.isinf(c):
                weights.append(0.0)
            elif not explained:
                weights.append(prior)
            else:
                weights.append(0.0 if math.isinf(co) else prior * math.exp(-self.beta * (co - c)))
        total = sum(weights)
        beliefs = [GoalBelief(h.text, w / total if total > 0 else 0.0, c, co)
                   for h, w, c, co in zip(self.hypotheses, weights, costs, observed, strict=True)]
        ranked = sorted(beliefs, key=lambda g: (-g.probability, g.cost_observed))
        return Recognition(tuple(ranked), obs, explained, time.perf_counter() - started)

    def cost(self, index: int, observations: tuple[Observation, ...]) -> float:
        """c(G_index, O) (O empty: c(G)); inf when no plan exists. Cached."""
        key = (index, observations)
        if key not in self._costs:
            problem, flag = self._with_observations(observations)
            goals = (*self.hypotheses[index].goals, *((flag,) if flag is not None else ()))
            steps = self._optimal_plan(problem, goals, self.hypotheses[index].text)
            self._costs[key] = math.inf if steps is None else float(len(steps))
            if steps is not None:
                self._plans[key] = steps
        return self._costs[key]

    def next_actions(self, recognition: Recognition) -> dict[str, float]:
        """What the person is likely to do next: for each goal, the action after the last
        observed one on its optimal plan that embeds the observations (the first action if
        nothing was observed), weighted by the goal's probability; a goal already reached
        adds nothing. Action texts as ``(name arg …)``."""
        out: dict[str, float] = {}
        for p, rest in self.plans_ahead(recognition):
            text = str(rest[0])
            out[text] = out.get(text, 0.0) + p
        return out

    def plans_ahead(self, recognition: Recognition) -> list[tuple[float, tuple[Observation, ...]]]:
        """Per goal of probability > 0 that is not reached yet: its probability and the rest of
        its optimal plan after the last observed action (the observation copies named as the
        actions they copy), most probable first."""
        obs = recognition.observations
        n = len(obs)
        out: list[tuple[float, tuple[Observation, ...]]] = []
        for index, hypothesis in enumerate(self.hypotheses):
            p = next((g.probability for g in recognition.goals if g.goal == hypothesis.text), 0.0)
            plan = self._plans.get((index, obs)) if p > 0 else None
            if not plan:
                continue
            last = max((i for i, step in enumerate(plan) if step.action.startswith(f"observed_{n - 1}_")),
                       default=-1) if n else -1
            rest = tuple(Observation(step.action.split("_", 2)[2], step.args)
                         if step.action.startswith("observed_") else step for step in plan[last + 1:])
            if rest:
                out.append((p, rest))
        out.sort(key=lambda item: -item[0])
        return out

    # --------------------------------------------------------------------- planning
    def _with_observations(self, observations: tuple[Observation, ...]) -> tuple[Any, Any]:
        """The problem with the observations compiled in, and the last one's flag (None: none)."""
        if not observations:
            return self.problem, None
        if observations not in self._compiled:
            self._compiled[observations] = compile_observations(self.problem, observations)
        return self._compiled[observations]

    def _optimal_plan(self, problem: Any, goals: Sequence[Any], what: str) -> list[Observation] | None:
        self.searches += 1
        left = None if self._deadline is None else self._deadline - time.perf_counter()
        with _time_limit(self.time_limit, left, what):
            return optimal_plan(problem, goals)


def optimal_plan(problem: Any, goals: Sequence[Any]) -> list[Observation] | None:
    """An optimal plan for ``goals`` from ``problem``'s initial state (its own goal ignored), as
    ground actions; None when none exists (A* with LM-cut is complete and optimal)."""
    from care_kb.symbolic.planner import SOLVED, solve

    problem = problem.clone()
    problem.clear_goals()
    for goal in goals:
        problem.add_goal(goal)
    problem.environment.credits_stream = None
    status, steps = solve(problem)
    return [Observation(name, args) for name, args in steps] if status == SOLVED else None


def compile_observations(problem: Any, observations: Sequence[Observation]) -> tuple[Any, Any]:
    """``problem`` with a ground copy of each observed action that also sets ``observed_i``
    (and needs ``observed_{i-1}``); the compiled problem and the last flag (an expression)."""
    from unified_planning.model import Fluent, InstantaneousAction
    from unified_planning.shortcuts import BoolType

    compiled = problem.clone()
    em, substituter = compiled.environment.expression_manager, compiled.environment.substituter
    previous = None
    for i, obs in enumerate(observations):
        flag = Fluent(f"observed_{i}", BoolType(), environment=compiled.environment)
        compiled.add_fluent(flag, default_initial_value=False)
        schema = compiled.action(obs.action)
        binding = {em.ParameterExp(par): em.ObjectExp(compiled.object(name))
                   for par, name in zip(schema.parameters, obs.args, strict=True)}
        copy = InstantaneousAction(f"observed_{i}_{obs.action}", _env=compiled.environment)
        for condition in schema.preconditions:
            copy.add_precondition(substituter.substitute(condition, binding))
        if previous is not None:
            copy.add_precondition(previous)
        for effect in schema.effects:
            if effect.is_conditional():
                copy.add_effect(substituter.substitute(effect.fluent, binding),
                                substituter.substitute(effect.value, binding),
                                substituter.substitute(effect.condition, binding))
            else:
                copy.add_effect(substituter.substitute(effect.fluent, binding),
                                substituter.substitute(effect.value, binding))
        previous = em.FluentExp(flag)
        copy.add_effect(previous, True)
        compiled.add_action(copy)
    return compiled, previous


@contextmanager
def _time_limit(limit: float | None, left: float | None, what: str) -> Iterator[None]:
    """Interrupt a search once the ``left`` seconds of a ``limit`` are spent (pyperplan is
    Python: SIGALRM reaches it); only on the main thread, elsewhere unbounded."""
    if limit is None or left is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    seconds = limit

    def expired(signum: int, frame: object) -> None:
        raise _Expired

    if left <= 0:
        raise UserError(f"the planner's time limit ({seconds:g} s) was hit before planning for {what}; "
                        "give more time (--time-limit) or fewer hypotheses")
    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, left)
    try:
        yield
    except _Expired:
        raise UserError(f"the planner's time limit ({seconds:g} s) was hit planning for {what}; "
                        "give more time (--time-limit) or fewer objects") from None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


class _Expired(Exception):
    pass
