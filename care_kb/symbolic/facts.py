"""Between the KB's triples and PDDL facts, both ways.

How facts are stored (the ontology documents each property):

- a **binary** fluent is an object property between world IRIs: ``world:bottle care:on
  world:desk`` is ``(on bottle desk)``; it is false when the triple is absent;
- a **unary** fluent is a boolean datatype property: ``world:robot_arm care:free true`` is
  ``(free robot_arm)``; ``false`` and absence both mean false (closed world);
- the **static** ``accepts`` is class level: ``(accepts c l)`` holds when the nearest place in
  ``c``'s class chain (the instance first) that states any ``care:accepts`` names a class in
  ``l``'s class chain;
- **geometric** predicates are never stored: no fact, no triple.

Object names are the local names of ``https://care-kb.org/world#`` IRIs; an instance's PDDL
type is the ``care:pddlType`` of the nearest class of its class chain that has one (an
instance without one is not a PDDL object).

:func:`state` reads the whole state with prepared SPARQL (start-up);
:func:`facts_of_change` translates one committed :class:`~care_kb.kb.Change` by direct
lookups, without SPARQL (the hot path); :func:`apply_effects` writes a grounded action's
effects as one transaction.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Collection, Iterable
from dataclasses import dataclass
from typing import Any

from rdflib import RDF, RDFS, Literal, URIRef

from care_kb.kb import CARE, WORLD, Change, KnowledgeBase
from care_kb.symbolic.domain import Domain, domain
from care_kb.symbolic.types import Condition, Fact, GroundAction

Triple = tuple[Any, Any, Any]
_WORLD = str(WORLD)
_WORLD_LEN = len(_WORLD)

#: Evaluates a geometric fact (e.g. ``(pour-frame-reachable bottle cup)``) in the current world.
GeometricEvaluator = Callable[[Fact], bool]


@dataclass(frozen=True)
class _Vocabulary:
    """Property IRI <-> fluent predicate, built once from the domain and the ontology."""

    binary: dict[URIRef, str]
    unary: dict[URIRef, str]
    properties: dict[str, URIRef]
    container_class: URIRef
    content_class: URIRef
    class_types: dict[URIRef, str]  # ontology class -> PDDL type


@functools.lru_cache(maxsize=1)
def _vocabulary() -> _Vocabulary:
    dom = domain()
    binary: dict[URIRef, str] = {}
    unary: dict[URIRef, str] = {}
    for name in sorted(dom.fluent):
        prop = dom.predicate_properties.get(name)
        if prop is None:
            raise LookupError(f"PDDL predicate {name!r} has no care:pddlPredicate property")
        arity = dom.arity(name)
        if arity == 1:
            unary[prop] = name
        elif arity == 2:
            binary[prop] = name
        else:
            raise LookupError(f"PDDL predicate {name!r}: arity {arity} has no KB mapping")
    properties = {name: prop for prop, name in (*binary.items(), *unary.items())}
    return _Vocabulary(
        binary=binary,
        unary=unary,
        properties=properties,
        container_class=dom.type_classes["container"],
        content_class=dom.type_classes["content"],
        class_types={cls: t for t, cls in dom.type_classes.items() if t in dom.parents},
    )


def _name(node: Any) -> str | None:
    """The object name of a world IRI, else None."""
    if isinstance(node, URIRef):
        text = str(node)
        if text.startswith(_WORLD):
            return text[_WORLD_LEN:]
    return None


def _is_true(node: Any) -> bool:
    return isinstance(node, Literal) and node.value is True


# ------------------------------------------------------------------------------ objects
# Plain triple patterns: rdflib evaluates FILTERs slowly (~0.5 ms a row), so names, IRIs and
# truth values are checked in Python.
_Q_INSTANCES = "SELECT ?s ?c WHERE { ?s a ?c }"


def _rows(kb: KnowledgeBase, sparql: str, bindings: dict[str, Any]) -> Iterable[Any]:
    """The rows of a prepared SELECT (``kb.query`` prepares each text once)."""
    result: Any = kb.query(sparql, bindings)
    return iter(result)


def object_types(kb: KnowledgeBase) -> dict[str, str]:
    """Every PDDL object of the world: name -> PDDL type (sorted by name)."""
    classes: dict[str, list[URIRef]] = {}
    for row in _rows(kb, _Q_INSTANCES, {}):
        s, c = row[0], row[1]
        name = _name(s)
        if name is not None and isinstance(c, URIRef):
            classes.setdefault(name, []).append(c)
    out: dict[str, str] = {}
    for name in sorted(classes):
        pddl_type = _pddl_type(kb, classes[name])
        if pddl_type is not None:
            out[name] = pddl_type
    return out


def _pddl_type(kb: KnowledgeBase, classes: Iterable[URIRef]) -> str | None:
    """The PDDL type of an instance of ``classes``: its most specific class's nearest type."""
    class_types = _vocabulary().class_types
    chains = sorted((kb.class_chain(c) for c in classes), key=lambda ch: (-len(ch), str(ch[0])))
    for chain in chains:
        for cls in chain:
            t = class_types.get(cls)
            if t is not None:
                return t
    return None


