"""The facts the world shows: read off the simulator's geometry and liquid, never asserted.

On read-back the KB follows the physical world (docs/architecture.md, "Real time and the physical
world"). For the properties the ontology marks ``care:observed``:

* ``care:on`` — a portable object not in the hand, standing upright (within
  :data:`TIPPED_ANGLE`) with its frame (its bottom) within :data:`REST_DISTANCE` of a
  support's top, inside its region of interest, is on that support; the nearest such top if
  several. On the floor (its frame within :data:`REST_DISTANCE` of z = 0) it is on the
  floor, when the world has one (a ``care:Floor``). Anything else — held, in the air, lying
  tipped over — is on nothing;
* ``care:tipped true`` — not held and more than :data:`TIPPED_ANGLE` from upright (absent
  otherwise);
* ``care:bound``, ``care:free`` — what the hand holds (the object it is bound to, a handle
  included), and whether it holds nothing;
* ``care:volume``, ``care:filled``, ``care:empty`` — from the liquid's volumes: a container
  holding at least :data:`EMPTY_FRACTION` of its capacity is filled with its content, else
  empty;
* spills — one ``care:Spill`` per surface that liquid landed on (``world:spill_on_<name>``):
  its volume, content and where (``care:landedOn``, ``care:position``).

:func:`observed_changes` compares what the world shows with what the KB says and returns the
triples to add and remove, so a read-back writes only what changed.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterable
from typing import Any, Protocol

import numpy as np
from rdflib import RDF, RDFS, BNode, Graph, Literal, URIRef
from rdflib.namespace import XSD

from care_kb.geometry import tilt_angle
from care_kb.kb import CARE, WORLD, KnowledgeBase
from care_kb.kb.objects import pose_triples, pose_values, read_pose
from care_kb.kb.placement import RoiPlane, roi_plane
from care_kb.sim.liquid import Liquids, Spill

Array = np.ndarray
Triple = tuple[Any, Any, Any]

TIPPED_ANGLE = math.radians(30.0)
"""An object more than this far from upright lies tipped over (and is on nothing)."""
REST_DISTANCE = 0.015
"""An object's frame this close (m) to a support's top (or the floor) rests on it."""
EMPTY_FRACTION = 0.05
"""A container holding less than this fraction of its capacity is empty (a film, a few
drops: thesis Snippet 6's "not full" target, and a glass being poured into is filled once
this much is in it)."""
VOLUME_RESOLUTION = 1e-8
"""Volumes are written to the KB rounded to this (m³, a hundredth of a millilitre)."""
FLOOR_HEIGHT = 0.0


class PhysicalWorld(Protocol):
    """What :func:`observed_changes` reads of the simulator."""

    @property
    def bound(self) -> str | None: ...

    @property
    def manipulator(self) -> str: ...

    @property
    def grip(self) -> Array | None:
        """The hand's frame relative to the held object's (None: nothing held)."""

    def object_pose(self, name: str) -> Array: ...


def supports_of(kb: KnowledgeBase) -> list[RoiPlane]:
    """The top planes of the world's supports (with a region of interest and a pose)."""
    planes = []
    for s in kb.instances(CARE.Support):
        if kb.roi(s) is not None and kb.graph.value(WORLD[s], CARE.pose) is not None:
            planes.append(roi_plane(kb, s))
    return planes


def floor_of(kb: KnowledgeBase) -> str | None:
    floors = kb.instances(CARE.Floor)
    return floors[0] if floors else None


def resting_on(T: Array, planes: Iterable[RoiPlane], floor: str | None) -> str | None:
    """What an upright object with frame ``T`` stands on (see the module docstring)."""
    if tilt_angle(T) > TIPPED_ANGLE:
        return None
    best: tuple[float, str] | None = None
    for plane in planes:
        a, b, d = plane.coordinates(T[:3, 3])
        if abs(d) <= REST_DISTANCE and -1e-9 <= a <= 1 + 1e-9 and -1e-9 <= b <= 1 + 1e-9 and (
                best is None or abs(d) < best[0]):
            best = (abs(d), plane.name)
    if best is not None:
        return best[1]
    if floor is not None and abs(float(T[2, 3]) - FLOOR_HEIGHT) <= REST_DISTANCE:
        return floor
    return None


