"""SHACL validation without re-parsing SPARQL: full-graph checks in about a second, not ten.

pyshacl runs each ``sh:sparql`` constraint as a query *string* once per focus node
(``graph.query(text, initBindings={"this": node})``), and rdflib parses a string query with
pyparsing every time (~50-100 ms). The query text is the same for every focus node (pyshacl
binds ``$this`` through ``initBindings``), so a graph whose ``query`` parses each text once per
process gives the same results an order of magnitude faster: ``care-kb validate`` on the
pouring world drops from ~12 s to ~1.5 s. :class:`CachedQueryGraph` is such a graph, a view on
another graph's store (no copy).

The KB's transaction validator (:mod:`care_kb.kb.validation`), ``care-kb validate`` and
``care-kb classes add`` all call it. A transaction's check is narrowed twice: to the shapes of
the nodes it touched, and to the constraints of those shapes that read a predicate it changed
(:mod:`care_kb.kb.shape_reads`) — completing a pick went from ~50 ms to ~5 ms of pyshacl.
"""

from __future__ import annotations

import functools
from collections.abc import Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from pyshacl import validate as _pyshacl_validate
from rdflib import BNode, Graph, URIRef
from rdflib.namespace import RDF, RDFS
from rdflib.plugins.sparql import prepareQuery
from rdflib.query import Result

from care_kb.kb import loading, shape_reads
from care_kb.kb.namespaces import SH, local_name


@functools.lru_cache(maxsize=1)
def _shapes() -> Graph:
    return loading.shapes_graph()


_PREPARED: dict[tuple[str, tuple[tuple[str, str], ...]], Any] = {}


class CachedQueryGraph(Graph):
    """A view on another graph's store whose string SPARQL queries are parsed once per process."""

    @classmethod
    def view(cls, graph: Graph) -> CachedQueryGraph:
        return cls(store=graph.store, identifier=graph.identifier, namespace_manager=graph.namespace_manager)

    def query(
        self,
        query_object: Any,
        processor: Any = "sparql",
        result: Any = "sparql",
        initNs: Mapping[str, Any] | None = None,
        initBindings: Mapping[str, Any] | None = None,
        use_store_provided: bool = True,
        **kwargs: Any,
    ) -> Result:
        if isinstance(query_object, str) and processor == "sparql":
            ns = dict(initNs) if initNs is not None else dict(self.namespaces())
            key = (query_object, tuple(sorted((k, str(v)) for k, v in ns.items())))
            prepared = _PREPARED.get(key)
            if prepared is None:
                prepared = _PREPARED[key] = prepareQuery(query_object, initNs=ns)
            query_object = prepared
        return super().query(
            query_object, processor, result, initNs, initBindings, use_store_provided, **kwargs
        )


@dataclass(frozen=True)
class Violation:
    """One SHACL violation: the focus node, the property path (if any) and a readable line."""

    focus: Any
    path: Any
    message: str
    where: str = ""

    def __str__(self) -> str:
        where = self.where or (local_name(self.focus) if isinstance(self.focus, URIRef) else "a blank node")
        prop = f" {local_name(self.path)}" if isinstance(self.path, URIRef) else ""
        return f"{where}{prop}: {self.message}"


def violations(graph: Graph, focus: Sequence[URIRef] | None = None,
               changed: Collection[URIRef] | None = None) -> list[Violation]:
    """Validate ``graph`` against ``ontology/shapes.ttl``; the violations, sorted by text.

    ``focus`` restricts the check to the shapes that target those named nodes, *and* everything
    those shapes reach through ``sh:node`` (poses, grasps, phases: blank nodes). pyshacl's own
    ``focus_nodes`` option silently skips such nested blank nodes (its focus filter applies at
    every depth and keeps IRIs only; its ``use_shapes`` mode drops the nested shapes), so a
    world pose without ``care:z`` would pass. Here the shapes graph is rewritten instead: every
    shape's targets are replaced by ``sh:targetNode`` for the focus nodes it targets, and the
    whole (rewritten) graph is validated normally.

    ``changed``, the predicates of a change to a graph that conformed before it, further keeps
    only the constraints that read one of them (:mod:`care_kb.kb.shape_reads`): the others
    cannot have come to fail. A change of what shapes target (a type, a subclass axiom, a
    pose link…) is checked whole.
    """
    if focus is None:
        return _run(graph, _shapes())
    shapes = focus_shapes(graph, focus, changed)
    return [] if shapes is None else _run(graph, shapes)


