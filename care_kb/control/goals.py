"""The person's long-term goal, recognized beside the loop from the activities they complete.

A session given goal hypotheses (PDDL goals: ``Session(..., goals=[...])``, teleop's
``--goals FILE``) keeps a :class:`GoalWatch`: goal recognition as planning
(:mod:`care_kb.symbolic.recognition`) on the world as it was when the session began, the
activities completed so far (in order) its observations. Each completion asks for a new
posterior — one optimal search per hypothesis, tens to hundreds of milliseconds — so the
searches run in a worker thread and a step reports the latest posterior there is: it never
waits for one (the first, with nothing observed, is ready a moment after the start).

The goals inform the intention posterior too: the actions that come next on the optimal plans
to the probable goals get a **plan prior** of up to :data:`PLAN_PRIOR_WEIGHT` nats
(:meth:`~care_kb.symbolic.recognition.Recognizer.next_actions`, weighted by each goal's
probability): after the bottle is picked with pouring the likely goal, pouring outweighs
setting the bottle down where the hand's motion cannot tell them apart yet. And they inform
the put-down (:meth:`GoalWatch.next_uses`): per object, the next action on the most probable
goal's plan that uses it, from which the place activity keeps the spot reachable
(``care_kb.activity.spot_reach``). Only when the session was given goals; weight 0 hands on
neither (the study's arm without them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor, wait

from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.symbolic.recognition import Observation, Recognition
from care_kb.symbolic.recognition_problems import kb_observation, kb_recognizer

PLAN_PRIOR_WEIGHT = 1.0
"""Nats added to the log-prior of an action that is next on the plan to a goal of probability 1
(≈ 2.7×; the proximity term gives 0.5 nats per 10 cm). Not tuned. Measured (issue 20, item 4;
BENCHMARKS.md, "Plans that help?"): on held-out seed 1004 in the cereal scene it changes
action-inference accuracy by +0.006 (95 % −0.025…+0.037) and completion time by −0.03 s
against weight 0 — no measurable help: the command history's evidence (150 nats per metre of
relative progress) outweighs it within millimetres."""


class GoalWatch:
    """The goal posterior of one session, updated in a worker thread as activities complete."""

    def __init__(self, kb: KnowledgeBase, goals: Sequence[str], weight: float = PLAN_PRIOR_WEIGHT) -> None:
        if not (math.isfinite(weight) and weight >= 0):
            raise UserError(f"plan prior weight: expected a finite number >= 0, got {weight!r}")
        self.weight = weight
        """Nats of the plan prior at probability 1 (0: the goals are recognized but do not
        inform the intention posterior: the study's arm without it)."""
        self.recognizer = kb_recognizer(kb, goals)  # checks every goal now: bad input fails here
        self._kb = kb
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="goal-recognition")
        self._observed: list[Observation] = []
        self._future: Future[Recognition] | None = self._pool.submit(self.recognizer.recognize, ())
        self._asked = 0
        self.latest: Recognition | None = None
        self.error: str | None = None

    def update(self, completed: Sequence[str]) -> Recognition | None:
        """Take in the activities completed so far; the latest posterior there is (None: the
        first is still being planned)."""
        self._collect()
        if len(completed) > len(self._observed):
            for text in completed[len(self._observed):]:
                self._observed.append(kb_observation(self._kb, text))
        if self._future is None and self.error is None and self._asked < len(self._observed):
            self._asked = len(self._observed)
            self._future = self._pool.submit(self.recognizer.recognize, tuple(self._observed))
        return self.latest

    def plan_prior(self) -> dict[str, float]:
        """Log-weights for the intention posterior: the likely next actions (empty before the
        first posterior)."""
        if self.latest is None or self.weight == 0.0:
            return {}
        return {a: self.weight * p for a, p in self.recognizer.next_actions(self.latest).items()}

    def next_uses(self) -> dict[str, tuple[str, tuple[str, ...]]]:
        """For each object, the next action that uses it on the most probable goal's plan
        (after the current one: the put-down under way is not its own next use), as
        ``(name, args)``: what the put-down keeps reachable (``spot_reach``). Empty before the
        first posterior and with the plan prior off (weight 0: the arm without the goals)."""
        if self.latest is None or self.weight == 0.0:
            return {}
        ahead = self.recognizer.plans_ahead(self.latest)
        if not ahead:
            return {}
        out: dict[str, tuple[str, tuple[str, ...]]] = {}
        for step in ahead[0][1][1:]:
            for name in step.args:
                out.setdefault(name, (step.action, step.args))
        return out

    def flush(self) -> Recognition | None:
        """Wait for the posterior of everything observed so far."""
        while self._future is not None:
            wait([self._future])
            self._collect()
            self.update(())
        return self.latest

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def _collect(self) -> None:
        future = self._future
        if future is None or not future.done():
            return
        self._future = None
        try:
            self.latest = future.result()
        except UserError as exc:  # e.g. a planner's limit: said once, the watch stops
            self.error = str(exc)
