"""SHACL validation of the graph, reported as one readable line per violation.

The work is done by :mod:`care_kb.kb.fastshacl`: pyshacl with each SPARQL constraint parsed
once per process, and focus checks that reach nested blank nodes (poses, grasps, phases),
which pyshacl's own ``focus_nodes`` mode skips.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

from rdflib import Graph, URIRef

from care_kb.kb import fastshacl


class Validator:
    """Checks a data graph (ontology + ODB + world together) against ontology/shapes.ttl."""

    def validate(self, graph: Graph, focus: Sequence[URIRef] | None,
                 changed: Collection[URIRef] | None = None) -> list[str]:
        """Return the violations (empty when the graph conforms).

        With ``focus`` only those nodes (and the value nodes they own) are checked: a
        transaction validates what it touched; with ``changed``, the predicates it changed,
        only the constraints that read one of them (``fastshacl.violations``).
        """
        if focus is not None and not focus:
            return []
        return fastshacl.describe(fastshacl.violations(graph, focus, changed))

    def prepare(self) -> None:
        """Pay now for what checking a change needs (``fastshacl.prepare_change_checks``)."""
        fastshacl.prepare_change_checks()