def focus_shapes(graph: Graph, focus: Sequence[URIRef], changed: Collection[URIRef] | None = None
                 ) -> Graph | None:
    """The shapes graph that :func:`violations` runs for ``focus`` (and ``changed``): the
    shapes that target those nodes, retargeted to them by ``sh:targetNode``; None if none."""
    if not focus:
        return None
    targets = _shape_targets()
    targeting: dict[URIRef, list[URIRef]] = {}
    closure: dict[Any, set[Any]] = {}
    for node in dict.fromkeys(focus):
        classes: set[Any] = set()
        for cls in graph.objects(node, RDF.type):
            if cls not in closure:
                closure[cls] = set(graph.transitive_objects(cls, RDFS.subClassOf))
            classes |= closure[cls]
        for shape, tests in targets.items():
            if _targets(graph, node, classes, tests):
                targeting.setdefault(shape, []).append(node)
    if not targeting:
        return None
    if changed is not None and not set(changed) & _targeting_predicates():
        base = _pruned(frozenset(targeting), frozenset(changed))
    else:
        base = _untargeted()
    if base is None:
        return None
    shapes = _copy(base)
    for shape, nodes in targeting.items():
        for node in nodes:
            shapes.add((shape, SH.targetNode, node))
    return shapes


def prepare_change_checks() -> None:
    """Work out now what every constraint reads (each SPARQL constraint parsed once, ~40 ms
    apiece), so that the first change checked with ``changed`` does not pay for it: a control
    loop calls this at start-up."""
    shapes = _shapes()
    for shape in _shape_targets():
        for _, component in shape_reads.components(shapes, shape):
            _reads(component)
    _targeting_predicates()


@functools.cache
def _reads(component: Any) -> shape_reads.Reads:
    """What a constraint of the shapes graph reads (the shapes are fixed per process)."""
    return shape_reads.reads(_shapes(), component)


@functools.lru_cache(maxsize=1)
def _untargeted() -> Graph:
    """The shapes without their target declarations."""
    out = Graph()
    for triple in _shapes():
        if triple[1] not in shape_reads.TARGETS:
            out.add(triple)
    return out


@functools.lru_cache(maxsize=1)
def _targeting_predicates() -> frozenset[URIRef]:
    return shape_reads.targeting_predicates(_shapes())


@functools.lru_cache(maxsize=256)
def _pruned(shapes_in_use: frozenset[URIRef], changed: frozenset[URIRef]) -> Graph | None:
    """The constraints of ``shapes_in_use`` that read one of ``changed``, without targets;
    None when there are none."""
    shapes = _shapes()
    out = Graph()
    for shape in shapes_in_use:
        kept = [(link, c) for link, c in shape_reads.components(shapes, shape)
                if _reads_any(_reads(c), changed)]
        own = [t for t in shapes.triples((shape, None, None))
               if t[1] not in shape_reads.TARGETS and t[1] not in shape_reads.COMPONENTS]
        if not kept and all(t[1] in _ANNOTATIONS for t in own):
            continue  # nothing of this shape reads the change (node-level constraints stay)
        for triple in own:
            out.add(triple)
            for nested in shape_reads.subtree(shapes, triple[2]):
                out.add(nested)
        for link, c in kept:
            out.add((shape, link, c))
            for triple in shape_reads.subtree(shapes, c):
                out.add(triple)
    return out if len(out) else None


_ANNOTATIONS = frozenset({RDF.type, SH.message, SH.name, SH.description, SH.severity, SH.deactivated})


def _reads_any(reads: shape_reads.Reads, changed: frozenset[URIRef]) -> bool:
    return reads is None or not reads.isdisjoint(changed)


def _copy(shapes: Graph) -> Graph:
    out = Graph()
    for triple in shapes:
        out.add(triple)
    return out


def _run(graph: Graph, shapes: Graph) -> list[Violation]:
    conforms, report, _ = _pyshacl_validate(
        CachedQueryGraph.view(graph),
        shacl_graph=shapes,
        inference="none",
        inplace=True,
        allow_warnings=True,
    )
    if conforms:
        return []
    return _collect(report, graph)


