"""Seeded, randomized object placements for the study's trials, as thesis 5.3 varies them.

Thesis 5.3: "Each task was performed 5 times where the involved objects were placed in
different arbitrary positions" — the bottle and the bowl close together and far apart, the
bottle between the user and the bowl and the reverse; the window and the wiper at arbitrary
angles; the night stand facing the user, facing away and sideways. Here each trial gets one
:class:`Placement`, a pure function of the task family and the trial's seed, so shared and
direct mode see the very same scene, and so ``pour`` and ``pick-place`` (both in the
``pouring`` scene) share their placements.

    placement = placement_for("pour", 7)
    kb = KnowledgeBase.from_scene(placement.scene)
    apply(kb, placement)                       # one KB transaction, validated
    session = Session(kb, mode="shared", seed=7)

**Variants.** Each family has a few named conditions; trial seed ``s`` gets condition
``VARIANTS[s % n]`` (consecutive seeds cycle through them, so a study is balanced), and the
continuous parameters are drawn within that condition's ranges from a generator seeded by
``(s, family)``. The ranges are in :data:`POURING`, :data:`WIPING` and :data:`DRAWER` and in
``docs/evaluation.md``; they are modest on purpose — the arm's base is at (0, 0, 0.60), the
scenes' objects sit 0.72–0.90 m from it, and a side grasp at the far edge of that band is
close to the iiwa's reach.

**Reachable by construction.** A candidate is kept only if (cheap tests first):

1. every moved object rests inside its support's region of interest, keeps
   :data:`CLEARANCE` to the other objects' footprints (``care_kb.kb.placement``), and — for
   the night stand — keeps :data:`PEDESTAL_CLEARANCE` to the arm's pedestal;
2. every key frame of the task (the grasp, the lift, the bottle tilted at the bowl's pouring
   frame, the wiper's edge on the glass at both ends of a stroke, the handle closed, half
   open and open) is reached by cold IK (:class:`~care_kb.evaluation.reach.ReachChecker`);
3. the hand can be tracked through those frames in order, from the session's start pose, by
   warm-started IK as the controller does it;

otherwise it is drawn again (rejection sampling, at most :data:`MAX_ATTEMPTS` draws). All of
it is deterministic: the same family and seed give the same placement on any machine, at
any load, in any worker process.

**"Facing away".** A night stand whose front faces away from the arm cannot be opened by it
(the handle is behind the carcass), so the thesis's "facing away from the user" is read
relative to the user's *seat* (``care_kb.sim.camera.user_seat``: beside the pedestal, on its
−y side): the night stand on the user's side of the arm (bearing −30…−15°), its front turned
towards +y by 50–60° from facing the arm, far enough that its face is hidden from the seat
(its outward normal points away from the eye) while the arm, standing nearer, still reaches
the handle. That condition is checked for every ``away`` placement; "sideways" turns the
front 25–45° to either side.
"""

from __future__ import annotations

import functools
import math
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from care_kb.control.tasks import pick_place_spot as task_spot
from care_kb.control.tasks import wipe_stroke
from care_kb.errors import UserError
from care_kb.geometry import invert, make_pose, pour_axis, rot_z, rotate_about_line, symmetric_grasp
from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.placement import Footprint, class_footprint, collisions, pose_at, roi_plane
from care_kb.robot import pedestal_box
from care_kb.sim.camera import user_seat

from .reach import ReachChecker

Array = np.ndarray
Range = tuple[float, float]

MAX_ATTEMPTS = 200
"""Draws before giving up on a seed (never reached with the shipped ranges and scenes)."""
CLEARANCE = 0.03
"""Gap (m) kept between the footprints of objects on the same support."""
EDGE_MARGIN = 0.04
"""Gap (m) kept between a footprint and the edge of its support's region of interest."""
PEDESTAL_CLEARANCE = 0.10
"""Gap (m) kept between the night stand and the arm's pedestal."""
DECIMALS = 4
"""Sampled values are rounded to 0.1 mm / 0.1 mrad before they are checked and reported."""

