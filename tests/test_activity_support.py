"""Helpers for the activity tests (no tests here): a kinematic hand that goes where the runner
says, with the fingertips at fixed offsets (0, ∓0.05, 0.10) in the ee frame."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from rdflib import Graph

from care_kb.activity import (
    ActivityContext,
    ActivityRunner,
    KBWorldView,
    StepResult,
    activity_for,
    bind_parameters,
    kinematic_view,
)
from care_kb.geometry import make_pose, rot_y, translation
from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.namespaces import PREFIXES
from care_kb.symbolic.types import GroundAction

Array = np.ndarray

#: The bottle's predefined side grasp (objects/containers.ttl): palm 0.10 m from the axis on
#: -x, 0.10 m up, z (approach) along +x.
SIDE_GRASP = make_pose(rot_y(np.pi / 2), [-0.10, 0.0, 0.10])


def runner_for(
    kb: KnowledgeBase, action: str, args: tuple[str, ...], view: KBWorldView
) -> tuple[ActivityRunner, ActivityContext]:
    ga = GroundAction(action, args)
    activity = activity_for(kb, action, args)
    assert activity is not None, f"no activity for {ga}"
    ctx = ActivityContext(view, kb)
    return ActivityRunner(activity, bind_parameters(ga), ctx), ctx


def toward(goal: Callable[[], Array], speed: float = 0.005) -> Callable[[Array], Array]:
    """A command of ``speed`` metres per step straight at ``goal()`` (a point)."""

    def command(current: Array) -> Array:
        cmd = current.copy()
        d = goal() - current[:3, 3]
        n = float(np.linalg.norm(d))
        if n > 1e-12:
            cmd[:3, 3] += d / n * min(speed, n)
        return cmd

    return command


def along(direction: Array, speed: float = 0.005) -> Callable[[Array], Array]:
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)

    def command(current: Array) -> Array:
        cmd = current.copy()
        cmd[:3, 3] += speed * u
        return cmd

    return command


def zero(current: Array) -> Array:
    return current.copy()


def drive(
    runner: ActivityRunner,
    view: KBWorldView,
    command: Callable[[Array], Array],
    steps: int,
    until: Callable[[StepResult], bool] | None = None,
) -> list[StepResult]:
    """Step the runner; the hand goes where it says; skills are carried out at once."""
    out = []
    for _ in range(steps):
        current = view.frame("ee")
        res = runner.step(command(current), current)
        out.append(res)
        for skill in res.skills:
            if skill.kind == "bind":
                assert skill.object is not None
                view.bind(skill.object)
            elif skill.kind == "release":
                view.release()
        if res.skills:
            runner.skill_done()
        view.set_frames(res.frame)
        if res.done or res.cancelled or (until is not None and until(res)):
            break
    return out


# The tests' own worlds, so that moving a shipped scene does not move them. Class data (grasps,
# clearances, thresholds) comes from the ODB and is read from the KB where a test needs it.
_PREAMBLE = """@prefix care: <https://care-kb.org/ontology#> . @prefix : <https://care-kb.org/world#> .
:robot_arm a care:Manipulator ; care:free true ;
    care:pose [ a care:Pose ; care:x 0 ; care:y 0 ; care:z 0.6 ] .
:water a care:Water .
"""

POURING_WORLD = _PREAMBLE + """
:desk a care:Desk ; care:pose [ a care:Pose ; care:x 0.3 ; care:y -0.6 ; care:z 0.0 ] .
:bottle a care:Bottle ; care:on :desk ; care:filled :water ; care:opened true ;
    care:pose [ a care:Pose ; care:x 0.55 ; care:y -0.15 ; care:z 0.72 ] .
:bowl a care:Bowl ; care:on :desk ; care:empty true ;
    care:pose [ a care:Pose ; care:x 0.62 ; care:y 0.15 ; care:z 0.72 ] .
"""

WIPING_WORLD = _PREAMBLE + """
:table a care:Table ; care:pose [ a care:Pose ; care:x 0.35 ; care:y -0.4 ; care:z 0.0 ] .
:wiper a care:Wiper ; care:on :table ; care:pose [ a care:Pose ; care:x 0.48 ; care:y -0.25 ; care:z 0.72 ] .
:window a care:Window ; care:pose [ a care:Pose ; care:x 0.72 ; care:y 0.2 ; care:z 0.72 ] .
"""

# The drawer's frame: the centre of its front face, x out of the front; turned a half turn.
DRAWER_WORLD = _PREAMBLE + """
:nightstand a care:NightStand ; care:pose [ a care:Pose ; care:x 0.65 ; care:y -0.225 ; care:z 0.0 ] .
:drawer a care:Drawer ; care:partOf :nightstand ; care:open false ;
    care:pose [ a care:Pose ; care:x 0.65 ; care:y 0.0 ; care:z 0.4 ;
                care:qx 0 ; care:qy 0 ; care:qz 1 ; care:qw 0 ] .
"""


def world_kb(turtle: str) -> KnowledgeBase:
    g = Graph()
    for prefix, ns in PREFIXES.items():
        g.bind(prefix, ns)
    g.parse(data=turtle, format="turtle")
    return KnowledgeBase(g)


def pouring_kb() -> KnowledgeBase:
    return world_kb(POURING_WORLD)


def wiping_kb() -> KnowledgeBase:
    return world_kb(WIPING_WORLD)


def drawer_kb() -> KnowledgeBase:
    return world_kb(DRAWER_WORLD)


def clearance(kb: KnowledgeBase, name: str) -> float:
    return kb.number(name, CARE.placeClearance)


def pouring_view(ee: Array | None = None) -> tuple[KnowledgeBase, KBWorldView]:
    kb = pouring_kb()
    return kb, kinematic_view(kb, translation([0.15, -0.15, 0.82]) if ee is None else ee)


def holding(kb: KnowledgeBase, name: str, object_pose: Array, grasp: Array = SIDE_GRASP) -> KBWorldView:
    """A view with ``name`` at ``object_pose``, held at ``grasp``."""
    view = kinematic_view(kb, object_pose @ grasp)
    view.set_pose(name, object_pose)
    view.bind(name)
    return view
