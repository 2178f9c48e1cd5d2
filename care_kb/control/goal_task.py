"""A task given as a goal: the simulated person plans for it and carries out each action.

    task = goal_task(kb, "(filled bowl water)")           # teleop: --goal "(filled bowl water)"

The person plans with the PDDL domain (unified-planning, pyperplan's A* with LM-cut: the
shortest plan) from the world as it is when the task starts, and goes through the plan's
actions one after the other the way the built-in tasks do (:mod:`care_kb.control.tasks`: the
same sub-goals, aimed at what a person sees), through the same device interface:

* ``pick o s``: level in front of ``o``, in to take it, lift;
* ``pour src dst``: the mouth of ``src`` toward ``dst`` and on until they see the glass's worth
  (:data:`~care_kb.control.tasks.GLASS`) inside, then back upright;
* ``place o s``: back over where ``o`` was taken from if that was on ``s``, else over the
  middle of ``s``'s top, and down until the hand is empty; then the hand away. An object still
  in the hand when the plan ends (the goal did not need it put down) goes back where it was
  taken from, as a person leaves things.

Any object class works whose activities are these actions (a class added as data, without
Python). Success: every literal of the goal holds in the KB — whose observed facts follow the
simulated world (on, filled, empty, what the hand holds) — and nothing is left in the hand.
A plan with another action (a drawer, a wipe) is refused, naming it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from care_kb.control.tasks import Task, pour_into, put_down, retreat, take
from care_kb.devices.scripted import SubGoal
from care_kb.errors import UserError
from care_kb.kb import CARE, KnowledgeBase
from care_kb.symbolic import GroundAction
from care_kb.symbolic.facts import object_types, state
from care_kb.symbolic.planner import plan
from care_kb.symbolic.problem import parse_goal
from care_kb.symbolic.types import Condition

Array = np.ndarray
ACTIONS = ("pick", "pour", "place")
"""The actions a simulated person knows how to carry out."""


def goal_plan(kb: KnowledgeBase, goal: str) -> tuple[tuple[Condition, ...], tuple[GroundAction, ...]]:
    """The goal's literals and the shortest plan for it from ``kb``'s world; UserError for a
    goal that does not fit the world, has no plan, or needs an action the person cannot do yet."""
    literals = parse_goal(goal, object_types(kb))
    result = plan(kb, literals)
    if not result.found:
        raise UserError(str(result))
    unknown = [str(a) for a in result.plan if a.name not in ACTIONS]
    if unknown:
        raise UserError(f"--goal {goal}: the plan needs {unknown[0]}; a simulated person carries out "
                        f"only {', '.join(ACTIONS)} so far")
    return literals, result.plan


def goal_task(kb: KnowledgeBase, goal: str, scene: str = "") -> Task:
    """The task of reaching ``goal`` (PDDL) in ``kb``'s world (:func:`goal_plan`)."""
    literals, steps = goal_plan(kb, goal)

    def subgoals(world: KnowledgeBase) -> list[SubGoal]:
        return person_plan(world, steps)

    def success(world: KnowledgeBase, sim: Any) -> bool:
        facts = state(world)
        return all((lit.fact in facts) == lit.positive for lit in literals) and sim.bound is None

    text = "; ".join(str(a) for a in steps) or "nothing to do"
    return Task(f"goal {goal}", scene, f"reach {goal}: {text}", subgoals, success)


def person_plan(kb: KnowledgeBase, steps: tuple[GroundAction, ...]) -> list[SubGoal]:
    """The sub-goals of a person carrying out ``steps`` in order, then moving the hand away."""
    return [g for _, chunk in plan_chunks(kb, steps) for g in chunk]


def plan_actions(kb: KnowledgeBase, steps: tuple[GroundAction, ...]) -> list[str | None]:
    """The action (``(pick bottle desk robot_arm)``) each of :func:`person_plan`'s sub-goals
    carries out, None for the hand moving away at the end: the truth that the study's
    action-inference accuracy compares the intention posterior with."""
    return [action for action, chunk in plan_chunks(kb, steps) for _ in chunk]


def plan_chunks(kb: KnowledgeBase, steps: tuple[GroundAction, ...]) -> list[tuple[str | None, list[SubGoal]]]:
    """Per action the person carries out (its text), its sub-goals; an object still held when
    the plan ends is put back where it was taken from (its own ``place``); then the retreat."""
    out: list[tuple[str | None, list[SubGoal]]] = []
    taken_from: dict[str, tuple[str, Array]] = {}
    held: str | None = None
    arm = kb.instances(CARE.Manipulator)[0]
    for action in steps:
        if action.name == "pick":
            name, support = action.args[0], action.args[1]
            taken_from[name] = (support, kb.pose(name)[:3, 3].copy())
            out.append((str(action), take(kb, name, lift=0.12)))
            held = name
        elif action.name == "pour":
            out.append((str(action), pour_into(kb, action.args[0], action.args[1])))
        elif action.name == "place":
            name, support = action.args[0], action.args[1]
            out.append((str(action), _place(kb, name, support, taken_from.get(name))))
            held = None
    if held is not None:  # the goal did not need it put down: a person puts it back all the same
        support, _ = taken_from[held]
        out.append((f"(place {held} {support} {arm})", _place(kb, held, support, taken_from[held])))
    out.append((None, [retreat()]))
    return out


def place_spot(kb: KnowledgeBase, name: str, support: str, taken: tuple[str, Array] | None) -> Array:
    """Where a person puts ``name`` down on ``support`` (its frame's position): back where it
    was taken from (``taken``: that support and position) if that was on ``support``, else over
    the middle of the support's top, at the object's height above it."""
    if taken is not None and taken[0] == support:
        return taken[1]
    spot = kb.pose(support)[:3, 3].copy()
    spot[2] = kb.pose(name)[2, 3]
    return spot


def _place(kb: KnowledgeBase, name: str, support: str, taken: tuple[str, Array] | None) -> list[SubGoal]:
    return put_down(name, place_spot(kb, name, support, taken), above=0.10, below=0.02, tolerance=0.02,
                    dwell=0.1, carry=f"carry {name}", down=f"put {name} down")