def filled_with(kb: KnowledgeBase, liquids: Liquids, name: str) -> str | None:
    """The content ``name`` is filled with (None: empty), from its volume."""
    capacity = liquids.models[name].vessel.capacity
    if liquids.volume(name) < EMPTY_FRACTION * capacity:
        return None
    return liquids.content(name)


def spill_name(surface: str) -> str:
    return f"spill_on_{surface}"


OBSERVED = (CARE.on, CARE.tipped, CARE.bound, CARE.free, CARE.volume, CARE.filled, CARE.empty)


class FactObserver:
    """:func:`observed_changes` for one simulated world, ten times a second, cheaply: the
    world's instances and its supports' planes are read once (again when the KB's types or
    a support's pose change), and when what the world shows is what it showed at the last
    read-back and nobody has changed an observed fact since, the KB is not read at all."""

    def __init__(self, kb: KnowledgeBase, world: PhysicalWorld, liquids: Liquids | None) -> None:
        self.kb, self.world, self.liquids = kb, world, liquids
        self._last: tuple[Any, ...] | None = None
        self._pending: tuple[Any, ...] | None = None
        self._stale = True
        self._planes: list[RoiPlane] = []
        self._support_nodes: set[Any] = set()
        self._portable: list[str] = []
        self._floor: str | None = None
        kb.subscribe(self._changed)

    def close(self) -> None:
        with contextlib.suppress(ValueError):
            self.kb.unsubscribe(self._changed)

    def _changed(self, change: Any) -> None:
        """Any change to an observed fact makes the next read-back compare with the KB; one
        to the world's types or a support's pose re-reads the instances and the planes."""
        for s, p, _ in (*change.added, *change.removed):
            if p in (RDF.type, RDFS.subClassOf, CARE.pose) or s in self._support_nodes:
                self._last = None
                self._stale = True
                return
            if p in OBSERVED:
                self._last = None

    def _refresh(self) -> None:
        kb = self.kb
        supports = kb.instances(CARE.Support)
        self._support_nodes = {kb.graph.value(WORLD[name], CARE.pose) for name in supports} - {None}
        self._planes = supports_of(kb)
        self._portable = kb.instances(CARE.Portable)
        self._floor = floor_of(kb)
        self._stale = False

    def changes(self, poses: dict[str, Array]) -> tuple[list[Triple], list[Triple]]:
        """(to add, to remove) for the world as ``poses`` and the liquid show it."""
        if self._stale:
            self._refresh()
        shown = self._shown(poses)
        if shown == self._last:
            return [], []
        add, remove = observed_changes(self.kb, self.world, self.liquids, poses, self._planes)
        self._pending = shown
        if not add and not remove:
            self._last = shown
        return add, remove

    def committed(self) -> None:
        """The read-back's transaction with :meth:`changes`' answer committed: the KB says
        what the world showed (a rolled-back one leaves the next read-back to compare again)."""
        self._last = self._pending

    def _shown(self, poses: dict[str, Array]) -> tuple[Any, ...]:
        held = self.world.bound
        rows: list[Any] = [held]
        for name in self._portable:
            T = poses.get(name)
            if T is None:
                continue
            tipped = held != name and tilt_angle(T) > TIPPED_ANGLE
            on = None if held == name or tipped else resting_on(T, self._planes, self._floor)
            rows.append((name, on, tipped))
        liquids = self.liquids
        if liquids is not None:
            for name in liquids.models:
                rows.append((name, round(liquids.volume(name) / VOLUME_RESOLUTION), liquids.content(name)))
            rows.extend((s.surface, round(s.volume / VOLUME_RESOLUTION)) for s in liquids.spills.values())
        return tuple(rows)


