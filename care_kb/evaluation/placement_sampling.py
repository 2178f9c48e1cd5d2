"""How one trial's placement is drawn: the scene's world as sampling reads it, and a sampler
per task family that draws a candidate and keeps it only if it is reachable by construction
(the tests of :mod:`care_kb.evaluation.placements`' module doc). :func:`placements.placement_for`
seeds and repeats the draws; this module only draws."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from care_kb.geometry import make_pose, rot_z
from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.placement import Footprint, class_footprint, collisions, pose_at, roi_plane
from care_kb.robot import pedestal_box
from care_kb.sim.camera import user_seat

from .placement_conditions import (
    ranges,
)
from .placement_frames import (
    DRAWER_IN_STAND,
    drawer_frames,
    pick_place_spot,
    pouring_frames,
    stand_pose_for,
    wiping_frames,
)
from .reach import ReachChecker

Array = np.ndarray
Range = tuple[float, float]

CLEARANCE = 0.03
"""Gap (m) kept between the footprints of objects on the same support."""
EDGE_MARGIN = 0.04
"""Gap (m) kept between a footprint and the edge of its support's region of interest."""
PEDESTAL_CLEARANCE = 0.10
"""Gap (m) kept between the night stand and the arm's pedestal."""
START_CLEARANCE = 0.10
"""Gap (m) kept between every placed object and the arm as it stands at the session's start
(the hand at ``care_kb.control.session.START_OFFSET``, the forearm behind it): an object
there is pressed at the first step and the arm is held (``contact_hold``) from the start."""
START_BAND = 0.03
"""Half-height (m) of that volume about the hand's start height (1.0 m): the window's pane
(up to 1.22 m) reaches it, a bottle (0.96 m) standing below the hand does not."""
TABLE_FROM_BASE = 0.30
"""Gap (m) kept between a moved table's footprint and the arm's base axis: the pouring scene's
desk's (its near edge 0.30 m from it), clear of the arm's first links (a table top, at 0.72 m,
is above the base)."""
WIPER_DRAWS = 20
"""Draws of the wiper on a moved table before the whole placement is drawn again."""
WIPER_REACH = (0.40, 0.85)
"""The wiper's frame, on a moved table, this far (m) from the base axis: a cheap test before
the IK, which decides."""
WIPER_IN_FRONT = 0.10
WIPER_BESIDE = 0.10
"""The wiper's frame at least this far (m) in front of a steep window's glass (on the arm's
side) or beyond an end of its pane: behind the pane (which IK does not see) the arm pressed
into the window reaching for it."""
DECIMALS = 4
"""Sampled values are rounded to 0.1 mm / 0.1 mrad before they are checked and reported."""

# ------------------------------------------------------------------------------ worlds
class World:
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
    def of(scene: str) -> World:
        """The world of ``scene``, built once per process."""
        return World(scene)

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

    def fits(self, name: str, yaw: float, support: str, bounds: tuple[Range, Range]) -> tuple[Range, Range]:
        """``bounds`` (x and y ranges of ``name``'s frame) cut to where its footprint, turned by
        ``yaw``, lies inside ``support``'s region of interest :data:`EDGE_MARGIN` from its edges
        (an axis-aligned region): a wide condition draws only where the object fits."""
        plane = roi_plane(self.kb, support)
        assert abs(plane.u[1]) < 1e-9 and abs(plane.v[0]) < 1e-9, "an axis-aligned region"
        corners = np.array([plane.p1[:2], (plane.p1 + plane.u + plane.v)[:2]])
        low, high = corners.min(axis=0) + EDGE_MARGIN, corners.max(axis=0) - EDGE_MARGIN
        offsets = self.footprint(name, pose_at(0.0, 0.0, 0.0, yaw)).corners()
        lo, hi = low - offsets.min(axis=0), high - offsets.max(axis=0)
        return ((max(bounds[0][0], float(lo[0])), min(bounds[0][1], float(hi[0]))),
                (max(bounds[1][0], float(lo[1])), min(bounds[1][1], float(hi[1]))))

    def clear_of_arm_at_start(self, fps: Sequence[Footprint]) -> bool:
        """None of ``fps`` comes within :data:`START_CLEARANCE` of the arm at its start pose: a
        box from the base's axis to the hand, :data:`START_BAND` above and below it."""
        hand = self.reach.start[:3, 3]
        base = self.base[:3, 3]
        reach = float(np.linalg.norm(hand[:2] - base[:2]))
        yaw = math.atan2(hand[1] - base[1], hand[0] - base[0])
        centre = 0.5 * (hand[:2] + base[:2])
        arm = Footprint("arm at start", "box", (float(centre[0]), float(centre[1])), yaw,
                        (0.5 * reach, 0.0), (float(hand[2]) - START_BAND, float(hand[2]) + START_BAND))
        return not any(fp.overlaps(arm, START_CLEARANCE) for fp in fps)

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


