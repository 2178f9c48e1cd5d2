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
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from pyshacl import validate as _pyshacl_validate
from rdflib import BNode, Graph, URIRef
from rdflib.namespace import RDF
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

    def __str__(self) -> str:
        where = local_name(self.focus) if isinstance(self.focus, URIRef) else "a blank node"
        prop = f" {local_name(self.path)}" if isinstance(self.path, URIRef) else ""
        return f"{where}{prop}: {self.message}"


def violations(graph: Graph, focus: Sequence[URIRef] | None = None) -> list[Violation]:
    """Validate ``graph`` against ``ontology/shapes.ttl``; the violations, sorted by text.

    ``focus`` restricts the check to those named nodes (pyshacl ignores blank-node focus nodes;
    nodes reached through ``sh:node`` from a focus node are still checked).
    """
    if focus is not None and not focus:
        return []
    conforms, report, _ = _pyshacl_validate(
        CachedQueryGraph.view(graph),
        shacl_graph=_shapes(),
        inference="none",
        inplace=True,
        focus_nodes=list(focus) if focus is not None else None,
        allow_warnings=True,
    )
    if conforms:
        return []
    return _collect(report)


def _collect(report: Graph) -> list[Violation]:
    found: dict[str, Violation] = {}
    for result in report.subjects(RDF.type, SH.ValidationResult):
        if report.value(result, SH.resultSeverity) != SH.Violation:
            continue
        message = report.value(result, SH.resultMessage)
        v = Violation(report.value(result, SH.focusNode), report.value(result, SH.resultPath), str(message))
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
