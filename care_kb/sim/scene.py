"""The simulated scene from the KB: a floor, every object's body, the robot on its pedestal.

:func:`build_scene` creates, in one physics client, one body per simulated KB object (see
:func:`care_kb.sim.objects.simulated_objects`; a drawer shares its night stand's body as a
link on a prismatic joint), the robot from the shared URDF at the manipulator's KB base pose
(``useFixedBase``), and a pedestal box from the floor up to that base. :class:`Scene` maps
each KB name to its :class:`SimObject` (body id, link, joint).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from care_kb.errors import UserError
from care_kb.geometry import make_pose
from care_kb.kb import CARE, KnowledgeBase
from care_kb.robot.model import RobotModel, load_robot
from care_kb.sim._bullet import p
from care_kb.sim.arm import SimArm
from care_kb.sim.articulation import Articulation
from care_kb.sim.bodies import (
    body_frame,
    create_body,
    inertial_frame,
    link_frame,
    set_body_frame,
)
from care_kb.sim.objects import ObjectModel, plan_bodies
from care_kb.sim.parts import BodySpec, Part

Array = np.ndarray

FLOOR_RGBA = (0.82, 0.82, 0.8, 1.0)
PEDESTAL_RGBA = (0.35, 0.37, 0.4, 1.0)
PEDESTAL_SIZE = (0.30, 0.30)
"""Footprint (x, y) of the pedestal box under the robot's base."""
REST_DISTANCE = 1e-4
"""An object this close (m) to another body at the start rests on it (see :func:`settle`)."""
JOINT_FRICTION = 5.0
"""Force (N) / torque (N·m) holding a free drawer or door joint still: a little friction."""


@dataclass(frozen=True)
class SimObject:
    """One KB object in the simulator."""

    name: str
    body: int
    link: int
    """-1 when the object is its body's base; else the link (= joint) index of the body."""
    model: ObjectModel = field(repr=False)
    inertial: Array = field(repr=False, default_factory=lambda: np.eye(4))
    """The body's centre-of-mass frame in its base frame (see :func:`bodies.body_frame`)."""

    @property
    def articulation(self) -> Articulation | None:
        return self.model.articulation

    @property
    def joint(self) -> int | None:
        """The PyBullet joint index of a drawer's slide or a door's hinge."""
        return self.link if self.model.articulation is not None else None

    @property
    def dynamic(self) -> bool:
        return self.model.dynamic

    @property
    def grip(self) -> tuple[Part, ...]:
        return self.model.grip


@dataclass
class Scene:
    client: int
    objects: dict[str, SimObject]
    arm: SimArm
    manipulator: str
    floor: int
    pedestal: int | None

    def joint_value(self, name: str) -> float:
        obj = self.objects[name]
        if obj.joint is None:
            raise ValueError(f"{name} has no joint")
        return float(p.getJointState(obj.body, obj.joint, physicsClientId=self.client)[0])

    def set_joint_value(self, name: str, q: float, hold: bool = False) -> float:
        """Put a drawer's or door's joint at ``q`` (clamped to its limits), at rest. With
        ``hold`` a strong motor keeps it there (a hand holds it); else a little friction."""
        obj = self.objects[name]
        art = obj.articulation
        if art is None or obj.joint is None:
            raise ValueError(f"{name} has no joint")
        q = art.clamp(q)
        p.resetJointState(obj.body, obj.joint, q, 0.0, physicsClientId=self.client)
        if hold:
            p.setJointMotorControl2(obj.body, obj.joint, p.POSITION_CONTROL, targetPosition=q,
                                    force=1000.0, physicsClientId=self.client)
        else:
            p.setJointMotorControl2(obj.body, obj.joint, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                    force=JOINT_FRICTION, physicsClientId=self.client)
        return q

    def object_frame(self, name: str) -> Array:
        """The object's KB frame as the simulator has it now (a drawer: its joint-displaced
        frame; a door: its frame turned about the hinge)."""
        obj = self.objects[name]
        if obj.articulation is not None:
            return obj.articulation.frame_at(self.joint_value(name))
        if obj.link >= 0:
            return link_frame(self.client, obj.body, obj.link)
        return body_frame(self.client, obj.body, obj.inertial)


def manipulator_of(kb: KnowledgeBase, name: str | None = None) -> str:
    arms = kb.instances(CARE.Manipulator)
    if name is not None:
        if name not in arms:
            raise UserError(f"{name!r} is not a manipulator; expected one of: {', '.join(arms) or 'none'}")
        return name
    if not arms:
        raise UserError("the world has no care:Manipulator instance to stand the robot at")
    return arms[0]


