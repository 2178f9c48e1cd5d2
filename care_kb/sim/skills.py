"""Hand skills: ``bind`` (close the fingers on an object, then hold it) and ``release``.

Closing: each finger moves along ``ee``'s y axis (the thumb from −y, the forefinger from +y)
until it meets the object — the object's parts are intersected with lines across the hand
at several depths along the fingers, and each finger stops at the first surface it meets
(:func:`finger_closure`). A finger that meets nothing closes fully.

Holding a portable object: a PyBullet fixed constraint (``JOINT_FIXED``) between the ``ee``
link and the object, keeping their relative pose at the bind; collisions between the hand
and the object are off while it is held (the fingers touch it exactly). In the kinematic
mode the object is also put at ``ee · (ee⁻¹ · object at bind)`` after every arm move, so it
follows the hand exactly.

Holding a drawer's handle or a door's knob: no constraint (it would fight the joint); the
hand's motion drives the joint (:meth:`Articulation.follow`): along the slide for a drawer,
about the hinge for a door, clamped to the joint's limits.

``release`` removes the constraint, opens the fingers and turns the collisions back on.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from care_kb.geometry import invert, pose_to_xyz_quat
from care_kb.robot.model import MAX_OPENING
from care_kb.sim._bullet import p
from care_kb.sim.arm import Mode
from care_kb.sim.bodies import com_frame, set_body_frame
from care_kb.sim.parts import Part, chords
from care_kb.sim.scene import Scene, wake

Array = np.ndarray

CONSTRAINT_FORCE = 500.0
"""Largest force (N) the hand↔object constraint applies (PyBullet ``maxForce``)."""
FINGER_SAMPLES = 5
"""Lines across the hand, from the finger roots to the tips, that the closing tests."""


@dataclass(frozen=True)
class Closure:
    thumb: float
    forefinger: float
    thumb_contact: bool
    forefinger_contact: bool

    @property
    def opening(self) -> float:
        return self.thumb + self.forefinger

    @property
    def contact(self) -> bool:
        return self.thumb_contact and self.forefinger_contact


def finger_closure(parts: Sequence[Part], ee_in_object: Array, reach: tuple[float, float],
                   start: tuple[float, float], upper: tuple[float, float],
                   samples: int = FINGER_SAMPLES) -> Closure:
    """Finger joint values (thumb, forefinger) after closing on ``parts``.

    ``ee_in_object`` is the ``ee`` pose in the parts' frame; the thumb's inner face is at
    ``y = −q_thumb`` of ``ee``, the forefinger's at ``y = +q_forefinger``, along the fingers
    from ``reach[0]`` to ``reach[1]`` on ``ee``'s z axis; ``start`` are the joint values
    before closing (a finger already inside the object stays where it is)."""
    y = ee_in_object[:3, 1]
    thumb, fore = 0.0, 0.0
    thumb_hit = fore_hit = False
    for s in np.linspace(reach[0], reach[1], samples):
        origin = ee_in_object[:3, 3] + s * ee_in_object[:3, 2]
        spans = chords(parts, origin, y)
        entries = [a for a, b in spans if b > -start[0] and a < start[1]]
        exits = [b for a, b in spans if b > -start[0] and a < start[1]]
        if entries:
            t_thumb = max(-start[0], min(entries))  # the thumb comes from -y
            if t_thumb <= 0:
                thumb = max(thumb, -t_thumb)
                thumb_hit = True
        if exits:
            t_fore = min(start[1], max(exits))  # the forefinger comes from +y
            if t_fore >= 0:
                fore = max(fore, t_fore)
                fore_hit = True
    return Closure(min(thumb, upper[0]), min(fore, upper[1]), thumb_hit, fore_hit)


@dataclass
class Binding:
    """The hand holding one object."""

    name: str
    closure: Closure
    constraint: int | None = None
    ee_to_object: Array = field(default_factory=lambda: np.eye(4), repr=False)
    joint_at_bind: float = 0.0
    hand_at_bind: Array = field(default_factory=lambda: np.zeros(3), repr=False)

    @property
    def articulated(self) -> bool:
        return self.constraint is None


class Hand:
    """Bind and release for the robot of one scene."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.binding: Binding | None = None

    @property
    def bound(self) -> str | None:
        return self.binding.name if self.binding is not None else None

    def _collisions(self, name: str, enable: bool) -> None:
        obj = self.scene.objects[name]
        arm = self.scene.arm
        links = [obj.link] if obj.link >= 0 else [-1]
        for hand_link in arm.hand_links:
            for link in links:
                p.setCollisionFilterPair(arm.body, obj.body, hand_link, link, int(enable),
                                         physicsClientId=self.scene.client)

    def bind(self, name: str, mode: Mode) -> Binding:
        scene = self.scene
        if name not in scene.objects:
            raise ValueError(f"unknown simulated object {name!r}; expected one of: "
                             f"{', '.join(sorted(scene.objects))}")
        if self.binding is not None:
            if self.binding.name == name:
                return self.binding
            raise ValueError(f"the hand already holds {self.binding.name}; release it first")
        obj = scene.objects[name]
        if not obj.dynamic and obj.articulation is None:
            raise ValueError(f"{name} is static (care:mass 0) and has no joint: it cannot be held")
        arm = scene.arm
        ee = arm.link_pose("ee")
        frame = scene.object_frame(name)
        upper = (float(arm.robot.finger_upper[0]), float(arm.robot.finger_upper[1]))
        start = arm.finger_positions()
        closure = finger_closure(obj.grip, invert(frame) @ ee, arm.finger_reach(),
                                 (float(start[0]), float(start[1])), upper)
        self._collisions(name, False)
        wake(scene.client, obj, sleeping=False)
        arm.set_fingers((closure.thumb, closure.forefinger), mode)
        if obj.articulation is not None:
            q = scene.joint_value(name)
            scene.set_joint_value(name, q, hold=True)
            self.binding = Binding(name, closure, None, invert(ee) @ frame, q, ee[:3, 3].copy())
            return self.binding
        parent = invert(arm.ee_com()) @ com_frame(scene.client, obj.body, -1)
        pos, quat = pose_to_xyz_quat(parent)
        cid = p.createConstraint(
            arm.body, arm.ee_link, obj.body, -1, p.JOINT_FIXED, [0.0, 0.0, 0.0],
            [float(v) for v in pos], [0.0, 0.0, 0.0],
            parentFrameOrientation=[float(v) for v in quat],
            childFrameOrientation=[0.0, 0.0, 0.0, 1.0],
            physicsClientId=scene.client)
        p.changeConstraint(cid, maxForce=CONSTRAINT_FORCE, physicsClientId=scene.client)
        self.binding = Binding(name, closure, cid, invert(ee) @ frame)
        return self.binding

    def release(self, mode: Mode, opening: float = MAX_OPENING) -> str | None:
        """Let go (if holding anything) and open the hand; the name of what was held."""
        binding = self.binding
        if binding is None:
            self.scene.arm.set_fingers((opening / 2, opening / 2), mode)
            return None
        self.binding = None
        if binding.constraint is not None:
            p.removeConstraint(binding.constraint, physicsClientId=self.scene.client)
        else:
            name = binding.name
            self.scene.set_joint_value(name, self.scene.joint_value(name), hold=False)
        self.scene.arm.set_fingers((opening / 2, opening / 2), mode)
        self._collisions(binding.name, True)
        wake(self.scene.client, self.scene.objects[binding.name])
        return binding.name

    def follow(self, mode: Mode) -> None:
        """After the arm moved: the held object goes with the hand (kinematic mode; the
        constraint does it under dynamics), a held handle drives its joint."""
        binding = self.binding
        if binding is None:
            return
        scene = self.scene
        ee = scene.arm.link_pose("ee")
        obj = scene.objects[binding.name]
        if obj.articulation is not None:
            q = obj.articulation.follow(binding.joint_at_bind, binding.hand_at_bind, ee[:3, 3])
            scene.set_joint_value(binding.name, q, hold=True)
        elif mode == "kinematic":
            set_body_frame(scene.client, obj.body, ee @ binding.ee_to_object, obj.inertial)