def pddl_type(kb: KnowledgeBase, name: str) -> str | None:
    """The PDDL type of one instance (None when it is not a PDDL object)."""
    return _pddl_type(kb, (o for o in kb.graph.objects(WORLD[name], RDF.type) if isinstance(o, URIRef)))


# -------------------------------------------------------------------------------- state
_Q_FACTS = "SELECT ?s ?o WHERE { ?s ?p ?o }"


def state(kb: KnowledgeBase) -> frozenset[Fact]:
    """The world's current fluent and static facts (geometric predicates are never stored).

    Uses prepared SPARQL (``kb.query`` prepares each text once): meant for start-up and for
    checks, not for the control loop (use :func:`facts_of_change` there).
    """
    voc = _vocabulary()
    objects = object_types(kb)
    facts: set[Fact] = set()
    for prop, predicate in voc.binary.items():
        for row in _rows(kb, _Q_FACTS, {"p": prop}):
            s, o = _name(row[0]), _name(row[1])
            if s in objects and o in objects:
                facts.add(Fact(predicate, (s, o)))
    for prop, predicate in voc.unary.items():
        for row in _rows(kb, _Q_FACTS, {"p": prop}):
            s = _name(row[0])
            if s in objects and _is_true(row[1]):
                facts.add(Fact(predicate, (s,)))
    facts |= accepts_facts(kb, objects)
    return frozenset(facts)


def accepts_facts(kb: KnowledgeBase, objects: dict[str, str] | None = None) -> set[Fact]:
    """The static ``(accepts container content)`` facts of the world."""
    dom = domain()
    objects = object_types(kb) if objects is None else objects
    containers = [n for n, t in objects.items() if dom.is_subtype(t, "container")]
    contents = {
        n: set(kb.class_chain(kb.class_of(n))) for n, t in objects.items() if dom.is_subtype(t, "content")
    }
    facts: set[Fact] = set()
    for c in containers:
        accepted = set(kb.values(c, CARE.accepts))
        for content, chain in contents.items():
            if accepted & chain:
                facts.add(Fact("accepts", (c, content)))
    return facts


# --------------------------------------------------------------------- change -> facts
def facts_of_change(kb: KnowledgeBase, change: Change) -> tuple[set[Fact], set[Fact]]:
    """The facts a committed change added and removed — direct mapping, no SPARQL.

    A unary fact turned on (``free false`` removed, ``free true`` added) is one added fact;
    ``false`` triples alone change nothing. A change that touches types or ``care:accepts``
    (an object added or removed, a class's accepts overridden) also yields the ``accepts``
    facts it makes or breaks, computed from the graph before and after the change.
    Invariant: ``state(after) == (state(before) - removed) | added``.
    """
    voc = _vocabulary()
    added: set[Fact] = set()
    removed: set[Fact] = set()
    schema = False
    for triples, out in ((change.added, added), (change.removed, removed)):
        for s, p, o in triples:
            predicate = voc.binary.get(p)
            if predicate is not None:
                sn, on = _name(s), _name(o)
                if sn is not None and on is not None:
                    out.add(Fact(predicate, (sn, on)))
                continue
            predicate = voc.unary.get(p)
            if predicate is not None:
                sn = _name(s)
                if sn is not None and _is_true(o):
                    out.add(Fact(predicate, (sn,)))
                continue
            # a named node's type, not a blank pose node's (``[] a care:Pose``): only named
            # instances and classes take part in ``accepts``
            if (p == RDF.type and isinstance(s, URIRef)) or p == CARE.accepts or p == RDFS.subClassOf:
                schema = True
    if schema:
        before, after = _accepts_delta(kb, change)
        removed |= before - after
        added |= after - before
    # A fact both removed and added (e.g. two equal literals swapped) did not change.
    both = added & removed
    return added - both, removed - both


