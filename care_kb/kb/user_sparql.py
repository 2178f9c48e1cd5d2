"""SPARQL a user typed: ``care-kb query`` and ``care-kb update``, held to the rules of a world.

A query or update from the command line is untrusted text. :mod:`care_kb.kb.sparql_guard`
keeps it inside the world (no LOAD, SERVICE, FROM, named graphs, files, network). An update is
then held to what ``care-kb objects add|remove`` would allow, inside its one transaction, so a
refusal rolls everything back and the world file is not written:

* first, what it adds follows :mod:`care_kb.kb.world_rules`: instances and their facts, no
  class, property or shape changes, known classes only, finite numbers; and an existing object
  keeps its class (``world:bowl a care:Desk`` is refused: remove it and add a new one);
* then the shapes (as every transaction), exactly one manipulator among them;
* last (the poses are valid now), no new geometric problem: an object ``on`` a support rests
  on it, objects do not collide (:func:`care_kb.kb.editing.geometry_problems`, as ``objects
  add`` checks).

Programs use :meth:`KnowledgeBase.update` directly: it is trusted (e.g. a class's prior set
in a test) and costs nothing of this.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

from rdflib import RDF, URIRef
from rdflib.query import Result

from care_kb.errors import UserError, ValidationError
from care_kb.kb import editing, sparql_guard, world_rules
from care_kb.kb.events import Change
from care_kb.kb.knowledge_base import KnowledgeBase
from care_kb.kb.namespaces import PREFIXES, WORLD


def run_query(kb: KnowledgeBase, text: str) -> Result:
    """A user's SELECT / ASK / CONSTRUCT / DESCRIBE on the whole graph, sealed off the outside."""
    prepared = sparql_guard.prepare_query(text, PREFIXES)
    with sparql_guard.sealed(), _one_line_errors("query"):
        result = kb.graph.query(prepared)
        if result.type == "SELECT":  # rdflib evaluates lazily: run it while sealed
            result.bindings = list(result.bindings)
        elif result.type in ("CONSTRUCT", "DESCRIBE") and result.graph is not None:
            len(result.graph)
    return result


@contextlib.contextmanager
def _one_line_errors(what: str) -> Iterator[None]:
    """rdflib's evaluation errors (a type error in a FILTER, an unsupported form) as one line."""
    try:
        yield
    except UserError:
        raise
    except Exception as exc:
        detail = " ".join(str(exc).split()) or type(exc).__name__
        tail = "; nothing was changed" if what == "update" else ""
        raise UserError(f"the SPARQL {what} failed: {detail[:300]}{tail}") from exc


def run_update(kb: KnowledgeBase, text: str) -> Change:
    """A user's SPARQL UPDATE as one transaction held to the rules above; what it changed."""
    prepared = sparql_guard.prepare_update(text, PREFIXES)
    names = kb.graph.namespace_manager
    before = _world_types(kb, None)
    geometry_before = set(editing.geometry_problems(kb))

    def rules(change: Change) -> None:
        problems = world_rules.triple_problems(sorted(change.added), names)
        touched = {
            s for s, _, _ in change.added | change.removed
            if isinstance(s, URIRef) and str(s).startswith(str(WORLD))
        }
        after = _world_types(kb, touched)
        for s, classes in sorted(after.items()):
            if s in before and before[s] and classes and classes != before[s]:
                was = ", ".join(sorted(c.n3(names) for c in before[s]))
                now = ", ".join(sorted(c.n3(names) for c in classes))
                problems.append(
                    f"an update does not change an object's class (world:{s[len(WORLD):]} a {was} → "
                    f"{now}): remove the object and add a new one"
                )
        problems += world_rules.class_problems(
            {s: c for s, c in after.items() if not before.get(s) or c != before[s]},
            set(kb.known_classes()), kb.static_terms(), names,
        )
        if problems:
            raise ValidationError("the update was refused; nothing was changed:", sorted(set(problems)))

    def check(change: Change) -> None:
        broken = sorted(set(editing.geometry_problems(kb)) - geometry_before)
        if broken:
            raise ValidationError(
                "the update breaks the world's geometry (as `care-kb objects add` would refuse); "
                "nothing was changed:",
                broken,
            )

    with sparql_guard.sealed(), _one_line_errors("update"):
        return kb.update(prepared, rules=rules, check=check)


def _world_types(kb: KnowledgeBase, subjects: set[URIRef] | None) -> dict[URIRef, set[Any]]:
    """The classes of world instances (``subjects``, or all): those that still have triples."""
    if subjects is None:
        subjects = {
            s for s in kb.graph.subjects(None, None)
            if isinstance(s, URIRef) and str(s).startswith(str(WORLD))
        }
    return {
        s: set(kb.graph.objects(s, RDF.type)) for s in subjects if (s, None, None) in kb.graph
    }
