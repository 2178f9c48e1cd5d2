"""The closest-object rule as a fair baseline: ties broken at random, seeded, not by name.

The controller ranks feasible candidates by the distance to their focus and breaks ties by the
action's text (``care_kb.inference.ranking``): in ``sponge_table`` wiping the table and putting
the sponge on it share a focus, so the rule always says "place" — right for every placing
trial, wrong for every wiping one, an artefact of the alphabet. The inference study scores the
rule that way (``closest``) and, beside it, with :class:`SeededTieBreak` (``closest_seeded``):
a per-trial random order over the actions, drawn from the trial's seed, decides among the
candidates tied for nearest. It is drawn once per trial and kept (a person's fixed but unknown
preference, not a coin flipped every step, which would flicker), so over trials each tied
action wins about as often, and a trial is reproducible from its seed.

Only the candidates a step report carries (``care_kb.control.controller.TOP_CANDIDATES``, 3)
can be chosen among; a tie of more than three would be cut by name before it gets here (none
of the study's scenes has one).
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from typing import Protocol

TIE = 1e-6
"""Candidates within this distance (m) of the nearest are tied with it."""


class Ranked(Protocol):
    @property
    def action(self) -> str: ...

    @property
    def distance(self) -> float: ...


class SeededTieBreak:
    """``choose(candidates)``: the nearest candidate's action, ties broken by a random order of
    the actions drawn from ``seed`` (the same seed, the same order; independent of names)."""

    def __init__(self, seed: int) -> None:
        self.seed = int(seed)
        self._priority: dict[str, float] = {}

    def priority(self, action: str) -> float:
        """The action's place in this trial's random order (lower wins): a number drawn from
        the seed and the action (``random.Random`` hashes a text seed with SHA-512, so it is
        the same in every process)."""
        value = self._priority.get(action)
        if value is None:
            value = self._priority[action] = random.Random(f"{self.seed}\x00{action}").random()
        return value

    def choose(self, candidates: Sequence[Ranked]) -> str:
        """The chosen action ("" when there is no candidate); ``candidates`` nearest first."""
        if not candidates:
            return ""
        nearest = min(c.distance for c in candidates)
        tied = [c.action for c in candidates if c.distance <= nearest + TIE]
        return min(tied, key=lambda a: (self.priority(a), a))