# ------------------------------------------------------------------------------ ranges
POURING: dict[str, Any] = {
    "scene": "pouring",
    "variants": ("near-bottle-front", "near-bowl-front", "far-bottle-front", "far-bowl-front"),
    "midpoint_x": (0.72, 0.84),   # the point halfway between the bottle and the bowl (world, m)
    "midpoint_y": (-0.15, 0.10),
    "near": (0.16, 0.21),         # centre-to-centre distance, bottle to bowl (m): rims 4.5-9.5 cm apart
    "far": (0.26, 0.31),          # rims 14.5-19.5 cm apart
    # The pair's direction, from the one in front to the one behind, about the user's line of
    # sight to it (deg, + = counter-clockwise). Skewed towards +y: the desk is 0.70 m deep and
    # the bottle's side grasp needs it >= 0.66 m from the base, so a pair straight along the
    # line of sight (about 27 deg from +x) does not fit when far apart.
    "jitter_deg": (-20.0, 40.0),
}
"""Pouring scene (tasks ``pour`` and ``pick-place``): the bottle and the bowl on the desk.
"Bottle in front" puts the bottle between the user's eye and the bowl, along the line of
sight to the pair give or take ``jitter_deg``; "bowl in front" the reverse."""

WIPING: dict[str, Any] = {
    "scene": "wiping",
    "variants": ("window-ccw", "window-cw"),
    "window_x": (0.74, 0.82),     # the window's frame: the bottom centre of its pane (m)
    "window_y": (-0.02, 0.06),    # the pane is 0.60 m wide: it stays on the 0.80 m table
    "window_yaw_deg": (6.0, 25.0),  # about z, counter-clockwise (ccw) or clockwise (cw) seen from above
    "wiper_x": (0.56, 0.66),
    "wiper_y": (-0.30, -0.20),
    "wiper_yaw_deg": (-30.0, 30.0),
    "max_relative_yaw_deg": 35.0,  # |wiper yaw - window yaw|: the edge meets the glass at most this skew
}
"""Wiping scene: the window and the wiper on the table, each turned about the vertical."""

DRAWER: dict[str, Any] = {
    "scene": "drawer",
    "variants": ("facing", "sideways-right", "sideways-left", "away"),
    # Per condition: the distance from the arm's base axis to the drawer front's centre (m,
    # in xy), that centre's azimuth about the base (deg, 0 = +x) and the turn of the front's
    # outward normal from pointing at the base (deg, + = towards -y, the user's side).
    "facing": {"distance": (0.76, 0.86), "bearing_deg": (-15.0, 10.0), "turn_deg": (-8.0, 8.0)},
    "sideways-right": {"distance": (0.76, 0.84), "bearing_deg": (-15.0, 10.0), "turn_deg": (25.0, 45.0)},
    "sideways-left": {"distance": (0.76, 0.84), "bearing_deg": (-15.0, 10.0), "turn_deg": (-45.0, -25.0)},
    # On the user's side of the desk area, turned away from them towards the arm.
    "away": {"distance": (0.70, 0.76), "bearing_deg": (-30.0, -15.0), "turn_deg": (-60.0, -50.0)},
}
"""Drawer scene: the night stand with its drawer, placed by the drawer front's centre and the
direction its front faces."""

FAMILIES: dict[str, dict[str, Any]] = {"pouring": POURING, "wiping": WIPING, "drawer": DRAWER}
TASK_FAMILY: dict[str, str] = {"pour": "pouring", "pick-place": "pouring", "wipe": "wiping",
                               "drawer": "drawer"}


