"""What a constraint function sees of the world: a :class:`WorldView` plus cached class data.

The controller evaluates an activity's constraints every control step, so the functions read
*poses* through a :class:`WorldView` (the simulator's or the robot's read-back in the
controller, a KB-backed view in tests), never through SPARQL. *Class data* (grasp sets,
toolframes, ROIs, radii) does not change during an activity: :class:`ActivityContext` reads it
once from the knowledge base, at the activity's start, and caches it
(:mod:`care_kb.activity.args` resolves the constraint args through it).

The robot frames are ``ee`` (the palm; its z axis points along the fingers), ``thumb`` and
``forefinger`` (the fingertips). The activity layer never imports the robot: frames come in
through the view.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from rdflib import URIRef

from care_kb.geometry import invert
from care_kb.kb import KnowledgeBase
from care_kb.kb.objects import Grasp

Array = np.ndarray

ROBOT_FRAMES = ("ee", "thumb", "forefinger")


@runtime_checkable
class WorldView(Protocol):
    """The world as the controller sees it in one control step."""

    def pose(self, name: str) -> Array:
        """The instance's frame in the world (4×4); a held object's follows the hand."""
        ...

    def frame(self, name: str) -> Array:
        """A robot frame in the world (4×4): ``"ee"``, ``"thumb"`` or ``"forefinger"``."""
        ...

    def held(self) -> str | None:
        """The object bound to the hand, if any."""
        ...


@dataclass(frozen=True)
class LiquidReading:
    """What the world shows of the liquid in one container (a simulator's view has it; a
    KB-backed view has none): pour constraints read it."""

    volume: float
    """m³ inside now"""
    critical_angle: float
    """the tilt (rad) at which the liquid reaches the lip"""
    poured: float
    """m³ poured since the container was last upright"""
    flow: float
    """m³/s pouring out now"""
    opening: float = 0.0
    """the mouth's radius (m) the liquid leaves over (the lip is this far from its centre)"""
    stream_speed: Callable[[float], float] | None = None
    """the speed (m/s) a stream would leave the lip with at a tilt (rad), the volume as now:
    0 where nothing would flow (the liquid model's; the pour aims its landing with it)"""


class KBWorldView:
    """A :class:`WorldView` from the knowledge base's poses, robot frames given by the caller.

    Meant for tests and kinematic scripts: :meth:`set_frames` moves the hand, :meth:`bind`
    attaches an object (its pose then follows ``ee`` rigidly, as the simulator's fixed
    constraint would), :meth:`release` drops it where it is. Poses changed here live in the
    view only; the KB is not written.
    """

    def __init__(
        self,
        kb: KnowledgeBase,
        ee: Array | None = None,
        thumb: Array | None = None,
        forefinger: Array | None = None,
    ) -> None:
        self.kb = kb
        self._frames: dict[str, Array] = {}
        self._poses: dict[str, Array] = {}
        self._held: str | None = None
        self._grip = np.eye(4)
        self.set_frames(np.eye(4) if ee is None else ee, thumb, forefinger)

    def set_frames(self, ee: Array, thumb: Array | None = None, forefinger: Array | None = None) -> None:
        """Move the hand; fingers not given keep their pose relative to ``ee``."""
        ee = np.array(ee, dtype=float)
        old = self._frames.get("ee")
        for name, given in (("thumb", thumb), ("forefinger", forefinger)):
            if given is not None:
                self._frames[name] = np.array(given, dtype=float)
            elif old is not None and name in self._frames:
                self._frames[name] = ee @ invert(old) @ self._frames[name]
            else:
                self._frames[name] = ee.copy()
        self._frames["ee"] = ee

    def pose(self, name: str) -> Array:
        if name == self._held:
            return np.asarray(self._frames["ee"] @ self._grip, dtype=float)
        if name in self._poses:
            return self._poses[name].copy()
        return self.kb.pose(name)

    def set_pose(self, name: str, T: Array) -> None:
        self._poses[name] = np.array(T, dtype=float)

    def frame(self, name: str) -> Array:
        try:
            return self._frames[name].copy()
        except KeyError:
            raise KeyError(f"no robot frame {name!r}; expected one of {', '.join(ROBOT_FRAMES)}") from None

    def held(self) -> str | None:
        return self._held

    def bind(self, name: str) -> None:
        """Attach ``name`` to the hand where it is now."""
        self._grip = invert(self._frames["ee"]) @ self.pose(name)
        self._held = name

    def release(self) -> str | None:
        """Detach the held object, leaving it where it is; returns its name."""
        name = self._held
        if name is not None:
            self._poses[name] = self.pose(name)
        self._held = None
        return name


