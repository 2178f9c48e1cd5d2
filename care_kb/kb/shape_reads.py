"""What a SHACL shape reads: the predicates its constraints can look at, for checking a change.

A transaction is validated on the nodes it touched (:mod:`care_kb.kb.fastshacl`), and until
now on every shape of those nodes: completing a pick (``bottle care:on desk`` removed, ``bottle
care:bound robot_arm`` added, ``robot_arm care:free false``) re-checked the bottle's pose, its
quaternion's unit length in SPARQL, the desk's pose… — 50 ms, on a control step.

The graph conformed before the change (every validated transaction keeps it so, and a world is
checked when it is loaded). A constraint evaluated at a focus node can only come out
differently if a triple it reads changed; and every triple it reads has one of the predicates
it can read. So a change whose predicates none of a constraint's reads meet cannot make that
constraint fail, and only the others need checking. What a constraint reads:

* a property shape: the predicates of its ``sh:path`` (every IRI in the path expression), and
  what its value constraints read: ``sh:class`` the values' ``rdf:type`` and
  ``rdfs:subClassOf``, ``sh:node``/``sh:property``/``sh:or``/``sh:and``/``sh:xone``/``sh:not``
  what their shapes read; ``sh:datatype``, ``sh:in``, counts, ranges, ``sh:pattern`` read
  nothing more than the values;
* a SPARQL constraint: every IRI in its parsed query (a superset of its predicates); a triple
  pattern with a variable or negated predicate reads anything;
* anything this module does not know: anything.

Which nodes a shape *targets* is another matter: a change of ``rdf:type``, of a subclass axiom
or of a ``sh:targetSubjectsOf``/``sh:targetObjectsOf`` predicate can give a node new shapes, so
such a change is checked whole (:func:`targeting_predicates`).
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Iterator
from typing import Any

from rdflib import BNode, Graph, Literal, URIRef, Variable
from rdflib.namespace import RDF, RDFS
from rdflib.paths import NegatedPath, Path
from rdflib.plugins.sparql import prepareQuery

from care_kb.kb.namespaces import SH

Reads = frozenset[URIRef] | None
"""The predicates a constraint can read; None: any."""

TARGETS = (SH.targetClass, SH.targetNode, SH.targetSubjectsOf, SH.targetObjectsOf)
COMPONENTS = (SH.property, SH.sparql)
"""A node shape's links to the constraints this module prunes one by one."""

_VALUE_ONLY = frozenset({
    SH.path, SH.datatype, SH["in"], SH.minCount, SH.maxCount, SH.minExclusive, SH.maxExclusive,
    SH.minInclusive, SH.maxInclusive, SH.pattern, SH.flags, SH.minLength, SH.maxLength,
    SH.nodeKind, SH.hasValue, SH.message, SH.name, SH.description, SH.severity, SH.order,
    SH.group, SH.deactivated, SH.languageIn, SH.uniqueLang, RDF.type,
})
"""Property-shape predicates that read nothing beyond the values the path reaches."""
_SHAPE_LISTS = (SH["or"], SH["and"], SH.xone)
_SHAPE_REFS = (SH.node, SH["not"], SH.property, SH.qualifiedValueShape)
_CLASS_READS = frozenset({RDF.type, RDFS.subClassOf})


def targeting_predicates(shapes: Graph) -> frozenset[URIRef]:
    """Predicates whose change can change which nodes a shape targets."""
    out = {RDF.type, RDFS.subClassOf}
    for kind in (SH.targetSubjectsOf, SH.targetObjectsOf):
        out.update(o for o in shapes.objects(None, kind) if isinstance(o, URIRef))
    return frozenset(out)


def components(shapes: Graph, shape: Any) -> list[tuple[URIRef, Any]]:
    """A node shape's pruneable constraints: ``(sh:property | sh:sparql, node)``."""
    return [(link, c) for link in COMPONENTS for c in shapes.objects(shape, link)]


def reads(shapes: Graph, node: Any) -> Reads:
    """What the constraint or shape at ``node`` (in ``shapes``) can read; None: anything."""
    return _reads(shapes, node, frozenset())


def _union(parts: Iterable[Reads]) -> Reads:
    out: set[URIRef] = set()
    for part in parts:
        if part is None:
            return None
        out |= part
    return frozenset(out)


