"""Contact monitoring: what the arm (or the object it holds) is pressing into.

A real arm's collision detection stops it when a link meets something it was not meant to
touch. In the kinematic mode the simulated arm is put at each commanded configuration, so
nothing but this check stops it from pushing — with unbounded force — whatever it meets: a
bottle knocked off the desk by the forearm, a held cup pressed through the table.

:meth:`ContactMonitor.depths` asks PyBullet (``getClosestPoints`` with distance 0, so only
touching pairs; valid right after the arm was put at a configuration, before any physics step)
for the deepest penetration of

* any robot link into a KB object's body, counted from :data:`ARM_TOUCH` — except the hand's
  own links touching a ``graspable`` object, and any link touching a movable object that is
  ``allowed`` (the one an activity grasps): a hand handles things (a person driving the arm
  directly nudges the bottle they are about to take), so those touches are reported apart
  (:attr:`Contacts.touched`) and the caller bounds how deep and how far they may push it. The
  surface an activity touches is touched by what the hand holds (the wiper on the glass, the
  cup set down on the desk), never by the arm itself: the forearm has no business in the desk;
* the held object into any other KB object's body, counted from :data:`HELD_PRESS` (setting
  it down *on* a support is fine, pressing it into one is what this stops) — but the surface
  the active activity is meant to touch with it: the wiping constraints keep the edge on the
  glass and turn it flat there, the put-down lets go at its support; that contact is theirs.

The caller (:class:`~care_kb.control.controller.Controller`) compares with the depths before
the step: a step that makes any of them deeper is not taken (a contact hold).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from care_kb.sim._bullet import p
from care_kb.sim.scene import Scene

ARM_TOUCH = 1e-3
"""Penetration (m) of a robot link into an object from which it counts as a contact."""
HAND_TOUCH = 0.0
"""Penetration (m) from which the hand touching a graspable object it is not grasping counts
as a touch: any. Through the arm's compliant contacts (``sim.arm.CONTACT_STIFFNESS``) a
millimetre is a newton, enough to tip a bottle pushed near its top, so the push limits below
must see the touch from its first contact."""
HELD_PRESS = 1e-2
"""Penetration (m) of the held object into another object from which it counts."""
PUSH_LIMIT = 0.01
"""How far (m) the hand may push a graspable object it touches, from where the touch began …"""
PUSH_TILT = 0.03
"""… and how far (rad) it may tip it: a bottle nudged at its top tips over long before it slides 1 cm."""


@dataclass(frozen=True)
class Contacts:
    """Penetrations beyond the thresholds (m) by object: ``pressed`` — a robot link (or the
    held object) into something it must not press; ``touched`` — the hand on a graspable one."""

    pressed: dict[str, float]
    touched: dict[str, float]


@dataclass(frozen=True)
class LinkContact:
    """Where an arm link (not the hand's) meets an object it may not touch: the link's URDF
    name, the point on the link and the unit normal pointing away from the object (world),
    and the depth (m; negative: still that far apart)."""

    link: str
    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    depth: float


class ContactMonitor:
    """The contacts of one simulated scene's arm and held object."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self._names: dict[int, str] = {}
        for name, obj in sorted(scene.objects.items(), key=lambda kv: kv[1].link):
            self._names.setdefault(obj.body, name)  # a body's contacts named by its base object

    def body_of(self, name: str) -> int:
        return self.scene.objects[name].body

    def near(self, held: str | None, within: float) -> bool:
        """Whether any robot link, or the held object, is within ``within`` metres of a KB
        object's body (the broad test: nothing near, nothing to press into in one step)."""
        client, arm = self.scene.client, self.scene.arm.body
        held_body = self.body_of(held) if held is not None and held in self.scene.objects else None
        for body in self._names:
            if body == held_body:
                continue
            if p.getClosestPoints(arm, body, within, physicsClientId=client):
                return True
            if held_body is not None and p.getClosestPoints(held_body, body, within, physicsClientId=client):
                return True
        return False

    def depths(self, allowed: Iterable[str] = (), held: str | None = None,
               graspable: frozenset[str] = frozenset()) -> Contacts:
        """How far (m) each object is penetrated beyond its threshold (only those > 0)."""
        client, arm = self.scene.client, self.scene.arm.body
        hand = set(self.scene.arm.hand_links)
        objects = self.scene.objects
        meant = {self.body_of(n) for n in allowed if n in objects}
        held_body = self.body_of(held) if held is not None and held in objects else None
        out = Contacts({}, {})
        for body, name in self._names.items():
            if body == held_body:
                continue
            points = p.getClosestPoints(arm, body, 0.0, physicsClientId=client) or ()
            if points:
                if body in meant and objects[name].dynamic:  # the one an activity grasps: touched
                    self._deepest(out.touched, name, points, ARM_TOUCH)
                    points = ()
                elif name in graspable:
                    self._deepest(out.touched, name, [q for q in points if q[3] in hand], HAND_TOUCH)
                    points = [q for q in points if q[3] not in hand]
                self._deepest(out.pressed, name, points, ARM_TOUCH)
            if held_body is not None and body not in meant:
                self._deepest(out.pressed, name, p.getClosestPoints(held_body, body, 0.0,
                                                                    physicsClientId=client), HELD_PRESS)
        return out

    def link_contacts(self, within: float, allowed: Iterable[str] = ()) -> list[LinkContact]:
        """The arm links' closest points (within ``within`` m) to every KB object's body but
        the ``allowed`` movable ones (the held object, the one grasped) — the forearm over
        the bowl, the elbow at the desk: what a redundant arm can swing clear of without
        moving the hand. The hand's own links are not among them."""
        scene = self.scene
        client, arm = scene.client, scene.arm
        hand = set(arm.hand_links)
        names = {j: name for name, j in arm.link_index.items()}
        objects = scene.objects
        skip = {self.body_of(n) for n in allowed if n in objects and objects[n].dynamic}
        out = []
        for body in self._names:
            if body in skip:
                continue
            for q in p.getClosestPoints(arm.body, body, within, physicsClientId=client) or ():
                link = int(q[3])
                if link in hand or link not in names:
                    continue
                out.append(LinkContact(names[link], tuple(q[5]), tuple(q[7]), -float(q[8])))
        return out

    @staticmethod
    def _deepest(out: dict[str, float], name: str, points: Sequence[Sequence[Any]] | None,
                 threshold: float) -> None:
        for point in points or ():
            depth = -float(point[8]) - threshold  # contactDistance
            if depth > 0.0 and depth > out.get(name, 0.0):
                out[name] = depth


SLIDE_TOLERANCE = 2e-4
"""Deepening (m) in one step that still counts as sliding along a contact, not into it (a
held object carried along the desk at the depth it has)."""
PRESS_LIMIT = 5e-3
"""Beyond this depth past its threshold (m), any deepening counts: slow pressing adds up."""


def deepest(a: Contacts, b: Contacts) -> Contacts:
    """Per object, the deeper of two measurements (the arm at two poses)."""
    def each(x: dict[str, float], y: dict[str, float]) -> dict[str, float]:
        return {n: max(x.get(n, 0.0), y.get(n, 0.0)) for n in x.keys() | y.keys()}
    return Contacts(each(a.pressed, b.pressed), each(a.touched, b.touched))


def deeper(before: dict[str, float], after: dict[str, float]) -> list[str]:
    """The objects ``after`` presses into further than ``before`` did: by more than
    :data:`SLIDE_TOLERANCE`, or at all once past :data:`PRESS_LIMIT` (a contact hold's cause)."""
    out = []
    for name, d in after.items():
        was = before.get(name, 0.0)
        if d > was + SLIDE_TOLERANCE or (d > PRESS_LIMIT and d > was + 1e-9):
            out.append(name)
    return sorted(out)
