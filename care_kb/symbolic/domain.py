"""The PDDL domain, parsed once per process with unified-planning, and its ontology mirror.

:func:`domain` returns a :class:`Domain`: the type hierarchy, the predicates with their
signatures, the action headers as *lifted templates* — :class:`~care_kb.symbolic.types.Fact`
and :class:`~care_kb.symbolic.types.Condition` values whose arguments are parameter names
with a leading ``?`` (``(on ?o ?s)``) — and the unified-planning problem the domain parses to
(no objects, no initial state), which :mod:`care_kb.symbolic.problem` clones.

Predicates fall in three kinds:

- **geometric** (``pour-frame-reachable``, ``handle-reachable``): marked ``care:geometric true``
  in the ontology, never stored in the KB, evaluated lazily by a registered function; checked
  here to be domain predicates that no action changes.
- **static** (``accepts``): stated at class level in the KB (``care:Cup care:accepts
  care:Water``) and in no action's effects, so a world change to an instance cannot change it.
  Only static facts and types prune grounding.
- **fluent**: everything else (``on``, ``bound``, ``free``, ``filled``, ``empty``, ``open``,
  ``opened``, ``clean``) — per-instance world facts. ``opened`` is in no action's effects
  (there is no uncap action), so unified-planning calls it static, but it is an instance fact
  that ``care-kb update`` may change (a bottle is uncapped): grounding keeps a pour from a
  closed bottle, whose ``opened`` edge is disabled.

unified-planning runs in its global environment (its grounder builds actions there whatever
the problem's environment is); loading the domain turns its credits stream off, so engines
print nothing on stdout (``--json`` output stays clean), and lets an object share its type's
name (the ``bottle`` of type ``bottle``).
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rdflib import OWL, RDF, RDFS, Literal, URIRef

from care_kb import paths
from care_kb.kb import CARE
from care_kb.kb import loading as kb_loading
from care_kb.symbolic.types import Condition, Fact, GroundAction

#: Predicates whose facts the KB states at class level (static; not in any action effect).
#: The ontology documents this in ``care:accepts``'s comment; there is no annotation for it.
CLASS_LEVEL_PREDICATES = frozenset({"accepts"})

ROOT_TYPE = "object"


class DomainError(Exception):
    """The shipped domain and ontology disagree (a packaging bug, not a user error)."""


@dataclass(frozen=True)
class Parameter:
    """A typed action parameter (``name`` without the ``?``)."""

    name: str
    type: str

    @property
    def var(self) -> str:
        return "?" + self.name

    def __str__(self) -> str:
        return f"?{self.name} - {self.type}"


@dataclass(frozen=True)
class ActionSchema:
    """A lifted action header: typed parameters, preconditions and effects as templates.

    Template arguments are ``?param`` names or object constants; preconditions and effects
    keep the domain file's order.
    """

    name: str
    parameters: tuple[Parameter, ...]
    preconditions: tuple[Condition, ...]
    add: tuple[Fact, ...]
    delete: tuple[Fact, ...]

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def parameter(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name.lstrip("?"):
                return p
        raise KeyError(name)

    def header(self) -> str:
        return "(" + " ".join((self.name, *(str(p) for p in self.parameters))) + ")"

    def ground(self, args: tuple[str, ...]) -> GroundAction:
        """The header with ``args`` bound to the parameters, in order (no type check)."""
        if len(args) != len(self.parameters):
            raise ValueError(f"{self.name} takes {len(self.parameters)} arguments, got {len(args)}")
        subs = {p.var: a for p, a in zip(self.parameters, args, strict=True)}
        return GroundAction(
            self.name,
            tuple(args),
            tuple(Condition(substitute(c.fact, subs), c.positive) for c in self.preconditions),
            tuple(substitute(f, subs) for f in self.add),
            tuple(substitute(f, subs) for f in self.delete),
        )


@dataclass(frozen=True)
class Domain:
    """The parsed domain: types, predicates, action templates and their ontology mirror."""

    path: Path
    problem: Any  # unified_planning.model.Problem with the domain only (cloned per problem)
    environment: Any  # unified-planning's (global) Environment
    #: type -> parent type (``object`` for the roots)
    parents: dict[str, str]
    #: predicate -> its typed parameters
    predicates: dict[str, tuple[Parameter, ...]]
    actions: dict[str, ActionSchema]
    geometric: frozenset[str]
    static: frozenset[str]
    #: predicates in no action's effects (unified-planning's "static fluents")
    effect_free: frozenset[str]
    #: PDDL type -> ontology class (``care:pddlType``), predicate -> property (``care:pddlPredicate``)
    type_classes: dict[str, URIRef]
    predicate_properties: dict[str, URIRef]

    # -------------------------------------------------------------------- types
    @property
    def types(self) -> tuple[str, ...]:
        return tuple(sorted(self.parents))

    def ancestors(self, pddl_type: str) -> tuple[str, ...]:
        """``pddl_type`` and its supertypes, nearest first, ending with ``object``."""
        chain = [pddl_type]
        while chain[-1] != ROOT_TYPE:
            chain.append(self.parents[chain[-1]])
        return tuple(chain)

    def is_subtype(self, pddl_type: str, ancestor: str) -> bool:
        return pddl_type in self.parents and ancestor in self.ancestors(pddl_type)

    def subtypes(self, pddl_type: str) -> frozenset[str]:
        """``pddl_type`` and every type below it."""
        return frozenset(t for t in (*self.parents, ROOT_TYPE) if self.is_subtype(t, pddl_type)) | {pddl_type}

    # --------------------------------------------------------------- predicates
    @property
    def fluent(self) -> frozenset[str]:
        """Predicates stored per instance in the KB (neither geometric nor static)."""
        return frozenset(self.predicates) - self.geometric - self.static

    def arity(self, predicate: str) -> int:
        return len(self.predicates[predicate])

    def action(self, name: str) -> ActionSchema:
        return self.actions[name]

    def __iter__(self) -> Iterator[ActionSchema]:
        return iter(self.actions.values())


@functools.lru_cache(maxsize=4)
def domain(path: Path | None = None) -> Domain:
    """Parse the domain (the shipped ``care.pddl`` by default) once per process."""
    from unified_planning.environment import get_environment
    from unified_planning.io import PDDLReader

    path = Path(path) if path is not None else paths.pddl_domain()
    env = get_environment()
    env.credits_stream = None
    env.error_used_name = False  # an object may share its type's name (`bottle - bottle`)
    up_problem = PDDLReader(environment=env).parse_problem(str(path), None)

    parents: dict[str, str] = {}
    for t in up_problem.user_types:
        father = t.father
        parents[t.name] = father.name if father is not None else ROOT_TYPE
    predicates = {
        f.name: tuple(Parameter(p.name, p.type.name) for p in f.signature) for f in up_problem.fluents
    }
    actions = {a.name: _schema(a) for a in up_problem.actions}
    in_effects = {f.predicate for a in actions.values() for f in (*a.add, *a.delete)}
    effect_free = frozenset(predicates) - in_effects

    type_classes, predicate_properties, geometric = _ontology_mirror()
    unknown = sorted(geometric - set(predicates))
    if unknown:
        raise DomainError(f"geometric predicates {unknown} of the ontology are not in {path}")
    changed = sorted((geometric | CLASS_LEVEL_PREDICATES) & in_effects)
    if changed:
        raise DomainError(f"predicates {changed} are never stored per instance but actions change them")
    static = CLASS_LEVEL_PREDICATES & frozenset(predicates)
    return Domain(
        path=path,
        problem=up_problem,
        environment=env,
        parents=parents,
        predicates=predicates,
        actions=actions,
        geometric=frozenset(geometric),
        static=static,
        effect_free=effect_free,
        type_classes=type_classes,
        predicate_properties=predicate_properties,
    )


def _ontology_mirror() -> tuple[dict[str, URIRef], dict[str, URIRef], set[str]]:
    """care:pddlType and care:pddlPredicate annotations, and the geometric predicates."""
    type_classes: dict[str, URIRef] = {}
    predicate_properties: dict[str, URIRef] = {}
    geometric_props: set[URIRef] = set()
    for s, p, o in kb_loading.static_graph():
        if not isinstance(s, URIRef):
            continue
        if p == CARE.pddlType:
            type_classes[str(o)] = s
        elif p == CARE.pddlPredicate:
            predicate_properties[str(o)] = s
        elif p == CARE.geometric and isinstance(o, Literal) and o.value is True:
            geometric_props.add(s)
    geometric = {name for name, prop in predicate_properties.items() if prop in geometric_props}
    return type_classes, predicate_properties, geometric


def ontology_property_kinds() -> dict[URIRef, str]:
    """``owl:ObjectProperty`` / ``owl:DatatypeProperty`` of the mirrored properties (for tests)."""
    kinds: dict[URIRef, str] = {}
    for s, p, o in kb_loading.static_graph():
        if p == RDF.type and o in (OWL.ObjectProperty, OWL.DatatypeProperty):
            kinds[s] = "object" if o == OWL.ObjectProperty else "datatype"
    return kinds


def ontology_superclasses() -> dict[URIRef, list[URIRef]]:
    """``rdfs:subClassOf`` of the static graph (for tests)."""
    supers: dict[URIRef, list[URIRef]] = {}
    for s, p, o in kb_loading.static_graph():
        if p == RDFS.subClassOf and isinstance(s, URIRef) and isinstance(o, URIRef):
            supers.setdefault(s, []).append(o)
    return supers


# ------------------------------------------------------------------ unified-planning -> templates
def _schema(action: Any) -> ActionSchema:
    parameters = tuple(Parameter(p.name, p.type.name) for p in action.parameters)
    preconditions: list[Condition] = []
    for node in action.preconditions:
        preconditions.extend(_conditions(node, action.name))
    add: list[Fact] = []
    delete: list[Fact] = []
    for effect in action.effects:
        if effect.is_conditional() or not effect.value.is_bool_constant():
            raise DomainError(f"action {action.name}: only STRIPS effects are supported, got {effect}")
        fact = _atom(effect.fluent, action.name)
        (add if effect.value.bool_constant_value() else delete).append(fact)
    return ActionSchema(action.name, parameters, tuple(preconditions), tuple(add), tuple(delete))


def _conditions(node: Any, where: str) -> list[Condition]:
    if node.is_and():
        out: list[Condition] = []
        for arg in node.args:
            out.extend(_conditions(arg, where))
        return out
    if node.is_not():
        return [Condition(_atom(node.arg(0), where), positive=False)]
    return [Condition(_atom(node, where), positive=True)]


def _atom(node: Any, where: str) -> Fact:
    if not node.is_fluent_exp():
        raise DomainError(f"action {where}: only conjunctions of literals are supported, got {node}")
    args = []
    for arg in node.args:
        if arg.is_parameter_exp():
            args.append("?" + arg.parameter().name)
        elif arg.is_object_exp():
            args.append(arg.object().name)
        else:
            raise DomainError(f"action {where}: unsupported argument {arg}")
    return Fact(node.fluent().name, tuple(args))


def is_variable(term: str) -> bool:
    return term.startswith("?")


def substitute(template: Fact, subs: dict[str, str]) -> Fact:
    """A template atom with its ``?parameters`` replaced (constants stay)."""
    return Fact(template.predicate, tuple(subs.get(a, a) for a in template.args))
