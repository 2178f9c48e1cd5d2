"""What a world may say: instances and their facts, never the ontology, the ODB or the shapes.

The world is whatever a world file or an update adds to the static graph (ontology, ODB, user
classes; ``docs/decisions.md`` "Guarded KB"). These rules hold for a world file when it loads
and for what ``care-kb update`` adds; each problem is one line naming the triple:

* a triple's subject is a world instance (``world:NAME``, a valid name) or a blank node (a
  pose, a list): a world does not change a class, a property or a shape (``care:Bowl
  care:radius -0.1`` is refused; a class is changed in its class file);
* no schema predicates (``rdfs:subClassOf``, ``rdfs:domain``, ``owl:…``, ``sh:…``): a world
  does not declare classes or shapes, not even on its own names;
* every instance has exactly one class, and it is an object or content class of the ODB (or
  the floor, or a spill: :data:`WORLD_STATE_CLASSES`): a
  class that is no longer defined (its class file removed) is named with its objects;
* numbers are finite, and pose coordinates within :data:`MAX_COORDINATE` metres.
"""

from __future__ import annotations

import math
import re
from collections.abc import Collection, Iterable, Mapping
from decimal import Decimal
from typing import Any

from rdflib import OWL, RDF, RDFS, XSD, BNode, Literal, URIRef
from rdflib.namespace import NamespaceManager

from care_kb.kb.namespaces import CARE, SH, WORLD, is_valid_name, local_name

Triple = tuple[Any, Any, Any]

#: The largest pose coordinate (m) a world may state: a room, not 1e300.
MAX_COORDINATE = 1000.0
_COORDINATES = frozenset({CARE.x, CARE.y, CARE.z})
WORLD_STATE_CLASSES = frozenset({CARE.Floor, CARE.Spill})
"""Classes of the world's state that are neither objects nor contents: the room's floor, and
liquid spilled onto a surface (the simulator's read-back records spills)."""
_SCHEMA = (str(RDFS), str(OWL), str(SH))
_ANNOTATIONS = frozenset({RDFS.label, RDFS.comment})
_PLAIN = frozenset({XSD.integer, XSD.decimal, XSD.boolean})
_NUMERIC = frozenset({XSD.integer, XSD.decimal, XSD.double, XSD.float, XSD.int, XSD.long})
_NUMBER = re.compile(r"[+-]?\d*\.?\d+|true|false")


def triple_text(triple: Triple, names: NamespaceManager | None = None) -> str:
    """A triple as Turtle-like text with short names: ``(care:Bowl care:radius -0.1)``."""
    def term(t: Any) -> str:
        if isinstance(t, BNode):
            return "[]"
        if isinstance(t, Literal) and t.datatype in _PLAIN and _NUMBER.fullmatch(str(t)):
            return str(t)  # as Turtle writes it: 0.5, true
        text = t.n3(names) if names is not None else t.n3()
        return text if len(text) <= 80 else text[:77] + "..."

    return "(" + " ".join(term(t) for t in triple) + ")"


def triple_problems(triples: Iterable[Triple], names: NamespaceManager | None = None) -> list[str]:
    """Problems of single triples: whose they are, schema predicates, numbers."""
    problems: list[str] = []
    valid: dict[Any, bool] = {}  # subject -> a world instance with a valid name (checked once)
    for triple in triples:
        s, p, o = triple
        ok = valid.get(s)
        if ok is None:
            ok = valid[s] = _subject_problem(s, names) is None
        if not ok:
            problems.append(f"{triple_text(triple, names)}: {_subject_problem(s, names)}")
            continue
        if p not in _ANNOTATIONS and str(p).startswith(_SCHEMA):
            problems.append(
                f"{triple_text(triple, names)}: a world may not state schema "
                f"({p.n3(names) if names else p.n3()}): classes, properties and shapes belong to "
                "the ontology and the object database"
            )
            continue
        if isinstance(o, Literal) and o.datatype in _NUMERIC:
            value = o.value
            if not isinstance(value, int | float | Decimal) or isinstance(value, bool):
                continue  # ill-typed: the shapes say what the property expects
            number = float(value)
            if not math.isfinite(number):
                problems.append(f"{triple_text(triple, names)}: {o} is not a finite number")
            elif p in _COORDINATES and abs(number) > MAX_COORDINATE:
                problems.append(
                    f"{triple_text(triple, names)}: a pose coordinate is at most "
                    f"{MAX_COORDINATE:g} m from the origin"
                )
    return problems


def _subject_problem(s: Any, names: NamespaceManager | None) -> str | None:
    """Why a world may not state facts about ``s`` (None: it may: a blank node, a world name)."""
    if not isinstance(s, URIRef):
        return None
    if not str(s).startswith(str(WORLD)):
        return (
            f"a world states facts about its own instances (world:NAME), not about "
            f"{s.n3(names) if names else s.n3()}: the ontology, the object database and the shapes "
            "are read-only to worlds and updates (change a class in its class file)"
        )
    if not is_valid_name(local_name(s)):
        return (
            f"{local_name(s)[:40]!r} is not a valid instance name (a letter or _, then letters, "
            "digits, _ or -, at most 64 characters)"
        )
    return None


def class_problems(
    types: Mapping[URIRef, Collection[Any]],
    known: Collection[URIRef],
    defined: Collection[Any],
    names: NamespaceManager | None = None,
) -> list[str]:
    """Each instance has one class, a known object or content class (``types``: its classes).

    ``defined``: every term of the static graph, to tell a class that is not there (named with
    the objects that use it) from a term that is there but is no object or content class.
    """
    problems: list[str] = []
    missing: dict[Any, list[str]] = {}
    for s, classes in sorted(types.items()):
        name = local_name(s)
        if not classes:
            problems.append(f"world:{name} has facts but no class (expected `world:{name} a care:CLASS`)")
        elif len(classes) > 1:
            listed = ", ".join(sorted(c.n3(names) if names else c.n3() for c in classes))
            problems.append(f"world:{name} has {len(classes)} classes ({listed}): an instance has one")
        for cls in classes:
            if cls in known or cls in WORLD_STATE_CLASSES:
                continue
            if cls in defined:
                problems.append(
                    f"(world:{name} a {cls.n3(names) if names else cls.n3()}): "
                    "not an object or content class of the object database"
                )
            else:
                missing.setdefault(cls, []).append(name)
    for cls, objects in sorted(missing.items()):
        problems.append(
            f"class {cls.n3(names) if names else cls.n3()} is not defined (was its class file removed?), "
            f"and the world has {len(objects)} object(s) of it: {', '.join(objects)}; install the class "
            "again (`care-kb classes add FILE.ttl`) or remove them from the world file"
        )
    return problems


def instance_types(triples: Iterable[Triple]) -> dict[URIRef, set[Any]]:
    """The classes of each world instance that is the subject of one of ``triples``."""
    out: dict[URIRef, set[Any]] = {}
    for s, p, o in triples:
        if isinstance(s, URIRef) and str(s).startswith(str(WORLD)):
            out.setdefault(s, set())
            if p == RDF.type:
                out[s].add(o)
    return out
