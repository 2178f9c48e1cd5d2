"""PyBullet bodies from :class:`~care_kb.sim.parts.BodySpec`\\ s, and their frames.

Every call names its physics client (``physicsClientId``): several simulators coexist in one
process and none touches PyBullet's global default client.

Frames: the base of a body built here *is* the object's KB frame (a corner of a desk, the
bottom centre of a bottle). PyBullet reports and resets a base at its centre of mass, which
for a dynamic object sits at the middle of its shape, so :func:`body_frame` and
:func:`set_body_frame` convert with the base's local inertial frame. Links are created with
their inertial frame at the link frame, so a link's frame is the joint frame of the spec.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from care_kb.geometry import invert, pose_to_xyz_quat
from care_kb.paths import data_dir
from care_kb.sim._bullet import p
from care_kb.sim.parts import BodySpec, Part

Array = np.ndarray

MAX_PARTS = 16
"""PyBullet's limit on the shapes of one compound, visual or collision (more crash
``createVisualShapeArray``)."""

_JOINTS = {"fixed": p.JOINT_FIXED, "prismatic": p.JOINT_PRISMATIC, "revolute": p.JOINT_REVOLUTE}


def _xyzw(T: npt.ArrayLike) -> tuple[list[float], list[float]]:
    pos, quat = pose_to_xyz_quat(T)
    return [float(v) for v in pos], [float(v) for v in quat]


def _shape_args(parts: tuple[Part, ...], visual: bool) -> dict[str, Any]:
    """Keyword arguments of ``createCollisionShapeArray`` / ``createVisualShapeArray``."""
    types, halves, radii, lengths, files, scales, positions, orientations, colours = (
        [], [], [], [], [], [], [], [], [])
    for part in parts:
        pos, quat = _xyzw(part.pose)
        positions.append(pos)
        orientations.append(quat)
        colours.append(list(part.rgba))
        if part.kind == "box":
            types.append(p.GEOM_BOX)
            halves.append([v / 2 for v in part.size])
            radii.append(0.0)
            lengths.append(0.0)
            files.append("")
            scales.append([1.0, 1.0, 1.0])
        elif part.kind == "cylinder":
            types.append(p.GEOM_CYLINDER)
            halves.append([0.0, 0.0, 0.0])
            radii.append(part.size[0])
            lengths.append(part.size[2])
            files.append("")
            scales.append([1.0, 1.0, 1.0])
        else:
            types.append(p.GEOM_MESH)
            halves.append([0.0, 0.0, 0.0])
            radii.append(0.0)
            lengths.append(0.0)
            files.append(str(mesh_path(part.mesh or "")))
            scales.append(list(part.size))
    prefix = "visual" if visual else "collision"
    args: dict[str, Any] = {
        "shapeTypes": types, "halfExtents": halves, "radii": radii, "lengths": lengths,
        f"{prefix}FramePositions": positions, f"{prefix}FrameOrientations": orientations,
    }
    if any(f for f in files):  # PyBullet crashes on empty file names in a primitive array
        args["fileNames"] = files
        args["meshScales"] = scales
    if visual:
        args["rgbaColors"] = colours
    return args


def mesh_path(name: str) -> Path:
    """A mesh file named relative to the shipped ``sim/`` directory (ontology: care:meshFile)."""
    path = Path(name)
    if not path.is_absolute():
        path = data_dir("sim") / path
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    return path


def _shapes(client: int, parts: tuple[Part, ...]) -> tuple[int, int]:
    """(collision, visual) shape ids of a compound of parts; -1 for none."""
    if not parts:
        return -1, -1
    colliding = tuple(part for part in parts if part.collide)
    visible = tuple(part for part in parts if part.visible)
    for group in (colliding, visible):
        if len(group) > MAX_PARTS:
            raise ValueError(f"a link has {len(group)} parts; PyBullet takes at most {MAX_PARTS}")
    col = vis = -1
    if colliding:
        col = p.createCollisionShapeArray(**_shape_args(colliding, visual=False),
                                          physicsClientId=client)
    if visible:
        vis = p.createVisualShapeArray(**_shape_args(visible, visual=True),
                                       physicsClientId=client)
    if (visible and vis < 0) or (colliding and col < 0):
        raise RuntimeError("PyBullet could not create the shapes of a body")
    return col, vis


def create_body(client: int, spec: BodySpec, pose: npt.ArrayLike) -> int:
    """Create the multibody of ``spec`` with its base (object) frame at world ``pose``."""
    base_col, base_vis = _shapes(client, spec.parts)
    com = np.zeros(3) if spec.com is None or spec.mass <= 0 else np.asarray(spec.com, float)
    pos, quat = _xyzw(pose)
    kwargs: dict[str, Any] = {}
    if spec.links:
        cols, viss, masses, positions, orientations, parents, joints, axes = (
            [], [], [], [], [], [], [], [])
        for link in spec.links:
            col, vis = _shapes(client, link.parts)
            lpos, lquat = _xyzw(link.frame)
            cols.append(col)
            viss.append(vis)
            masses.append(link.mass)
            positions.append(lpos)
            orientations.append(lquat)
            parents.append(link.parent)
            joints.append(_JOINTS[link.joint])
            axes.append(list(link.axis))
        n = len(spec.links)
        kwargs = {
            "linkMasses": masses, "linkCollisionShapeIndices": cols,
            "linkVisualShapeIndices": viss, "linkPositions": positions,
            "linkOrientations": orientations,
            "linkInertialFramePositions": [[0.0, 0.0, 0.0]] * n,
            "linkInertialFrameOrientations": [[0.0, 0.0, 0.0, 1.0]] * n,
            "linkParentIndices": parents, "linkJointTypes": joints, "linkJointAxis": axes,
        }
    body = p.createMultiBody(
        baseMass=spec.mass,
        baseCollisionShapeIndex=base_col,
        baseVisualShapeIndex=base_vis,
        basePosition=pos,
        baseOrientation=quat,
        baseInertialFramePosition=[float(v) for v in com],
        useMaximalCoordinates=False,
        physicsClientId=client,
        **kwargs,
    )
    if body < 0:
        raise RuntimeError("PyBullet could not create a body")
    if spec.fixed_base and spec.mass > 0:
        raise ValueError("a fixed-base body must have a static (mass 0) base")
    for j, link in enumerate(spec.links):
        if link.joint != "fixed":
            p.changeDynamics(body, j, jointLowerLimit=link.lower, jointUpperLimit=link.upper,
                             physicsClientId=client)
    return body


def _pose(pos: Sequence[float], quat: Sequence[float]) -> Array:
    """4×4 pose from PyBullet's position and quaternion (its own C rotation matrix: this runs
    for every object at every read-back)."""
    m = p.getMatrixFromQuaternion(quat)
    x, y, z = pos  # one array from PyBullet's floats: several conversions a step
    return np.array([[m[0], m[1], m[2], x], [m[3], m[4], m[5], y], [m[6], m[7], m[8], z],
                     [0.0, 0.0, 0.0, 1.0]])


_INVERSES: dict[bytes, Array] = {}
"""``invert(com)`` of the inertial frames seen, by their bytes (constant per body: computed once)."""


def _inverse(com: Array) -> Array:
    key = com.tobytes()
    found = _INVERSES.get(key)
    if found is None:
        if len(_INVERSES) > 1024:
            _INVERSES.clear()
        found = _INVERSES[key] = invert(com)
        found.flags.writeable = False
    return found


def inertial_frame(client: int, body: int) -> Array:
    """The base's centre-of-mass frame in its object frame (constant: cache it)."""
    info = p.getDynamicsInfo(body, -1, physicsClientId=client)
    return _pose(info[3], info[4])


