"""User SPARQL sees the world and nothing else: no files, no network, no named graphs.

``care-kb query`` and ``care-kb update`` run text a user (or whatever wrote their script) gave.
rdflib would happily ``LOAD <file:///…>`` into the world, fetch ``SERVICE <http://…>`` or
``FROM <http://…>``, and fail with a traceback on ``CLEAR ALL`` or a named graph. Two layers
keep it out:

* the parsed algebra is walked before anything runs (:func:`prepare_query`,
  :func:`prepare_update`): LOAD, SERVICE, FROM / FROM NAMED, GRAPH, WITH / USING, quads in a
  named graph and the graph-management forms (CLEAR, DROP, CREATE, ADD, MOVE, COPY) are
  refused with one line each — the KB is one graph, the world;
* rdflib's own switch ``SPARQL_LOAD_GRAPHS`` is off (FROM would not fetch even if it got
  through), and while user SPARQL runs (:func:`sealed`) a Python audit hook — the mechanism
  rdflib's security notes recommend — refuses opening URLs, sockets and any file outside the
  Python installation (where a lazy import may read code).
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import sys
from collections.abc import Iterator, Mapping
from typing import Any

import rdflib.plugins.sparql
from rdflib.plugins.sparql import prepareQuery, prepareUpdate
from rdflib.plugins.sparql.parserutils import CompValue
from rdflib.plugins.sparql.sparql import Query, Update

from care_kb.errors import UserError

rdflib.plugins.sparql.SPARQL_LOAD_GRAPHS = False  # FROM <iri> never fetches <iri>

_ONE_GRAPH = "the knowledge base is one graph (ontology, object database and world), with no named graphs"

#: algebra node name -> why it is refused
_REFUSED: Mapping[str, str] = {
    "Load": "LOAD reads a file or a URL into the world; add objects with `care-kb objects add` "
    "or INSERT DATA",
    "ServiceGraphPattern": "SERVICE sends a query over the network; only the world can be queried",
    "Graph": f"GRAPH patterns are not supported: {_ONE_GRAPH}",
    "Clear": "CLEAR would empty the ontology, the object database and the world; remove objects "
    "with `care-kb objects remove` or DELETE",
    "Drop": "DROP would delete the ontology, the object database and the world; remove objects "
    "with `care-kb objects remove` or DELETE",
    "Create": f"CREATE GRAPH is not supported: {_ONE_GRAPH}",
    "Add": f"ADD is not supported: {_ONE_GRAPH}",
    "Move": f"MOVE is not supported: {_ONE_GRAPH}",
    "Copy": f"COPY is not supported: {_ONE_GRAPH}",
}


def _keyword(name: str) -> str:
    return {"ServiceGraphPattern": "SERVICE", "Graph": "GRAPH"}.get(name, name.upper())


def prepare_query(text: str, init_ns: Mapping[str, Any]) -> Query:
    """Parse a user query and refuse what reaches outside the world (one clear line)."""
    try:
        query = prepareQuery(text, initNs=dict(init_ns))
    except Exception as exc:  # pyparsing's ParseException and friends
        raise UserError(f"SPARQL syntax error: {_one_line(exc)}") from exc
    if _field(query.algebra, "datasetClause"):
        raise UserError(
            "SPARQL FROM / FROM NAMED is refused: a query reads the world only (drop the FROM clause; "
            f"{_ONE_GRAPH})"
        )
    _refuse_in(query.algebra)
    return query


def prepare_update(text: str, init_ns: Mapping[str, Any]) -> Update:
    """Parse a user update and refuse what reaches outside the world or past the one graph."""
    try:
        update = prepareUpdate(text, initNs=dict(init_ns))
    except Exception as exc:
        raise UserError(f"SPARQL syntax error: {_one_line(exc)}") from exc
    for op in update.algebra:
        if op.name in _REFUSED:
            raise UserError(f"SPARQL {_keyword(op.name)} is refused: {_REFUSED[op.name]}")
        if _field(op, "withClause") is not None:
            raise UserError(f"SPARQL WITH <graph> is refused: {_ONE_GRAPH}")
        if _field(op, "using"):
            raise UserError(
                f"SPARQL USING / USING NAMED is refused: an update reads the world only; {_ONE_GRAPH}"
            )
        for part in (op, _field(op, "insert"), _field(op, "delete")):
            if isinstance(part, CompValue) and _field(part, "quads"):
                raise UserError(f"SPARQL INSERT / DELETE into a named graph is refused: {_ONE_GRAPH}")
        _refuse_in(_field(op, "where"))
    return update


def _field(node: CompValue, key: str) -> Any:
    """A field of an algebra node, None if absent (``CompValue.get`` answers the key itself)."""
    return dict.get(node, key)


def _refuse_in(node: Any) -> None:
    """Walk an algebra (sub)tree; raise for the first refused form met."""
    stack = [node]
    while stack:
        item = stack.pop()
        if isinstance(item, CompValue):
            if item.name in _REFUSED:
                raise UserError(f"SPARQL {_keyword(item.name)} is refused: {_REFUSED[item.name]}")
            stack.extend(item.values())
        elif isinstance(item, list | tuple):
            stack.extend(item)
        elif isinstance(item, dict):
            stack.extend(item.values())


# --------------------------------------------------------------------- the audit hook
_SEALED: contextvars.ContextVar[bool] = contextvars.ContextVar("care_kb_sparql_sealed", default=False)
_NETWORK_EVENTS = frozenset({"urllib.Request", "socket.connect", "socket.getaddrinfo", "socket.bind"})
_hooked = False


def _installation() -> tuple[str, ...]:
    """Where Python and the venv live: a lazy import or plugin lookup may read code and
    package metadata there while user SPARQL runs; nothing there is the user's."""
    return tuple(sorted({os.path.realpath(p) + os.sep for p in (sys.prefix, sys.base_prefix)}))


_INSTALLATION = _installation()


def _audit(event: str, args: tuple[Any, ...]) -> None:
    if not _SEALED.get():
        return
    if event in _NETWORK_EVENTS:
        raise PermissionError(f"user SPARQL may not reach the network ({event})")
    if event == "open" and args and isinstance(args[0], str | bytes):
        name = os.fsdecode(args[0])
        if not os.path.realpath(name).startswith(_INSTALLATION):
            raise PermissionError("user SPARQL may not open files")


@contextlib.contextmanager
def sealed() -> Iterator[None]:
    """Run user SPARQL with no file or network access: what tries is refused in one line."""
    global _hooked
    if not _hooked:
        sys.addaudithook(_audit)  # audit hooks cannot be removed; this one is off outside sealed()
        _hooked = True
    token = _SEALED.set(True)
    try:
        yield
    except PermissionError as exc:
        raise UserError(f"refused: {exc}") from None
    finally:
        _SEALED.reset(token)


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())