class _View:
    """The graph as it is now, or as it was before ``change`` (for the few schema changes)."""

    def __init__(self, kb: KnowledgeBase, change: Change, before: bool) -> None:
        self.graph = kb.graph
        self.plus: dict[tuple[Any, Any], set[Any]] = {}
        self.minus: dict[tuple[Any, Any], set[Any]] = {}
        if before:
            for s, p, o in change.removed:
                self.plus.setdefault((s, p), set()).add(o)
            for s, p, o in change.added:
                self.minus.setdefault((s, p), set()).add(o)
        self._chains: dict[URIRef, tuple[URIRef, ...]] = {}

    def objects(self, s: Any, p: Any) -> list[Any]:
        out = [o for o in self.graph.objects(s, p) if o not in self.minus.get((s, p), ())]
        out += [o for o in self.plus.get((s, p), ()) if o not in out]
        return out

    def chain(self, cls: URIRef) -> tuple[URIRef, ...]:
        cached = self._chains.get(cls)
        if cached is None:
            seen: list[URIRef] = []
            queue = [cls]
            while queue:
                c = queue.pop(0)
                if c not in seen:
                    seen.append(c)
                    queue.extend(o for o in self.objects(c, RDFS.subClassOf) if isinstance(o, URIRef))
            cached = self._chains[cls] = tuple(seen)
        return cached

    def class_chain(self, iri: URIRef) -> tuple[URIRef, ...]:
        """The instance's most specific class chain (as ``KnowledgeBase.class_of``)."""
        chains = [self.chain(c) for c in self.objects(iri, RDF.type) if isinstance(c, URIRef)]
        if not chains:
            return ()
        return max(chains, key=len)

    def accepted(self, iri: URIRef, chain: tuple[URIRef, ...]) -> set[Any]:
        for subject in (iri, *chain):
            found = self.objects(subject, CARE.accepts)
            if found:
                return set(found)
        return set()


def _accepts_delta(kb: KnowledgeBase, change: Change) -> tuple[set[Fact], set[Fact]]:
    """``accepts`` facts before and after ``change`` for what it can affect."""
    voc = _vocabulary()
    touched_instances: set[URIRef] = set()
    class_level = False
    for s, p, _ in (*change.added, *change.removed):
        if p in (RDF.type, CARE.accepts, RDFS.subClassOf):
            if _name(s) is not None:
                touched_instances.add(s)
            elif p != RDF.type:
                class_level = True  # a class's accepts or parents changed: every pair may change
    candidates: set[URIRef] = {
        s for s in kb.graph.subjects(RDF.type, None) if isinstance(s, URIRef) and _name(s) is not None
    }
    candidates |= {t[0] for t in change.removed if t[1] == RDF.type and _name(t[0]) is not None}
    results = []
    for before in (True, False):
        view = _View(kb, change, before)
        chains = {iri: view.class_chain(iri) for iri in candidates}
        containers = [i for i, ch in chains.items() if voc.container_class in ch]
        contents = [i for i, ch in chains.items() if voc.content_class in ch]
        facts: set[Fact] = set()
        for c in containers:
            pairs = (
                contents
                if class_level or c in touched_instances
                else [ct for ct in contents if ct in touched_instances]
            )
            if not pairs:
                continue
            accepted = view.accepted(c, chains[c])
            for ct in pairs:
                if accepted & set(chains[ct]):
                    facts.add(Fact("accepts", (str(_name(c)), str(_name(ct)))))
        results.append(facts)
    return results[0], results[1]