# --------------------------------------------------------------------------- placement
@dataclass(frozen=True)
class Placement:
    """Where one trial's objects stand. ``poses`` maps object names to upright poses
    ``(x, y, z, yaw)`` (m, rad; the KB frames of ``care_kb.kb``), ``params`` the sampled
    values in readable units, ``attempts`` the draws it took."""

    family: str
    scene: str
    seed: int
    variant: str
    poses: Mapping[str, tuple[float, float, float, float]]
    params: Mapping[str, float] = field(default_factory=dict)
    attempts: int = 1

    def pose(self, name: str) -> Array:
        """The 4×4 world pose of ``name``."""
        return pose_at(*self.poses[name])

    def to_dict(self) -> dict[str, Any]:
        return {"family": self.family, "scene": self.scene, "seed": self.seed, "variant": self.variant,
                "poses": {k: list(v) for k, v in self.poses.items()}, "params": dict(self.params),
                "attempts": self.attempts}


def family_of(task: str) -> str:
    try:
        return TASK_FAMILY[task]
    except KeyError:
        raise UserError(f"no placements for task {task!r}; expected one of: "
                        f"{', '.join(TASK_FAMILY)}") from None


def variants(task: str) -> tuple[str, ...]:
    """The named conditions of ``task``'s placements, in the order seeds cycle through them."""
    return tuple(FAMILIES[family_of(task)]["variants"])


def placement_for(task: str, trial_seed: int, variant: str | None = None) -> Placement:
    """The placement of trial ``trial_seed`` of ``task`` (deterministic; see the module doc).

    ``variant`` picks the condition; by default it is ``variants(task)[trial_seed % n]``.
    """
    family = family_of(task)
    if isinstance(trial_seed, bool) or not isinstance(trial_seed, (int, np.integer)) or trial_seed < 0:
        raise UserError(f"trial seed must be an integer >= 0, got {trial_seed!r}")
    names = variants(task)
    if variant is None:
        variant = names[int(trial_seed) % len(names)]
    elif variant not in names:
        raise UserError(f"unknown {family} variant {variant!r}; expected one of: {', '.join(names)}")
    return _cached_placement(family, int(trial_seed), variant)


@functools.lru_cache(maxsize=256)
def _cached_placement(family: str, seed: int, variant: str) -> Placement:
    sampler = _SAMPLERS[family]
    world = _World.of(FAMILIES[family]["scene"])
    key = zlib.crc32(f"{family}/{variant}".encode())
    rng = np.random.default_rng(np.random.SeedSequence([seed, key]))
    for attempt in range(1, MAX_ATTEMPTS + 1):
        candidate = sampler(world, rng, variant)
        if candidate is not None:
            poses, params = candidate
            return Placement(family, world.scene, seed, variant, poses, params, attempt)
    raise UserError(f"no reachable {family} placement ({variant}) for seed {seed} in "
                    f"{MAX_ATTEMPTS} draws: the ranges in care_kb.evaluation.placements are too wide")


def apply(kb: KnowledgeBase, placement: Placement) -> None:
    """Move the placement's objects in ``kb``: one validated transaction (all or nothing)."""
    missing = [name for name in placement.poses if not kb.has_instance(name)]
    if missing:
        raise UserError(f"the world has no {', '.join(missing)}: a {placement.family} placement is "
                        f"for the {placement.scene!r} scene")
    kb.set_poses([(name, placement.pose(name)) for name in placement.poses], validate=True)


