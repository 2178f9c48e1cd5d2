"""The unified-planning problem of a world, and PDDL goals and actions read from text.

:func:`make_problem` clones the parsed domain and adds the world's PDDL objects with their
types and its initial state, read from the KB by SPARQL (:func:`care_kb.symbolic.facts.state`).

Geometric predicates (``pour-frame-reachable``, ``handle-reachable``) are never stored; the
problem states them **true for every type-correct tuple**: planning is optimistic about
geometry (a plan may pour into a cup the arm cannot reach). Intention inference evaluates
them lazily instead; ``care-kb apply`` evaluates them when given an evaluator.

Goals are PDDL text: an atom ``(filled cup_empty water)``, a negated atom ``(not (open
drawer))``, or a conjunction ``(and ...)`` of those (nested conjunctions are flattened). Bad
goals and actions raise :class:`~care_kb.errors.UserError` naming what was wrong and what
was expected.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.symbolic.domain import Domain, Parameter, domain
from care_kb.symbolic.facts import object_types, state
from care_kb.symbolic.types import Condition, Fact, GroundAction

SExpr = str | list["SExpr"]

GOAL_FORMS = "an atom like (filled cup_empty water), (not ATOM) or (and LITERAL ...)"


# --------------------------------------------------------------------------- s-expressions
def parse_sexpr(text: str, what: str = "PDDL") -> SExpr:
    """One s-expression; a clear UserError on anything else."""
    stripped = text.strip()
    tokens = stripped.replace("(", " ( ").replace(")", " ) ").split()
    if not tokens:
        raise UserError(f"empty {what}; expected {_expected(what)}")
    stack: list[list[SExpr]] = [[]]
    for tok in tokens:
        if tok == "(":
            stack.append([])
        elif tok == ")":
            if len(stack) == 1:
                raise UserError(f"malformed {what} {stripped!r}: unbalanced ')'; expected {_expected(what)}")
            done = stack.pop()
            stack[-1].append(done)
        else:
            stack[-1].append(tok)
    if len(stack) != 1:
        raise UserError(f"malformed {what} {stripped!r}: missing ')'; expected {_expected(what)}")
    top = stack[0]
    if len(top) != 1 or not isinstance(top[0], list):
        raise UserError(
            f"malformed {what} {stripped!r}: expected a single parenthesised {what}, {_expected(what)}"
        )
    return top[0]


def _expected(what: str) -> str:
    return GOAL_FORMS if what == "goal" else "(ACTION OBJECT ...), e.g. (pick cup_empty desk robot_arm)"


def _show(expr: SExpr) -> str:
    if isinstance(expr, str):
        return expr
    return "(" + " ".join(_show(e) for e in expr) + ")"


# ---------------------------------------------------------------------------------- goals
def parse_goal(text: str, objects: Mapping[str, str], dom: Domain | None = None) -> tuple[Condition, ...]:
    """A goal as a conjunction of literals, checked against the domain and the objects.

    ``objects`` maps object names to PDDL types (:func:`~care_kb.symbolic.facts.object_types`).
    """
    dom = dom or domain()
    literals: list[Condition] = []
    _literals(parse_sexpr(text, "goal"), objects, dom, True, literals)
    return tuple(dict.fromkeys(literals))


def _literals(
    expr: SExpr, objects: Mapping[str, str], dom: Domain, positive: bool, out: list[Condition]
) -> None:
    if isinstance(expr, str) or not expr:
        raise UserError(f"malformed goal {_show(expr)!r}; expected {GOAL_FORMS}")
    head = expr[0]
    if not isinstance(head, str):
        raise UserError(f"malformed goal {_show(expr)!r}: a goal starts with a predicate, 'not' or 'and'")
    key = head.lower()
    if key in ("or", "imply", "forall", "exists", "when", "either"):
        raise UserError(f"unsupported goal connective {head!r} in {_show(expr)}; expected {GOAL_FORMS}")
    if key == "and":
        if not positive:
            raise UserError(
                f"unsupported goal (not {_show(expr)}): a negated conjunction is a disjunction; "
                f"expected {GOAL_FORMS}"
            )
        for sub in expr[1:]:
            _literals(sub, objects, dom, True, out)
        return
    if key == "not":
        if len(expr) != 2 or isinstance(expr[1], str):
            raise UserError(f"malformed goal {_show(expr)!r}: expected (not ATOM)")
        if not positive:
            _literals(expr[1], objects, dom, True, out)  # (not (not A)) is A
            return
        inner = expr[1]
        if inner and isinstance(inner[0], str) and inner[0].lower() in ("and", "not"):
            _literals(inner, objects, dom, False, out)
            return
        out.append(Condition(check_atom(inner, objects, dom, "goal"), positive=False))
        return
    out.append(Condition(check_atom(expr, objects, dom, "goal"), positive=positive))


def check_atom(expr: SExpr, objects: Mapping[str, str], dom: Domain, what: str = "goal") -> Fact:
    """A ground atom ``(predicate object ...)``: known predicate, arity, objects and types."""
    if isinstance(expr, str) or not expr or any(not isinstance(e, str) for e in expr):
        raise UserError(f"malformed {what} {_show(expr)!r}: expected an atom (PREDICATE OBJECT ...)")
    predicate, *args = (str(e) for e in expr)
    signature = dom.predicates.get(predicate.lower())
    if signature is None:
        raise UserError(
            f"unknown predicate {predicate!r} in {what} {_show(expr)}; expected one of: "
            + ", ".join(sorted(dom.predicates))
        )
    predicate = predicate.lower()
    _check_args(f"predicate {predicate!r}", signature, args, objects, dom, f"{what} {_show(expr)}")
    return Fact(predicate, tuple(args))


def _check_args(
    who: str,
    signature: Sequence[Parameter],
    args: Sequence[str],
    objects: Mapping[str, str],
    dom: Domain,
    where: str,
) -> None:
    expected = " ".join(str(p) for p in signature)
    if len(args) != len(signature):
        raise UserError(f"{who} takes {len(signature)} argument(s) ({expected}), got {len(args)} in {where}")
    for i, (arg, param) in enumerate(zip(args, signature, strict=True), start=1):
        if arg.startswith("?"):
            raise UserError(f"{where} must be ground: {arg!r} is a variable; expected an object name")
        t = objects.get(arg)
        if t is None:
            raise UserError(
                f"unknown object {arg!r} in {where}; expected one of: " + ", ".join(sorted(objects))
            )
        if not dom.is_subtype(t, param.type):
            candidates = sorted(n for n, tt in objects.items() if dom.is_subtype(tt, param.type))
            raise UserError(
                f"object {arg!r} is a {t}, but argument {i} (?{param.name}) of {who} must be a "
                f"{param.type} (in {where}); expected one of: {', '.join(candidates) or 'none in this world'}"
            )


# -------------------------------------------------------------------------------- actions
def parse_action(text: str, objects: Mapping[str, str], dom: Domain | None = None) -> GroundAction:
    """A grounded action from ``(name object ...)``, checked like a goal atom."""
    dom = dom or domain()
    expr = parse_sexpr(text, "action")
    if isinstance(expr, str) or not expr or any(not isinstance(e, str) for e in expr):
        raise UserError(
            f"malformed action {_show(expr)!r}: expected (ACTION OBJECT ...), "
            "e.g. (pick cup_empty desk robot_arm)"
        )
    name, *args = (str(e) for e in expr)
    schema = dom.actions.get(name.lower())
    if schema is None:
        raise UserError(
            f"unknown action {name!r} in {_show(expr)}; expected one of: "
            + ", ".join(f"{a.header()}" for a in dom.actions.values())
        )
    _check_args(f"action {schema.name!r}", schema.parameters, args, objects, dom, f"action {_show(expr)}")
    return schema.ground(tuple(args))


# -------------------------------------------------------------------------------- problem
def make_problem(
    kb: KnowledgeBase,
    goal: str | Sequence[Condition] | None = None,
    name: str = "care_world",
    facts: frozenset[Fact] | None = None,
) -> Any:
    """The unified-planning ``Problem`` of the world (objects, initial state, optional goal).

    The initial state is the KB's state (SPARQL) plus every type-correct geometric atom set
    true (optimistic). ``goal`` is PDDL text (checked: UserError) or literals.
    """
    dom = domain()
    objects = object_types(kb)
    facts = state(kb) if facts is None else facts
    problem = dom.problem.clone()
    problem.name = name
    up_objects = {}
    from unified_planning.model import Object

    with warnings.catch_warnings():
        # unified-planning warns when an object shares its type's name (`bottle - bottle`).
        warnings.simplefilter("ignore", UserWarning)
        for obj, t in objects.items():
            up_objects[obj] = Object(obj, problem.user_type(t), problem.environment)
            problem.add_object(up_objects[obj])
    fluents = {f.name: f for f in problem.fluents}
    for fact in sorted(facts):
        if fact.predicate in fluents and _typed(fact, objects, dom):
            problem.set_initial_value(fluents[fact.predicate](*(up_objects[a] for a in fact.args)), True)
    for fact in geometric_facts(objects, dom):
        problem.set_initial_value(fluents[fact.predicate](*(up_objects[a] for a in fact.args)), True)
    if goal is not None:
        literals = parse_goal(goal, objects, dom) if isinstance(goal, str) else tuple(goal)
        for lit in literals:
            if not _typed(lit.fact, objects, dom):
                raise UserError(
                    f"goal literal {lit} does not fit the domain's predicates and this world's objects"
                )
            atom = fluents[lit.fact.predicate](*(up_objects[a] for a in lit.fact.args))
            em = problem.environment.expression_manager
            problem.add_goal(atom if lit.positive else em.Not(atom))
    return problem


def geometric_facts(objects: Mapping[str, str], dom: Domain | None = None) -> list[Fact]:
    """Every type-correct geometric atom (what the planner assumes true)."""
    dom = dom or domain()
    out: list[Fact] = []
    for predicate in sorted(dom.geometric):
        domains = [
            sorted(n for n, t in objects.items() if dom.is_subtype(t, p.type))
            for p in dom.predicates[predicate]
        ]
        out.extend(Fact(predicate, args) for args in itertools.product(*domains))
    return out


def _typed(fact: Fact, objects: Mapping[str, str], dom: Domain) -> bool:
    signature = dom.predicates.get(fact.predicate)
    if signature is None or len(signature) != len(fact.args):
        return False
    return all(
        a in objects and dom.is_subtype(objects[a], p.type) for a, p in zip(fact.args, signature, strict=True)
    )
