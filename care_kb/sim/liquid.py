"""Liquid in the simulated world: volumes in containers, pours as streams, spills.

Each step (:meth:`Liquids.step`) every container holding liquid is asked how much flows over
its lip at its tilt (:mod:`care_kb.sim.vessel`). What flows leaves the lip as a stream —
horizontally, in the downhill direction, at Torricelli's speed — and falls freely: it lands
in the first container whose opening it meets on the way down (the highest one under it),
or else on whatever surface is below (:data:`SurfaceBelow`, a ray test in the simulator:
the desk, a table, the floor), where it is recorded as spilled. Volume is conserved: what
left the sources is in the containers or in the spills.

The state is the simulator's (the physical world); the KB follows it on read-back
(``care:volume``, ``care:filled``, ``care:empty``, spill records; see
:mod:`care_kb.sim.world_facts`). A person sees the volumes (:meth:`Liquids.volume`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np
from rdflib import Literal, URIRef

from care_kb.geometry.stream import landing_at, lip_point
from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.namespaces import local_name
from care_kb.sim.vessel import Vessel, exit_speed, weir_flow

Array = np.ndarray
SurfaceBelow = Callable[[float, float, float, str | None], tuple[str | None, float]]
"""``(x, y, z, ignore) → (name of the body hit straight below, height of the hit)``, looking
through the object named ``ignore`` (the source); ``(None, z)`` when nothing is there."""

UPRIGHT_TILT = math.radians(10.0)
"""A container this close to upright is "upright again": what it poured since the last time
counts from zero (:meth:`Liquids.poured_since_upright`)."""
CATCH_TILT = math.radians(45.0)
"""A container tilted further than this catches no stream."""
TRACE = 1e-9
"""Volumes below this (m³, a thousandth of a millilitre) are nothing."""
DEFAULT_WALL = 0.003
"""A container's wall thickness (m) when its class states no care:thickness."""
DEFAULT_FILL = 0.5
"""A container the world says is filled, with no care:volume, holds this fraction of its
capacity."""


def container_model(kb: KnowledgeBase, name: str) -> ContainerModel | None:
    """The liquid geometry of ``name`` from its class (None: it states no care:capacity)."""
    capacity = kb.value(name, CARE.capacity)
    if capacity is None:
        return None
    inner = kb.number(name, CARE.radius) - float(kb.value(name, CARE.thickness, DEFAULT_WALL))
    mouth = float(kb.value(name, CARE.mouthRadius, inner))
    tool = kb.relative_pose(name, CARE.toolframe)
    centre = tool[:3, 3] if tool is not None else np.array([0.0, 0.0, kb.number(name, CARE.height)])
    return ContainerModel(Vessel.of_capacity(inner, float(capacity), mouth), np.array(centre, dtype=float))


def fill_of(kb: KnowledgeBase, name: str, model: ContainerModel) -> tuple[float, str | None]:
    """(volume, content) of ``name`` as the world states it (care:volume, care:filled)."""
    filled = kb.graph.value(kb.iri(name), CARE.filled)
    content = local_name(filled) if isinstance(filled, URIRef) else None
    stated = kb.graph.value(kb.iri(name), CARE.volume)
    if isinstance(stated, Literal):
        volume = float(stated.toPython())
    else:
        volume = DEFAULT_FILL * model.vessel.capacity if content is not None else 0.0
    return volume, content


@dataclass(frozen=True)
class ContainerModel:
    """One container's liquid geometry: its vessel and its mouth in the object's frame."""

    vessel: Vessel
    mouth: Array = field(repr=False)
    """The mouth's centre (the class's toolframe origin), object frame."""

    @property
    def opening(self) -> float:
        return self.vessel.mouth_radius

    @functools.cached_property
    def mouth_h(self) -> Array:
        """The mouth's centre in homogeneous coordinates."""
        return np.append(self.mouth, 1.0)


