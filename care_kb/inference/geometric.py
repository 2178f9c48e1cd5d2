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
from care_kb.geometry import invert, make_pose, pour_axis, rot_z, rotate_about_line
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


@dataclass(frozen=True)
class LocalFrames:
    """An object's class-level frames, relative to the object (read once, then cached)."""

    pouring: tuple[Array, ...]
    toolframe: Array
    upright: Array  # 3×3
    grasps: tuple[Array, ...]
    handle_open: Array | None
    handle_closed: Array | None
    hinge_point: Array | None
    hinge_axis: Array | None
    open_angle: float | None


def local_frames(kb: KnowledgeBase, name: str) -> LocalFrames:
    """Read an object's class-level frames from the ODB (typed accessors, no SPARQL)."""
    tool = kb.relative_pose(name, CARE.toolframe)
    up = kb.relative_pose(name, CARE.upright)
    angle = kb.value(name, CARE.openAngle)
    return LocalFrames(
        pouring=tuple(read_pose(kb.graph, node) for node in kb.values(name, CARE.pouringFrame)),
        toolframe=np.eye(4) if tool is None else tool,
        upright=np.eye(3) if up is None else up[:3, :3],
        grasps=tuple(g.frame for g in kb.grasps(name)) or (np.eye(4),),
        handle_open=kb.relative_pose(name, CARE.handleOpen),
        handle_closed=kb.relative_pose(name, CARE.handleClosed),
        hinge_point=kb.relative_vector(name, CARE.hingePoint),
        hinge_axis=kb.relative_vector(name, CARE.hingeAxis),
        open_angle=None if angle is None else float(angle),
    )


Frames = Callable[[KnowledgeBase, str], LocalFrames]


class FrameCache:
    """:func:`local_frames` per object, kept until :meth:`forget` (objects removed or edited)."""

    def __init__(self) -> None:
        self._data: dict[str, LocalFrames] = {}

    def __call__(self, kb: KnowledgeBase, name: str) -> LocalFrames:
        found = self._data.get(name)
        if found is None:
            found = self._data[name] = local_frames(kb, name)
        return found

    def forget(self, names: Iterable[str]) -> None:
        for name in names:
            self._data.pop(name, None)


Points = Callable[[KnowledgeBase, Fact, Frames], list[Array]]
Targets = Callable[[KnowledgeBase, Fact, Frames], list[Target]]


# --------------------------------------------------------------------------- targets
def pour_points(kb: KnowledgeBase, fact: Fact, frames: Frames = local_frames) -> list[Array]:
    """``(pour-frame-reachable src goal)``: the goal's pouring frames (world points)."""
    goal = fact.args[1]
    T = kb.pose(goal)
    return [T[:3, :3] @ P[:3, 3] + T[:3, 3] for P in frames(kb, goal).pouring]


def pour_targets(kb: KnowledgeBase, fact: Fact, frames: Frames = local_frames) -> list[Target]:
    """``(pour-frame-reachable src goal)``: the goal's pouring frames, nearest the bottle first.

    Each target's point is a pouring frame of the goal (where the bottle's toolframe goes);
    its end-effector frame holds the bottle, by each of its grasps — once it is held, by the
    grasp the hand took (``care:grip``) — tilted by :data:`POUR_TILT` about its toolframe
    towards the goal.
    """
    src, goal = fact.args
    goal_pose = kb.pose(goal)
    g_local, s_local = frames(kb, goal), frames(kb, src)
    targets_world = [goal_pose @ P for P in g_local.pouring]
    if not targets_world:
        return []
    bottle = kb.pose(src)
    tool = s_local.toolframe
    rim_now = (bottle @ tool)[:3, 3]
    goal_rim = (goal_pose @ g_local.toolframe)[:3, 3]
    targets_world.sort(key=lambda P: float(np.linalg.norm(P[:3, 3] - rim_now)))
    axis = pour_axis(bottle, goal_pose, goal_rim)
    held = kb.relative_pose(src, CARE.grip)
    # held: the grasp the hand took it by, about the bottle's own heading; else the class's
    grasps = s_local.grasps if held is None else (held,)
    upright = s_local.upright if held is None else rot_z(heading(bottle)) @ s_local.upright
    targets: list[Target] = []
    for P in targets_world:
        p = P[:3, 3]
        upright_bottle = make_pose(upright, p - upright @ tool[:3, 3])
        tilted = rotate_about_line(upright_bottle, p, axis, POUR_TILT)
        targets.extend(Target(p.copy(), tilted @ G) for G in grasps)
    return targets


