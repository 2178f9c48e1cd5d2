"""Engagement: which activity the assistance serves, when it engages, and when it lets go.

The controller's step pipeline (:mod:`care_kb.control.controller`) asks this module which
candidate is active this step (:meth:`Engagement.choose`), how strongly its frame is blended
into the user's (:meth:`Engagement.strength`), and whether the active activity may go on into
its next phase (:meth:`Engagement.may_enter`). It keeps the state those answers depend on — the
command-history posterior, the arbiter's selection, the runner of each candidate, the actions
held off for now — and is told when an activity ends or cannot reach its frame. It never moves
the arm and never writes the KB.

The rules (issue 18), each for a mistake a person would not forgive:

* **Commitment.** An activity is served blended by the confidence in its first phase only.
  Going on past it — a full-strength virtual fixture, a tilt — waits while the posterior
  does not select it or the user moves away from it; a grasp waits until the posterior is
  sure of it (the arbiter's ``full``) *and* the user's own commands made net progress toward it
  (:data:`COMMIT_PROGRESS` of the posterior's evidence): with one object in reach the
  posterior is 1 whatever the user does, and only the evidence says they move toward it. So
  the bowl is not grasped while the user lines up in front of the bottle behind it, and a
  bottle just put down is not taken again by a hand retreating from it.
* **Letting go** (:meth:`Engagement.may_let_go`): a release waits for full confidence while
  another use of the held object could engage right there.
* **Hysteresis.** The runner's own phase changes stand :data:`~care_kb.activity.executor.PHASE_DWELL`
  before a reversal; the engagement keeps an engaged activity as long (no cancel by the
  posterior), and does not engage a cancelled one again for as long.
* **Reach** (:class:`ReachWatch`): when the active activity's frame cannot be reached for
  :data:`OUT_OF_REACH_AFTER`, the assistance says so once (an ``out_of_reach`` event) and
  yields: an unlatched activity is cancelled and held off until the hand has moved
  :data:`YIELD_DISTANCE` away; a latched one (the bottle already held), or one acting with the
  held object (the pour's tilt), is *suspended* — the user's translation moves the hand — until
  its frame is reachable again.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from care_kb.activity import activity_for
from care_kb.activity.args import bind_parameters
from care_kb.activity.context import ActivityContext
from care_kb.activity.executor import PHASE_DWELL, ActivityRunner, StepResult
from care_kb.activity.registry import REGISTRY
from care_kb.control.arbitration import Arbiter, ArbitrationParams
from care_kb.inference import Belief, Candidate, IntentionEngine, Motion, PosteriorParams
from care_kb.inference.posterior import Key, key_of
from care_kb.kb import KnowledgeBase
from care_kb.symbolic import GroundAction

Array = np.ndarray

REENGAGE_DISTANCE = 0.03
"""After an activity completes, the hand moves this far (m) before another one may engage."""
CANDIDATES_TRIED = 4
"""How many of the nearest candidates (with the selected one's focus) may stand in for a
selected one that cannot engage."""
COMMIT_PROGRESS = 0.005
"""Net progress (m) toward an activity's interaction point, in the posterior's memory of the
commands (``β·progress`` of evidence), before the assistance commits to it past its first
phase. Small on purpose: it tells "moving toward" from "moving away or standing by" (a hand
retreating from the bottle it just put down has negative evidence), while how much more the
user moves toward this candidate than toward the others is the posterior's to say — the
evidence toward a pouring frame well below the carried bottle's rim grows by only
``β·L·cos θ`` with a steep ``θ``."""
RETREAT_PROGRESS = 0.02
"""Net progress (m) *away* from an activity, in the posterior's memory, past which the user is
taken to be leaving it: no later phase of it is entered (a hand retreating from the bottle it
just put down is not pulled back onto the grasp line). Not 0: carrying the bottle level
toward the bowl makes no progress toward its pouring frame, and the lift before it a little
away (−1.9 cm at dev seed 4)."""
OUT_OF_REACH_AFTER = 0.25
"""Seconds the active activity's frame may stay out of reach (IK failing or stalled) before
the assistance yields: long enough to pass a singular moment, short against a person's
reaction (the operator model's 0.25 s)."""
YIELD_DISTANCE = 0.05
"""After yielding an out-of-reach activity, the hand moves this far (m) before it may engage
again: the user backs off and comes in again, and the assistance tries once more."""
PROBE_PERIOD = 0.5
"""Seconds between the tries of a suspended activity's frame (one silent IK solve each)."""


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
        self._held_off: dict[Key, tuple[Array | None, float]] = {}
        """Actions not engaged for now: until the hand is :data:`YIELD_DISTANCE` from the
        point (yielded for reach), or until the time (cancelled)."""
        self.suspended: str | None = None
        """The latched activity whose frame is out of reach (its ``out_of_reach`` frame name)."""
        self.reach = ReachWatch()

    def prepare(self, actions: Iterable[GroundAction]) -> None:
        """Pay before the loop starts what the activities of ``actions`` would compute on their
        first step (:meth:`~care_kb.activity.executor.ActivityRunner.prepare`: a put-down's
        reachable spots); the runners made for it are dropped (a runner snapshots its objects
        when it starts)."""
        for action in actions:
            activity = activity_for(self.kb, action.name, action.args)
            if activity is not None and any(REGISTRY.preparer(c.type, c.function) is not None
                                            for phase in activity.phases for c in phase.constraints):
                ActivityRunner(activity, bind_parameters(action), self.context).prepare()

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
            if (active.runner.since_change(t) < PHASE_DWELL
                    or not self._turned_away(active, selected, belief, candidates)):
                self.arbiter.keep(active.action)
                return active
            events.append({"kind": "activity_cancelled", "t": t, "action": str(active.action),
                           "reason": "posterior"})
            self.cancelled(active.action, t)
        if self._rest_point is not None:
            if float(np.linalg.norm(ee[:3, 3] - self._rest_point)) < REENGAGE_DISTANCE:
                self.active = None
                return None
            self._rest_point = None
        chosen = self._runner_for(self._engageable(selected, belief, candidates)) \
            if selected is not None else None
        if chosen is not None and self._is_held_off(chosen.action, ee, t):
            chosen = None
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
        # only while it is itself a candidate: one gone from the feasible set (a geometric
        # precondition read at the hand's pose — the pour's, mid-pour) leaves the others a
        # probability of 1 that says nothing of the user (dev 12000: a pour cancelled tilted)
        if not any(key_of(c.action) == key_of(active.action) for c in candidates):
            return False
        # first phase: the selection moved off it (to another activity that can engage now, or
        # to none) — the user cancels by heading elsewhere;
        if runner.phase == 1:
            return selected is None or (elsewhere and self.can_engage(selected))
        # later phases, nothing done yet: only a confident switch (the posterior at the
        # arbiter's ``full``) — the hand passed over the bowl's rim on its way to the bottle.
        # Not at ``engage``: with the bowl right behind the bottle the posterior crosses 0.6 to
        # and fro on the way in, and each cancelled fixture turned the hand (it knocked the
        # bottle over). And the other activity can engage now, or the user's commands are
        # leaving this one (:data:`RETREAT_PROGRESS`): the bowl's fixture kept until the
        # bottle's pick could engage held the hand over the bowl for 16 s while the person,
        # sure of the bottle by the posterior, headed past it (dev 12003); but a hand held
        # still over the cup, waiting for the stream, is not leaving the cup's pour however
        # the posterior drifts toward the bowl beside it (dev 21002).
        if not (elsewhere and selected is not None
                and belief.probability(selected) >= self.arbiter.params.full):
            return False
        return self.can_engage(selected) or self._progress(active.action) <= -RETREAT_PROGRESS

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
        motion for a skill, and not at a release the posterior holds (the object rests on the
        support: the user's push into it means nothing); full strength otherwise."""
        assert self.active is not None
        runner = self.active.runner
        if (result.phase == 1 and not runner.latched and not result.skills and not runner.pending
                and not runner.held_at_release):
            p = self.belief.probability(self.active.action)
            if p > 0.0:  # an engaged candidate gone from the feasible set keeps full strength
                return self.arbiter.strength(p)
        return 1.0

    def may_enter(self, action: GroundAction, index: int, candidates: list[Candidate]) -> bool:
        """Whether the active activity may enter its phase ``index`` (≥ 2) now: a release
        by :meth:`may_let_go`; past the commitment point (a skill has run, an autonomous
        segment begun) always; else only when :meth:`committed`."""
        runner = self._runner_for(action).runner
        if runner.releases_in(index):
            return self.may_let_go(action, candidates)
        return runner.latched or self.committed(action, grasp=runner.binds_in(index),
                                                approach=not self._uses(action, self._held()))

    def committed(self, action: GroundAction, grasp: bool = False, approach: bool = False) -> bool:
        """Whether the posterior selects ``action`` (the arbiter's ``engage``) and the user is
        not leaving it (:data:`RETREAT_PROGRESS`) — on an ``approach`` (the hand not holding
        the activity's subject: coming in on an object or a handle) whether the user's commands
        made :data:`COMMIT_PROGRESS` of net progress toward it; for a ``grasp``
        (a phase that binds an object: a discrete step, undone only by a put-down) whether it
        is sure of it (``full``) and the user's commands made that progress. An action that
        dropped out of the feasible set while engaged (probability 0) counts as selected.

        The approach's progress: the hand at rest above the bowl at the start of a trial, the
        prior alone (0.72 for the nearer bowl) put the bowl's pick past its first phase before
        any command, and its fixture held the hand there while the person headed for the
        bottle behind it (dev trial 12003). A held object's activities keep the weaker test:
        carrying the bottle level toward the bowl makes no progress toward its pouring frame."""
        p = self.belief.probability(action)
        params = self.arbiter.params
        if p == 0.0:
            return True
        evidence = self._progress(action)
        if grasp:
            return p >= params.full and evidence >= COMMIT_PROGRESS
        return p >= params.engage and evidence >= (COMMIT_PROGRESS if approach else -RETREAT_PROGRESS)

    def _progress(self, action: GroundAction) -> float:
        """The user's net progress (m) toward ``action``, in the posterior's memory of the
        commands (its evidence over ``β``; the arrival term not included)."""
        return self.posterior.filter.evidence.get(key_of(action), 0.0) / self.posterior.params.beta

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
        self.suspended = None
        self.reach.clear()
        if self._held() is None:
            self._rest_point = ee[:3, 3].copy()

    def cancelled(self, action: GroundAction, t: float) -> None:
        """The active activity was cancelled (its phase shifts: the user moved away; or the
        posterior turned): not engaged again within :data:`PHASE_DWELL`."""
        self._runners.pop(action, None)
        self._held_off[key_of(action)] = (None, t + PHASE_DWELL)
        self.active = None
        self.suspended = None
        self.reach.clear()

    def out_of_reach(self, ee: Array, t: float) -> str:
        """The active activity's frame has been out of reach for :data:`OUT_OF_REACH_AFTER`:
        yield to the user. Returns the frame's name (the activity and its phase) for the
        ``out_of_reach`` event. Unlatched, the activity is cancelled and held off until the
        hand has moved :data:`YIELD_DISTANCE`; latched, or acting with the held object (a
        pour's tilt), it is suspended: cancelled, a pour left the bottle tilted in the hand
        with nothing to bring it upright, and the person's pulling back no longer tilted it
        back (dev trial 9007, bci)."""
        active = self.active
        assert active is not None
        runner = active.runner
        label = runner.activity.phases[runner.phase - 1].label if runner.activity and runner.phase else ""
        name = f"{active.action} phase {runner.phase} {label}".rstrip()
        self.reach.clear()
        if runner.latched or runner.pending or self._uses(active.action, self._held()):
            self.suspended = name
        else:
            self._runners.pop(active.action, None)
            self._held_off[key_of(active.action)] = (ee[:3, 3].copy(), t)
            self.active = None
        return name

    def resumed(self) -> None:
        """The suspended activity's frame is reachable again: its constraints hold again."""
        self.suspended = None
        self.reach.clear()

    def _is_held_off(self, action: GroundAction, ee: Array, t: float) -> bool:
        entry = self._held_off.get(key_of(action))
        if entry is None:
            return False
        point, until = entry
        off = t < until if point is None else float(np.linalg.norm(ee[:3, 3] - point)) < YIELD_DISTANCE
        if not off:
            del self._held_off[key_of(action)]
        return off

    @property
    def yielded(self) -> str:
        """What the assistance yielded for reach and still holds off (for the status line)."""
        if self.suspended:
            return self.suspended
        return ", ".join(f"({' '.join((k[0], *k[1]))})" for k, (point, _) in self._held_off.items()
                         if point is not None)


class ReachWatch:
    """How long the active activity's frame has been out of reach (the IK failing or stalled
    on consecutive steps)."""

    def __init__(self) -> None:
        self._since: float | None = None

    def clear(self) -> None:
        """The frame was reached (or the activity ended): the watch starts afresh."""
        self._since = None

    def failed(self, t: float) -> bool:
        """This step's frame was not reached; True once that has lasted
        :data:`OUT_OF_REACH_AFTER`."""
        if self._since is None:
            self._since = t
        return t - self._since >= OUT_OF_REACH_AFTER