def _reads(shapes: Graph, node: Any, visiting: frozenset[Any]) -> Reads:
    if node in visiting:  # a recursive shape: its reads are being collected further up
        return frozenset()
    visiting = visiting | {node}
    if (node, SH.select, None) in shapes or (node, SH.ask, None) in shapes:
        return _sparql_reads(shapes, node)
    parts: list[Reads] = []
    for p, o in shapes.predicate_objects(node):
        if p == SH.path:
            parts.append(frozenset(_iris(shapes, o)))
        elif p == SH["class"]:
            parts.append(_CLASS_READS)
        elif p in _SHAPE_REFS or p == SH.sparql:
            parts.append(_reads(shapes, o, visiting))
        elif p in _SHAPE_LISTS:
            parts.extend(_reads(shapes, member, visiting) for member in _members(shapes, o))
        elif p in TARGETS or p in _VALUE_ONLY or p == SH.prefixes:
            continue
        else:
            return None  # a constraint this module does not know
    return _union(parts)


def _members(shapes: Graph, head: Any) -> Iterator[Any]:
    while head != RDF.nil and head is not None:
        yield shapes.value(head, RDF.first)
        head = shapes.value(head, RDF.rest)


def _iris(shapes: Graph, node: Any) -> Iterator[URIRef]:
    """Every IRI in a path expression: a predicate, or one in a sequence list or a
    ``sh:zeroOrMorePath``/``sh:inversePath``/``sh:alternativePath`` node."""
    if isinstance(node, URIRef) and node != RDF.nil:
        yield node
    elif isinstance(node, BNode):
        for o in shapes.objects(node, None):
            yield from _iris(shapes, o)


def _sparql_reads(shapes: Graph, node: Any) -> Reads:
    text = shapes.value(node, SH.select) or shapes.value(node, SH.ask)
    prefixes = {}
    for decl in shapes.objects(node, SH.prefixes):
        for d in shapes.objects(decl, SH.declare):
            prefix, namespace = shapes.value(d, SH.prefix), shapes.value(d, SH.namespace)
            if prefix is not None and namespace is not None:
                prefixes[str(prefix)] = str(namespace)
    return _query_reads(str(text), tuple(sorted(prefixes.items())))


@functools.lru_cache(maxsize=256)
def _query_reads(text: str, prefixes: tuple[tuple[str, str], ...]) -> Reads:
    try:
        algebra = prepareQuery(text, initNs=dict(prefixes)).algebra
    except Exception:  # a query this module cannot parse reads anything
        return None
    found: set[URIRef] = set()
    if not _walk(algebra, found, set()):
        return None
    return frozenset(found)


def _walk(value: Any, found: set[URIRef], seen: set[int]) -> bool:
    """Collect the IRIs of a query's algebra; False where a predicate may be anything."""
    if id(value) in seen:
        return True
    if isinstance(value, URIRef):
        found.add(value)
        return True
    if isinstance(value, Variable | BNode | Literal | str | int | float | bool) or value is None:
        return True
    seen.add(id(value))
    if isinstance(value, NegatedPath):
        return False
    if isinstance(value, Path):
        return all(_walk(v, found, seen) for v in vars(value).values())
    if isinstance(value, tuple) and len(value) == 3 and isinstance(value[1], Variable):
        return False  # a triple pattern with a variable predicate
    if isinstance(value, dict):
        return all(_walk(v, found, seen) for v in value.values())
    if isinstance(value, list | tuple | set | frozenset):
        return all(_walk(v, found, seen) for v in value)
    return False  # an algebra node this module does not know: it may read anything


def subtree(shapes: Graph, node: Any) -> Iterator[tuple[Any, Any, Any]]:
    """The triples of a constraint and everything it refers to (lists, nested shapes, prefix
    declarations), without any target declaration: a nested shape applies only where it is
    referenced."""
    stack, seen = [node], set()
    while stack:
        n = stack.pop()
        if n in seen:
            continue
        seen.add(n)
        for triple in shapes.triples((n, None, None)):
            if triple[1] in TARGETS:
                continue
            yield triple
            if isinstance(triple[2], BNode | URIRef) and (triple[2], None, None) in shapes:
                stack.append(triple[2])