# ------------------------------------------------------------------------------ worlds
class _World:
    """What sampling reads from a scene: its KB (never modified), the arm, the user's eye."""

    def __init__(self, scene: str) -> None:
        self.scene = scene
        self.kb = KnowledgeBase.from_scene(scene)
        arm = self.kb.instances(CARE.Manipulator)[0]
        self.base = self.kb.pose(arm)
        self.eye = np.asarray(user_seat(self.base).eye)
        self.reach = ReachChecker(self.base)

    @staticmethod
    @functools.cache
    def of(scene: str) -> _World:
        """The world of ``scene``, built once per process."""
        return _World(scene)

    def footprint(self, name: str, pose: Array) -> Footprint:
        fp = class_footprint(self.kb, self.kb.class_of(name), pose, name)
        assert fp is not None, f"{name} has no footprint"
        return fp

    def on_support(self, fp: Footprint, support: str, margin: float = EDGE_MARGIN) -> bool:
        """The footprint lies inside ``support``'s region of interest, ``margin`` from its edges."""
        plane = roi_plane(self.kb, support)
        lu, lv = float(np.linalg.norm(plane.u)), float(np.linalg.norm(plane.v))
        for x, y in fp.corners():
            a, b, _ = plane.coordinates(np.array([x, y, plane.p1[2]]))
            if not (margin / lu <= a <= 1 - margin / lu and margin / lv <= b <= 1 - margin / lv):
                return False
        return True

    def clear(self, fps: Sequence[Footprint], moved: Sequence[str], support: str) -> bool:
        """No two of ``fps`` overlap (with :data:`CLEARANCE`), nor any with an unmoved object."""
        for i, a in enumerate(fps):
            if any(a.overlaps(b, CLEARANCE) for b in fps[i + 1:]):
                return False
            if collisions(self.kb, a, exclude=[*moved, support], margin=CLEARANCE):
                return False
        return True

    def reachable(self, key_frames: Sequence[Array], paths: Sequence[Sequence[Array]]) -> bool:
        return (all(self.reach.frame(T) for T in key_frames)
                and all(self.reach.path(path) for path in paths))


def _uniform(rng: np.random.Generator, bounds: Range) -> float:
    return round(float(rng.uniform(bounds[0], bounds[1])), DECIMALS)


def _lifted(T: Array, dz: float) -> Array:
    out = T.copy()
    out[2, 3] += dz
    return out


def _rounded(pose: tuple[float, ...]) -> tuple[float, float, float, float]:
    x, y, z, yaw = (round(float(v), DECIMALS) for v in pose)
    return x, y, z, yaw


def _upright(T: Array) -> tuple[float, float, float, float]:
    """``(x, y, z, yaw)`` of an upright pose, rounded."""
    return _rounded((T[0, 3], T[1, 3], T[2, 3], math.atan2(T[1, 0], T[0, 0])))


Sampler = Callable[[_World, np.random.Generator, str], Any]
"""``(world, rng, variant) -> (poses, params)``, or None to draw again."""


# -------------------------------------------------------------------------- pouring
def pick_place_spot(kb: KnowledgeBase, bottle: Array, bowl: Array) -> Array:
    """Where pick-place puts the bottle down (``care_kb.control.tasks``' rule: 12 cm to the
    freer side), as a pose, with the bottle at ``bottle`` and the bowl at ``bowl``."""
    poses = {"bottle": bottle, "bowl": bowl}
    spot = task_spot(kb, lambda name: poses.get(name, kb.pose(name)))
    return pose_at(float(spot[0]), float(spot[1]), float(bottle[2, 3]))


