"""Geometric preconditions (thesis 4.4.3): functions registered by predicate name.

A geometric predicate (``pour-frame-reachable ?src ?goal``, ``handle-reachable ?a``) is never
stored in the KB. Its edges are always present in the graph and evaluated, when the search
reaches them, by the function registered for the predicate: ``fn(kb, fact) -> bool``.

Until the robot layer's IK is wired in, the default functions are distance-based: the target
point (a pouring frame of the target container; the handle's open position) must lie within
``radius`` of the manipulator's base. The controller layer swaps in IK with one line::

    registry.use_frame_reachability(ik_reachability(kinematics))

which registers, for both predicates, "one of the end-effector frames that would realise the
precondition is reachable" — for pouring, the bottle (held by its grasp) tilted with its
toolframe at a pouring frame of the target (the pouring frames nearest the bottle first, thesis
Fig. 18); for a handle, the hand at the handle's open position.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from rdflib import URIRef

from care_kb.errors import UserError
from care_kb.geometry import invert, make_pose, pour_axis, rotate_about_line
from care_kb.kb import CARE, WORLD, KnowledgeBase
from care_kb.kb.namespaces import local_name
from care_kb.kb.objects import read_pose
from care_kb.symbolic.types import Fact

Array = npt.NDArray[np.float64]
GeometricFn = Callable[[KnowledgeBase, Fact], bool]
FrameReachability = Callable[[Array], bool]
"""Is this 4×4 world end-effector frame reachable? (``care_kb.robot``'s ``ik_reachability``)"""

POUR_FRAME_REACHABLE = "pour-frame-reachable"
HANDLE_REACHABLE = "handle-reachable"

DEFAULT_REACH = 1.0
"""Metres from the manipulator's base frame: the iiwa R800's shoulder sits 0.36 m above its
base and reaches 0.82 m (arm straight) plus the hand; 1.0 m is the distance-based default."""

POUR_TILT = math.pi / 2
"""The tilt of the bottle, about its toolframe, at which a pouring frame is checked for IK."""


@dataclass(frozen=True)
class Target:
    """A place a geometric precondition needs the hand at: a point and an end-effector frame."""

    point: Array
    ee: Array


Targets = Callable[[KnowledgeBase, Fact], list[Target]]


# --------------------------------------------------------------------------- targets
def _poses(kb: KnowledgeBase, name: str, prop: object) -> list[Array]:
    return [read_pose(kb.graph, node) for node in kb.values(name, prop)]  # type: ignore[arg-type]


def _grasp_frames(kb: KnowledgeBase, name: str) -> list[Array]:
    return [g.frame for g in kb.grasps(name)] or [np.eye(4)]


def pour_targets(kb: KnowledgeBase, fact: Fact) -> list[Target]:
    """``(pour-frame-reachable src goal)``: the goal's pouring frames, nearest the bottle first.

    Each target's point is a pouring frame of the goal (where the bottle's toolframe goes);
    its end-effector frame holds the bottle, by each of its grasps, tilted by
    :data:`POUR_TILT` about its toolframe towards the goal.
    """
    src, goal = fact.args
    goal_pose = kb.pose(goal)
    frames = [goal_pose @ pf for pf in _poses(kb, goal, CARE.pouringFrame)]
    if not frames:
        return []
    bottle = kb.pose(src)
    tool = kb.relative_pose(src, CARE.toolframe)
    tool = np.eye(4) if tool is None else tool
    up = kb.relative_pose(src, CARE.upright)
    up_rot = np.eye(3) if up is None else up[:3, :3]
    rim_now = (bottle @ tool)[:3, 3]
    goal_tool = kb.relative_pose(goal, CARE.toolframe)
    goal_rim = (goal_pose @ (np.eye(4) if goal_tool is None else goal_tool))[:3, 3]
    frames.sort(key=lambda P: float(np.linalg.norm(P[:3, 3] - rim_now)))
    grasps = _grasp_frames(kb, src)
    targets: list[Target] = []
    for P in frames:
        p = P[:3, 3]
        upright_bottle = make_pose(up_rot, p - up_rot @ tool[:3, 3])
        axis = pour_axis(bottle, goal_pose, goal_rim)
        tilted = rotate_about_line(upright_bottle, p, axis, POUR_TILT)
        targets.extend(Target(p.copy(), tilted @ G) for G in grasps)
    return targets


def handle_targets(kb: KnowledgeBase, fact: Fact) -> list[Target]:
    """``(handle-reachable a)``: the hand at the handle's open position.

    A drawer: its ``care:handleOpen`` (relative to the closed frame), the grasp moved with it.
    A door: its knob (toolframe) and grasp turned about the hinge by ``care:openAngle``.
    Otherwise the toolframe (or frame) where it is.
    """
    (name,) = fact.args
    T = kb.pose(name)
    grasps = _grasp_frames(kb, name)
    opened = kb.relative_pose(name, CARE.handleOpen)
    if opened is not None:
        closed = kb.relative_pose(name, CARE.handleClosed)
        shift = opened @ invert(closed) if closed is not None else opened
        return [Target((T @ opened)[:3, 3], T @ shift @ G) for G in grasps]
    tool = kb.relative_pose(name, CARE.toolframe)
    tool = np.eye(4) if tool is None else tool
    hinge = kb.relative_vector(name, CARE.hingePoint)
    axis = kb.relative_vector(name, CARE.hingeAxis)
    angle = kb.value(name, CARE.openAngle)
    if hinge is not None and axis is not None and angle is not None:
        h = T[:3, :3] @ hinge + T[:3, 3]
        a = T[:3, :3] @ axis
        knob = rotate_about_line(T @ tool, h, a, float(angle))
        return [Target(knob[:3, 3], rotate_about_line(T @ G, h, a, float(angle))) for G in grasps]
    return [Target((T @ tool)[:3, 3], T @ G) for G in grasps]


#: Targets of the geometric predicates this module knows.
TARGETS: dict[str, Targets] = {POUR_FRAME_REACHABLE: pour_targets, HANDLE_REACHABLE: handle_targets}


# ------------------------------------------------------------------------- functions
def acting_manipulator(kb: KnowledgeBase, name: str) -> str:
    """The manipulator holding ``name``, else the world's only manipulator."""
    holder = kb.graph.value(WORLD[name], CARE.bound)
    if isinstance(holder, URIRef):
        return local_name(holder)
    arms = kb.instances(CARE.Manipulator)
    if len(arms) != 1:
        raise UserError(
            f"cannot tell which manipulator acts on {name}: the world has "
            f"{len(arms)} ({', '.join(arms) or 'none'})"
        )
    return arms[0]


class WithinReach:
    """Distance-based reachability: a target point within ``radius`` of the acting arm's base."""

    def __init__(self, targets: Targets, radius: float = DEFAULT_REACH) -> None:
        self.targets = targets
        self.radius = float(radius)

    def __call__(self, kb: KnowledgeBase, fact: Fact) -> bool:
        base = kb.pose(acting_manipulator(kb, fact.args[0]))[:3, 3]
        return any(
            float(np.linalg.norm(t.point - base)) <= self.radius for t in self.targets(kb, fact)
        )


class FramesReachable:
    """Frame-based reachability: one of the targets' end-effector frames is reachable."""

    def __init__(self, targets: Targets, reachable: FrameReachability) -> None:
        self.targets = targets
        self.reachable = reachable

    def __call__(self, kb: KnowledgeBase, fact: Fact) -> bool:
        return any(self.reachable(t.ee) for t in self.targets(kb, fact))


# -------------------------------------------------------------------------- registry
class GeometricRegistry:
    """Geometric predicate name → ``fn(kb, fact) -> bool``; counts the calls it makes."""

    def __init__(self) -> None:
        self._fns: dict[str, GeometricFn] = {}
        self.calls: Counter[str] = Counter()

    @classmethod
    def default(cls, radius: float = DEFAULT_REACH) -> GeometricRegistry:
        """The distance-based functions for the domain's geometric predicates."""
        registry = cls()
        for predicate, targets in TARGETS.items():
            registry.register(predicate, WithinReach(targets, radius))
        return registry

    def register(self, predicate: str, fn: GeometricFn) -> None:
        """Evaluate ``predicate`` with ``fn(kb, fact)`` from now on (replaces any previous)."""
        self._fns[predicate] = fn

    def use_frame_reachability(self, reachable: FrameReachability) -> None:
        """Check every known geometric predicate by end-effector frames, e.g. by IK."""
        for predicate, targets in TARGETS.items():
            self.register(predicate, FramesReachable(targets, reachable))

    def function(self, predicate: str) -> GeometricFn:
        """The function registered for ``predicate`` (UserError if none)."""
        self.require([predicate])
        return self._fns[predicate]

    def __contains__(self, predicate: object) -> bool:
        return predicate in self._fns

    def predicates(self) -> list[str]:
        return sorted(self._fns)

    def require(self, predicates: Iterable[str]) -> None:
        """Fail now, with one clear line, if a geometric predicate has no function."""
        missing = sorted(set(predicates) - set(self._fns))
        if missing:
            raise UserError(
                f"no function registered for geometric predicate(s) {', '.join(missing)}; "
                "register one with GeometricRegistry.register(predicate, fn)"
            )

    def evaluate(self, kb: KnowledgeBase, fact: Fact) -> bool:
        fn = self._fns.get(fact.predicate)
        if fn is None:
            self.require([fact.predicate])
        assert fn is not None
        self.calls[fact.predicate] += 1
        return bool(fn(kb, fact))

    def bind(self, kb: KnowledgeBase) -> Callable[[Fact], bool]:
        """The ``check`` the query takes: ``fact -> bool`` on this KB."""
        def check(fact: Fact) -> bool:
            return self.evaluate(kb, fact)

        return check
