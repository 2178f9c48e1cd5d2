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
import operator
from collections.abc import Callable, Collection, Iterable, Mapping
from typing import Any

from care_kb.kb import KnowledgeBase
from care_kb.symbolic.domain import ActionSchema, Domain, domain, is_variable
from care_kb.symbolic.facts import accepts_facts, object_types
from care_kb.symbolic.types import Condition, Fact, GroundAction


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
    interned = _Interned()
    out: dict[tuple[str, tuple[str, ...]], GroundAction] = {}
    for schema in dom:
        compiled = _compile(schema, dom)
        domains = [by_type.get(p.type, []) for p in schema.parameters]
        if only is None:
            for action in compiled.ground(domains, static_index, interned):
                out[(action.name, action.args)] = action
            continue
        # Once per parameter that one of the objects can fill: that parameter restricted to
        # them, the others free. The union is every instance involving one of them.
        for i, d in enumerate(domains):
            chosen = [o for o in d if o in only]
            if chosen:
                restricted = [*domains[:i], chosen, *domains[i + 1 :]]
                for action in compiled.ground(restricted, static_index, interned):
                    out[(action.name, action.args)] = action
    # (name, args) identifies an instance, and sorting by it is sorting by GroundAction's own
    # order, without comparing (and rebuilding tuples of) every field.
    return [out[key] for key in sorted(out)]


def fluent_free_parameters(schema: ActionSchema, dom: Domain | None = None) -> tuple[str, ...]:
    """The parameters no static precondition mentions: enumerated over their whole type."""
    dom = dom or domain()
    bound = {a for c in schema.preconditions if c.fact.predicate in dom.static for a in c.fact.args}
    return tuple(p.name for p in schema.parameters if p.var not in bound)


Spec = tuple[int, ...]  # argument slots: parameter indices, then the schema's constants


class _Interned:
    """Equal facts and conditions of different instances share one object (memory, hashing)."""

    def __init__(self) -> None:
        self.facts: dict[tuple[str, tuple[str, ...]], Fact] = {}
        self.conditions: dict[tuple[tuple[str, tuple[str, ...]], bool], Condition] = {}

    def fact(self, predicate: str, args: tuple[str, ...]) -> Fact:
        key = (predicate, args)
        fact = self.facts.get(key)
        if fact is None:
            fact = self.facts[key] = Fact(predicate, args)
        return fact