def pouring_frames(kb: KnowledgeBase, bottle: Array, bowl: Array, base: Array
                   ) -> tuple[list[Array], list[Array]]:
    """Key frames and the hand's path for pour and pick-place with the bottle at ``bottle`` and
    the bowl at ``bowl`` (4×4 world poses): (cold-IK frames, the path through them)."""
    grasp_rel = kb.grasps("bottle")[0].frame
    height = float(grasp_rel[2, 3])
    toward = base[:3, 3] - bottle[:3, 3]
    toward[2] = 0.0
    toward /= np.linalg.norm(toward)
    in_front = bottle[:3, 3] + 0.16 * toward + np.array([0.0, 0.0, height])
    grasp = symmetric_grasp(bottle, grasp_rel, in_front)
    pre = make_pose(grasp[:3, :3], in_front)
    lift = _lifted(grasp, 0.15)
    in_bottle = invert(bottle) @ grasp  # the hand in the bottle's frame while it is held
    tool = kb.relative_pose("bottle", CARE.toolframe)
    bowl_tool = kb.relative_pose("bowl", CARE.toolframe)
    pouring = kb.relative_pose("bowl", CARE.pouringFrame)
    assert tool is not None and bowl_tool is not None and pouring is not None
    P = (bowl @ pouring)[:3, 3]
    lifted_bottle = _lifted(bottle, 0.15)
    axis = pour_axis(lifted_bottle, bowl, (bowl @ bowl_tool)[:3, 3])
    upright_at_p = make_pose(np.eye(3), P - tool[:3, 3])
    tilts = [rotate_about_line(upright_at_p, P, axis, angle) @ in_bottle
             for angle in (math.pi / 4, math.pi / 2)]
    over = make_pose(lift[:3, :3], 0.5 * (lift[:3, 3] + _lifted(upright_at_p @ in_bottle, 0.1)[:3, 3]))
    place = pick_place_spot(kb, bottle, bowl) @ in_bottle
    key = [grasp, lift, *tilts, place]
    path = [pre, grasp, lift, over, *tilts, over, lift, grasp, lift, _lifted(place, 0.08), place]
    return key, path


def _pouring(world: _World, rng: np.random.Generator, variant: str) -> Any:
    spec = POURING
    mid = np.array([_uniform(rng, spec["midpoint_x"]), _uniform(rng, spec["midpoint_y"])])
    spacing = _uniform(rng, spec["near" if variant.startswith("near") else "far"])
    jitter = math.radians(_uniform(rng, spec["jitter_deg"]))
    sight = mid - world.eye[:2]
    direction = math.atan2(sight[1], sight[0]) + jitter  # away from the user, along their sight
    u = np.array([math.cos(direction), math.sin(direction)])
    front, back = mid - 0.5 * spacing * u, mid + 0.5 * spacing * u
    b_xy, w_xy = (front, back) if variant.endswith("bottle-front") else (back, front)
    kb = world.kb
    z_bottle, z_bowl = float(kb.pose("bottle")[2, 3]), float(kb.pose("bowl")[2, 3])
    poses = {"bottle": _rounded((b_xy[0], b_xy[1], z_bottle, 0.0)),
             "bowl": _rounded((w_xy[0], w_xy[1], z_bowl, 0.0))}
    bottle, bowl = pose_at(*poses["bottle"]), pose_at(*poses["bowl"])
    spot = pick_place_spot(kb, bottle, bowl)
    fps = [world.footprint("bottle", bottle), world.footprint("bowl", bowl)]
    fp_spot = world.footprint("bottle", spot)
    if not all(world.on_support(fp, "desk") for fp in (*fps, fp_spot)):
        return None
    if not world.clear(fps, ["bottle", "bowl"], "desk") or fp_spot.overlaps(fps[1], CLEARANCE):
        return None
    key, path = pouring_frames(kb, bottle, bowl, world.base)
    if not world.reachable(key, [path]):
        return None
    params = {"midpoint_x": float(mid[0]), "midpoint_y": float(mid[1]), "spacing": spacing,
              "direction_deg": round(math.degrees(direction), 2)}
    return poses, params


# ---------------------------------------------------------------------------- wiping
def wiping_frames(kb: KnowledgeBase, wiper: Array, window: Array, aligned: bool) -> list[Array]:
    """The hand's path for the wipe task (pick, two strokes, put back): with ``aligned`` the
    wiper is turned so that its edge lies flat on the glass (what a direct-mode operator must
    do), otherwise it keeps the heading it was picked with (shared mode, rotations off)."""
    grasp_rel = kb.grasps("wiper")[0].frame
    tool = kb.relative_pose("wiper", CARE.toolframe)
    assert tool is not None
    left, right, toward_robot = wipe_stroke(kb, window)
    R = window[:3, :3] if aligned else wiper[:3, :3]

    def hand_with_edge_at(point: Array) -> Array:
        held = make_pose(R, point - R @ tool[:3, 3])
        return held @ grasp_rel

    grasp = wiper @ grasp_rel
    return [_lifted(grasp, 0.10), grasp, _lifted(grasp, 0.15),
            hand_with_edge_at(left + 0.15 * toward_robot), hand_with_edge_at(left),
            hand_with_edge_at(right), hand_with_edge_at(left),
            hand_with_edge_at(left + 0.20 * toward_robot), _lifted(grasp, 0.10), grasp]


