"""Grounding: every action header instantiated on the world's objects that types and static
facts allow — *not* only the currently applicable ones.

The intention graph keeps an edge for each precondition of each grounded action, enabled or
disabled by the current facts, and flips edges as facts change; it never re-grounds. So only
what no world change can make true may prune:

- **types**: each parameter ranges over the objects whose PDDL type is its type or below it
  (no pick of a table: a table is not ``portable``);
- **static facts** (``accepts``, class level): a positive static precondition is joined
  against the static facts (no pour of juice into a cereal bowl); a negative one filters.

Fluent preconditions (``on``, ``bound``, ``free``, ``filled``, ``empty``, ``open``, ``opened``,
``clean``) never prune: in ``breakfast`` with the hand free, ``(place bottle desk robot_arm)``
exists, its ``(bound bottle robot_arm)`` edge disabled. Geometric preconditions stay as
positive :class:`~care_kb.symbolic.types.Condition` on their predicate (evaluated lazily);
negative preconditions stay negative Conditions.

**Fluent-free parameters.** A parameter that occurs in no static precondition of its action
is *fluent-free*: only fluent or geometric preconditions (or none) mention it, and those must
not prune, so it is enumerated over all objects of its type. In this domain every parameter
is fluent-free except ``?goal`` and ``?l`` of ``pour``, which are joined on ``(accepts ?goal
?l)``. Grounding an action is: join its positive static preconditions (binding their
parameters to static facts whose objects have the right types), take the product of the
fluent-free parameters' type domains, filter by negative static preconditions, instantiate.

Instances are dropped as meaningless (:func:`is_meaningful`) when they have no effects, when
their preconditions require an atom both true and false, or when their effects add and delete
the same atom: ``(pour bottle bottle water robot_arm)``, a bottle poured into itself, which
would leave it both filled and empty.

:func:`ground_with_up` is the reference: unified-planning's ``GROUNDING`` compiler on the
generated problem. It prunes more, by *its* notion of static fluent — a predicate in no
action's effects, substituted with its initial value: ``accepts``, both geometric predicates
(true in the problem) and ``opened`` (there is no uncap action). So it drops pours from a
closed bottle and removes those conditions from the actions it keeps. It prunes less in one
respect: it keeps the self-pours whose effects add and delete the same atom. :func:`as_up_grounds`
applies its simplification to our output; after dropping its self-pours (``not
is_meaningful``) the two agree exactly (tests check it on every scene).
"""

from __future__ import annotations

import itertools
from collections.abc import Collection, Iterable, Mapping
from typing import Any

from care_kb.kb import KnowledgeBase
from care_kb.symbolic.domain import ActionSchema, Domain, domain, is_variable
from care_kb.symbolic.facts import accepts_facts, object_types
from care_kb.symbolic.types import Condition, Fact, GroundAction

Binding = dict[str, str]


def ground(kb: KnowledgeBase, objects: Iterable[str] | None = None) -> list[GroundAction]:
    """Every grounded action of the world that types and static facts allow, sorted.

    With ``objects``, only the actions with at least one of them among their arguments
    (for objects added online: ground what involves them, nothing else).
    """
    types = object_types(kb)
    static = accepts_facts(kb, types)
    return ground_facts(types, static, objects=objects)


def ground_facts(
    types: Mapping[str, str],
    static: Collection[Fact],
    objects: Iterable[str] | None = None,
    dom: Domain | None = None,
) -> list[GroundAction]:
    """:func:`ground` on given objects (name -> PDDL type) and static facts."""
    dom = dom or domain()
    by_type: dict[str, list[str]] = {}
    for name, t in sorted(types.items()):
        for ancestor in dom.ancestors(t):
            by_type.setdefault(ancestor, []).append(name)
    static_index: dict[str, set[tuple[str, ...]]] = {}
    for fact in static:
        static_index.setdefault(fact.predicate, set()).add(fact.args)
    only = None if objects is None else set(objects)
    out: set[GroundAction] = set()
    for schema in dom:
        domains = [by_type.get(p.type, []) for p in schema.parameters]
        if only is None:
            out.update(_ground_schema(schema, domains, static_index, dom))
            continue
        # Once per parameter that one of the objects can fill: that parameter restricted to
        # them, the others free. The union is every instance involving one of them.
        for i, d in enumerate(domains):
            chosen = [o for o in d if o in only]
            if chosen:
                restricted = [*domains[:i], chosen, *domains[i + 1 :]]
                out.update(_ground_schema(schema, restricted, static_index, dom))
    return sorted(out)


def fluent_free_parameters(schema: ActionSchema, dom: Domain | None = None) -> tuple[str, ...]:
    """The parameters no static precondition mentions: enumerated over their whole type."""
    dom = dom or domain()
    bound = {a for c in schema.preconditions if c.fact.predicate in dom.static for a in c.fact.args}
    return tuple(p.name for p in schema.parameters if p.var not in bound)


