"""SHACL validation of the graph (pyshacl), reported as one readable line per violation."""

from __future__ import annotations

import functools
from collections.abc import Sequence

from pyshacl import validate
from rdflib import Graph, URIRef
from rdflib.namespace import RDF

from care_kb.kb import loading
from care_kb.kb.namespaces import SH, local_name


@functools.lru_cache(maxsize=1)
def _shapes() -> Graph:
    return loading.shapes_graph()


class Validator:
    """Checks a data graph (ontology + ODB + world together) against ontology/shapes.ttl."""

    def validate(self, graph: Graph, focus: Sequence[URIRef] | None) -> list[str]:
        """Return the violations (empty when the graph conforms).

        With ``focus`` only those nodes are checked: a transaction validates what it touched.
        """
        if focus is not None and not focus:
            return []
        conforms, report, _ = validate(
            graph,
            shacl_graph=_shapes(),
            inference="none",
            inplace=True,
            focus_nodes=list(focus) if focus is not None else None,
            allow_warnings=True,
        )
        if conforms:
            return []
        return describe(report)


def describe(report: Graph) -> list[str]:
    lines = []
    for result in report.subjects(RDF.type, SH.ValidationResult):
        if report.value(result, SH.resultSeverity) != SH.Violation:
            continue
        node = report.value(result, SH.focusNode)
        path = report.value(result, SH.resultPath)
        message = report.value(result, SH.resultMessage)
        where = local_name(node) if isinstance(node, URIRef) else "a blank node"
        prop = f" {local_name(path)}" if isinstance(path, URIRef) else ""
        lines.append(f"{where}{prop}: {message}")
    return sorted(set(lines))
