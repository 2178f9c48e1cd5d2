"""Namespaces and name rules shared by every layer."""

from __future__ import annotations

import re

from rdflib import OWL, RDF, RDFS, XSD, Namespace, URIRef

CARE = Namespace("https://care-kb.org/ontology#")
WORLD = Namespace("https://care-kb.org/world#")
SH = Namespace("http://www.w3.org/ns/shacl#")

#: Prefixes pre-bound in every query and update (``care-kb query``, ``care-kb update``).
PREFIXES: dict[str, Namespace | URIRef] = {
    "care": CARE,
    "world": WORLD,
    "rdf": Namespace(str(RDF)),
    "rdfs": Namespace(str(RDFS)),
    "owl": Namespace(str(OWL)),
    "xsd": Namespace(str(XSD)),
    "sh": SH,
}

#: The longest instance name accepted (it is an IRI's local name and a PDDL object name).
MAX_NAME_LENGTH = 64

# ``\Z``, not ``$``: ``$`` also matches before a final newline, which would let ``"mug\n"`` in
_NAME = re.compile(rf"[A-Za-z_][A-Za-z0-9_-]{{0,{MAX_NAME_LENGTH - 1}}}\Z")


def is_valid_name(name: str) -> bool:
    """Instance names are also PDDL object names: a letter or _, then letters, digits, _ or -,
    at most :data:`MAX_NAME_LENGTH` characters, nothing after (no trailing newline)."""
    return bool(_NAME.match(name))


def instance_iri(name: str) -> URIRef:
    return WORLD[name]


def class_iri(name: str) -> URIRef:
    return CARE[name]


def local_name(iri: URIRef | str) -> str:
    text = str(iri)
    for sep in ("#", "/"):
        if sep in text:
            text = text.rsplit(sep, 1)[1]
    return text