def observed_changes(kb: KnowledgeBase, world: PhysicalWorld, liquids: Liquids | None,
                     poses: dict[str, Array] | None = None,
                     planes: list[RoiPlane] | None = None) -> tuple[list[Triple], list[Triple]]:
    """(to add, to remove): the KB's observed facts made to match the world now."""
    g = kb.graph
    add: list[Triple] = []
    remove: list[Triple] = []
    planes = supports_of(kb) if planes is None else planes
    floor = floor_of(kb)
    held = world.bound

    def make(s: URIRef, p: URIRef, wanted: Any) -> None:
        """``s p wanted`` (None: no value) in place of what the KB has."""
        current = list(g.objects(s, p))
        if wanted is None:
            remove.extend((s, p, o) for o in current)
        elif current != [wanted]:
            remove.extend((s, p, o) for o in current if o != wanted)
            if wanted not in current:
                add.append((s, p, wanted))

    arm = WORLD[world.manipulator]
    make(arm, CARE.free, Literal(held is None))
    grip = world.grip
    for name in kb.instances(CARE.Graspable):
        make(WORLD[name], CARE.bound, arm if held == name else None)
        _grip_changes(g, WORLD[name], grip if held == name else None, add, remove)
    for name in kb.instances(CARE.Portable):
        if poses is not None and name not in poses:
            continue
        T = poses[name] if poses is not None else world.object_pose(name)
        iri = WORLD[name]
        in_hand = held == name
        tipped = not in_hand and tilt_angle(T) > TIPPED_ANGLE
        on = None if in_hand or tipped else resting_on(T, planes, floor)
        make(iri, CARE.on, None if on is None else WORLD[on])
        make(iri, CARE.tipped, Literal(True) if tipped else None)
    if liquids is not None:
        for name in liquids.models:
            iri = WORLD[name]
            volume = round(liquids.volume(name) / VOLUME_RESOLUTION) * VOLUME_RESOLUTION
            current = g.value(iri, CARE.volume)
            if not isinstance(current, Literal) or not _same_volume(current, volume):
                make(iri, CARE.volume, Literal(volume, datatype=XSD.double))
            content = filled_with(kb, liquids, name)
            make(iri, CARE.filled, None if content is None else WORLD[content])
            make(iri, CARE.empty, Literal(content is None))
        for spill in liquids.spills.values():
            add_spill = _spill_changes(kb, spill)
            add.extend(add_spill[0])
            remove.extend(add_spill[1])
    return add, remove


GRIP_TOLERANCE = 1e-4
"""A grip (m, and quaternion components) within this of the KB's is the same grip."""


def _grip_changes(g: Graph, iri: URIRef, wanted: Array | None, add: list[Triple],
                  remove: list[Triple]) -> None:
    """``iri care:grip [pose]`` made to say ``wanted`` (None: not held, no grip): written once
    when the hand takes the object (constant while it holds it), removed when it lets go."""
    nodes = list(g.objects(iri, CARE.grip))
    if wanted is not None and len(nodes) == 1 and np.allclose(
            pose_values(read_pose(g, nodes[0])), pose_values(wanted), atol=GRIP_TOLERANCE):
        return
    for node in nodes:
        remove.append((iri, CARE.grip, node))
        remove.extend(g.triples((node, None, None)))
    if wanted is not None:
        node = BNode()
        add.append((iri, CARE.grip, node))
        add.extend(pose_triples(node, wanted))


def _spill_changes(kb: KnowledgeBase, spill: Spill) -> tuple[list[Triple], list[Triple]]:
    g = kb.graph
    iri = WORLD[spill_name(spill.surface)]
    add: list[Triple] = []
    remove: list[Triple] = []
    volume = round(spill.volume / VOLUME_RESOLUTION) * VOLUME_RESOLUTION
    if (iri, RDF.type, CARE.Spill) not in g:
        add += [(iri, RDF.type, CARE.Spill), (iri, RDFS.label, Literal(f"spill on {spill.surface}"))]
        if kb.has_instance(spill.surface):
            add.append((iri, CARE.landedOn, WORLD[spill.surface]))
        if spill.content is not None:
            add.append((iri, CARE.content, WORLD[spill.content]))
    current = g.value(iri, CARE.volume)
    if isinstance(current, Literal) and _same_volume(current, volume):
        return add, remove
    if current is not None:
        remove.append((iri, CARE.volume, current))
    add.append((iri, CARE.volume, Literal(volume, datatype=XSD.double)))
    for old in list(g.objects(iri, CARE.position)):
        remove.extend(g.triples((old, None, None)))
        remove.append((iri, CARE.position, old))
    node = BNode()
    x, y, z = (round(float(v), 4) for v in spill.position)
    add += [(iri, CARE.position, node), (node, RDF.type, CARE.Vector),
            (node, CARE.x, Literal(x, datatype=XSD.double)),
            (node, CARE.y, Literal(y, datatype=XSD.double)),
            (node, CARE.z, Literal(z, datatype=XSD.double))]
    return add, remove


def _same_volume(literal: Literal, volume: float) -> bool:
    return abs(float(literal.toPython()) - volume) <= 0.5 * VOLUME_RESOLUTION
