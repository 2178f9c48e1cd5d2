"""The knowledge base layer: ontology, object database and world state in one RDF graph."""

from care_kb.kb.events import Change
from care_kb.kb.knowledge_base import KnowledgeBase
from care_kb.kb.namespaces import CARE, PREFIXES, WORLD

__all__ = ["CARE", "PREFIXES", "WORLD", "Change", "KnowledgeBase"]