class ActivityContext:
    """A :class:`WorldView` for the per-step poses plus class data read once from the KB.

    Constraint functions receive it as their first argument. ``pose``, ``frame`` and
    ``held`` go to the view every call; :meth:`class_data` caches.
    """

    def __init__(self, world: WorldView, kb: KnowledgeBase) -> None:
        self.world = world
        self.kb = kb
        self._cache: dict[tuple[str, str], Any] = {}
        self.next_use: dict[str, tuple[str, tuple[str, ...]]] = {}
        """Per object, the next action that uses it on the plan the person most probably
        follows (``(name, args)``; empty without goal recognition): set from above (the
        session's goal posterior), read by the put-down's spot preference."""

    def pose(self, name: str) -> Array:
        return np.asarray(self.world.pose(name), dtype=float)

    def frame(self, name: str) -> Array:
        return np.asarray(self.world.frame(name), dtype=float)

    def held(self) -> str | None:
        return self.world.held()

    def liquid(self, name: str) -> LiquidReading | None:
        """The liquid in ``name``, when the view has a liquid model (an optional capability
        of a :class:`WorldView`: ``liquid(name)``) and ``name`` is a container in it."""
        read = getattr(self.world, "liquid", None)
        return None if read is None else read(name)

    def gap(self, a: str, b: str) -> float | None:
        """The clearance (m) between two objects' shapes (≤ 0: touching), when the view knows
        their shapes (an optional capability of a :class:`WorldView`: ``gap(a, b)``, the
        simulator's); None when it does not (a KB-backed view knows frames only)."""
        measure = getattr(self.world, "gap", None)
        gap = None if measure is None else measure(a, b)
        return None if gap is None else float(gap)

    # ------------------------------------------------------------ class data (cached)
    def class_data(self, name: str, key: str, read: Any) -> Any:
        """``read()`` once per (instance, key); later calls return the cached value."""
        cache_key = (name, key)
        if cache_key not in self._cache:
            self._cache[cache_key] = read()
        return self._cache[cache_key]

    def grasps(self, name: str) -> tuple[Grasp, ...]:
        return tuple(self.class_data(name, "grasp", lambda: self.kb.grasps(name)))

    def relative_pose(self, name: str, prop: URIRef) -> Array | None:
        return self.class_data(name, f"pose:{prop}", lambda: self.kb.relative_pose(name, prop))

    def relative_vector(self, name: str, prop: URIRef) -> Array | None:
        return self.class_data(name, f"vector:{prop}", lambda: self.kb.relative_vector(name, prop))

    def value(self, name: str, prop: URIRef) -> Any:
        return self.class_data(name, f"value:{prop}", lambda: self.kb.value(name, prop))

    def roi(self, name: str) -> Array | None:
        return self.class_data(name, "roi", lambda: self.kb.roi(name))

    def kb_class_of(self, name: str) -> URIRef:
        return self.class_data(name, "class", lambda: self.kb.class_of(name))


def kinematic_view(
    kb: KnowledgeBase, ee: Array, finger_offsets: Mapping[str, Array] | None = None
) -> KBWorldView:
    """A :class:`KBWorldView` whose fingertips sit at fixed offsets in the ``ee`` frame.

    Default offsets: thumb ``(0, −0.05, 0.10)``, forefinger ``(0, 0.05, 0.10)`` (the open hand).
    """
    offsets = dict(
        finger_offsets or {"thumb": np.array([0.0, -0.05, 0.10]), "forefinger": np.array([0.0, 0.05, 0.10])}
    )
    ee = np.asarray(ee, dtype=float)
    frames = {}
    for name, off in offsets.items():
        T = np.eye(4)
        T[:3, 3] = off
        frames[name] = ee @ T
    return KBWorldView(kb, ee, frames.get("thumb"), frames.get("forefinger"))


@dataclass(frozen=True)
class Skill:
    """A hand operation an end-effector constraint asks for: ``bind`` or ``release`` an object
    (``object`` None: release whatever is held)."""

    kind: str
    object: str | None = None

    def __str__(self) -> str:
        return self.kind if self.object is None else f"{self.kind} {self.object}"
