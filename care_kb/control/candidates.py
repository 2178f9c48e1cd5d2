"""The controller's ranked candidates, recomputed only when they can differ.

Ranking every feasible action on every control step costs 0.5–0.9 ms while a bottle is held:
the query evaluates the IK-based pour reachability (its targets rebuilt from the poses) and the
desk's distance point is an ROI projection. Yet what it returns is a function of two things
only:

* the KB's state — the graph's edges, the geometric preconditions (functions of the KB by the
  :class:`~care_kb.inference.GeometricRegistry` contract) and the distance points all follow
  from it; every committed change bumps the engine's ``live.events`` counter;
* the reference point — the held object's frame *as the KB has it* (so it too moves only with
  a KB change), else the end effector, which moves on nearly every step.

So the cache answers again, exactly, while both are unchanged: while something is held the
ranking is recomputed once per KB change (the simulator's read-back, every 0.1 s); with the
hand free on every step that moves the hand — but only the distances: the feasible set itself
is a function of the KB alone and is queried again only after a KB change. The engine's own
``feasible`` stays uncached: it promises one fresh geometric evaluation per query.
"""

from __future__ import annotations

import numpy as np

from care_kb.inference import Candidate, IntentionEngine
from care_kb.symbolic import GroundAction


class CandidateCache:
    """``candidates(ee)``: :meth:`IntentionEngine.candidates` remembered for the last
    (KB change count, reference point). Invalidated by any KB change the engine follows."""

    def __init__(self, engine: IntentionEngine) -> None:
        self.engine = engine
        self._key: tuple[int, bytes] | None = None
        self._ranked: list[Candidate] = []
        self._feasible_at: int | None = None  # the KB change count the feasible set is for
        self._feasible: list[GroundAction] = []

    def candidates(self, ee: np.ndarray) -> list[Candidate]:
        engine = self.engine
        if not engine.live.subscribed:  # a graph that does not follow the KB: nothing to key on
            return engine.candidates(ee=ee)
        events = engine.live.events
        reference = engine.reference_point(ee)
        key = (events, reference.tobytes())
        if key != self._key:
            if events != self._feasible_at:
                self._feasible = engine.feasible()
                self._feasible_at = events
            self._ranked = engine.rank(self._feasible, reference)
            self._key = key
        return list(self._ranked)

    def clear(self) -> None:
        self._key = self._feasible_at = None
