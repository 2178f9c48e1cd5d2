"""The robot in PyBullet: the shared URDF, its joints, hand frames and fingers.

The URDF and joint names are those of :mod:`care_kb.robot.model` (Pinocchio loads the same
file), so a ``q`` here is the 7 arm joints in ``RobotModel.joint_names`` order and the hand
frames ``ee``, ``thumb``, ``forefinger`` are URDF links read with ``getLinkState(...)[4:6]``
(the link frame, not the centre of mass).

Two ways to move: ``dynamic`` — position control with the URDF's effort and velocity limits,
the arm gets there over the following steps; ``kinematic`` — ``resetJointState`` puts it
there at once (what the controller's contact check and FK read), and over the physics steps
that follow sweeps it there from where the last ones left it, at that speed (:meth:`SimArm.sweep`),
ending at rest on the targets (teleoperation: the controller's IK output is the truth, physics
only moves the free objects, pushed by the arm at the arm's speed through compliant contacts:
:data:`CONTACT_STIFFNESS`).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

from care_kb.geometry import invert, pose_to_xyz_quat
from care_kb.robot.model import (
    ARM_JOINTS,
    EE_FRAME,
    FINGER_JOINTS,
    FOREFINGER_FRAME,
    HAND_FRAMES,
    MAX_OPENING,
    THUMB_FRAME,
    RobotModel,
)
from care_kb.sim._bullet import p
from care_kb.sim.bodies import com_frame, link_frame

Array = np.ndarray
Mode = Literal["kinematic", "dynamic"]

HOME_Q: tuple[float, ...] = (0.0, 0.2, 0.0, -1.9, 0.0, -0.5, 0.0)
"""The start configuration: the hand in front of the base at about (0.58, 0, 1.17) m (default
mount), pointing +x (forward, over the desk) with the fingers open; clear of every built-in
scene's objects and away from the joint limits."""

POSITION_GAIN = 0.3
"""PyBullet's position-control gain for the arm (``positionGains``)."""
CONTACT_STIFFNESS = 1000.0
"""N/m: the arm's links (the hand's pads among them) meet things as a spring of this stiffness
(PyBullet's ``contactStiffness``), not as a rigid body that the solver's penetration recovery
pushes out of an overlap — which, with the kinematic arm resting a few millimetres inside a
bottle it touched, tipped the bottle over in seconds. 1000 N/m puts 1.5 N (what slides a
0.3 kg bottle) at 1.5 mm and 6 N at the contact hold's 6 mm: a touch the hold bounds."""
CONTACT_DAMPING = 30.0
"""N·s/m: about critical (2√(k·m)) for the 0.3 kg bottle, so a touch does not ring."""