def _rounded(pose: tuple[float, ...]) -> tuple[float, float, float, float]:
    x, y, z, yaw = (round(float(v), DECIMALS) for v in pose)
    return x, y, z, yaw


def _upright(T: Array) -> tuple[float, float, float, float]:
    """``(x, y, z, yaw)`` of an upright pose, rounded."""
    return _rounded((T[0, 3], T[1, 3], T[2, 3], math.atan2(T[1, 0], T[0, 0])))


Sampler = Callable[[World, np.random.Generator, str, dict[str, float]], Any]
"""``(world, rng, variant, kept) -> (poses, params)``, or None to draw again; ``kept`` holds
what a condition draws once per placement (the steep window's turn) across its attempts."""


# -------------------------------------------------------------------------- pouring
def _pouring(world: World, rng: np.random.Generator, variant: str, kept: dict[str, float]) -> Any:
    spec = ranges("pouring", variant)
    variant = variant.removeprefix("wide-")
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
    if not world.clear_of_arm_at_start(fps):
        return None
    key, path = pouring_frames(kb, bottle, bowl, world.base)
    if not world.reachable(key, [path]):
        return None
    params = {"midpoint_x": float(mid[0]), "midpoint_y": float(mid[1]), "spacing": spacing,
              "direction_deg": round(math.degrees(direction), 2)}
    return poses, params


# ---------------------------------------------------------------------------- wiping
def _wiping(world: World, rng: np.random.Generator, variant: str, kept: dict[str, float]) -> Any:
    spec = ranges("wiping", variant)
    sign = 1.0 if "window-ccw" in variant else -1.0
    if "facing_deg" in spec:  # a steep window: its turn drawn once, the rest until it is reached
        if "window_yaw" not in kept:  # (else the kept turns crowd at 45°, where reach is easiest)
            kept["window_yaw"] = sign * _uniform(rng, spec["window_yaw_deg"])
        window_yaw = kept["window_yaw"]
        limit, (lo, hi) = spec["max_relative_yaw_deg"], spec["wiper_yaw_deg"]
        wiper_yaw = _uniform(rng, (max(lo, window_yaw - limit), min(hi, window_yaw + limit)))
    else:
        window_yaw = sign * _uniform(rng, spec["window_yaw_deg"])
        wiper_yaw = _uniform(rng, spec["wiper_yaw_deg"])
    if abs(wiper_yaw - window_yaw) > spec["max_relative_yaw_deg"]:
        return None
    kb = world.kb
    bounds = {name: (spec[f"{name}_x"], spec[f"{name}_y"]) for name in ("window", "wiper")}
    if spec.get("where_it_fits"):
        bounds = {name: world.fits(name, math.radians(yaw), "table", bounds[name])
                  for name, yaw in (("window", window_yaw), ("wiper", wiper_yaw))}
        if any(r[0] > r[1] for b in bounds.values() for r in b):
            return None
    if "facing_deg" in spec:
        return _steep_wiping(world, rng, spec, bounds, window_yaw, wiper_yaw)
    poses = {
        "window": _rounded((_uniform(rng, bounds["window"][0]), _uniform(rng, bounds["window"][1]),
                            float(kb.pose("window")[2, 3]), math.radians(window_yaw))),
        "wiper": _rounded((_uniform(rng, bounds["wiper"][0]), _uniform(rng, bounds["wiper"][1]),
                           float(kb.pose("wiper")[2, 3]), math.radians(wiper_yaw))),
    }
    window, wiper = pose_at(*poses["window"]), pose_at(*poses["wiper"])
    fps = [world.footprint("window", window), world.footprint("wiper", wiper)]
    if not all(world.on_support(fp, "table") for fp in fps):
        return None
    if not world.clear(fps, ["window", "wiper"], "table") or not world.clear_of_arm_at_start(fps):
        return None
    return _wiping_reached(world, poses, {"window_yaw_deg": window_yaw, "wiper_yaw_deg": wiper_yaw})