# --------------------------------------------------------------------- facts -> triples
def fact_triples(fact: Fact, value: bool = True) -> list[Triple]:
    """The triples that state ``fact`` with truth ``value``.

    Binary facts: ``[(s, p, o)]`` when true, ``[]`` when false (falsehood is absence).
    Unary facts: ``[(s, p, true)]`` or ``[(s, p, false)]``. Static and geometric facts are
    not stored per instance: ``ValueError``.
    """
    voc = _vocabulary()
    prop = voc.properties.get(fact.predicate)
    if prop is None:
        dom = domain()
        kind = (
            "geometric (never stored)"
            if fact.predicate in dom.geometric
            else "static (class level)"
            if fact.predicate in dom.static
            else "not a PDDL predicate"
        )
        raise ValueError(f"{fact}: {fact.predicate} is {kind}; it has no instance triples")
    if prop in voc.unary:
        (s,) = fact.args
        return [(WORLD[s], prop, Literal(bool(value)))]
    s, o = fact.args
    return [(WORLD[s], prop, WORLD[o])] if value else []


def observed_predicates(kb: KnowledgeBase) -> frozenset[str]:
    """The PDDL predicates whose properties the ontology marks ``care:observed``: the
    simulator's read-back derives them from the world (``on``, ``filled``, ``empty``)."""
    voc = _vocabulary()
    names = set()
    for prop in kb.graph.subjects(CARE.observed, Literal(True)):
        name = (voc.binary.get(prop) or voc.unary.get(prop)) if isinstance(prop, URIRef) else None
        if name is not None:
            names.add(name)
    return frozenset(names)


def effect_triples(action: GroundAction, skip: Collection[str] = ()) -> tuple[list[Triple], list[Triple]]:
    """The (to add, to remove) triples of an action's effects: deletes first, adds win;
    effects on the predicates in ``skip`` are left out."""
    to_add: dict[Triple, None] = {}
    to_remove: dict[Triple, None] = {}

    def put(fact: Fact, value: bool) -> None:
        if fact.predicate in skip:
            return
        for t in fact_triples(fact, not value):
            to_remove[t] = None
            to_add.pop(t, None)
        for t in fact_triples(fact, value):
            to_add[t] = None
            to_remove.pop(t, None)

    for fact in action.delete:
        put(fact, False)
    for fact in action.add:
        put(fact, True)
    return list(to_add), list(to_remove)


def apply_effects(kb: KnowledgeBase, action: GroundAction, skip_observed: bool = False,
                  skip: Collection[str] = ()) -> Change:
    """Write ``action``'s effects to the KB as one validated transaction; return the change.

    Deletes are applied before adds (PDDL semantics: an atom both deleted and added holds).
    A change that violates the shapes is rolled back and raises
    :class:`~care_kb.errors.ValidationError`; nothing is announced then. With
    ``skip_observed`` the effects on observed predicates (:func:`observed_predicates`) are
    not written: a simulated world shows them, and its read-back writes them (the caller
    runs both in one transaction); ``skip`` names further predicates to leave out.
    """
    skipped = set(skip) | (observed_predicates(kb) if skip_observed else set())
    to_add, to_remove = effect_triples(action, skipped)
    captured: list[Change] = []

    def capture(change: Change) -> None:
        captured.append(change)

    kb.subscribe(capture)
    try:
        with kb.transaction() as graph:
            for t in to_remove:
                graph.remove(t)
            for t in to_add:
                graph.add(t)
    finally:
        kb.unsubscribe(capture)
    return captured[0] if captured else Change()


# ------------------------------------------------------------------------ preconditions
def failing_preconditions(
    action: GroundAction,
    facts: Collection[Fact],
    geometric: GeometricEvaluator | None = None,
    dom: Domain | None = None,
) -> list[Condition]:
    """The preconditions of ``action`` that do not hold in ``facts``.

    Geometric preconditions are evaluated by ``geometric`` when given; without it they are
    treated as holding (as the planner does: optimistic).
    """
    dom = dom or domain()
    failing = []
    for cond in action.preconditions:
        if cond.fact.predicate in dom.geometric:
            if geometric is not None and geometric(cond.fact) != cond.positive:
                failing.append(cond)
        elif not cond.holds(facts):
            failing.append(cond)
    return failing