@dataclass
class Spill:
    """Liquid that landed on a surface: how much, of what, and where (the volume-weighted
    centre of where it landed)."""

    surface: str
    content: str | None
    volume: float = 0.0
    _moment: Array = field(default_factory=lambda: np.zeros(3), repr=False)

    @property
    def position(self) -> Array:
        return self._moment / self.volume if self.volume > 0.0 else self._moment.copy()

    def add(self, volume: float, where: Array) -> None:
        self.volume += volume
        self._moment = self._moment + volume * np.asarray(where, dtype=float)


@dataclass
class Stream:
    """This step's stream out of one container."""

    source: str
    rate: float
    """m³/s"""
    lip: Array
    landing: Array
    into: str | None
    """The container it fell into, or None (spilled onto :attr:`surface`)."""
    surface: str | None = None


class Liquids:
    """The liquid state of one simulated world."""

    def __init__(self, models: Mapping[str, ContainerModel], volumes: Mapping[str, float],
                 contents: Mapping[str, str | None], surface_below: SurfaceBelow) -> None:
        self.models = dict(models)
        for model in self.models.values():
            model.vessel.held(0.0)  # tabulate now, not on the first pour
        self._volume = {name: max(0.0, float(volumes.get(name, 0.0))) for name in self.models}
        self._content: dict[str, str | None] = {name: contents.get(name) for name in self.models}
        self._surface_below = surface_below
        self._poured: dict[str, float] = dict.fromkeys(self.models, 0.0)
        self._criticals: dict[str, tuple[float, float]] = {}
        self.left: dict[str, float] = dict.fromkeys(self.models, 0.0)
        """Volume that left each container over its lip, in all."""
        self.received: dict[str, float] = dict.fromkeys(self.models, 0.0)
        """Volume each container caught from streams, in all."""
        self.spills: dict[str, Spill] = {}
        self.streams: list[Stream] = []
        """The streams of the last step."""
        self.version = 0
        """Counts the steps that moved liquid (read-back writes only after a change)."""

    @classmethod
    def from_kb(cls, kb: KnowledgeBase, names: Iterable[str], surface_below: SurfaceBelow) -> Liquids:
        """The containers among ``names`` (the simulated objects) with their fills."""
        models: dict[str, ContainerModel] = {}
        volumes: dict[str, float] = {}
        contents: dict[str, str | None] = {}
        for name in sorted(names):
            if not kb.is_a(name, CARE.Container):
                continue
            model = container_model(kb, name)
            if model is None:
                continue
            models[name] = model
            volumes[name], contents[name] = fill_of(kb, name, model)
        return cls(models, volumes, contents, surface_below)

    # -- what a person sees ------------------------------------------------------------
    def volume(self, name: str) -> float:
        return self._volume[name]

    def content(self, name: str) -> str | None:
        return self._content[name] if self._volume[name] > TRACE else None

    @property
    def spilled(self) -> float:
        return sum(s.volume for s in self.spills.values())

    def total(self) -> float:
        """Every drop in the world: in containers and spilled (conserved)."""
        return sum(self._volume.values()) + self.spilled

    def flowing(self, name: str) -> float:
        """The rate (m³/s) at which ``name`` poured in the last step."""
        return sum(s.rate for s in self.streams if s.source == name)

    def poured_since_upright(self, name: str) -> float:
        """Volume ``name`` poured since it was last upright (a pour in progress)."""
        return self._poured[name]

    def critical_angle(self, name: str) -> float:
        """The tilt (rad) at which ``name``'s liquid reaches its lip now."""
        return self._critical(name, self._volume[name])

    def stream_speed(self, name: str, tilt: float) -> float:
        """The speed (m/s) a stream would leave ``name``'s lip with at ``tilt`` (rad) and its
        volume now — what :meth:`step` gives it; 0 where nothing would flow. The pour's aim
        predicts the landing with it before the stream runs."""
        V = self._volume[name]
        if V <= TRACE or tilt < self._critical(name, V):
            return 0.0
        model = self.models[name]
        head = model.vessel.head(V, tilt)
        return exit_speed(head) if weir_flow(head, model.opening) > 0.0 else 0.0

    def _critical(self, name: str, volume: float) -> float:
        """The critical angle of ``volume`` in ``name``, remembered until the volume changes
        (it changes only while liquid flows)."""
        cached = self._criticals.get(name)
        if cached is None or cached[0] != volume:
            cached = self._criticals[name] = (volume, self.models[name].vessel.critical_angle(volume))
        return cached[1]

    # -- changes -------------------------------------------------------------------------
    def set_volume(self, name: str, volume: float, content: str | None) -> None:
        self._volume[name] = max(0.0, float(volume))
        self._content[name] = content if volume > TRACE else None

    def step(self, dt: float, frame: Callable[[str], Array],
             tilt: Callable[[str], float] | None = None) -> list[Stream]:
        """Pour for ``dt`` seconds with the containers at ``frame(name)`` (4×4, world);
        ``tilt(name)`` (rad from upright), if given, is a cheaper read of the tilt alone: a
        container that does not flow needs no frame."""
        self.streams = []
        if dt <= 0.0:
            return self.streams
        frames: dict[str, Array] = {}

        def frame_of(name: str) -> Array:
            T = frames.get(name)
            if T is None:
                T = frames[name] = np.asarray(frame(name), dtype=float)
            return T

        for name, model in self.models.items():
            V = self._volume[name]
            if V <= TRACE:
                continue
            if tilt is not None:
                angle = tilt(name)
            else:
                angle = math.acos(max(-1.0, min(1.0, float(frame_of(name)[2, 2]))))
            if angle <= UPRIGHT_TILT:
                self._poured[name] = 0.0
            if angle < self._critical(name, V):
                continue
            head = model.vessel.head(V, angle)
            rate = weir_flow(head, model.opening)
            if rate <= 0.0:
                continue
            T = frame_of(name)
            out = min(V, rate * dt)
            self._volume[name] = V - out
            self.left[name] += out
            self._poured[name] += out
            stream = self._stream(name, T, model, exit_speed(head), out / dt, frame_of)
            self.streams.append(stream)
            content = self._content[name]
            if stream.into is not None:
                into = stream.into
                if self._volume[into] <= TRACE:
                    self._content[into] = content
                self._volume[into] += out
                self.received[into] += out
            else:
                key = stream.surface or "nowhere"
                spill = self.spills.get(key)
                if spill is None:
                    spill = self.spills[key] = Spill(key, content)
                spill.add(out, stream.landing)
            if self._volume[name] <= TRACE:
                self._volume[name] = 0.0
        if self.streams:
            self.version += 1
        return self.streams

    def _stream(self, name: str, T: Array, model: ContainerModel, speed: float, rate: float,
                frame_of: Callable[[str], Array]) -> Stream:
        lip, direction = lip_point(T, model.mouth, model.opening)
        velocity = speed * direction
        best: tuple[float, str, Array] | None = None
        for other, om in self.models.items():
            if other == name:
                continue
            To = frame_of(other)
            if float(To[2, 2]) < math.cos(CATCH_TILT):
                continue
            centre = (To @ om.mouth_h)[:3]
            hit = landing_at(lip, velocity, float(centre[2]))
            if hit is None:
                continue
            if math.hypot(hit[0] - centre[0], hit[1] - centre[1]) <= om.opening and (
                    best is None or centre[2] > best[0]):
                best = (float(centre[2]), other, hit)
        if best is not None:
            return Stream(name, rate, lip, best[2], best[1])
        surface, z = self._surface_below(float(lip[0]), float(lip[1]), float(lip[2]), name)
        hit = landing_at(lip, velocity, z)
        landing = hit if hit is not None else np.array([lip[0], lip[1], z])
        if surface is not None:  # the ray went straight down; where the stream lands may differ
            surface2, z2 = self._surface_below(float(landing[0]), float(landing[1]), float(lip[2]), name)
            if surface2 != surface:
                surface = surface2
                hit = landing_at(lip, velocity, z2)
                landing = hit if hit is not None else np.array([landing[0], landing[1], z2])
        return Stream(name, rate, lip, landing, None, surface)