def _wiping_reached(world: World, poses: dict[str, tuple[float, float, float, float]],
                    params: dict[str, float]) -> Any:
    """``(poses, params)`` when the wipe's key frames and paths are reached, else None."""
    window, wiper = pose_at(*poses["window"]), pose_at(*poses["wiper"])
    shared, direct = (wiping_frames(world.kb, wiper, window, aligned) for aligned in (False, True))
    if not world.reachable([*shared[1:7], *direct[3:7]], [shared, direct]):
        return None
    return poses, params


def _steep_wiping(world: World, rng: np.random.Generator, spec: Mapping[str, Any],
                  bounds: Mapping[str, tuple[Range, Range]], window_yaw: float, wiper_yaw: float) -> Any:
    """A window turned 45–90°: drawn on the table, the table moved with it
    (:func:`_table_moved`), then the wiper drawn on the moved table where it fits, clear of the
    window, not behind its pane (:func:`_behind_the_pane`) and within :data:`WIPER_REACH` of
    the base axis (up to :data:`WIPER_DRAWS` draws)."""
    kb = world.kb
    window0 = pose_at(_uniform(rng, bounds["window"][0]), _uniform(rng, bounds["window"][1]),
                      float(kb.pose("window")[2, 3]), math.radians(window_yaw))
    if not world.on_support(world.footprint("window", window0), "table"):
        return None
    moved = _table_moved(world, rng, spec, window0)
    if moved is None:
        return None
    shift, params = moved
    base = world.base[:2, 3]
    for _ in range(WIPER_DRAWS):
        wiper0 = pose_at(_uniform(rng, bounds["wiper"][0]), _uniform(rng, bounds["wiper"][1]),
                         float(kb.pose("wiper")[2, 3]), math.radians(wiper_yaw))
        fps0 = [world.footprint("window", window0), world.footprint("wiper", wiper0)]
        reach = float(np.linalg.norm(wiper0[:2, 3] + shift - base))
        if (WIPER_REACH[0] <= reach <= WIPER_REACH[1] and not _behind_the_pane(window0, wiper0)
                and world.on_support(fps0[1], "table") and world.clear(fps0, ["window", "wiper"], "table")):
            break
    else:
        return None
    table = kb.pose("table")
    poses = {name: _rounded((T[0, 3] + shift[0], T[1, 3] + shift[1], T[2, 3], math.atan2(T[1, 0], T[0, 0])))
             for name, T in (("window", window0), ("wiper", wiper0), ("table", table))}
    fps = [world.footprint(name, pose_at(*poses[name])) for name in ("window", "wiper")]
    if not world.clear_of_arm_at_start(fps):
        return None
    return _wiping_reached(world, poses, {"window_yaw_deg": window_yaw, "wiper_yaw_deg": wiper_yaw,
                                          **params})


def _behind_the_pane(window: Array, wiper: Array) -> bool:
    """Whether the wiper lies behind the window's pane as the arm sees it: less than
    :data:`WIPER_IN_FRONT` in front of the glass (the window's −x face) and less than
    :data:`WIPER_BESIDE` beyond either end of the 0.6 m pane."""
    d = wiper[:2, 3] - window[:2, 3]
    in_front = float(d @ -window[:2, 0])
    beside = abs(float(d @ window[:2, 1])) - 0.30
    return in_front < WIPER_IN_FRONT and beside < WIPER_BESIDE


