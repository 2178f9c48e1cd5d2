"""An in-memory rdflib store that records exactly which triples a change adds and removes.

rdflib's own event dispatch is not reliable for this (``Memory.remove`` dispatches nothing,
``add`` dispatches even for triples already present), and SPARQL UPDATE reaches the store only
through ``add``/``remove``, so recording here captures every change, whatever made it.
"""

from __future__ import annotations

from typing import Any

from rdflib.plugins.stores.memory import Memory

Triple = tuple[Any, Any, Any]


class RecordingMemory(Memory):
    """A Memory store that, while recording, logs real additions and removals in order."""

    def __init__(self) -> None:
        super().__init__()
        self.log: list[tuple[bool, Triple]] | None = None  # (added?, triple)

    def add(self, triple: Any, context: Any, quoted: bool = False) -> None:
        if self.log is not None and not quoted and not self._has(triple):
            self.log.append((True, triple))
        super().add(triple, context, quoted)

    def remove(self, triple_pattern: Any, context: Any = None) -> None:
        if self.log is not None:
            for triple, _ in list(self.triples(triple_pattern, context=None)):
                self.log.append((False, triple))
        super().remove(triple_pattern, context)

    def _has(self, triple: Triple) -> bool:
        for _ in self.triples(triple, context=None):
            return True
        return False