def build_scene(client: int, kb: KnowledgeBase, manipulator: str | None = None,
                robot: RobotModel | None = None, q0: npt.ArrayLike | None = None) -> Scene:
    """Create the floor, every object, the pedestal and the robot (at ``q0``, default
    :data:`~care_kb.sim.arm.HOME_Q`, the hand open) in ``client``."""
    arm_name = manipulator_of(kb, manipulator)
    base = kb.pose(arm_name)
    robot = (robot or load_robot()).with_base(base)
    floor = create_floor(client)
    objects: dict[str, SimObject] = {}
    for plan in plan_bodies(kb):
        body = create_body(client, plan.spec, plan.pose)
        inertial = inertial_frame(client, body)
        for model in plan.objects:
            objects[model.name] = SimObject(model.name, body, model.link, model, inertial)
    pedestal = None
    height = float(base[2, 3])
    if height > 0.01:
        size = (*PEDESTAL_SIZE, height)
        pedestal = create_body(client, BodySpec((Part.box(size, (0.0, 0.0, height / 2),
                                                          PEDESTAL_RGBA),)),
                               make_pose(np.eye(3), (base[0, 3], base[1, 3], 0.0)))
    arm = SimArm(client, robot)
    if q0 is not None:
        arm.reset(q0)
    if pedestal is not None:
        p.setCollisionFilterPair(arm.body, pedestal, -1, -1, 0, physicsClientId=client)
    scene = Scene(client, objects, arm, arm_name, floor, pedestal)
    for obj in objects.values():
        if obj.articulation is not None:
            scene.set_joint_value(obj.name, obj.model.initial)
    settle(scene, [floor] + ([pedestal] if pedestal is not None else []))
    return scene


def create_floor(client: int) -> int:
    """The floor at z = 0: an unbounded plane (a half-space: nothing falls through it, however
    fast), drawn as an 8 m square. Every world has it, named or not in the KB (``care:Floor``)."""
    collision = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
    visual = p.createVisualShape(p.GEOM_BOX, halfExtents=[4.0, 4.0, 0.01], rgbaColor=list(FLOOR_RGBA),
                                 visualFramePosition=[0.0, 0.0, -0.01], physicsClientId=client)
    body = p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=collision,
                             baseVisualShapeIndex=visual, physicsClientId=client)
    if body < 0:
        raise RuntimeError("PyBullet could not create the floor")
    return int(body)


def settle(scene: Scene, supports: Iterable[int] = ()) -> None:
    """Let the free objects resting at their KB poses sleep there.

    An object within ``REST_DISTANCE`` of another body rests on it. Bullet integrates even a
    sleeping body in its first steps and its contacts settle by ~1e-5 m (a resting cylinder
    then creeps, ~1e-4 rad/s): so two steps are taken, the resting objects are put back at
    their KB poses and sent to sleep — they stay exactly there until something touches them or the
    hand takes them. Objects in the air fall, come to rest and then sleep. The arm and the
    joints are put back where they were."""
    client = scene.client
    free = [o for o in scene.objects.values() if o.dynamic and o.link < 0]
    bodies = {o.body for o in scene.objects.values()} | set(supports)
    resting = []
    for obj in free:
        p.changeDynamics(obj.body, -1, activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING,
                         physicsClientId=client)
        if any(p.getClosestPoints(obj.body, other, REST_DISTANCE, physicsClientId=client)
               for other in bodies if other != obj.body):
            resting.append((obj, body_frame(client, obj.body, obj.inertial)))
    joints = {name: scene.joint_value(name) for name, o in scene.objects.items()
              if o.articulation is not None}
    for _ in range(2):  # the first step makes the contact pairs; sleep sticks after the second
        p.stepSimulation(physicsClientId=client)
        for obj, frame in resting:
            set_body_frame(client, obj.body, frame, obj.inertial)
            p.changeDynamics(obj.body, -1, activationState=p.ACTIVATION_STATE_SLEEP,
                             physicsClientId=client)
    for name, q in joints.items():
        scene.set_joint_value(name, q)
    scene.arm.enforce()


def wake(client: int, obj: SimObject, sleeping: bool = True) -> None:
    """Wake a free object; ``sleeping=False`` keeps it awake (while a hand holds it)."""
    if not obj.dynamic or obj.link >= 0:
        return
    state = p.ACTIVATION_STATE_ENABLE_SLEEPING if sleeping else p.ACTIVATION_STATE_DISABLE_SLEEPING
    p.changeDynamics(obj.body, -1, activationState=p.ACTIVATION_STATE_WAKE_UP | state,
                     physicsClientId=client)
