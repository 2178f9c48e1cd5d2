"""Arbitration: which candidate the assistance serves, and how strongly (policy blending).

Dragan & Srinivasa's policy blending (IJRR 2013) splits shared control into *prediction* (the
posterior, :mod:`care_kb.inference.posterior`) and *arbitration*: how much of the robot's
policy to blend into the user's, as a function of the confidence. Here:

* **Selection with hysteresis.** The assistance *selects* the posterior's top candidate once
  its probability reaches ``engage`` (default 0.6). It keeps it until another candidate
  reaches ``engage`` (the user now clearly heads elsewhere: the selection switches to it) or
  its own probability falls below ``release`` (default 0.2: the user turned away from it
  without a clear new goal; the selection is dropped). With ``engage > 0.5`` two candidates
  never both qualify, so between two cups the selection moves only when the posterior crosses
  from 0.4 to 0.6 for the other one — a band of 0.2 that noise does not cross back and forth
  (no flicker). A selected action that drops out of the feasible set is released at once (its
  probability is 0). A belief that only relaxes toward the prior (no new evidence) switches
  nothing: with up to four candidates the prior stays above ``release``.
* **Engagement.** The selected activity engages when its own first phase test passes (as the
  thesis's phase shifts say: within 30 cm of the bottle, 8 cm of a surface); until then the
  command passes through. None selected: no assistance.
* **Strength** (``α``, :meth:`Arbiter.strength`) rises linearly from ``min_strength`` at
  ``engage`` to 1 at ``full`` (default 0.9) and blends the activity's frame ``e''`` into the
  user's commanded frame ``e'``: position ``e' + α·(e'' − e')``, rotation ``α`` of the way along
  the geodesic from ``e'`` to ``e''`` (:func:`blend`). The blend applies only while the activity
  is in its **first phase** and has not changed the world: there the constraints steer toward
  the activity (turn the hand toward the grasp, keep the bottle upright, tilt toward the cup),
  and a half-confident steer is what the user should feel. From the second phase on — a virtual
  fixture on the line to the grasp, the rim kept over the cup — and once a skill has run or an
  autonomous segment begun, the constraints hold at full strength: half a fixture is no fixture,
  and a lift or a return upright must finish. End-effector constraints (bind, release) are
  discrete and never blended. **Letting go** of the held object waits for full confidence
  (``full``) while another use of it could engage right there (the sponge at the table: wipe
  it, or put it down; ``Engagement.may_let_go``): a release cannot be taken at half
  strength, a wrong one costs a new pick, and holding on a moment longer costs the user
  nothing — the history decides once the sponge moves along the table or presses on into it
  (the argument of Javdani et al.'s hindsight optimisation: act where the action is good under
  every goal the belief still holds).
* **Cancelling.** The user can always cancel by moving away: the activity's own phase shifts
  cancel it when the hand leaves the first phase's region (thesis 4.3), and, in the first phase,
  when the selection moves off it (another candidate reached ``engage``, or it fell below
  ``release``) — the runner is dropped and the command passes through again.

The arbiter is pure state over beliefs: no geometry, no KB.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from care_kb.errors import UserError
from care_kb.geometry import rodrigues, rotation_vector
from care_kb.inference.posterior import Belief, key_of
from care_kb.symbolic import GroundAction

Array = np.ndarray


@dataclass(frozen=True)
class ArbitrationParams:
    """Thresholds on the selected candidate's probability, and the blend's range."""

    engage: float = 0.6
    release: float = 0.2
    full: float = 0.9
    min_strength: float = 0.5

    def __post_init__(self) -> None:
        values = (self.engage, self.release, self.full, self.min_strength)
        if not all(math.isfinite(v) for v in values):
            raise UserError(f"arbitration: thresholds must be finite numbers, got {values}")
        if not (0.0 < self.release < self.engage <= self.full <= 1.0):
            raise UserError("arbitration: expected 0 < release < engage <= full <= 1, got "
                            f"release={self.release}, engage={self.engage}, full={self.full}")
        if self.engage < 0.5:
            raise UserError(f"arbitration: engage must be >= 0.5 (two candidates cannot both pass), "
                            f"got {self.engage}")
        if not (0.0 <= self.min_strength <= 1.0):
            raise UserError(f"arbitration: min_strength must be within 0..1, got {self.min_strength}")


class Arbiter:
    """The selection with hysteresis, step by step over the posterior's beliefs."""

    def __init__(self, params: ArbitrationParams | None = None) -> None:
        self.params = params or ArbitrationParams()
        self.selected: GroundAction | None = None

    def reset(self) -> None:
        self.selected = None

    def probability(self, belief: Belief) -> float:
        return belief.probability(self.selected)

    def update(self, belief: Belief) -> GroundAction | None:
        """The selected candidate after this step's belief (None: no assistance)."""
        p = self.params
        if self.selected is not None and belief.probability(self.selected) < p.release:
            self.selected = None
        top = belief.top
        if top is not None and belief.top_probability >= p.engage:
            self.selected = top
        return self.selected

    def keep(self, action: GroundAction) -> None:
        """An engaged activity stays selected whatever the belief (it is past its first phase)."""
        if self.selected is None or key_of(self.selected) != key_of(action):
            self.selected = action

    def strength(self, probability: float) -> float:
        """``α``: ``min_strength`` at ``engage``, rising linearly to 1 at ``full``."""
        p = self.params
        if probability >= p.full:
            return 1.0
        if probability <= p.engage:
            return p.min_strength
        return p.min_strength + (1.0 - p.min_strength) * (probability - p.engage) / (p.full - p.engage)


def blend(commanded: Array, constrained: Array, alpha: float) -> Array:
    """``α`` of the way from the user's frame to the activity's: position on the straight line,
    rotation on the geodesic (``R = exp(α·log(R''·R'ᵀ))·R'``)."""
    if alpha >= 1.0:
        return np.array(constrained, dtype=float)
    out = np.array(commanded, dtype=float)
    if alpha <= 0.0:
        return out
    out[:3, 3] = commanded[:3, 3] + alpha * (constrained[:3, 3] - commanded[:3, 3])
    w = rotation_vector(constrained[:3, :3] @ commanded[:3, :3].T)
    angle = float(np.linalg.norm(w))
    if angle > 1e-12:
        out[:3, :3] = rodrigues(w, alpha * angle) @ commanded[:3, :3]
    return out