class _CompiledSchema:
    """An action template with its arguments resolved to slots, ready to instantiate fast."""

    def __init__(self, schema: ActionSchema, dom: Domain) -> None:
        self.name = schema.name
        self.arity = len(schema.parameters)
        templates = [c.fact for c in schema.preconditions] + list(schema.add) + list(schema.delete)
        self.constants = tuple(sorted({a for f in templates for a in f.args if not is_variable(a)}))
        slots = {p.var: i for i, p in enumerate(schema.parameters)}
        slots.update({c: self.arity + j for j, c in enumerate(self.constants)})

        def spec(f: Fact) -> Spec:
            return tuple(slots[a] for a in f.args)

        self.pre = [(c.fact.predicate, spec(c.fact), c.positive) for c in schema.preconditions]
        self.add = [(f.predicate, spec(f)) for f in schema.add]
        self.delete = [(f.predicate, spec(f)) for f in schema.delete]
        self.positive_static = [(p, sp) for p, sp, pos in self.pre if pos and p in dom.static]
        self.negative_static = [(p, sp) for p, sp, pos in self.pre if not pos and p in dom.static]
        # Pairs of templates that become the same atom under some bindings: an added and a
        # deleted one (conflicting effects), a positive and a negative precondition.
        self.clashes: list[tuple[Spec, Spec]] = [
            (a, d) for pa, a in self.add for pd, d in self.delete if pa == pd
        ] + [
            (a, b)
            for pa, a, pos_a in self.pre
            for pb, b, pos_b in self.pre
            if pa == pb and pos_a and not pos_b
        ]
        self.empty = not self.add and not self.delete
        self._pre_get = [(p, _getter(sp), pos) for p, sp, pos in self.pre]
        self._add_get = [(p, _getter(sp)) for p, sp in self.add]
        self._delete_get = [(p, _getter(sp)) for p, sp in self.delete]
        self._clash_get = [(_getter(x), _getter(y)) for x, y in self.clashes]

    def ground(
        self,
        domains: list[list[str]],
        static_index: Mapping[str, set[tuple[str, ...]]],
        interned: _Interned,
    ) -> Iterable[GroundAction]:
        if self.empty or any(not d for d in domains):
            return
        allowed = [set(d) for d in domains]
        constants = self.constants

        # 1. Join the positive static preconditions (the most selective: a few facts).
        bindings: list[list[str | None]] = [[None] * self.arity]
        for predicate, spec in self.positive_static:
            facts = static_index.get(predicate, set())
            extended: list[list[str | None]] = []
            for b in bindings:
                for args in facts:
                    nb = _unify(spec, args, b, allowed, constants, self.arity)
                    if nb is not None:
                        extended.append(nb)
            bindings = extended
            if not bindings:
                return

        # 2. The fluent-free parameters range over their whole type domain.
        for b in bindings:
            free = [i for i, v in enumerate(b) if v is None]
            for values in itertools.product(*(domains[i] for i in free)):
                full = list(b)
                for i, v in zip(free, values, strict=True):
                    full[i] = v
                slots = (*full, *constants) if constants else tuple(full)
                if any(
                    tuple([slots[i] for i in spec]) in static_index.get(predicate, ())
                    for predicate, spec in self.negative_static
                ):
                    continue
                if any(gx(slots) == gy(slots) for gx, gy in self._clash_get):
                    continue  # meaningless: see is_meaningful
                yield self._instantiate(slots, interned)

    def _instantiate(self, slots: tuple[Any, ...], interned: _Interned) -> GroundAction:
        facts, conditions = interned.facts, interned.conditions
        pre = []
        for p, get, pos in self._pre_get:
            key = (p, get(slots))
            f = facts.get(key)
            if f is None:
                f = facts[key] = Fact(*key)
            ckey = (key, pos)
            c = conditions.get(ckey)
            if c is None:
                c = conditions[ckey] = Condition(f, pos)
            pre.append(c)
        effects: list[list[Fact]] = [[], []]
        for out, getters in zip(effects, (self._add_get, self._delete_get), strict=True):
            for p, get in getters:
                key = (p, get(slots))
                f = facts.get(key)
                if f is None:
                    f = facts[key] = Fact(*key)
                out.append(f)
        return GroundAction(self.name, slots[: self.arity], tuple(pre), tuple(effects[0]), tuple(effects[1]))


def _getter(spec: Spec) -> Callable[[tuple[Any, ...]], tuple[str, ...]]:
    """A fast ``slots -> tuple(slots[i] for i in spec)``."""
    if not spec:
        return lambda slots: ()
    if len(spec) == 1:
        (i,) = spec
        return lambda slots: (slots[i],)
    return operator.itemgetter(*spec)


_COMPILED: dict[tuple[int, str], _CompiledSchema] = {}


def _compile(schema: ActionSchema, dom: Domain) -> _CompiledSchema:
    key = (id(dom), schema.name)
    compiled = _COMPILED.get(key)
    if compiled is None:
        compiled = _COMPILED[key] = _CompiledSchema(schema, dom)
    return compiled


def _unify(
    spec: Spec,
    args: tuple[str, ...],
    binding: list[str | None],
    allowed: list[set[str]],
    constants: tuple[str, ...],
    arity: int,
) -> list[str | None] | None:
    if len(spec) != len(args):
        return None
    out = binding
    for slot, value in zip(spec, args, strict=True):
        if slot >= arity:
            if constants[slot - arity] != value:
                return None
            continue
        current = out[slot]
        if current is None:
            if value not in allowed[slot]:
                return None
            if out is binding:
                out = list(binding)
            out[slot] = value
        elif current != value:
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