def _wiping(world: _World, rng: np.random.Generator, variant: str) -> Any:
    spec = WIPING
    sign = 1.0 if variant == "window-ccw" else -1.0
    window_yaw = sign * _uniform(rng, spec["window_yaw_deg"])
    wiper_yaw = _uniform(rng, spec["wiper_yaw_deg"])
    if abs(wiper_yaw - window_yaw) > spec["max_relative_yaw_deg"]:
        return None
    kb = world.kb
    poses = {
        "window": _rounded((_uniform(rng, spec["window_x"]), _uniform(rng, spec["window_y"]),
                            float(kb.pose("window")[2, 3]), math.radians(window_yaw))),
        "wiper": _rounded((_uniform(rng, spec["wiper_x"]), _uniform(rng, spec["wiper_y"]),
                           float(kb.pose("wiper")[2, 3]), math.radians(wiper_yaw))),
    }
    window, wiper = pose_at(*poses["window"]), pose_at(*poses["wiper"])
    fps = [world.footprint("window", window), world.footprint("wiper", wiper)]
    if not all(world.on_support(fp, "table") for fp in fps):
        return None
    if not world.clear(fps, ["window", "wiper"], "table"):
        return None
    shared, direct = (wiping_frames(kb, wiper, window, aligned) for aligned in (False, True))
    if not world.reachable([*shared[1:7], *direct[3:7]], [shared, direct]):
        return None
    return poses, {"window_yaw_deg": window_yaw, "wiper_yaw_deg": wiper_yaw}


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


def _drawer(world: _World, rng: np.random.Generator, variant: str) -> Any:
    spec = DRAWER
    ranges = spec[variant]
    distance = _uniform(rng, ranges["distance"])
    bearing = math.radians(_uniform(rng, ranges["bearing_deg"]))
    turn = _uniform(rng, ranges["turn_deg"])
    base = world.base[:3, 3]
    front = base[:2] + distance * np.array([math.cos(bearing), math.sin(bearing)])
    normal_yaw = bearing + math.pi + math.radians(turn)  # the front's outward normal (drawer +x)
    z = float(world.kb.pose("drawer")[2, 3])
    drawer = make_pose(rot_z(normal_yaw), [front[0], front[1], z])
    stand = stand_pose_for(drawer)
    poses = {"nightstand": _upright(stand)}
    stand = pose_at(*poses["nightstand"])
    drawer = stand @ DRAWER_IN_STAND
    poses["drawer"] = _upright(drawer)
    fp = world.footprint("nightstand", stand)
    centre, half = pedestal_box(world.base)
    pedestal = Footprint("pedestal", "box", (float(centre[0]), float(centre[1])), 0.0,
                         (float(half[0]), float(half[1])), (0.0, float(2 * half[2])))
    if fp.overlaps(pedestal, PEDESTAL_CLEARANCE):
        return None
    normal = drawer[:3, 0]
    sees_front = float(normal[:2] @ (world.eye[:2] - drawer[:2, 3])) > 0.0
    if variant == "away" and sees_front:
        return None
    key, path = drawer_frames(world.kb, drawer)
    if not world.reachable(key, [path]):
        return None
    return poses, {"distance": distance, "bearing_deg": round(math.degrees(bearing), 2), "turn_deg": turn,
                   "front_visible": float(sees_front)}


_SAMPLERS: dict[str, Sampler] = {"pouring": _pouring, "wiping": _wiping, "drawer": _drawer}
