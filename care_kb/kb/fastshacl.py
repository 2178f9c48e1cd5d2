"""SHACL validation without re-parsing SPARQL: full-graph checks in about a second, not ten.

pyshacl runs each ``sh:sparql`` constraint as a query *string* once per focus node
(``graph.query(text, initBindings={"this": node})``), and rdflib parses a string query with
pyparsing every time (~50-100 ms). The query text is the same for every focus node (pyshacl
binds ``$this`` through ``initBindings``), so a graph whose ``query`` parses each text once per
process gives the same results an order of magnitude faster: ``care-kb validate`` on the
pouring world drops from ~12 s to ~1.5 s. :class:`CachedQueryGraph` is such a graph, a view on
another graph's store (no copy).

The KB's own transaction validator (:mod:`care_kb.kb.validation`) can use it the same way;
until it does, this module is what ``care-kb validate`` and ``care-kb classes add`` call.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from pyshacl import validate as _pyshacl_validate
from rdflib import BNode, Graph, URIRef
from rdflib.namespace import RDF, RDFS
from rdflib.plugins.sparql import prepareQuery
from rdflib.query import Result

from care_kb.kb import loading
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


def violations(graph: Graph, focus: Sequence[URIRef] | None = None) -> list[Violation]:
    """Validate ``graph`` against ``ontology/shapes.ttl``; the violations, sorted by text.

    ``focus`` restricts the check to the shapes that target those named nodes, *and* everything
    those shapes reach through ``sh:node`` (poses, grasps, phases: blank nodes). pyshacl's own
    ``focus_nodes`` option silently skips such nested blank nodes (its focus filter applies at
    every depth and keeps IRIs only; its ``use_shapes`` mode drops the nested shapes), so a
    world pose without ``care:z`` would pass. Here the shapes graph is rewritten instead: every
    shape's targets are replaced by ``sh:targetNode`` for the focus nodes it targets, and the
    whole (rewritten) graph is validated normally.
    """
    if focus is None:
        return _run(graph, _shapes())
    if not focus:
        return []
    targets = _shape_targets()
    kinds = (SH.targetClass, SH.targetNode, SH.targetSubjectsOf, SH.targetObjectsOf)
    shapes = Graph()
    for triple in _shapes():
        if triple[1] not in kinds:
            shapes.add(triple)
    targeted = False
    closure: dict[Any, set[Any]] = {}
    for node in dict.fromkeys(focus):
        classes: set[Any] = set()
        for cls in graph.objects(node, RDF.type):
            if cls not in closure:
                closure[cls] = set(graph.transitive_objects(cls, RDFS.subClassOf))
            classes |= closure[cls]
        for shape, tests in targets.items():
            if _targets(graph, node, classes, tests):
                shapes.add((shape, SH.targetNode, node))
                targeted = True
    return _run(graph, shapes) if targeted else []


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


def _targets(graph: Graph, node: URIRef, classes: set[Any], tests: Iterable[tuple[URIRef, Any]]) -> bool:
    """Whether a shape with these target declarations targets ``node`` (of ``classes``)."""
    for kind, value in tests:
        if kind == SH.targetNode and node == value:
            return True
        if kind == SH.targetSubjectsOf and (node, value, None) in graph:
            return True
        if kind == SH.targetObjectsOf and (None, value, node) in graph:
            return True
        if kind == SH.targetClass and value in classes:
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
