"""Putting an object in the hand: the world state of a scene that starts with something held.

    put_in_hand(kb, "bottle", pose)      # one validated transaction

The object leaves its support (``care:on`` removed), is ``care:bound`` to the manipulator, the
manipulator is no longer ``care:free``, and the object's pose is ``pose`` (where the hand holds
it). ``care_kb.Session`` starts such a world with the hand at the object's grasp, bound to it
(the built-in ``sponge_table`` scene states the same facts in its Turtle).
"""

from __future__ import annotations

import numpy as np
from rdflib import Literal

from care_kb.errors import UserError
from care_kb.kb.knowledge_base import KnowledgeBase
from care_kb.kb.namespaces import CARE, WORLD
from care_kb.kb.objects import add_pose

Array = np.ndarray


def put_in_hand(kb: KnowledgeBase, name: str, pose: Array, manipulator: str | None = None) -> None:
    """Make ``name`` held by ``manipulator`` (default: the world's only one) at ``pose``."""
    if not kb.is_a(name, CARE.Graspable):
        raise UserError(f"{name} cannot be held: it is not graspable (a care:Graspable)")
    if manipulator is None:
        arms = kb.instances(CARE.Manipulator)
        if len(arms) != 1:
            raise UserError(f"name the manipulator: the world has {len(arms)} ({', '.join(arms)})")
        manipulator = arms[0]
    if kb.value(manipulator, CARE.free) is not True:
        raise UserError(f"{manipulator} already holds something")
    obj, arm = kb.iri(name), kb.iri(manipulator)
    with kb.transaction() as graph:
        graph.remove((obj, CARE.on, None))
        graph.add((obj, CARE.bound, arm))
        graph.remove((arm, CARE.free, None))
        graph.add((arm, CARE.free, Literal(False)))
        for old in list(graph.objects(obj, CARE.pose)):
            graph.remove((old, None, None))
            graph.remove((obj, CARE.pose, old))
        add_pose(graph, WORLD[name], np.asarray(pose, dtype=float))
