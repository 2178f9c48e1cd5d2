"""Object-class files: check a Turtle class file against the ODB and the shapes, install it.

Accepted files are kept in ``$CARE_KB_HOME/classes/`` (see :mod:`care_kb.kb.loading`).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rdflib import OWL, RDF, RDFS, Graph, URIRef

from care_kb import paths
from care_kb.errors import UserError, ValidationError
from care_kb.kb import fastshacl, loading
from care_kb.kb.namespaces import CARE, WORLD, local_name
from care_kb.kb.objects import ObjectAccess
from care_kb.kb.placement import short


# ------------------------------------------------------------------------ class files
@dataclass
class ClassFile:
    """A checked class file: its graph, the classes it adds, and where it would be kept."""

    source: Path
    text: str
    graph: Graph
    classes: list[URIRef] = field(default_factory=list)

    @property
    def target(self) -> Path:
        return loading.user_classes_dir() / self.source.name


def domain_actions() -> set[str]:
    """The action names of ``domains/pddl/care.pddl`` (read textually: cheap, no planner)."""
    text = paths.pddl_domain().read_text(encoding="utf-8")
    return {m.lower() for m in re.findall(r"\(:action\s+([^\s()]+)", text)}


def known_functions(graph: Graph) -> set[tuple[Any, str]]:
    """``(constraint type, function name)`` pairs the ODB's constraints already use."""
    out = set()
    for c in set(graph.subjects(CARE.function, None)):
        out.add((graph.value(c, CARE.constraintType), str(graph.value(c, CARE.function))))
    return out


def static_base(exclude: Path | None = None) -> Graph:
    """The ontology, the ODB and the user classes, parsed afresh (without ``exclude``)."""
    graph = Graph()
    for path in loading.static_files():
        if exclude is None or path.resolve() != exclude.resolve():
            loading.parse_turtle(path, graph)
    return graph


def check_class_file(
    path: Path,
    *,
    replace: bool = False,
    functions: Iterable[tuple[Any, str]] = (),
) -> ClassFile:
    """Parse and check a class file against the ontology and ODB; raise a clear error if bad.

    A class file may only *add*: new classes under known ones (care:Object or care:Content
    descendants), their activities reusing constraint functions the ODB already uses (or that
    ``functions`` lists as ``(care:Geometric, "name")`` pairs) and actions of the PDDL domain;
    it may not change existing classes, declare PDDL types, or hold world instances. Then the
    SHACL shapes check the ontology, the ODB and the file together (the whole graph, so that
    nothing the file adds escapes), and the violations on the file's nodes are listed.
    ``replace`` allows replacing an installed class file of the same name.
    """
    path = Path(path)
    graph = loading.parse_turtle(path, limit=True)
    text = path.read_text(encoding="utf-8")
    target = loading.user_classes_dir() / path.name
    if target.exists() and not replace:
        raise UserError(
            f"a class file {path.name} is already installed ({target}); pass --replace to replace it"
        )
    base = static_base(exclude=target if target.exists() else None)
    access = ObjectAccess(base)
    problems: list[str] = []
    existing = {s for s in base.subjects() if isinstance(s, URIRef)}
    new_classes = sorted({s for s in graph.subjects(RDFS.subClassOf, None) if isinstance(s, URIRef)})
    if not new_classes:
        problems.append("it defines no class (expected e.g. `care:Mug rdfs:subClassOf care:Cup`)")
    for s in sorted({s for s in graph.subjects() if isinstance(s, URIRef)}):
        if str(s).startswith(str(WORLD)):
            problems.append(
                f"{short(s)} is a world instance: class files hold classes "
                "(add instances with `care-kb objects add`)"
            )
        elif s in existing:
            problems.append(
                f"{short(s)} already exists: a class file may only add new classes, not change existing ones"
            )
    known = set(access.known_classes())
    for cls in new_classes:
        for parent in graph.objects(cls, RDFS.subClassOf):
            if parent not in known and parent not in new_classes:
                problems.append(
                    f"{short(cls)} rdfs:subClassOf {short(parent)}: unknown parent class; expected one of: "
                    + ", ".join(sorted(local_name(c) for c in known))
                )
    for typed in graph.subjects(CARE.pddlType, None):
        problems.append(
            f"{short(typed)} declares care:pddlType: only the shipped ontology mirrors PDDL types "
            "(a new class plans as its nearest ancestor's type)"
        )
    allowed = known_functions(base) | set(functions)
    allowed_names = sorted({n for _, n in allowed})
    for c in set(graph.subjects(CARE.function, None)):
        kind, fname = graph.value(c, CARE.constraintType), str(graph.value(c, CARE.function))
        if (kind, fname) not in allowed:
            kinds = sorted({n for k, n in allowed if k == kind})
            problems.append(
                f"constraint function {fname!r} ({short(kind)}) is not a known function; "
                f"expected one of: {', '.join(kinds or allowed_names)}"
            )
    actions = domain_actions()
    for _, _, action in graph.triples((None, CARE.action, None)):
        if str(action).lower() not in actions:
            problems.append(
                f"care:action {str(action)!r} is not an action of the PDDL domain "
                f"({', '.join(sorted(actions))})"
            )
    if problems:
        raise ValidationError(f"{path} was rejected; nothing was installed:", sorted(set(problems)))
    for triple in graph:
        base.add(triple)
    mine = fastshacl.nodes_of(graph)
    whole_world = fastshacl.target_nodes()  # e.g. "one manipulator": no world here to check
    found = [v for v in fastshacl.violations(base) if v.focus in mine and v.focus not in whole_world]
    if found:
        raise ValidationError(
            f"{path} violates the shapes; nothing was installed:", fastshacl.describe(found)
        )
    return ClassFile(path, text, graph, new_classes)


def install_class_file(checked: ClassFile) -> Path:
    """Copy a checked class file into the user classes directory (atomically) and reload."""
    target = checked.target
    loading.write_atomically(target, checked.text)
    loading.reset_static()
    return target


def class_sources() -> Mapping[URIRef, Path]:
    """Where each class is defined: its user class file, else the ODB file stating its
    attributes, else the ontology file declaring it."""
    declared: dict[URIRef, Path] = {}
    described: dict[URIRef, Path] = {}
    user: dict[URIRef, Path] = {}
    user_dir = loading.user_classes_dir().resolve()
    bookkeeping = {RDF.type, RDFS.subClassOf, RDFS.label, RDFS.comment, CARE.pddlType}
    for path in loading.static_files():
        graph = loading.parse_turtle(path)
        classes = set(graph.subjects(RDFS.subClassOf, None)) | set(graph.subjects(RDF.type, OWL.Class))
        for s in {s for s in graph.subjects() if isinstance(s, URIRef)}:
            if path.resolve().parent == user_dir and s in classes:
                user.setdefault(s, path)
            elif s in classes:
                declared.setdefault(s, path)
            if any(p not in bookkeeping for p in graph.predicates(s, None)):
                described.setdefault(s, path)
    return {**declared, **{k: v for k, v in described.items() if k in declared}, **user}

