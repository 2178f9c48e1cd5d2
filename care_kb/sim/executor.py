"""The executor: a PyBullet simulation of the KB's world that the controller drives.

    with Executor(kb, mode="kinematic") as sim:
        sim.set_joint_targets(q)      # IK output
        sim.step(4)                   # physics for the free objects (1/240 s a step)
        sim.bind("bottle")            # close the fingers, hold it
        ...
        sim.release()
        sim.advance(0.01)             # the world for a control step: physics and liquid
        sim.read_back()               # poses and observed facts into the KB, one transaction
        sim.snapshot("view.png")      # the user's view (thesis Fig. 33)

Each executor owns its physics client (``DIRECT`` unless ``gui=True``) and passes its id to
every PyBullet call, so several coexist (tests, a planner's look-ahead) and none uses the
global default client. Modes (see :mod:`care_kb.sim.arm`): ``dynamic`` — position control,
the default; ``kinematic`` — the arm is put at its targets at once, what teleoperation uses.

The executor is the physical world: rigid bodies on a floor (PyBullet), and liquid in the
containers (:mod:`care_kb.sim.liquid`). :meth:`Executor.advance` moves both on by a control
step's simulated time, physics in fixed steps of ``time_step``; :meth:`Executor.read_back`
writes what moved and the facts the world shows (:mod:`care_kb.sim.world_facts`) to the KB.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np
import numpy.typing as npt

from care_kb.errors import ValidationError
from care_kb.geometry import invert, rotation_angle
from care_kb.kb import KnowledgeBase, observed
from care_kb.kb.events import Triple
from care_kb.robot.kinematics import finger_positions
from care_kb.robot.model import RobotModel
from care_kb.sim._bullet import p
from care_kb.sim.arm import HOME_Q, Mode
from care_kb.sim.bodies import set_body_frame
from care_kb.sim.camera import Camera, render, user_seat
from care_kb.sim.liquid import Liquids
from care_kb.sim.png import write_png
from care_kb.sim.scene import Scene, SimObject, build_scene, wake
from care_kb.sim.skills import Binding, Hand
from care_kb.sim.world_facts import FactObserver, floor_of, observed_changes

Array = np.ndarray

TIME_STEP = 1.0 / 240.0
GRAVITY = -9.81
MOVED_POSITION = 1e-6
"""read_back writes an object whose frame moved more than this (m) …"""
MOVED_ANGLE = 1e-6
"""… or turned more than this (rad) from its KB pose."""
_MODES = ("kinematic", "dynamic")
_DYNAMIC_GROUP = 1
_RAY_HIDDEN = 1 << 10
_RAY_VISIBLE = -1 ^ _RAY_HIDDEN
"""Collision groups: Bullet puts a dynamic body in group 1 (mask all) and a static one in
group 2; a ray for the liquid's stream tests every group but :data:`_RAY_HIDDEN`, and the
dynamic bodies it looks through are moved there meanwhile."""


GAP_RANGE = 0.05
"""How far (m) :meth:`Executor.gap` looks: beyond it, the exact clearance does not matter."""

class Executor:
    """The simulated world of one KB: objects, the robot, its hand skills, snapshots."""

    def __init__(self, kb: KnowledgeBase, *, mode: Mode = "dynamic", gui: bool = False,
                 q0: npt.ArrayLike | None = None, manipulator: str | None = None,
                 robot: RobotModel | None = None, time_step: float = TIME_STEP,
                 gravity: float = GRAVITY) -> None:
        if mode not in _MODES:
            raise ValueError(f"mode must be 'kinematic' or 'dynamic', got {mode!r}")
        self.kb = kb
        self.mode: Mode = mode
        self.time_step = float(time_step)
        self._closed = True
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            raise RuntimeError("could not start a PyBullet physics client"
                               + (" with a GUI (is there a display?)" if gui else ""))
        self._closed = False
        try:
            p.setGravity(0.0, 0.0, gravity, physicsClientId=self.client)
            p.setTimeStep(self.time_step, physicsClientId=self.client)
            if gui:
                p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=self.client)
            self.scene: Scene = build_scene(self.client, kb, manipulator, robot,
                                            HOME_Q if q0 is None else q0)
            self.hand = Hand(self.scene)
            self._bodies = {(o.body, o.link): name for name, o in self.scene.objects.items()}
            self._floor_name = floor_of(kb)
            self._aligned = {name: o.link < 0 and o.articulation is None and _axis_aligned(o.inertial)
                             for name, o in self.scene.objects.items()}
            self.liquids = Liquids.from_kb(kb, self.scene.objects, self.surface_below)
            self.facts = FactObserver(kb, self, self.liquids)
            self.time = 0.0
            """Simulated seconds :meth:`advance` has moved the world on."""
            self._physics_time = 0.0
            self.start_poses: dict[str, Array] = {name: self.object_pose(name) for name in self.objects}
            """Where each object was when the simulation started (a task's success test
            compares with it: "placed 12 cm to the left of where it stood")."""
        except BaseException:
            self.close()
            raise
        if gui:
            cam = self.camera()
            p.resetDebugVisualizerCamera(1.2, 30.0, -25.0, list(cam.target),
                                         physicsClientId=self.client)

    # -- lifetime ------------------------------------------------------------------------
    def close(self) -> None:
        if not self._closed:
            self._closed = True
            facts = getattr(self, "facts", None)
            if facts is not None:
                facts.close()
            p.disconnect(physicsClientId=self.client)

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort at interpreter exit
        with contextlib.suppress(Exception):
            self.close()

    # -- the scene -------------------------------------------------------------------------
    @property
    def objects(self) -> dict[str, SimObject]:
        """KB name → simulated object (body id, link, joint)."""
        return self.scene.objects

    @property
    def robot_id(self) -> int:
        return self.scene.arm.body

    @property
    def manipulator(self) -> str:
        """The KB name of the simulated arm."""
        return self.scene.manipulator

    @property
    def robot(self) -> RobotModel:
        """The robot model as mounted here (the manipulator's KB base pose)."""
        return self.scene.arm.robot

    def body_id(self, name: str) -> int:
        return self._object(name).body

    def joint_index(self, name: str) -> int | None:
        """The drawer's or door's joint index in its body (``None`` for other objects)."""
        return self._object(name).joint

    def _object(self, name: str) -> SimObject:
        try:
            return self.scene.objects[name]
        except KeyError:
            raise ValueError(f"unknown simulated object {name!r}; expected one of: "
                             f"{', '.join(sorted(self.scene.objects))}") from None

    def object_pose(self, name: str) -> Array:
        """The object's frame now, in the KB's convention (a drawer: joint-displaced)."""
        self._object(name)
        return self.scene.object_frame(name)

    def gap(self, a: str, b: str, within: float = GAP_RANGE) -> float:
        """The clearance (m) between objects ``a`` and ``b``: their collision shapes' closest
        distance, ≤ 0 when they touch (PyBullet's contact distance); ``within`` when farther."""
        oa, ob = self._object(a), self._object(b)
        points = p.getClosestPoints(oa.body, ob.body, within, linkIndexA=oa.link, linkIndexB=ob.link,
                                    physicsClientId=self.client)
        return min((float(q[8]) for q in points), default=within)

    def joint_value(self, name: str) -> float:
        """A drawer's slide (m) or a door's hinge angle (rad)."""
        self._object(name)
        return self.scene.joint_value(name)

    def set_joint_value(self, name: str, q: float) -> float:
        """Put a drawer or door at ``q`` (clamped to its limits); the value set."""
        self._object(name)
        return self.scene.set_joint_value(name, q, hold=self.hand.bound == name)

    def set_object_pose(self, name: str, T: npt.ArrayLike) -> None:
        """Move a free object's frame to ``T`` (at rest)."""
        obj = self._object(name)
        if obj.link >= 0:
            raise ValueError(f"{name} is part of another body; set its joint instead")
        set_body_frame(self.client, obj.body, T, obj.inertial)
        wake(self.client, obj, sleeping=self.hand.bound != name)

    # -- control -------------------------------------------------------------------------
    def set_joint_targets(self, q: npt.ArrayLike, mode: Mode | None = None) -> None:
        """New joint targets for the 7 arm joints (in ``robot.joint_names`` order)."""
        mode = self._mode(mode)
        self.scene.arm.command(q, mode)
        self.hand.follow(mode)

    def reset_joints(self, q: npt.ArrayLike) -> None:
        """Put the arm at ``q`` at once, whatever the mode."""
        self.scene.arm.reset(q)
        self.hand.follow("kinematic")

    def step(self, n: int = 1) -> None:
        """``n`` physics steps of ``time_step`` seconds."""
        if n < 0:
            raise ValueError(f"step count must be ≥ 0, got {n}")
        arm, kinematic = self.scene.arm, self.mode == "kinematic"
        n = int(n)
        for i in range(n):
            if kinematic:  # the arm (and what it holds) where its sweep is at this step
                arm.sweep(i, n, self.time_step)
                self.hand.follow(self.mode)
            p.stepSimulation(physicsClientId=self.client)
            if not kinematic:
                self.hand.follow(self.mode)
        if kinematic and n:  # at rest on the targets (the next sweep starts there)
            arm.enforce()
            self.hand.follow(self.mode)

    def advance(self, dt: float) -> None:
        """Move the world on by ``dt`` simulated seconds: physics in steps of ``time_step``
        (as many as bring its clock to the world's, so bodies fall at the real rate whatever
        the control period), then the liquid (pours, streams, spills) over ``dt``."""
        if not (dt >= 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a finite number of seconds >= 0, got {dt!r}")
        self.time += dt
        n = 0
        while self._physics_time + 0.5 * self.time_step <= self.time:
            self._physics_time += self.time_step
            n += 1
        if n:
            self.step(n)
        self.liquids.step(dt, self.object_pose, self.tilt)

    def tilt(self, name: str) -> float:
        """The angle (rad) between a free object's z axis and world up (cheap: no frame)."""
        obj = self._object(name)
        if not self._aligned[name]:
            T = self.scene.object_frame(name)
            return math.acos(max(-1.0, min(1.0, float(T[2, 2]))))
        _, (qx, qy, _qz, _qw) = p.getBasePositionAndOrientation(obj.body, physicsClientId=self.client)
        return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))

    def surface_below(self, x: float, y: float, z: float, ignore: str | None = None
                      ) -> tuple[str | None, float]:
        """What lies straight below ``(x, y, z)``: the KB name of the first body hit (the
        floor's, ``"floor"`` when the world names none) and the hit's height; (None, z)
        when nothing is there. The held object and ``ignore`` are looked through (their
        collision group is taken out of the ray's mask for the test)."""
        skipped = [o for o in (self._object(n) for n in {self.hand.bound, ignore} if n is not None)
                   if o.dynamic and o.link < 0]
        for obj in skipped:
            p.setCollisionFilterGroupMask(obj.body, obj.link, _RAY_HIDDEN, -1, physicsClientId=self.client)
        try:
            hit = p.rayTest([x, y, z], [x, y, -1.0], collisionFilterMask=_RAY_VISIBLE,
                            physicsClientId=self.client)[0]
        finally:
            for obj in skipped:
                p.setCollisionFilterGroupMask(obj.body, obj.link, _DYNAMIC_GROUP, -1,
                                              physicsClientId=self.client)
        body, link, position = hit[0], hit[1], hit[3]
        if body < 0:
            return None, z
        if body == self.scene.floor:
            return (self._floor_name or "floor"), float(position[2])
        name = self._bodies.get((body, link)) or self._bodies.get((body, -1))
        if name is None and body == self.robot_id:
            name = self.scene.manipulator
        return name, float(position[2])

    def joint_positions(self) -> Array:
        return self.scene.arm.joint_positions()

    def link_pose(self, name: str) -> Array:
        """World pose of the robot's ``ee``, ``thumb`` or ``forefinger`` link frame."""
        return self.scene.arm.link_pose(name)

    def finger_positions(self) -> Array:
        """The (thumb, forefinger) finger joint values (m)."""
        return self.scene.arm.finger_positions()

    def finger_opening(self) -> float:
        """The distance between the fingers' inner faces (m): thumb + forefinger joints."""
        return float(np.sum(self.scene.arm.finger_positions()))

    def set_finger_opening(self, width: float, mode: Mode | None = None) -> None:
        """Open or close the hand to ``width`` (m, 0 … ``MAX_OPENING``), both fingers alike."""
        self.scene.arm.set_fingers(finger_positions(width), self._mode(mode))

    def _mode(self, mode: Mode | None) -> Mode:
        if mode is None:
            return self.mode
        if mode not in _MODES:
            raise ValueError(f"mode must be 'kinematic' or 'dynamic', got {mode!r}")
        return mode

    # -- skills ----------------------------------------------------------------------------
    @property
    def bound(self) -> str | None:
        """The name of the object the hand holds, if any."""
        return self.hand.bound

    @property
    def grip(self) -> Array | None:
        """The hand's frame relative to the held object's, as it took it (None: nothing held)."""
        binding = self.hand.binding
        return None if binding is None else invert(binding.ee_to_object)

    def bind(self, name: str) -> Binding:
        """Close the fingers on ``name`` and hold it (see :mod:`care_kb.sim.skills`)."""
        self._object(name)
        return self.hand.bind(name, self.mode)

    def release(self) -> str | None:
        """Let go and open the hand; the name of what was held (``None`` if nothing)."""
        return self.hand.release(self.mode)

    # -- back to the KB ----------------------------------------------------------------------
    def poses(self) -> dict[str, Array]:
        """Every simulated object's frame now, in the KB's convention."""
        return {name: self.scene.object_frame(name) for name in sorted(self.scene.objects)}

    def read_back(self, kb: KnowledgeBase | None = None) -> list[str]:
        """Write the objects that moved (> 1e-6 m or rad), and the facts the world shows
        (:func:`~care_kb.sim.world_facts.observed_changes`: what stands on what, what lies
        tipped over, volumes, fills and spills), into the KB as one transaction — checked as
        :meth:`WorldUpdate.write` says; the names of the objects whose pose was written."""
        kb = self.kb if kb is None else kb
        update = self.observe(kb)
        if update:
            update.write(kb)
            if update.facts and kb is self.kb:
                self.facts.committed()
        return [name for name, _ in update.poses]

    def observe(self, kb: KnowledgeBase | None = None) -> WorldUpdate:
        """What :meth:`read_back` would write, without writing it: for a writer beside the
        control loop (:mod:`care_kb.kb.commits`), which calls :meth:`committed` once it is in."""
        kb = self.kb if kb is None else kb
        poses = self.poses()
        changed: list[tuple[str, Array]] = []
        for name, T in poses.items():
            old = kb.pose(name)
            if (np.linalg.norm(T[:3, 3] - old[:3, 3]) > MOVED_POSITION
                    or rotation_angle(T, old) > MOVED_ANGLE):
                changed.append((name, T))
        add, remove = (self.facts.changes(poses) if kb is self.kb
                       else observed_changes(kb, self, self.liquids, poses))
        return WorldUpdate(tuple(changed), tuple(add), tuple(remove))

    def committed(self, update: WorldUpdate) -> None:
        """An :meth:`observe`'s update is in the KB (a refused one leaves the next read-back
        to compare with the KB again)."""
        if update.facts:
            self.facts.committed()

    # -- pictures ------------------------------------------------------------------------------
    def camera(self) -> Camera:
        """The user's seat beside the pedestal (see :mod:`care_kb.sim.camera`)."""
        return user_seat(self.robot.base_pose)

    def render(self, width: int = 640, height: int = 480, camera: Camera | None = None) -> Array:
        return render(self.client, camera or self.camera(), width, height)

    def snapshot(self, path: str | Path, width: int = 640, height: int = 480,
                 camera: Camera | None = None) -> Path:
        """Write a PNG of the scene from the user's seat (or ``camera``); its path."""
        return write_png(path, self.render(width, height, camera))