class SimArm:
    """The robot body in one physics client."""

    def __init__(self, client: int, robot: RobotModel) -> None:
        self.client = client
        self.robot = robot
        position, quaternion = pose_to_xyz_quat(robot.base_pose)
        pos = [float(v) for v in position]
        quat = [float(v) for v in quaternion]
        self.body = p.loadURDF(str(robot.urdf), pos, quat, useFixedBase=True,
                               flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        joints: dict[str, int] = {}
        links: dict[str, int] = {}
        self.effort: dict[int, float] = {}
        self.max_velocity: dict[int, float] = {}
        for j in range(p.getNumJoints(self.body, physicsClientId=client)):
            info = p.getJointInfo(self.body, j, physicsClientId=client)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
            self.effort[j] = float(info[10])
            self.max_velocity[j] = float(info[11])
        missing = [n for n in (*ARM_JOINTS, *FINGER_JOINTS) if n not in joints]
        missing += [n for n in HAND_FRAMES if n not in links]
        if missing:
            raise ValueError(f"{robot.urdf} lacks {', '.join(missing)}")
        self.link_index = links
        for j in range(-1, p.getNumJoints(self.body, physicsClientId=client)):
            p.changeDynamics(self.body, j, contactStiffness=CONTACT_STIFFNESS,
                             contactDamping=CONTACT_DAMPING, physicsClientId=client)
        self.arm_joints = [joints[n] for n in ARM_JOINTS]
        self.finger_joints = [joints[n] for n in FINGER_JOINTS]
        self.ee_link = links[EE_FRAME]
        # The fingers' own links, the palm and everything after the last arm joint: what a
        # grasped object must not collide with while it is held.
        last_arm = self.arm_joints[-1]
        self.hand_links = [j for j in range(p.getNumJoints(self.body, physicsClientId=client))
                           if j >= last_arm]
        self.q_target = np.array(HOME_Q, dtype=float)
        self.finger_target = np.array([MAX_OPENING / 2, MAX_OPENING / 2])
        self._swept_from = self._targets()
        # What every motor command repeats (it runs every control step): built once.
        self._motors = self.arm_joints + self.finger_joints
        self._motor_args = {"targetVelocities": [0.0] * len(self._motors),
                            "forces": [self.effort[j] for j in self._motors],
                            "positionGains": [POSITION_GAIN] * len(self._motors)}
        # PyBullet starts every joint with a velocity motor; replace them by ours.
        self.reset(self.q_target, self.finger_target)

    # -- commands --------------------------------------------------------------------
    def reset(self, q: npt.ArrayLike, fingers: npt.ArrayLike | None = None) -> None:
        """Put the arm (and fingers) at ``q`` at once, at rest, and hold it there."""
        qa = self.robot.check_q(np.asarray(q, dtype=float))
        self.q_target = qa.copy()
        for j, v in zip(self.arm_joints, qa, strict=True):
            p.resetJointState(self.body, j, float(v), 0.0, physicsClientId=self.client)
        if fingers is not None:
            self.set_fingers(fingers, "kinematic")
        self._swept_from = self._targets()
        self._hold()

    def command(self, q: npt.ArrayLike, mode: Mode) -> None:
        """New arm joint targets: reached at once (``kinematic``) or by the motors."""
        qa = self.robot.check_q(np.asarray(q, dtype=float))
        self.q_target = qa.copy()
        if mode == "kinematic":
            self._put(self.arm_joints, qa.tolist())
        self._hold()

    def set_fingers(self, positions: npt.ArrayLike, mode: Mode) -> None:
        """Finger joint targets (thumb, forefinger), each in [0, MAX_OPENING / 2]."""
        pair = np.clip(np.asarray(positions, dtype=float).reshape(2), self.robot.finger_lower,
                       self.robot.finger_upper)
        self.finger_target = pair
        if mode == "kinematic":
            for j, v in zip(self.finger_joints, pair, strict=True):
                p.resetJointState(self.body, j, float(v), 0.0, physicsClientId=self.client)
        self._hold()

    def _hold(self) -> None:
        targets = self.q_target.tolist() + self.finger_target.tolist()
        p.setJointMotorControlArray(self.body, self._motors, p.POSITION_CONTROL,
                                    targetPositions=targets, physicsClientId=self.client,
                                    **self._motor_args)

    def enforce(self) -> None:
        """Kinematic mode, after the physics steps: on the targets, at rest."""
        self._put(self._motors, self._targets())
        self._swept_from = self._targets()

    def sweep(self, i: int, n: int, time_step: float) -> None:
        """Kinematic mode, before physics step ``i`` of ``n``: the arm where it is on its
        way from where the last physics steps left it to the targets, moving at that way's
        speed — so that what it touches is pushed at the arm's own speed, as by a stiff
        position-controlled arm, not flung out of an overlap by the solver's penetration
        recovery (a body put inside another at rest is pushed out with no bound on speed,
        and keeps being pushed while the arm rests against it)."""
        start, end = self._swept_from, self._targets()
        f = i / n
        positions = [a + f * (b - a) for a, b in zip(start, end, strict=True)]
        velocities = [(b - a) / (n * time_step) for a, b in zip(start, end, strict=True)]
        p.resetJointStatesMultiDof(self.body, self._motors, [[v] for v in positions],
                                   [[v] for v in velocities], physicsClientId=self.client)

    def _targets(self) -> list[float]:
        return self.q_target.tolist() + self.finger_target.tolist()

    def _put(self, joints: list[int], values: list[float]) -> None:
        """Joints at ``values``, at rest, at once: one PyBullet call for all of them (what a
        ``resetJointState`` per joint does, at a quarter of the cost; this runs twice a step)."""
        p.resetJointStatesMultiDof(self.body, joints, [[v] for v in values], [[0.0]] * len(joints),
                                   physicsClientId=self.client)

    # -- state -----------------------------------------------------------------------
    def joint_positions(self) -> Array:
        states = p.getJointStates(self.body, self.arm_joints, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def finger_positions(self) -> Array:
        states = p.getJointStates(self.body, self.finger_joints, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def link_pose(self, name: str) -> Array:
        """World pose of a URDF link's frame (``ee``, ``thumb``, ``forefinger``, …)."""
        if name not in self.link_index:
            raise ValueError(f"unknown robot link {name!r}; the hand frames are {HAND_FRAMES}")
        return link_frame(self.client, self.body, self.link_index[name])

    def ee_com(self) -> Array:
        return com_frame(self.client, self.body, self.ee_link)

    def fingertips(self) -> tuple[Array, Array]:
        return self.link_pose(THUMB_FRAME), self.link_pose(FOREFINGER_FRAME)

    def finger_reach(self) -> tuple[float, float]:
        """Where the fingers are along ``ee``'s z axis (approach): from the finger joints'
        origin (the finger roots) to the fingertip frames, read from the URDF as loaded."""
        ee_inv = invert(self.link_pose(EE_FRAME))
        thumb_link = self.finger_joints[0]
        root = ee_inv @ link_frame(self.client, self.body, thumb_link)
        tip = ee_inv @ self.link_pose(THUMB_FRAME)
        return float(root[2, 3]), float(tip[2, 3])

