"""Change events: what one committed transaction added and removed."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

Triple = tuple[Any, Any, Any]


@dataclass(frozen=True)
class Change:
    """The net effect of one committed transaction (a triple added then removed is in neither)."""

    added: frozenset[Triple] = field(default_factory=frozenset)
    removed: frozenset[Triple] = field(default_factory=frozenset)

    def __bool__(self) -> bool:
        return bool(self.added or self.removed)

    @property
    def subjects(self) -> set[Any]:
        return {t[0] for t in self.added} | {t[0] for t in self.removed}

    @staticmethod
    def from_log(log: list[tuple[bool, Triple]]) -> Change:
        """Net change of an ordered add/remove log."""
        state: dict[Triple, bool] = {}  # triple -> net added (True) or removed (False)
        for added, triple in log:
            if triple in state and state[triple] != added:
                del state[triple]  # added then removed, or removed then re-added
            else:
                state[triple] = added
        return Change(
            frozenset(t for t, a in state.items() if a),
            frozenset(t for t, a in state.items() if not a),
        )


Subscriber = Callable[[Change], None]