def body_frame(client: int, body: int, inertial: Array | None = None) -> Array:
    """The base's object frame in the world (PyBullet's centre-of-mass pose, converted);
    ``inertial``: the body's :func:`inertial_frame`, if known."""
    pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=client)
    com = inertial_frame(client, body) if inertial is None else inertial
    return _pose(pos, quat) @ _inverse(np.asarray(com, dtype=float))


def set_body_frame(client: int, body: int, T: npt.ArrayLike, inertial: Array | None = None
                   ) -> None:
    """Put the base's object frame at world ``T`` and zero its velocity."""
    com = inertial_frame(client, body) if inertial is None else inertial
    pos, quat = _xyzw(np.asarray(T, dtype=float) @ com)
    p.resetBasePositionAndOrientation(body, pos, quat, physicsClientId=client)
    p.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=client)


def link_frame(client: int, body: int, link: int) -> Array:
    """A link's frame in the world (``getLinkState(...)[4:6]``; the base for ``link == -1``)."""
    if link < 0:
        return body_frame(client, body)
    state = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)
    return _pose(state[4], state[5])


def com_frame(client: int, body: int, link: int) -> Array:
    """A link's (or the base's) centre-of-mass frame: what ``createConstraint`` frames are
    relative to."""
    if link < 0:
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=client)
    else:
        state = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)
        pos, quat = state[0], state[1]
    return _pose(pos, quat)
