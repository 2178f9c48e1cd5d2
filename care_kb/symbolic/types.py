"""Ground atoms, conditions and grounded actions: the symbolic layer's plain values.

They are what the intention graph keys its edges by and what effects write back to the KB,
so they are immutable, hashable, ordered (sort grounded actions before comparing: grounders'
orders are not stable) and print as PDDL.
"""

from __future__ import annotations

from collections.abc import Container
from dataclasses import dataclass


@dataclass(frozen=True, order=True)
class Fact:
    """A ground atom, e.g. ``(on bottle desk)``."""

    predicate: str
    args: tuple[str, ...]

    def __str__(self) -> str:
        return "(" + " ".join((self.predicate, *self.args)) + ")"


@dataclass(frozen=True, order=True)
class Condition:
    """A grounded precondition with its polarity: ``(not (filled cup water))`` is negative."""

    fact: Fact
    positive: bool = True

    def holds(self, state: Container[Fact]) -> bool:
        return (self.fact in state) == self.positive

    def __str__(self) -> str:
        return str(self.fact) if self.positive else f"(not {self.fact})"


@dataclass(frozen=True, order=True)
class GroundAction:
    """A grounded action header: name, object arguments, preconditions, add and delete effects."""

    name: str
    args: tuple[str, ...]
    preconditions: tuple[Condition, ...] = ()
    add: tuple[Fact, ...] = ()
    delete: tuple[Fact, ...] = ()

    def __str__(self) -> str:
        return "(" + " ".join((self.name, *self.args)) + ")"

    @property
    def objects(self) -> frozenset[str]:
        return frozenset(self.args)