@dataclass(frozen=True)
class WorldUpdate:
    """What the world shows that the KB does not say yet: poses of the objects that moved, and
    observed facts to add and remove (computed against the KB as it was when observed)."""

    poses: tuple[tuple[str, Array], ...] = ()
    add: tuple[Triple, ...] = ()
    remove: tuple[Triple, ...] = ()

    @property
    def facts(self) -> bool:
        """Whether facts change (volumes among them)."""
        return bool(self.add or self.remove)

    @property
    def shapes(self) -> bool:
        """Whether the transaction needs the SHACL shapes: facts other than new volumes and
        spills change. Poses, volumes and spills alone are the read-back's own, checked in Python
        (:mod:`care_kb.kb.observed`: ~0.1 ms, not pyshacl's 9–30 ms beside the loop)."""
        return self.facts and not observed.own_facts(self.add, self.remove)

    def __bool__(self) -> bool:
        return bool(self.poses) or self.facts

    def write(self, kb: KnowledgeBase) -> None:
        """Into ``kb`` as one transaction (joining one already open), validated by the shapes
        when :attr:`shapes`, else by :mod:`care_kb.kb.observed`; a violation (a
        :class:`~care_kb.errors.ValidationError`) changes nothing."""
        problems = observed.pose_problems(self.poses)
        if problems:
            raise ValidationError("the read-back's poses violate the shapes; nothing was changed:", problems)
        with kb.transaction(validate=self.shapes) as graph:
            if self.poses:
                kb.set_poses(self.poses)
                if not any(t[1] in observed.POSE_VALUES for t in (*self.add, *self.remove)):
                    kb.prechecked(observed.POSE_VALUES)  # checked above: the facts' shapes only
            for t in self.remove:
                graph.remove(t)
            for t in self.add:
                graph.add(t)
            if self.facts and not self.shapes:
                problems = observed.facts_problems(graph, self.add)
                if problems:  # raised inside the transaction: rolled back
                    raise ValidationError("the read-back's volumes violate the shapes; nothing was changed:",
                                          problems)


def _axis_aligned(inertial: Array) -> bool:
    """Whether a body's centre-of-mass frame has the object frame's orientation (then the
    base's quaternion is the object's)."""
    return bool(np.allclose(inertial[:3, :3], np.eye(3), atol=1e-9))