@functools.lru_cache(maxsize=1)
def target_nodes() -> frozenset[Any]:
    """The nodes shapes name by ``sh:targetNode`` (``care:Manipulator``: one per world): a
    change of types, and loading a world, check them besides the nodes touched."""
    return frozenset(_shapes().objects(None, SH.targetNode))


@functools.lru_cache(maxsize=1)
def _shape_targets() -> dict[URIRef, tuple[tuple[URIRef, Any], ...]]:
    """Each node shape's target declarations: ``(sh:targetClass, care:Pose)`` …"""
    shapes = _shapes()
    kinds = (SH.targetClass, SH.targetNode, SH.targetSubjectsOf, SH.targetObjectsOf)
    out: dict[URIRef, tuple[tuple[URIRef, Any], ...]] = {}
    for shape in set(shapes.subjects(RDF.type, SH.NodeShape)):
        if isinstance(shape, URIRef):
            tests = tuple((k, v) for k in kinds for v in shapes.objects(shape, k))
            if tests:
                out[shape] = tests
    return out


_TARGET_NODE, _TARGET_SUBJECTS_OF = SH.targetNode, SH.targetSubjectsOf
_TARGET_OBJECTS_OF, _TARGET_CLASS = SH.targetObjectsOf, SH.targetClass
"""The target kinds, made once: ``SH.targetNode`` builds (and validates) a new URIRef at every
access — 369 of them for a completion's check beside the loop (three focus nodes), about half
of working out its shapes (docs/decisions.md, "The step's own work trimmed")."""


def _targets(graph: Graph, node: URIRef, classes: set[Any], tests: Iterable[tuple[URIRef, Any]]) -> bool:
    """Whether a shape with these target declarations targets ``node`` (of ``classes``)."""
    for kind, value in tests:
        if kind == _TARGET_NODE and node == value:
            return True
        if kind == _TARGET_SUBJECTS_OF and (node, value, None) in graph:
            return True
        if kind == _TARGET_OBJECTS_OF and (None, value, node) in graph:
            return True
        if kind == _TARGET_CLASS and value in classes:
            return True
    return False


def _owner(graph: Graph, node: Any, depth: int = 0) -> str:
    """A readable name for a node: an IRI's local name, a blank node by its owner's property."""
    if isinstance(node, URIRef):
        return local_name(node)
    if isinstance(node, BNode) and depth < 4:
        for s, p, _ in graph.triples((None, None, node)):
            return f"{_owner(graph, s, depth + 1)} {local_name(p) if isinstance(p, URIRef) else p}"
    return "a blank node"


def _collect(report: Graph, data: Graph) -> list[Violation]:
    """Violations as lines; a nested ``sh:node`` failure is reported by its details' messages."""
    nested = set(report.objects(None, SH.detail))
    found: dict[str, Violation] = {}

    def leaves(result: Any) -> Iterator[Any]:
        details = list(report.objects(result, SH.detail))
        if not details:
            yield result
        for d in details:
            yield from leaves(d)

    for result in report.subjects(RDF.type, SH.ValidationResult):
        if result in nested or report.value(result, SH.resultSeverity) != SH.Violation:
            continue
        node = report.value(result, SH.focusNode)
        path = report.value(result, SH.resultPath)
        for leaf in leaves(result):
            message = str(report.value(leaf, SH.resultMessage))
            where, leaf_path = _owner(data, node), path
            if leaf != result:  # a nested node: name it by where it hangs (``bowl pose``)
                if isinstance(path, URIRef):
                    where = f"{where} {local_name(path)}"
                leaf_path = report.value(leaf, SH.resultPath)
            v = Violation(node, leaf_path, message, where)
            found.setdefault(str(v), v)
    return [found[k] for k in sorted(found)]


def describe(found: Iterable[Violation]) -> list[str]:
    return [str(v) for v in found]


def nodes_of(graph: Graph) -> set[Any]:
    """Every subject and object node of ``graph`` that can be a focus node (IRIs, blank nodes)."""
    out: set[Any] = set()
    for s, _, o in graph:
        out.add(s)
        if isinstance(o, URIRef | BNode):
            out.add(o)
    return out
