"""The judge of a trial given as a goal (``care-kb eval --goal``): the goal holding in the world.

Like the task judges (:mod:`.outcomes`) it reads the simulated world only, never the KB's
facts, which direct control does not write: each literal of the goal is read off the
simulator —

* ``(filled c l)``: ``c`` holds liquid ``l`` (the liquid model's content), and when the plan
  pours into ``c``, at least :data:`~.outcomes.POURED_FRACTION` of a glass
  (``tasks.GLASS``, the amount the simulated person pours);
* ``(empty c)``: nothing in ``c``;
* ``(on o s)``: ``o`` stands upright on ``s`` (``world_facts.resting_on``, as the read-back);
* ``(free m)`` / ``(bound o m)``: the hand empty / holding ``o``;

negated literals the other way round; any other predicate is refused when the study starts
(``(opened b)`` and ``(clean s)`` are no shape of the world the judge can see). Together with
the physical checks the pour judge makes, for every pour of the plan: the poured-from
container upright on a support again and the poured-into one standing; and over the trial at
most :data:`~.outcomes.SPILL_FRACTION` of what left the plan's sources spilled. The hand must
be empty at the end unless the goal says otherwise; objects knocked off are reported
(``knocked_off``), as for every task.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from care_kb.control.tasks import GLASS
from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.sim.world_facts import floor_of, resting_on, supports_of
from care_kb.symbolic import Condition, GroundAction

from .outcomes import POURED_FRACTION, SPILL_FRACTION, Judge, KnockWatch, PourJudge, _upright

JUDGED = ("filled", "empty", "on", "free", "bound")
"""The predicates a goal judge reads off the simulated world."""


class GoalJudge(Judge):
    """Whether ``literals`` hold in the simulated world after ``steps`` (the person's plan)."""

    task = "goal"

    def __init__(self, kb: KnowledgeBase, literals: Sequence[Condition], steps: Sequence[GroundAction],
                 intended: float = GLASS) -> None:
        bad = [str(lit) for lit in literals if lit.fact.predicate not in JUDGED]
        if bad:
            raise UserError(f"--goal: {bad[0]} cannot be judged from the simulated world; a goal's "
                            f"literals may use {', '.join(JUDGED)}")
        self.literals = tuple(literals)
        self.intended = intended
        self.pours = [PourJudge(kb, a.args[0], a.args[1], intended) for a in steps if a.name == "pour"]
        self.poured_into = {p.target for p in self.pours}
        self.planes = supports_of(kb)
        self.floor = floor_of(kb)
        self.hand_may_hold = any(lit.positive and lit.fact.predicate == "bound" for lit in literals)
        self.moved = tuple(dict.fromkeys(a.args[0] for a in steps if a.name == "pick"))
        self.failing: str | None = None

    def update(self, sim: Any) -> None:
        for pour in self.pours:
            pour.steps = self.steps
            pour.update(sim)

    def holds(self, lit: Condition, sim: Any) -> bool:
        """Whether the literal's fact holds in the simulated world (its sign not applied)."""
        name, args = lit.fact.predicate, lit.fact.args
        if name in ("filled", "empty"):
            liquids = sim.liquids
            content = liquids.content(args[0])
            if name == "empty":
                return content is None
            enough = (args[0] not in self.poured_into
                      or liquids.volume(args[0]) >= POURED_FRACTION * self.intended)
            return content == args[1] and enough
        if name == "on":
            T = sim.object_pose(args[0])
            return _upright(T) and resting_on(T, self.planes, self.floor) == args[1]
        if name == "free":
            return sim.bound is None
        return bool(sim.bound == args[0])  # bound

    def verdict(self, sim: Any) -> bool:
        self.failing = None
        for lit in self.literals:
            if self.holds(lit, sim) != lit.positive:
                self.failing = str(lit)
                return False
        if sim.bound is not None and not self.hand_may_hold:
            self.failing = "the hand still holds " + str(sim.bound)
            return False
        left = sum(p.amounts()[2] for p in self.pours)
        spilled = float(sim.liquids.spilled) if self.pours else 0.0
        if spilled > SPILL_FRACTION * max(left, 1e-12):
            self.failing = "spilled"
            return False
        for pour in self.pours:
            source = sim.object_pose(pour.source)
            if not (_upright(source) and resting_on(source, self.planes, None) is not None):
                self.failing = f"{pour.source} not upright on a support"
                return False
            if resting_on(sim.object_pose(pour.target), self.planes, None) is None:
                self.failing = f"{pour.target} not standing"
                return False
        return True

    def task_details(self) -> dict[str, Any]:
        return {"goal": " ".join(str(lit) for lit in self.literals), "failing": self.failing,
                "pours": {f"{p.source}->{p.target}": p.task_details() for p in self.pours}}


def goal_judge(kb: KnowledgeBase, literals: Sequence[Condition], steps: Sequence[GroundAction]) -> GoalJudge:
    """A fresh goal judge watching the objects the plan does not pick (:class:`KnockWatch`)."""
    judge = GoalJudge(kb, literals, steps)
    judge.knocks = KnockWatch(kb, judge.moved)
    return judge