def heading(T: Array) -> float:
    """The turn about the vertical of a frame standing (nearly) upright: its x axis's bearing."""
    return math.atan2(float(T[1, 0]), float(T[0, 0]))


def handle_targets(kb: KnowledgeBase, fact: Fact, frames: Frames = local_frames) -> list[Target]:
    """``(handle-reachable a)``: the hand at the handle's open position.

    A drawer: its ``care:handleOpen`` (relative to the closed frame), the grasp moved with it.
    A door: its knob (toolframe) and grasp turned about the hinge by ``care:openAngle``.
    Otherwise the toolframe (or frame) where it is.
    """
    (name,) = fact.args
    T = kb.pose(name)
    f = frames(kb, name)
    if f.handle_open is not None:
        shift = f.handle_open @ invert(f.handle_closed) if f.handle_closed is not None else f.handle_open
        return [Target((T @ f.handle_open)[:3, 3], T @ shift @ G) for G in f.grasps]
    if f.hinge_point is not None and f.hinge_axis is not None and f.open_angle is not None:
        h = T[:3, :3] @ f.hinge_point + T[:3, 3]
        a = T[:3, :3] @ f.hinge_axis
        knob = rotate_about_line(T @ f.toolframe, h, a, f.open_angle)
        return [Target(knob[:3, 3], rotate_about_line(T @ G, h, a, f.open_angle)) for G in f.grasps]
    return [Target((T @ f.toolframe)[:3, 3], T @ G) for G in f.grasps]


def handle_points(kb: KnowledgeBase, fact: Fact, frames: Frames = local_frames) -> list[Array]:
    """``(handle-reachable a)``: the handle's open position (world point)."""
    return [t.point for t in handle_targets(kb, fact, frames)[:1]]


#: Points and end-effector targets of the geometric predicates this module knows.
POINTS: dict[str, Points] = {POUR_FRAME_REACHABLE: pour_points, HANDLE_REACHABLE: handle_points}
TARGETS: dict[str, Targets] = {POUR_FRAME_REACHABLE: pour_targets, HANDLE_REACHABLE: handle_targets}


# ------------------------------------------------------------------------- functions
def acting_manipulator(kb: KnowledgeBase, name: str, arms: list[str] | None = None) -> str:
    """The world's only manipulator, else the one holding ``name``.

    ``arms``: the world's manipulators, if the caller knows them (they are looked up otherwise).
    """
    arms = kb.instances(CARE.Manipulator) if arms is None else arms
    if len(arms) == 1:
        return arms[0]
    holder = kb.graph.value(WORLD[name], CARE.bound)
    if isinstance(holder, URIRef):
        return local_name(holder)
    if len(arms) != 1:
        raise UserError(
            f"cannot tell which manipulator acts on {name}: the world has "
            f"{len(arms)} ({', '.join(arms) or 'none'})"
        )
    return arms[0]


class WithinReach:
    """Distance-based reachability: a target point within ``radius`` of the acting arm's base."""

    def __init__(self, points: Points, radius: float = DEFAULT_REACH) -> None:
        self.points = points
        self.radius = float(radius)
        self.frames = FrameCache()
        self._arms: list[str] | None = None  # the world's manipulators, until objects change

    def __call__(self, kb: KnowledgeBase, fact: Fact) -> bool:
        if self._arms is None:
            self._arms = kb.instances(CARE.Manipulator)
        base = kb.pose(acting_manipulator(kb, fact.args[0], self._arms))[:3, 3]
        r2 = self.radius * self.radius
        for p in self.points(kb, fact, self.frames):
            d = p - base
            if float(d @ d) <= r2:
                return True
        return False

    def forget(self, names: Iterable[str]) -> None:
        self.frames.forget(names)
        self._arms = None


class FramesReachable:
    """Frame-based reachability: one of the targets' end-effector frames is reachable."""

    def __init__(self, targets: Targets, reachable: FrameReachability) -> None:
        self.targets = targets
        self.reachable = reachable
        self.frames = FrameCache()

    def __call__(self, kb: KnowledgeBase, fact: Fact) -> bool:
        return any(self.reachable(t.ee) for t in self.targets(kb, fact, self.frames))

    def forget(self, names: Iterable[str]) -> None:
        self.frames.forget(names)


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
        for predicate, points in POINTS.items():
            registry.register(predicate, WithinReach(points, radius))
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

    def forget(self, names: Iterable[str]) -> None:
        """Objects removed, added or edited: functions that cache per object (``forget``) drop them."""
        for fn in self._fns.values():
            forget = getattr(fn, "forget", None)
            if forget is not None:
                forget(names)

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
