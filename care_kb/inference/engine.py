"""Intention inference for one KB: the live graph, its query, geometric checks and ranking.

    engine = IntentionEngine(kb)                 # graph creation: grounding, state, roles
    engine.feasible()                            # [GroundAction, ...], sorted
    engine.candidates(ee=[0.5, 0.0, 0.9])        # [Candidate(action, distance), ...], nearest first
    engine.registry.use_frame_reachability(ik_reachability(kinematics))   # IK, one line
    posterior = engine.posterior()               # the command-history posterior over them

The engine follows the KB's change events (apply an action's effects, add or remove an
object, move the base: the graph follows). Close it (or use it as a context manager) to stop.
"""

from __future__ import annotations

from collections.abc import Iterable
from types import TracebackType

import numpy as np
import numpy.typing as npt

from care_kb.errors import UserError
from care_kb.inference.geometric import GeometricRegistry
from care_kb.inference.graph import IntentionGraph
from care_kb.inference.interaction import InteractionModel
from care_kb.inference.interaction_points import Interaction, read_interactions
from care_kb.inference.posterior import IntentionPosterior, PosteriorParams
from care_kb.inference.query import feasible
from care_kb.inference.ranking import Candidate, default_ee, rank
from care_kb.inference.sync import LiveGraph
from care_kb.kb import KnowledgeBase
from care_kb.symbolic.types import GroundAction

Array = npt.NDArray[np.float64]


class IntentionEngine:
    """Feasible actions and ranked candidates of a KB, kept in sync with it."""

    def __init__(
        self,
        kb: KnowledgeBase,
        *,
        reach: float | None = None,
        manipulator: str | None = None,
        registry: GeometricRegistry | None = None,
        subscribe: bool = True,
    ) -> None:
        self.kb = kb
        self.registry = registry if registry is not None else GeometricRegistry.default()
        self.live = LiveGraph(kb, reach=reach, manipulator=manipulator, subscribe=subscribe)
        self.registry.require(self.live.dom.geometric)
        self.live.listeners.append(self.registry.forget)
        self._check = self.registry.bind(kb)
        self._starts: dict[float, tuple[list[str], int]] = {}
        self._interactions: dict[str, Interaction] | None = None

    @property
    def graph(self) -> IntentionGraph:
        return self.live.graph

    @property
    def manipulator(self) -> str | None:
        return self.live.manipulator

    def close(self) -> None:
        self.live.close()

    def __enter__(self) -> IntentionEngine:
        return self

    def __exit__(
        self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # ---------------------------------------------------------------------- query
    def starts_within(self, radius: float) -> list[str]:
        """The covered objects within ``radius`` of the base (cached until the next change)."""
        cached = self._starts.get(radius)
        if cached is not None and cached[1] == self.live.events:
            return cached[0]
        base = self.live.base()
        starts = sorted(n for n in self.graph.objects if self.live.in_reach(n, base, radius))
        self._starts = {radius: (starts, self.live.events)}
        return starts

    def feasible(
        self, within: float | None = None, starts: Iterable[str] | None = None
    ) -> list[GroundAction]:
        """The feasible grounded actions, sorted.

        ``within``: search only from objects within that many metres of the manipulator's
        base (thesis 4.4.4). ``starts``: search only from these objects.
        """
        if within is not None:
            starts = self.starts_within(within)
        return feasible(self.graph, self._check, starts)

    # -------------------------------------------------------------------- ranking
    def reference_point(self, ee: npt.ArrayLike | None = None) -> Array:
        """What approaches the focus: the held object's frame, else ``ee``, else the
        stand-in end effector (:data:`~care_kb.inference.ranking.DEFAULT_EE_OFFSET`)."""
        held = self.live.holding()
        if held is not None:
            frame = self.live.points.frame(held)
            if frame is not None:
                return frame.copy()
        if ee is not None:
            q = np.asarray(ee, dtype=float)
            if q.shape == (4, 4):
                q = q[:3, 3]
            if q.shape != (3,) or not np.all(np.isfinite(q)):
                raise UserError(f"end-effector position: expected three finite numbers, got {ee!r}")
            return q
        if self.manipulator is None:
            raise UserError("the world has no manipulator: give the end-effector position")
        return default_ee(self.kb.pose(self.manipulator))

    def rank(self, actions: Iterable[GroundAction], ee: npt.ArrayLike | None = None) -> list[Candidate]:
        return rank(actions, self.live.points, self.live.roles, self.reference_point(ee))

    def candidates(self, ee: npt.ArrayLike | None = None, within: float | None = None) -> list[Candidate]:
        """The feasible actions ranked by the distance to their focus, nearest first."""
        return self.rank(self.feasible(within), ee)

    # ------------------------------------------------------------------ posterior
    @property
    def interactions(self) -> dict[str, Interaction]:
        """Each action's interaction points, read from the ODB at the first use (one query)."""
        if self._interactions is None:
            params = {name: schema.parameter_names for name, schema in self.live.dom.actions.items()}
            self._interactions = read_interactions(self.kb, params, self.live.roles)
        return self._interactions

    def posterior(self, params: PosteriorParams | None = None) -> IntentionPosterior:
        """A new command-history posterior over this engine's candidates (:mod:`.posterior`);
        it follows the KB's object edits with the engine."""
        model = InteractionModel(self.kb, self.live.points, self.interactions)
        posterior = IntentionPosterior(self.kb, model, params)
        self.live.listeners.append(posterior.forget)
        return posterior