def _table_moved(world: World, rng: np.random.Generator, spec: Mapping[str, Any], window: Array
                 ) -> tuple[Array, dict[str, float]] | None:
    """The shift (m, world xy) of the table and all on it that puts the window's pane centre
    ``pane_distance`` from the arm's base axis, at the bearing from which its glass is turned
    ``facing_deg`` from facing the arm; None when the table would come within
    :data:`TABLE_FROM_BASE` of the base axis. A window turned 45–90° on the scene's table
    (x 0.35–1.15, y ±0.40) has the far end of its 0.6 m pane out of the arm's reach."""
    distance = _uniform(rng, spec["pane_distance"])
    facing = math.radians(_uniform(rng, spec["facing_deg"]))
    yaw = math.atan2(window[1, 0], window[0, 0])
    bearing = yaw + facing  # the glass faces −x of the window: toward the base from bearing = yaw
    roi = world.kb.roi("window")
    assert roi is not None
    centre = (window @ np.append(0.5 * (roi[1] + roi[2]), 1.0))[:2]
    base = world.base[:2, 3]
    shift = base + distance * np.array([math.cos(bearing), math.sin(bearing)]) - centre
    table = world.kb.pose("table").copy()
    table[:2, 3] += shift
    axis = Footprint("base axis", "circle", (float(base[0]), float(base[1])), 0.0,
                     (TABLE_FROM_BASE, TABLE_FROM_BASE), (0.0, 2.0))
    if world.footprint("table", table).overlaps(axis):
        return None
    return shift, {"pane_distance": distance, "facing_deg": round(math.degrees(facing), 4),
                   "table_shift_x": round(float(shift[0]), DECIMALS),
                   "table_shift_y": round(float(shift[1]), DECIMALS)}


# ---------------------------------------------------------------------------- drawer
def _drawer(world: World, rng: np.random.Generator, variant: str, kept: dict[str, float]) -> Any:
    spec = ranges("drawer", variant)
    distance = _uniform(rng, spec["distance"])
    bearing = math.radians(_uniform(rng, spec["bearing_deg"]))
    turn = _uniform(rng, spec["turn_deg"])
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
    if fp.overlaps(pedestal, PEDESTAL_CLEARANCE) or not world.clear_of_arm_at_start([fp]):
        return None
    normal = drawer[:3, 0]
    sees_front = float(normal[:2] @ (world.eye[:2] - drawer[:2, 3])) > 0.0
    if variant.endswith("away") and sees_front:
        return None
    key, path = drawer_frames(world.kb, drawer)
    if not world.reachable(key, [path]):
        return None
    return poses, {"distance": distance, "bearing_deg": round(math.degrees(bearing), 2), "turn_deg": turn,
                   "front_visible": float(sees_front)}


# ---------------------------------------------------------------------------- cereal
CEREAL_POURS = (("cereal_box", "bowl"), ("milk_bottle", "bowl"), ("milk_bottle", "cup"))
"""The pours the cereal scene's goal hypotheses need (sim/scenes/cereal.goals)."""


def _cereal(world: World, rng: np.random.Generator, variant: str, kept: dict[str, float]) -> Any:
    spec = ranges("cereal", variant)
    kb = world.kb
    names = ("cereal_box", "milk_bottle", "bowl", "cup")
    mirror = -1.0 if variant == "box-right" else 1.0
    swap = {"cereal_box": "milk_bottle", "milk_bottle": "cereal_box"} if mirror < 0 else {}
    poses = {}
    for name in names:
        home = kb.pose(swap.get(name, name))[:3, 3]
        if mirror < 0 and name in ("bowl", "cup"):
            home = home * np.array([1.0, -1.0, 1.0])
        x, y = (home[i] + _uniform(rng, (-spec["jitter"], spec["jitter"])) for i in (0, 1))
        poses[name] = _rounded((x, y, float(home[2]), 0.0))
    placed = {name: pose_at(*poses[name]) for name in names}
    fps = [world.footprint(name, placed[name]) for name in names]
    if not all(world.on_support(fp, "desk") for fp in fps):
        return None
    if not world.clear(fps, list(names), "desk") or not world.clear_of_arm_at_start(fps):
        return None
    for source, target in CEREAL_POURS:
        key, path = pouring_frames(kb, placed[source], placed[target], world.base, source, target,
                                   place=placed[source])
        if not world.reachable(key, [path]):
            return None
    return poses, {"mirrored": float(mirror < 0)}


SAMPLERS: dict[str, Sampler] = {"pouring": _pouring, "wiping": _wiping, "drawer": _drawer, "cereal": _cereal}
