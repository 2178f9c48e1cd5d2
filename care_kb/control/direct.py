"""Direct mode's grip button (the thesis's comparison baseline): the hand closes on the object
at hand or lets go, and the matching PDDL effects keep the KB in step (the controller writes
them beside the loop) — no inference, no constraints, as a person driving the arm joint by
joint through a SpaceMouse would have it."""

from __future__ import annotations

import numpy as np

from care_kb.geometry import symmetric_grasp
from care_kb.inference import IntentionEngine
from care_kb.kb import CARE, KnowledgeBase
from care_kb.sim.executor import Executor
from care_kb.symbolic import GroundAction

Array = np.ndarray

DIRECT_GRASP_REACH = 0.04
"""The grip closes on an object whose grasp frame is this close to the hand (m)."""
GRIP_ACTIONS = ("pick", "grasp")
LET_GO_ACTIONS = ("place", "open-drawer", "close-drawer", "open-door")


def object_at_hand(kb: KnowledgeBase, sim: Executor, ee: Array) -> str | None:
    """The graspable object with a grasp within :data:`DIRECT_GRASP_REACH` of the hand; for
    an object symmetric about an axis (a bottle) its grasps turned about it toward the hand
    (``symmetric_grasp``): a bottle turned on its axis looks the same, so a person takes it
    from any side."""
    best, best_d = None, DIRECT_GRASP_REACH
    for name in sim.objects:
        if not kb.is_a(name, CARE.Graspable):
            continue
        pose = sim.object_pose(name)
        axis = kb.relative_vector(name, CARE.symmetryAxis)
        for grasp in kb.grasps(name):
            frame = pose @ grasp.frame if axis is None else symmetric_grasp(pose, grasp.frame, ee, axis)
            d = float(np.linalg.norm(frame[:3, 3] - ee[:3, 3]))
            if d < best_d:
                best, best_d = name, d
    return best


def matching_action(engine: IntentionEngine, ee: Array, name: str,
                    actions: tuple[str, ...]) -> GroundAction | None:
    """The nearest feasible action of ``actions`` involving ``name`` (None: none matched)."""
    for candidate in engine.candidates(ee=ee[:3, 3]):
        if candidate.action.name in actions and name in candidate.action.args:
            return candidate.action
    return None


def direct_grip(kb: KnowledgeBase, sim: Executor, engine: IntentionEngine, ee: Array,
                grip: bool) -> GroundAction | None:
    """The grip button's state this step: close on the object at hand, or let go of the held
    one; the action whose effects the KB is to take (the caller writes them, with what the
    world then shows; None: nothing to write)."""
    held = sim.bound
    if grip and held is None:
        name = object_at_hand(kb, sim, ee)
        if name is None:
            return None
        sim.bind(name)
        return matching_action(engine, ee, name, GRIP_ACTIONS)
    if not grip and held is not None:
        sim.read_back()  # where it is let go: the place action's preconditions read its pose
        sim.release()
        return matching_action(engine, ee, held, LET_GO_ACTIONS)
    return None
