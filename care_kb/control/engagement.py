"""Engagement: which activity the assistance serves, when it engages, and when it lets go.

The controller's step pipeline (:mod:`care_kb.control.controller`) asks this module three
things: which candidate is active this step (:meth:`Engagement.choose`), how strongly its frame
is blended into the user's (:meth:`Engagement.strength`), and whether a discrete hand step may be
taken now (:meth:`Engagement.may_let_go`). It keeps the state those answers depend on — the
command-history posterior, the arbiter's selection, the runner of each candidate — and is told
when an activity ends (:meth:`Engagement.completed`, :meth:`Engagement.cancelled`). It never
moves the arm and never writes the KB.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from care_kb.activity import activity_for
from care_kb.activity.args import bind_parameters
from care_kb.activity.context import ActivityContext
from care_kb.activity.executor import ActivityRunner, StepResult
from care_kb.control.arbitration import Arbiter, ArbitrationParams
from care_kb.inference import Belief, Candidate, IntentionEngine, Motion, PosteriorParams
from care_kb.inference.posterior import key_of
from care_kb.kb import KnowledgeBase
from care_kb.symbolic import GroundAction

Array = np.ndarray

REENGAGE_DISTANCE = 0.03
"""After an activity completes, the hand moves this far (m) before another one may engage."""
CANDIDATES_TRIED = 4
"""How many of the nearest candidates (with the selected one's focus) may stand in for a
selected one that cannot engage."""


@dataclass
class Active:
    """An engaged (or engageable) candidate: its action, its runner and the action's bindings."""

    action: GroundAction
    runner: ActivityRunner
    bindings: dict[str, str] = field(default_factory=dict)


class Engagement:
    """The choosing, engaging and letting go of the shared-autonomy controller."""

    def __init__(self, kb: KnowledgeBase, context: ActivityContext, engine: IntentionEngine,
                 held: Callable[[], str | None], *, posterior: PosteriorParams | None = None,
                 arbitration: ArbitrationParams | None = None) -> None:
        self.kb = kb
        self.context = context
        self.posterior = engine.posterior(posterior)
        self.arbiter = Arbiter(arbitration)
        self.belief = Belief()
        self.active: Active | None = None
        self._held = held
        self._runners: dict[GroundAction, Active] = {}
        self._rest_point: Array | None = None

    # ------------------------------------------------------------------ choosing
    def choose(self, candidates: list[Candidate], motion: Motion, ee: Array, t: float, dt: float,
               events: list[dict[str, Any]]) -> Active | None:
        """Infer the activity (thesis 4.1, 4.3, 6.2.2): which candidate the assistance serves.

        The posterior over the feasible candidates is updated with this step's commanded
        motion (:mod:`care_kb.inference.posterior`), and the arbiter selects its top candidate
        with hysteresis (:mod:`care_kb.control.arbitration`); the selected activity becomes
        active and engages when its own first phase test passes — so a bottle carried over the
        desk toward the bowl is not taken for "place it", and the inference does not flicker
        between two cups.

        An engaged activity stays until it completes or cancels — by its own phase shifts (the
        user moved away), or, while still in its first phase and unlatched, when the arbiter's
        selection moves off it (the posterior turned to another candidate or away from it). Past
        its first phase it stays even if its candidate drops out of the feasible set meanwhile
        (a geometric precondition evaluated for the hand's current pose). Right after an
        activity that leaves the hand empty completes, none engages until the hand has moved
        :data:`REENGAGE_DISTANCE` away: the hand that just let go of the bottle, still at its
        grasp, must not take it again.
        """
        belief = self.belief = self.posterior.update(candidates, motion, dt)
        selected = self.arbiter.update(belief)
        active = self.active
        if active is not None and active.runner.phase > 0:
            if not self._turned_away(active, selected, belief, candidates):
                self.arbiter.keep(active.action)
                return active
            events.append({"kind": "activity_cancelled", "t": t, "action": str(active.action),
                           "reason": "posterior"})
            self._runners.pop(active.action, None)
            self.active = None
        if self._rest_point is not None:
            if float(np.linalg.norm(ee[:3, 3] - self._rest_point)) < REENGAGE_DISTANCE:
                self.active = None
                return None
            self._rest_point = None
        chosen = self._runner_for(self._engageable(selected, belief, candidates)) \
            if selected is not None else None
        if chosen is not None and (self.active is None or chosen.action != self.active.action):
            events.append({"kind": "candidate", "t": t, "action": str(chosen.action),
                           "p": round(belief.probability(chosen.action), 4)})
        self.active = chosen
        return chosen

    def _turned_away(self, active: Active, selected: GroundAction | None, belief: Belief,
                     candidates: list[Candidate]) -> bool:
        """Whether the user, by the posterior, turned away from the engaged activity."""
        runner = active.runner
        if runner.latched or runner.pending:
            return False
        elsewhere = selected is not None and key_of(selected) != key_of(active.action)
        # first phase: the selection moved off it (to another activity that can engage now, or
        # to none) — the user cancels by heading elsewhere;
        if runner.phase == 1:
            return (any(key_of(c.action) == key_of(active.action) for c in candidates)
                    and (selected is None or (elsewhere and self.can_engage(selected))))
        # later phases, nothing done yet: only a confident switch (the posterior at the
        # arbiter's ``full``) to an activity that can engage — the hand passed over the bowl's
        # rim on its way to the bottle. Not at ``engage``: with the bowl right behind the
        # bottle the posterior crosses 0.6 to and fro on the way in, and each cancelled fixture
        # turned the hand (it knocked the bottle over).
        return (elsewhere and selected is not None
                and belief.probability(selected) >= self.arbiter.params.full
                and self.can_engage(selected))

    def can_engage(self, action: GroundAction | None) -> bool:
        return action is not None and self._runner_for(action).runner.ready()

    def _puts_down(self, action: GroundAction, held: str | None) -> bool:
        """Whether ``action`` puts down what the hand holds (its activity's subject is the held
        object and it ends in a release): lowering a held wiper onto the table may be taken
        for wiping the window next to it by the command history, but a put-down that can
        engage — the object 8 cm above a support — is what the hand is doing."""
        return self._uses(action, held) and self._runner_for(action).runner.releases()

    def _uses(self, action: GroundAction, held: str | None) -> bool:
        """Whether ``action``'s activity has the held object as its subject."""
        if held is None:
            return False
        runner = self._runner_for(action).runner
        return runner.activity is not None and runner.bindings.get(runner.activity.subject) == held

    def _engageable(self, selected: GroundAction, belief: Belief,
                    candidates: list[Candidate]) -> GroundAction:
        """The selected action, or — when it cannot engage now and another plausible one
        (probability at least the arbiter's ``release``) *with the same focus* can — the most
        probable of those.

        Thesis 6.2.2's ambiguity: a wiper lowered onto the table may mean "wipe the table" or
        "put it down", and the command history cannot tell them apart on the way down (both
        head for the table). Place engages 8 cm above the surface, wipe only in contact: the
        activity that can act now is served, as the thesis's closest-feasible rule would, and
        it lets go of nothing until the posterior is sure (:meth:`may_let_go`). Only for the
        same focus: another object's activity that can engage is not what the user is heading
        for (the bottle within reach while they head for the cup behind it) — serving it would
        bring back the closest-object rule's mistake the posterior is there to avoid — and for
        putting the held object down (:meth:`_puts_down`).
        """
        if self.can_engage(selected):
            return selected
        key = key_of(selected)
        focus = next((c.focus for c in candidates if key_of(c.action) == key), None)
        floor = self.arbiter.params.release
        held = self._held()
        plausible = sorted((c for c in candidates[:CANDIDATES_TRIED]
                            if (c.focus == focus or self._puts_down(c.action, held))
                            and belief.probability(c.action) >= floor),
                           key=lambda c: -belief.probability(c.action))
        for candidate in plausible:
            if self.can_engage(candidate.action):
                self.arbiter.keep(candidate.action)
                return candidate.action
        return selected

    def _runner_for(self, action: GroundAction) -> Active:
        active = self._runners.get(action)
        if active is None or active.runner.cancelled or active.runner.done:
            activity = activity_for(self.kb, action.name, action.args)
            bindings = bind_parameters(action)
            active = Active(action, ActivityRunner(activity, bindings, self.context), bindings)
            self._runners[action] = active
        return active

    # ------------------------------------------------------------ strength, letting go
    def strength(self, result: StepResult) -> float:
        """How strongly the active activity's frame is blended into the user's (``α``): the
        arbiter's strength for the confidence, only in an unlatched first phase that holds no
        motion for a skill; full strength otherwise."""
        assert self.active is not None
        runner = self.active.runner
        if result.phase == 1 and not runner.latched and not result.skills and not runner.pending:
            p = self.belief.probability(self.active.action)
            if p > 0.0:  # an engaged candidate gone from the feasible set keeps full strength
                return self.arbiter.strength(p)
        return 1.0

    def may_let_go(self, action: GroundAction, candidates: list[Candidate]) -> bool:
        """Whether the active put-down may let go of the held object now: at full confidence
        (the arbiter's ``full``, where the blend reaches full strength), or when no other use of
        the held object could engage here — a release is a discrete step, not to be taken at
        half strength, and undoing it is a new pick.

        Thesis 6.2.2's ambiguity ends at the table: the sponge comes down to it whether the user
        means to wipe it or put the sponge down, and the history tells them apart only once the
        sponge is on it (pressing on, or moving along it). Another activity of the held object
        that could engage right here (wiping this table) is such a rival; one that could not
        (wiping the window the hand is not at) is not, and does not hold the release.
        """
        if self.belief.probability(action) >= self.arbiter.params.full:
            return True
        held = self._held()
        key = key_of(action)
        return not any(key_of(c.action) != key and self._uses(c.action, held) and self.can_engage(c.action)
                       for c in candidates[:CANDIDATES_TRIED])

    # ------------------------------------------------------------------- endings
    def completed(self, ee: Array) -> None:
        """The active activity completed: the world changed, so every candidate is new; a hand
        that just let go does not take the object again at once."""
        self.active = None
        self._runners.clear()
        self.arbiter.reset()
        if self._held() is None:
            self._rest_point = ee[:3, 3].copy()

    def cancelled(self, action: GroundAction) -> None:
        """The active activity cancelled itself (its phase shifts: the user moved away)."""
        self._runners.pop(action, None)
        self.active = None