def _ground_schema(
    schema: ActionSchema,
    domains: list[list[str]],
    static_index: Mapping[str, set[tuple[str, ...]]],
    dom: Domain,
) -> Iterable[GroundAction]:
    if any(not d for d in domains):
        return
    params = [p.var for p in schema.parameters]
    allowed = {v: set(d) for v, d in zip(params, domains, strict=True)}
    positive_static = [c.fact for c in schema.preconditions if c.positive and c.fact.predicate in dom.static]
    negative_static = [
        c.fact for c in schema.preconditions if not c.positive and c.fact.predicate in dom.static
    ]

    # 1. Join the positive static preconditions (the most selective: a few facts).
    bindings: list[Binding] = [{}]
    for template in positive_static:
        facts = static_index.get(template.predicate, set())
        extended: list[Binding] = []
        for b in bindings:
            for args in facts:
                nb = _unify(template.args, args, b, allowed)
                if nb is not None:
                    extended.append(nb)
        bindings = extended
        if not bindings:
            return

    # 2. The fluent-free parameters range over their whole type domain.
    for b in bindings:
        free = [v for v in params if v not in b]
        free_domains = [domains[params.index(v)] for v in free]
        for values in itertools.product(*free_domains):
            full = dict(b)
            full.update(zip(free, values, strict=True))
            if any(
                tuple(full.get(a, a) for a in t.args) in static_index.get(t.predicate, ())
                for t in negative_static
            ):
                continue
            action = schema.ground(tuple(full[v] for v in params))
            if is_meaningful(action):
                yield action


def _unify(
    template: tuple[str, ...], args: tuple[str, ...], binding: Binding, allowed: Mapping[str, set[str]]
) -> Binding | None:
    if len(template) != len(args):
        return None
    out = binding
    for term, value in zip(template, args, strict=True):
        if is_variable(term):
            current = out.get(term)
            if current is None:
                if value not in allowed.get(term, ()):
                    return None
                if out is binding:
                    out = dict(binding)
                out[term] = value
            elif current != value:
                return None
        elif term != value:
            return None
    return out


def is_meaningful(action: GroundAction) -> bool:
    """False for an instance with no effects, an atom both added and deleted, or contradictory
    preconditions (dropped by :func:`ground`)."""
    if not action.add and not action.delete:
        return False
    if set(action.add) & set(action.delete):
        return False
    positive = {c.fact for c in action.preconditions if c.positive}
    return not any(not c.positive and c.fact in positive for c in action.preconditions)


# ------------------------------------------------------------------ unified-planning reference
def ground_with_up(kb: KnowledgeBase) -> list[GroundAction]:
    """unified-planning's own grounder on the generated problem (the reference), sorted.

    Its actions carry the conditions *it* keeps: see :func:`as_up_grounds`.
    """
    from unified_planning.engines import CompilationKind

    from care_kb.symbolic.problem import make_problem

    dom = domain()
    problem = make_problem(kb)
    with dom.environment.factory.Compiler(
        problem_kind=problem.kind, compilation_kind=CompilationKind.GROUNDING
    ) as compiler:
        result = compiler.compile(problem, CompilationKind.GROUNDING)
    from unified_planning.plans import ActionInstance

    out = []
    for grounded in result.problem.actions:
        lifted = result.map_back_action_instance(ActionInstance(grounded))
        args = tuple(str(p.object().name) for p in lifted.actual_parameters)
        preconditions: list[Condition] = []
        for node in grounded.preconditions:
            preconditions.extend(_up_conditions(node))
        add = tuple(_up_fact(e.fluent) for e in grounded.effects if e.value.bool_constant_value())
        delete = tuple(_up_fact(e.fluent) for e in grounded.effects if not e.value.bool_constant_value())
        out.append(GroundAction(lifted.action.name, args, tuple(preconditions), add, delete))
    return sorted(out)


def _up_conditions(node: Any) -> list[Condition]:
    if node.is_and():
        return [c for arg in node.args for c in _up_conditions(arg)]
    if node.is_not():
        return [Condition(_up_fact(node.arg(0)), positive=False)]
    return [Condition(_up_fact(node), positive=True)]


def _up_fact(node: Any) -> Fact:
    return Fact(node.fluent().name, tuple(str(a.object().name) for a in node.args))


def as_up_grounds(
    actions: Iterable[GroundAction], initial: Collection[Fact], dom: Domain | None = None
) -> list[GroundAction]:
    """Our grounded actions simplified as unified-planning's grounder simplifies them.

    Its static fluents (predicates in no effect: ``dom.effect_free``) take their value in the
    problem's initial state — ``initial`` plus the geometric atoms, all true. An action with
    such a precondition false is dropped; true ones are removed. Conditions and effects are
    sorted, so the result compares with :func:`ground_with_up` as a set.
    """
    dom = dom or domain()
    out = []
    for a in actions:
        keep: list[Condition] = []
        possible = True
        for c in a.preconditions:
            if c.fact.predicate in dom.effect_free:
                value = True if c.fact.predicate in dom.geometric else c.fact in initial
                if value != c.positive:
                    possible = False
                    break
            else:
                keep.append(c)
        if possible:
            out.append(normalised(GroundAction(a.name, a.args, tuple(keep), a.add, a.delete)))
    return sorted(out)


def normalised(action: GroundAction) -> GroundAction:
    """The action with its conditions and effects sorted and deduplicated (for comparisons)."""
    return GroundAction(
        action.name,
        action.args,
        tuple(sorted(set(action.preconditions))),
        tuple(sorted(set(action.add))),
        tuple(sorted(set(action.delete))),
    )
