"""The simulated form of each KB object: its class's shape and frame convention as parts.

A builder turns one KB instance into a :class:`PlannedBody` (a :class:`BodySpec` and the
world pose of its base) and says which KB objects it carries: a night stand carries its
drawers (``partOf``) on prismatic joints, a door its leaf on a revolute hinge. Builders are
chosen by class, nearest first (``register_builder`` adds one for a new composite class),
then by ``care:shape``: a box, a cylinder or a mesh from the class's attributes.

Frame conventions (``objects/*.ttl``), each the base frame of the body built here:

* boxes, cylinders, bottles, cups, bowls, wipers, sponges: the bottom centre, z up;
  ``care:frameAtCorner`` boxes (desk, table, shelf): a lower corner, the box in +x +y +z.
  Tall supports (desk, table: a corner frame and ≥ 0.3 m high) get a top and four legs.
* window: the bottom centre of the pane; the pane in the y-z plane, its glass's −x face is
  the ROI plane (x = −sizeX/2); four frame bars of width care:thickness around the glass.
* night stand: a lower corner, its front the −x face (x = 0); carcass panels, and front
  rails around each drawer's opening.
* drawer: the centre of its front face when closed, x out of the front, the box towards −x;
  a handle bar at care:handleClosed; the joint slides along handleOpen − handleClosed.
* door: the bottom of the hinge, the leaf along +y, a lever handle at the toolframe; the
  hinge turns about care:hingeAxis through care:hingePoint.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from rdflib import URIRef

from care_kb.errors import UserError
from care_kb.geometry import invert, rot_x, rot_y, rot_z, translation
from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.namespaces import local_name
from care_kb.sim.articulation import Articulation
from care_kb.sim.parts import RGBA, BodySpec, LinkSpec, Part

Array = np.ndarray

DEFAULT_RGBA: RGBA = (0.7, 0.7, 0.7, 1.0)
GLASS_RGBA: RGBA = (0.65, 0.82, 0.95, 0.35)
METAL_RGBA: RGBA = (0.78, 0.78, 0.8, 1.0)
DEFAULT_PORTABLE_MASS = 0.2
DOOR_OVERTRAVEL = 0.3
"""A door's hinge turns this far (rad) past care:openAngle, so "above the open angle" can
hold; the hinge stops at π in any case."""
DRAWER_GAP = 0.004
"""Clearance (m) between a drawer's front and the night stand's rails around it."""


@dataclass(frozen=True)
class ObjectModel:
    """A KB object inside a built body: which link carries it (-1 = the base), the parts a
    hand closes on (in the object's KB frame), and its joint if it is articulated."""

    name: str
    link: int
    grip: tuple[Part, ...] = field(repr=False)
    articulation: Articulation | None = None
    initial: float = 0.0
    """The joint value the body is built with (from the KB pose)."""
    dynamic: bool = False


@dataclass(frozen=True)
class PlannedBody:
    owner: str
    spec: BodySpec
    pose: Array = field(repr=False)
    objects: tuple[ObjectModel, ...]


Builder = Callable[[KnowledgeBase, str], PlannedBody]
_BUILDERS: dict[URIRef, Builder] = {}


def register_builder(cls: URIRef, builder: Builder) -> None:
    """Use ``builder`` for instances of ``cls`` (and its subclasses without their own)."""
    _BUILDERS[cls] = builder


# ---------------------------------------------------------------------- attribute helpers
def rgba_of(kb: KnowledgeBase, name: str, default: RGBA = DEFAULT_RGBA) -> RGBA:
    text = kb.value(name, CARE.rgba)
    if text is None:
        return default
    values = [float(v) for v in str(text).split()]
    if len(values) != 4:
        raise UserError(f"{name}: care:rgba {text!r} is not four numbers 'r g b a'")
    r, g, b, a = (min(max(v, 0.0), 1.0) for v in values)
    return (r, g, b, a)


def _shade(rgba: RGBA, factor: float) -> RGBA:
    return (rgba[0] * factor, rgba[1] * factor, rgba[2] * factor, rgba[3])


def _size(kb: KnowledgeBase, name: str) -> tuple[float, float, float]:
    try:
        return (kb.number(name, CARE.sizeX), kb.number(name, CARE.sizeY),
                kb.number(name, CARE.sizeZ))
    except UserError as exc:
        raise UserError(f"{name} ({local_name(kb.class_of(name))}) needs care:sizeX/Y/Z to be "
                        f"simulated: {exc}") from exc


def _mass(kb: KnowledgeBase, name: str) -> float:
    default = DEFAULT_PORTABLE_MASS if kb.is_a(name, CARE.Portable) else 0.0
    return max(kb.number(name, CARE.mass, default), 0.0)


def _corner(kb: KnowledgeBase, name: str) -> bool:
    return bool(kb.value(name, CARE.frameAtCorner, False))


def _single(kb: KnowledgeBase, name: str, spec: BodySpec, dynamic: bool) -> PlannedBody:
    obj = ObjectModel(name, -1, spec.parts, dynamic=dynamic)
    return PlannedBody(name, spec, kb.pose(name), (obj,))


# -------------------------------------------------------------------------- plain shapes
def box_body(kb: KnowledgeBase, name: str) -> PlannedBody:
    """A box (bottom centre or corner frame); a tall corner-framed support gets legs."""
    sx, sy, sz = _size(kb, name)
    rgba = rgba_of(kb, name)
    mass = _mass(kb, name)
    corner = _corner(kb, name)
    centre = (sx / 2, sy / 2, sz / 2) if corner else (0.0, 0.0, sz / 2)
    if corner and kb.is_a(name, CARE.Support) and sz >= 0.3 and mass == 0:
        parts = _table_parts(sx, sy, sz, rgba)
    else:
        parts = (Part.box((sx, sy, sz), centre, rgba),)
    spec = BodySpec(parts, mass, com=centre if mass > 0 else None)
    return _single(kb, name, spec, mass > 0)


def _table_parts(sx: float, sy: float, sz: float, rgba: RGBA) -> tuple[Part, ...]:
    top = min(0.04, sz / 10)
    leg = min(0.05, sx / 6, sy / 6)
    inset = 0.02
    legs = []
    for x in (inset + leg / 2, sx - inset - leg / 2):
        for y in (inset + leg / 2, sy - inset - leg / 2):
            legs.append(Part.box((leg, leg, sz - top), (x, y, (sz - top) / 2), _shade(rgba, 0.75)))
    return (Part.box((sx, sy, top), (sx / 2, sy / 2, sz - top / 2), rgba), *legs)


def cylinder_body(kb: KnowledgeBase, name: str) -> PlannedBody:
    r = kb.number(name, CARE.radius)
    h = kb.number(name, CARE.height)
    mass = _mass(kb, name)
    spec = BodySpec((Part.cylinder(r, h, (0.0, 0.0, h / 2), rgba_of(kb, name)),), mass,
                    com=(0.0, 0.0, h / 2))
    return _single(kb, name, spec, mass > 0)


def open_container_body(kb: KnowledgeBase, name: str) -> PlannedBody:
    """A bowl or cup: a bottom disc and a ring of wall boxes, open at the top.

    The disc is seen, not collided with: a thin cylinder resting on a box jitters in Bullet
    (it never comes to rest); a square plate inscribed in it takes the contacts."""
    r = kb.number(name, CARE.radius)
    h = kb.number(name, CARE.height)
    t = min(kb.number(name, CARE.thickness, 0.005), r / 3, h / 3)
    rgba = rgba_of(kb, name)
    mass = _mass(kb, name)
    n = 15  # + the bottom: PyBullet's 16 shapes per compound (collision and visual alike)
    chord = 2 * (r - t / 2) * math.tan(math.pi / n) * 1.05  # slight overlap: no gaps
    disc = Part.cylinder(r, t, (0.0, 0.0, t / 2), rgba)
    plate = Part.box((r * math.sqrt(2), r * math.sqrt(2), t), (0.0, 0.0, t / 2), rgba)
    parts = [disc.ghost(), plate.hidden()]
    for k in range(n):
        a = 2 * math.pi * k / n
        centre = ((r - t / 2) * math.cos(a), (r - t / 2) * math.sin(a), t + (h - t) / 2)
        parts.append(Part.box((t, chord, h - t), centre, rgba, rotation=rot_z(a)))
    spec = BodySpec(tuple(parts), mass, com=(0.0, 0.0, h / 3))
    return _single(kb, name, spec, mass > 0)


def mesh_body(kb: KnowledgeBase, name: str) -> PlannedBody:
    mesh = kb.value(name, CARE.meshFile)
    if mesh is None:
        raise UserError(f"{name}: care:shape care:Mesh needs care:meshFile")
    scale = kb.number(name, CARE.meshScale, 1.0)
    mass = _mass(kb, name)
    part = Part("mesh", (scale, scale, scale), np.eye(4), rgba_of(kb, name), mesh=str(mesh))
    return _single(kb, name, BodySpec((part,), mass), mass > 0)


# ---------------------------------------------------------------------------- composites
def window_body(kb: KnowledgeBase, name: str) -> PlannedBody:
    sx, sy, sz = _size(kb, name)
    w = kb.number(name, CARE.thickness, 0.04)
    rgba = rgba_of(kb, name)
    depth = sx + 0.01
    parts = (
        Part.box((depth, sy, w), (0.0, 0.0, w / 2), rgba),
        Part.box((depth, sy, w), (0.0, 0.0, sz - w / 2), rgba),
        Part.box((depth, w, sz - 2 * w), (0.0, -(sy - w) / 2, sz / 2), rgba),
        Part.box((depth, w, sz - 2 * w), (0.0, (sy - w) / 2, sz / 2), rgba),
        # feet, so it stands
        Part.box((0.12, w, 0.02), (0.0, -(sy - w) / 2, 0.01), _shade(rgba, 0.8)),
        Part.box((0.12, w, 0.02), (0.0, (sy - w) / 2, 0.01), _shade(rgba, 0.8)),
        Part.box((sx, sy - 2 * w, sz - 2 * w), (0.0, 0.0, sz / 2), GLASS_RGBA),
    )
    return _single(kb, name, BodySpec(parts, 0.0), False)


def _drawer_parts(kb: KnowledgeBase, name: str) -> tuple[Part, ...]:
    """A drawer in its own frame: front, bottom, sides, back and a handle bar."""
    dx, dy, dz = _size(kb, name)
    t = kb.number(name, CARE.thickness, 0.015)
    rgba = rgba_of(kb, name)
    inner = _shade(rgba, 0.85)
    parts = [
        Part.box((t, dy, dz), (-t / 2, 0.0, 0.0), rgba),
        Part.box((dx - t, dy - 2 * t, t), (-(dx + t) / 2, 0.0, -dz / 2 + t / 2), inner),
        Part.box((dx - t, t, dz), (-(dx + t) / 2, -(dy - t) / 2, 0.0), inner),
        Part.box((dx - t, t, dz), (-(dx + t) / 2, (dy - t) / 2, 0.0), inner),
        Part.box((t, dy - 2 * t, dz), (-dx + t / 2, 0.0, 0.0), inner),
    ]
    handle = kb.relative_pose(name, CARE.handleClosed)
    if handle is None:
        handle = kb.relative_pose(name, CARE.toolframe)
    if handle is not None:
        hx, hy, hz = handle[:3, 3]
        length = min(0.12, dy * 0.6)
        parts.append(Part.cylinder(0.01, length, (hx, hy, hz), METAL_RGBA, rotation=rot_x(math.pi / 2)))
        if hx > 0.012:
            for y in (hy - length / 2 + 0.015, hy + length / 2 - 0.015):
                parts.append(Part.box((hx, 0.012, 0.012), (hx / 2, y, hz), METAL_RGBA))
    return tuple(parts)


def _drawer_joint(kb: KnowledgeBase, name: str) -> tuple[Array, float]:
    """The drawer's slide direction (unit, drawer frame) and travel (m)."""
    closed = kb.relative_pose(name, CARE.handleClosed)
    opened = kb.relative_pose(name, CARE.handleOpen)
    if closed is None or opened is None:
        return np.array([1.0, 0.0, 0.0]), 0.3
    delta = opened[:3, 3] - closed[:3, 3]
    travel = float(np.linalg.norm(delta))
    if travel < 1e-6:
        raise UserError(f"{name}: care:handleOpen equals care:handleClosed: the drawer cannot move")
    return delta / travel, travel


def _drawer_closed(kb: KnowledgeBase, name: str, stand: str | None, axis: Array,
                   travel: float) -> tuple[Array, float]:
    """The drawer's closed KB frame and its joint value now.

    A drawer's KB pose is its joint-displaced frame; the closed frame is where the drawer's
    front is flush with its night stand's front plane (x = 0 of the stand's frame), found by
    sliding back along the axis. Without a night stand facing the same way, the KB pose is
    taken as closed."""
    pose = kb.pose(name)
    if stand is None:
        return pose, 0.0
    in_stand = invert(kb.pose(stand)) @ pose
    axis_s = in_stand[:3, :3] @ axis
    if axis_s[0] > -0.99:  # the slide does not leave through the stand's -x face
        return pose, 0.0
    s = float(in_stand[0, 3] / axis_s[0])  # how far out of the front plane
    q = min(max(s, 0.0), travel)
    closed = pose @ translation(-axis * q)
    return closed, q


def _drawers_of(kb: KnowledgeBase, stand: str) -> list[str]:
    out = []
    for drawer in kb.instances(CARE.Drawer):
        parent = kb.value(drawer, CARE.partOf)
        if parent is not None and local_name(parent) == stand:
            out.append(drawer)
    return out


def night_stand_body(kb: KnowledgeBase, name: str) -> PlannedBody:
    """The carcass (static base) with each drawer `partOf` it on a prismatic joint."""
    sx, sy, sz = _size(kb, name)
    t = kb.number(name, CARE.thickness, 0.02)
    rgba = rgba_of(kb, name)
    if not _corner(kb, name):
        raise UserError(f"{name}: a night stand's frame is at a lower corner (care:frameAtCorner true)")
    parts = [
        Part.box((sx, sy, t), (sx / 2, sy / 2, sz - t / 2), rgba),
        Part.box((sx, sy, t), (sx / 2, sy / 2, t / 2), rgba),
        Part.box((sx, t, sz - 2 * t), (sx / 2, t / 2, sz / 2), rgba),
        Part.box((sx, t, sz - 2 * t), (sx / 2, sy - t / 2, sz / 2), rgba),
        Part.box((t, sy - 2 * t, sz - 2 * t), (sx - t / 2, sy / 2, sz / 2), rgba),
    ]
    stand_inv = invert(kb.pose(name))
    links: list[LinkSpec] = []
    objects: list[ObjectModel] = []
    openings: list[tuple[float, float, float, float]] = []
    for drawer in _drawers_of(kb, name):
        axis, travel = _drawer_joint(kb, drawer)
        closed, q = _drawer_closed(kb, drawer, name, axis, travel)
        frame = stand_inv @ closed
        dparts = _drawer_parts(kb, drawer)
        links.append(LinkSpec(drawer, dparts, frame, "prismatic", tuple(axis), 0.0, travel,
                              mass=_mass(kb, drawer)))
        objects.append(ObjectModel(drawer, len(links) - 1, dparts,
                                   Articulation("prismatic", closed, axis, np.zeros(3), 0.0, travel),
                                   initial=q))
        if (frame[:3, :3] @ axis)[0] < -0.99 and abs(frame[0, 3]) < 1e-6:
            _, dy, dz = _size(kb, drawer)
            y, z = frame[1, 3], frame[2, 3]
            openings.append((y - dy / 2 - DRAWER_GAP, y + dy / 2 + DRAWER_GAP,
                             z - dz / 2 - DRAWER_GAP, z + dz / 2 + DRAWER_GAP))
    parts += _front_rails(sx, sy, sz, t, openings, rgba)
    stand = ObjectModel(name, -1, tuple(parts))
    spec = BodySpec(tuple(parts), 0.0, tuple(links), fixed_base=True)
    return PlannedBody(name, spec, kb.pose(name), (stand, *objects))


def _front_rails(sx: float, sy: float, sz: float, t: float,
                 openings: list[tuple[float, float, float, float]], rgba: RGBA) -> list[Part]:
    """Front panels (x in [0, t]) around the drawer openings (y0, y1, z0, z1)."""
    if not openings:
        return []
    y_lo, y_hi, z_lo, z_hi = t, sy - t, t, sz - t
    rects: list[tuple[float, float, float, float]] = []
    ordered = sorted(openings, key=lambda o: o[2])
    z = z_lo
    for y0, y1, z0, z1 in ordered:
        z0, z1 = max(z0, z_lo), min(z1, z_hi)
        if z0 < z:  # overlapping openings: no rails can be built between them
            return []
        rects.append((y_lo, y_hi, z, z0))
        rects.append((y_lo, max(y0, y_lo), z0, z1))
        rects.append((min(y1, y_hi), y_hi, z0, z1))
        z = z1
    rects.append((y_lo, y_hi, z, z_hi))
    out = []
    for y0, y1, z0, z1 in rects:
        if y1 - y0 > 1e-4 and z1 - z0 > 1e-4:
            out.append(Part.box((t, y1 - y0, z1 - z0), (t / 2, (y0 + y1) / 2, (z0 + z1) / 2), rgba))
    return out


def drawer_body(kb: KnowledgeBase, name: str) -> PlannedBody:
    """A drawer without a night stand: a fixed invisible base, the drawer on its slide."""
    axis, travel = _drawer_joint(kb, name)
    closed, q = _drawer_closed(kb, name, None, axis, travel)
    parts = _drawer_parts(kb, name)
    link = LinkSpec(name, parts, np.eye(4), "prismatic", tuple(axis), 0.0, travel,
                    mass=_mass(kb, name))
    spec = BodySpec((), 0.0, (link,), fixed_base=True)
    obj = ObjectModel(name, 0, parts, Articulation("prismatic", closed, axis, np.zeros(3), 0.0,
                                                   travel), initial=q)
    return PlannedBody(name, spec, closed, (obj,))


def door_body(kb: KnowledgeBase, name: str) -> PlannedBody:
    """A door frame (static base) and the leaf with its lever handle on the hinge.

    The door's KB pose is taken as closed (joint value 0): the KB keeps no separate closed
    frame for a door, so a saved world with an open door is rebuilt closed at that angle."""
    sx, sy, sz = _size(kb, name)
    rgba = rgba_of(kb, name)
    jamb = _shade(rgba, 0.7)
    h = kb.relative_vector(name, CARE.hingePoint)
    h = np.zeros(3) if h is None else h
    a = kb.relative_vector(name, CARE.hingeAxis)
    a = np.array([0.0, 0.0, 1.0]) if a is None else a
    if np.linalg.norm(a) < 1e-9:
        raise UserError(f"{name}: care:hingeAxis is zero")
    a = a / np.linalg.norm(a)
    open_angle = kb.number(name, CARE.openAngle, math.pi / 2)
    depth = sx + 0.04
    base = (
        Part.box((depth, 0.05, sz + 0.06), (0.0, -0.035, (sz + 0.06) / 2), jamb),
        Part.box((depth, 0.05, sz + 0.06), (0.0, sy + 0.035, (sz + 0.06) / 2), jamb),
        Part.box((depth, sy + 0.12, 0.05), (0.0, sy / 2, sz + 0.035), jamb),
    )
    leaf = [Part.box((sx, sy - 0.01, sz - 0.01), (0.0, sy / 2, sz / 2), rgba)]
    knob = kb.relative_pose(name, CARE.toolframe)
    if knob is not None:
        kx, ky, kz = knob[:3, 3]
        face = -sx / 2 if kx < 0 else sx / 2
        stem = abs(kx - face)
        if stem > 1e-3:
            leaf.append(Part.cylinder(0.008, stem, ((kx + face) / 2, ky, kz), METAL_RGBA,
                                      rotation=rot_y(math.pi / 2)))
        leaf.append(Part.cylinder(0.01, 0.10, (kx, ky, kz), METAL_RGBA, rotation=rot_x(math.pi / 2)))
    leaf_parts = tuple(leaf)
    link_parts = tuple(part.moved(translation(-h)) for part in leaf_parts)
    upper = min(open_angle + DOOR_OVERTRAVEL, math.pi)
    link = LinkSpec(name, link_parts, translation(h), "revolute", tuple(a), 0.0, upper,
                    mass=_mass(kb, name))
    spec = BodySpec(base, 0.0, (link,), fixed_base=True)
    obj = ObjectModel(name, 0, leaf_parts, Articulation("revolute", kb.pose(name), a, h, 0.0, upper))
    return PlannedBody(name, spec, kb.pose(name), (obj,))


register_builder(CARE.Window, window_body)
register_builder(CARE.NightStand, night_stand_body)
register_builder(CARE.Drawer, drawer_body)
register_builder(CARE.Door, door_body)
register_builder(CARE.Bowl, open_container_body)
register_builder(CARE.Cup, open_container_body)

_BY_SHAPE: dict[URIRef, Builder] = {
    CARE.Box: box_body,
    CARE.Cylinder: cylinder_body,
    CARE.Mesh: mesh_body,
    CARE.CompositeShape: box_body,  # a composite class without a builder: its bounding box
}


def builder_for(kb: KnowledgeBase, name: str) -> Builder:
    for cls in kb.class_chain(kb.class_of(name)):
        if cls in _BUILDERS:
            return _BUILDERS[cls]
    shape = kb.value(name, CARE.shape)
    if shape in _BY_SHAPE:
        return _BY_SHAPE[shape]
    if shape is None:
        raise UserError(f"{name} ({local_name(kb.class_of(name))}) has no care:shape to simulate")
    raise UserError(f"{name}: unknown care:shape {local_name(shape)}; expected Box, Cylinder, "
                    "Mesh or CompositeShape")


def simulated_objects(kb: KnowledgeBase) -> list[str]:
    """The KB objects that get bodies of their own: every object instance except the
    manipulators (the robot stands in for them) and drawers that are part of a night stand
    (built with it)."""
    names = []
    for name in kb.instances(CARE.Object):
        if kb.is_a(name, CARE.Manipulator):
            continue
        if kb.is_a(name, CARE.Drawer):
            parent = kb.value(name, CARE.partOf)
            if parent is not None and kb.has_instance(local_name(parent)) and kb.is_a(
                    local_name(parent), CARE.NightStand):
                continue
        names.append(name)
    return names


def plan_bodies(kb: KnowledgeBase) -> list[PlannedBody]:
    """One planned body per simulated object, in name order."""
    return [builder_for(kb, name)(kb, name) for name in simulated_objects(kb)]
