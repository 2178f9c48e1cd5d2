"""The hand frames a task needs, for objects placed at given poses: what the sampler in
``care_kb.evaluation.placements`` checks for reach (cold IK on the key frames, tracked IK
along the path), one builder per task family."""

from __future__ import annotations

import math

import numpy as np

from care_kb.control.sight import line_up_point
from care_kb.control.tasks import pick_place_spot as task_spot
from care_kb.control.tasks import wipe_path
from care_kb.geometry import invert, make_pose, pour_axis, rot_z, rotate_about_line, symmetric_grasp
from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.placement import pose_at

Array = np.ndarray


def lifted(T: Array, dz: float) -> Array:
    """``T`` raised by ``dz`` (m)."""
    out = T.copy()
    out[2, 3] += dz
    return out


# -------------------------------------------------------------------------- pouring
def pick_place_spot(kb: KnowledgeBase, bottle: Array, bowl: Array) -> Array:
    """Where pick-place puts the bottle down (``care_kb.control.tasks``' rule: 12 cm to the
    freer side), as a pose, with the bottle at ``bottle`` and the bowl at ``bowl``."""
    poses = {"bottle": bottle, "bowl": bowl}
    spot = task_spot(kb, lambda name: poses.get(name, kb.pose(name)))
    return pose_at(float(spot[0]), float(spot[1]), float(bottle[2, 3]))


def pouring_frames(kb: KnowledgeBase, bottle: Array, bowl: Array, base: Array,
                   source: str = "bottle", target: str = "bowl", place: Array | None = None
                   ) -> tuple[list[Array], list[Array]]:
    """Key frames and the hand's path for pour and pick-place with the bottle at ``bottle`` and
    the bowl at ``bowl`` (4×4 world poses): (cold-IK frames, the path through them). For
    another pair, ``source`` and ``target`` name them and ``place`` is where the source goes
    down afterwards (default: pick-place's spot)."""
    grasp_rel = kb.grasps(source)[0].frame
    height = float(grasp_rel[2, 3])
    # where the person lines up: toward the base, or the open side if the target is in the way
    in_front = line_up_point(kb, source, {source: bottle[:3, 3], target: bowl[:3, 3]}, 0.16, height)
    grasp = symmetric_grasp(bottle, grasp_rel, in_front)
    pre = make_pose(grasp[:3, :3], in_front)
    lift = lifted(grasp, 0.15)
    in_bottle = invert(bottle) @ grasp  # the hand in the bottle's frame while it is held
    tool = kb.relative_pose(source, CARE.toolframe)
    bowl_tool = kb.relative_pose(target, CARE.toolframe)
    pouring = kb.relative_pose(target, CARE.pouringFrame)
    assert tool is not None and bowl_tool is not None and pouring is not None
    P = (bowl @ pouring)[:3, 3]
    lifted_bottle = lifted(bottle, 0.15)
    axis = pour_axis(lifted_bottle, bowl, (bowl @ bowl_tool)[:3, 3])
    upright_at_p = make_pose(np.eye(3), P - tool[:3, 3])
    tilts = [rotate_about_line(upright_at_p, P, axis, angle) @ in_bottle
             for angle in (math.pi / 4, math.pi / 2)]
    over = make_pose(lift[:3, :3], 0.5 * (lift[:3, 3] + lifted(upright_at_p @ in_bottle, 0.1)[:3, 3]))
    place = (pick_place_spot(kb, bottle, bowl) if place is None else place) @ in_bottle
    key = [grasp, lift, *tilts, place]
    path = [pre, grasp, lift, over, *tilts, over, lift, grasp, lift, lifted(place, 0.08), place]
    return key, path



# ---------------------------------------------------------------------------- wiping
def wiping_frames(kb: KnowledgeBase, wiper: Array, window: Array, aligned: bool) -> list[Array]:
    """The hand's path for the wipe task (pick, the strokes over the glass, put back): with ``aligned`` the
    wiper is turned so that its edge lies flat on the glass (what a direct-mode operator must
    do), otherwise it keeps the heading it was picked with (shared mode, rotations off)."""
    grasp_rel = kb.grasps("wiper")[0].frame
    tool = kb.relative_pose("wiper", CARE.toolframe)
    assert tool is not None
    path, toward_robot = wipe_path(kb, window)
    R = window[:3, :3] if aligned else wiper[:3, :3]

    def hand_with_edge_at(point: Array) -> Array:
        held = make_pose(R, point - R @ tool[:3, 3])
        return held @ grasp_rel

    grasp = wiper @ grasp_rel
    return [lifted(grasp, 0.10), grasp, lifted(grasp, 0.15),
            hand_with_edge_at(path[0] + 0.15 * toward_robot), *(hand_with_edge_at(p) for p in path),
            hand_with_edge_at(path[-1] + 0.20 * toward_robot), lifted(grasp, 0.10), grasp]


# ---------------------------------------------------------------------------- drawer
DRAWER_IN_STAND = make_pose(rot_z(math.pi), [0.0, 0.225, 0.52])
"""The closed drawer's frame in its night stand's frame (the shipped ``drawer`` scene): the
centre of the front face, x out of the front (the stand's −x face)."""


def drawer_frames(kb: KnowledgeBase, drawer: Array) -> tuple[list[Array], list[Array]]:
    """Key frames and the hand's path for the drawer task, the drawer closed at ``drawer``."""
    closed = kb.relative_pose("drawer", CARE.handleClosed)
    opened = kb.relative_pose("drawer", CARE.handleOpen)
    assert closed is not None and opened is not None
    G = kb.grasps("drawer")[0].frame
    out = opened[:3, 3] - closed[:3, 3]
    travel = float(np.linalg.norm(out))
    out /= travel

    def slid(s: float, extra: float = 0.0) -> Array:
        T = np.eye(4)
        T[:3, 3] = (s * travel + extra) * out
        return drawer @ T @ G

    key = [slid(0.0), slid(0.5), slid(1.0)]
    path = [slid(0.0, 0.09), *key]
    return key, path


def stand_pose_for(drawer: Array) -> Array:
    """The night stand's pose that puts its (closed) drawer at ``drawer``."""
    return drawer @ invert(DRAWER_IN_STAND)

