"""A study trial given as a goal (``care-kb eval --goal "(filled bowl cereal)"``).

The world is a built-in scene or a world file (``--world``); a scene with placements
(``placement_conditions.SCENE_FAMILY``: pouring, cereal) is placed per trial seed, any other
world runs as it stands. The simulated person plans for the goal with the PDDL domain from the
placed world (``goal_task.goal_plan``: the shortest plan) and carries out each action — with
translations only in shared mode (``goal_task.person_plan``), with rotations and the grip
button in direct mode (``direct_goals.plan_goals``) — and the trial is judged by the goal
holding in the simulated world (:mod:`.goal_judge`).

Given goal hypotheses (``--goals FILE``) the session recognizes the goal and weighs the
intention posterior with the plan prior (``control.goals``); a sweep's
``goals.plan_prior_weight`` sets its weight (0: recognition without the prior). Every shared-mode
goal trial also measures **action-inference accuracy** (:class:`ActionAccuracy`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from care_kb.control.goal_task import goal_plan, person_plan, plan_chunks
from care_kb.control.report import StepReport
from care_kb.devices.base import InputDevice
from care_kb.devices.scripted import OperatorParams, ScriptedOperator
from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.kb.loading import scene_names
from care_kb.symbolic import GroundAction

from .goal_judge import GoalJudge, goal_judge
from .operator import SHARED_DOF, DirectOperator
from .placements import apply, placement_for_scene


def open_world(world: str) -> tuple[KnowledgeBase, str]:
    """The KB of ``world`` (a built-in scene's name or a world file) and its scene name."""
    if world in scene_names():
        return KnowledgeBase.from_scene(world), world
    path = Path(world)
    if not path.is_file():
        raise UserError(f"--world {world}: no such scene or world file; scenes: {', '.join(scene_names())}")
    return KnowledgeBase.from_file(path), path.stem


@dataclass
class GoalTrial:
    """What a goal trial is built from, before its session exists."""

    kb: KnowledgeBase
    scene: str
    placement: dict[str, Any]
    variant: str
    steps: tuple[GroundAction, ...]
    device: InputDevice
    judge: GoalJudge
    truth: list[str | None]
    """The plan action each of the shared-mode person's sub-goals works toward (None: none)."""


def goal_trial(world: str, goal: str, mode: str, seed: int, params: OperatorParams,
               placement_set: str) -> GoalTrial:
    """The world placed for trial ``seed``, the person's plan, device and judge."""
    kb, scene = open_world(world)
    placement = placement_for_scene(scene, seed, placement_set) if world in scene_names() else None
    if placement is not None:
        apply(kb, placement)
    literals, steps = goal_plan(kb, goal)
    judge = goal_judge(kb, literals, steps)
    device: InputDevice
    if mode == "shared":
        device = ScriptedOperator(person_plan(kb, steps), seed=seed, params=params, dof=SHARED_DOF)
    elif mode == "direct":
        from .direct_goals import plan_goals

        device = DirectOperator(plan_goals(kb, steps), seed=seed, params=params)
    else:
        raise UserError(f"unknown mode {mode!r}; expected shared or direct")
    return GoalTrial(kb, scene, placement.to_dict() if placement is not None else {"family": "fixed"},
                     placement.variant if placement is not None else "as given", steps, device, judge,
                     step_truth(kb, steps))


def step_truth(kb: KnowledgeBase, steps: tuple[GroundAction, ...]) -> list[str | None]:
    """Per sub-goal of ``person_plan(kb, steps)``, the action the person is working toward:
    its own action, except the lift after a pick, which already heads for the next one (the
    pick is complete once the hand holds the object)."""
    chunks = plan_chunks(kb, steps)
    out: list[str | None] = []
    for i, (action, goals) in enumerate(chunks):
        following = chunks[i + 1][0] if i + 1 < len(chunks) else None
        out += [following if g.label == "lift" else action for g in goals]
    return out


class ActionAccuracy:
    """**Action-inference accuracy**, per control step: over the steps in which the simulated
    person works toward an action of their plan (:func:`step_truth`; not the retreat at the
    end), the fraction in which the intention posterior's most probable action is that action
    (the same name and objects). A step with no feasible candidate counts as wrong. Read from
    the step reports and the person's current sub-goal only."""

    def __init__(self, truth: list[str | None], current: Callable[[], int]) -> None:
        self.truth = truth
        self.current = current
        """The index of the sub-goal the person works on now (``ScriptedOperator.current_index``)."""
        self.steps = 0
        self.correct = 0
        self.by_action: dict[str, list[int]] = {}

    def __call__(self, report: StepReport) -> None:
        index = self.current()
        true = self.truth[index] if index < len(self.truth) else None
        if true is None:
            return
        hit = bool(report.posterior) and report.posterior[0].action == true
        self.steps += 1
        self.correct += hit
        tally = self.by_action.setdefault(true, [0, 0])
        tally[0] += hit
        tally[1] += 1

    def to_dict(self) -> dict[str, Any]:
        return {"steps": self.steps, "correct": self.correct,
                "accuracy": round(self.correct / self.steps, 4) if self.steps else None,
                "by_action": {a: {"correct": c, "steps": n} for a, (c, n) in self.by_action.items()}}
