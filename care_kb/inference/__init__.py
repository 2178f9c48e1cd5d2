"""Intention inference (thesis 4.4): the precondition graph, kept in sync with the KB.

- :mod:`.graph` — :class:`IntentionGraph`: a node per object, a path per grounded action, an
  edge per precondition, edges in enabled / disabled tables keyed by condition (Snippet 4);
- :mod:`.query` — :func:`feasible`: depth-first search over enabled edges;
- :mod:`.geometric` — :class:`GeometricRegistry`: lazily evaluated geometric preconditions;
- :mod:`.sync` — :class:`LiveGraph`: follows the KB's change events and the manipulator's reach;
- :mod:`.points`, :mod:`.ranking` — distance points (Fig. 14) and :class:`Candidate` ranking;
- :mod:`.roles` — the ODB's subject / target / focus of each action;
- :mod:`.interaction`, :mod:`.posterior` — the command-history posterior over the candidates
  (maximum-entropy cost-to-go likelihood, exponential forgetting, ODB priors);
- :mod:`.engine` — :class:`IntentionEngine`, the facade the controller and the CLI use.

The layer imports only ``kb``, ``symbolic`` and ``geometry``.
"""

from care_kb.inference.engine import IntentionEngine
from care_kb.inference.geometric import (
    DEFAULT_REACH,
    HANDLE_REACHABLE,
    POUR_FRAME_REACHABLE,
    FrameReachability,
    GeometricFn,
    GeometricRegistry,
)
from care_kb.inference.graph import Edge, GraphStats, IntentionGraph
from care_kb.inference.interaction import InteractionModel
from care_kb.inference.interaction_points import Interaction
from care_kb.inference.motion import Motion
from care_kb.inference.points import DistancePoints
from care_kb.inference.posterior import (
    Belief,
    ForgettingPosterior,
    IntentionPosterior,
    PosteriorParams,
)
from care_kb.inference.query import feasible
from care_kb.inference.ranking import DEFAULT_EE_OFFSET, Candidate, rank
from care_kb.inference.roles import ActionRoles, read_roles
from care_kb.inference.sync import LiveGraph

__all__ = [
    "DEFAULT_EE_OFFSET",
    "DEFAULT_REACH",
    "HANDLE_REACHABLE",
    "POUR_FRAME_REACHABLE",
    "ActionRoles",
    "Belief",
    "Candidate",
    "DistancePoints",
    "Edge",
    "ForgettingPosterior",
    "FrameReachability",
    "GeometricFn",
    "GeometricRegistry",
    "GraphStats",
    "IntentionEngine",
    "IntentionGraph",
    "IntentionPosterior",
    "Interaction",
    "InteractionModel",
    "LiveGraph",
    "Motion",
    "PosteriorParams",
    "feasible",
    "rank",
    "read_roles",
]
