"""The wide placement set (issue 18 item 3): every wide condition's draws stay within its
documented ranges, are reachable, and are a pure function of the seed; sets are selectable
and a bad one is refused. The ranges are checked from the poses, not from what the sampler
says it drew."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from care_kb.errors import UserError
from care_kb.evaluation import placements
from care_kb.evaluation.placement_conditions import WIDE_DRAWER, WIDE_POURING, WIDE_WIPING
from care_kb.evaluation.placements import Placement, placement_for, variants
from care_kb.geometry import symmetric_grasp
from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.placement import footprint
from care_kb.robot import Kinematics, load_robot
from care_kb.sim.camera import user_seat

SEEDS = st.integers(min_value=0, max_value=99_999)  # trial seeds of the development set
SETTINGS = settings(max_examples=8, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])
EYE = np.array([-0.35, -0.60])  # the user's eye (care_kb.sim.camera.user_seat), in xy
# The documented ranges (docs/evaluation.md, "Wide placements"), written out here so that a
# change to the code's ranges fails until the documentation is changed with it.
POUR_SPACING = {"near": (0.16, 0.21), "far": (0.26, 0.40)}
POUR_MIDPOINT = ((0.34, 0.96), (-0.56, 0.56))
POUR_OFF_SIGHT = (-60.0, 60.0)
DRAWER_RANGES = {  # distance (m), bearing (deg), turn (deg, + = towards -y)
    "wide-facing": ((0.68, 0.92), (-40.0, 40.0), (-20.0, 20.0)),
    "wide-sideways-right": ((0.68, 0.92), (-40.0, 40.0), (20.0, 60.0)),
    "wide-sideways-left": ((0.68, 0.92), (-40.0, 40.0), (-60.0, -20.0)),
    "wide-away": ((0.64, 0.82), (-40.0, -10.0), (-60.0, -40.0)),
}


def _kinematics(scene: str) -> Kinematics:
    kb = KnowledgeBase.from_scene(scene)
    return Kinematics(load_robot(base_pose=kb.pose("robot_arm")), seed=0)


KIN = {scene: _kinematics(scene) for scene in ("pouring", "wiping", "drawer")}
KBS = {scene: KnowledgeBase.from_scene(scene) for scene in ("pouring", "wiping", "drawer")}


def _inside_region(scene: str, name: str, pose: np.ndarray, x: tuple[float, float],
                   y: tuple[float, float]) -> bool:
    kb = KBS[scene]
    kb.set_poses([(name, pose)])
    fp = footprint(kb, name)
    assert fp is not None
    corners = fp.corners()
    return bool(corners[:, 0].min() >= x[0] and corners[:, 0].max() <= x[1]
                and corners[:, 1].min() >= y[0] and corners[:, 1].max() <= y[1])


HAND_AT_START = np.array([0.62, 0.0, 1.0])  # care_kb.control.session.START_OFFSET from the base (0, 0, 0.60)


def _clear_of_the_hand_at_start(scene: str, name: str, pose: np.ndarray) -> bool:
    """Whether ``name`` at ``pose`` keeps 10 cm (in xy) from the hand's start point, or stays
    below or above it: what would otherwise be pressed at the first step."""
    kb = KBS[scene]
    kb.set_poses([(name, pose)])
    fp = footprint(kb, name)
    assert fp is not None
    if not fp.z[0] < HAND_AT_START[2] < fp.z[1]:
        return True
    c, s = math.cos(fp.yaw), math.sin(fp.yaw)
    d = HAND_AT_START[:2] - np.asarray(fp.centre)
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    outside = np.maximum(np.abs(local) - np.asarray(fp.half), 0.0)
    gap = float(np.linalg.norm(outside)) if fp.kind == "box" else float(np.linalg.norm(d)) - fp.half[0]
    return gap >= 0.10


def _yaw_deg(pose: np.ndarray) -> float:
    return math.degrees(math.atan2(pose[1, 0], pose[0, 0]))


def _pouring(condition: str, p: Placement) -> None:
    bottle, bowl = p.pose("bottle"), p.pose("bowl")
    spacing = float(np.linalg.norm(bottle[:2, 3] - bowl[:2, 3]))
    lo, hi = POUR_SPACING["near" if "-near-" in condition else "far"]
    assert lo - 1e-3 <= spacing <= hi + 1e-3
    mid = 0.5 * (bottle[:2, 3] + bowl[:2, 3])
    for k in (0, 1):
        assert POUR_MIDPOINT[k][0] - 1e-3 <= mid[k] <= POUR_MIDPOINT[k][1] + 1e-3
    bottle_nearer = np.linalg.norm(bottle[:2, 3] - EYE) < np.linalg.norm(bowl[:2, 3] - EYE)
    assert bottle_nearer == condition.endswith("bottle-front")
    front, back = (bottle, bowl) if bottle_nearer else (bowl, bottle)
    along = back[:2, 3] - front[:2, 3]
    sight = mid - EYE
    off = math.degrees(math.atan2(sight[0] * along[1] - sight[1] * along[0], float(sight @ along)))
    assert POUR_OFF_SIGHT[0] - 0.1 <= off <= POUR_OFF_SIGHT[1] + 0.1
    for name, pose in (("bottle", bottle), ("bowl", bowl)):  # on the desk, x 0.30-1.00, y -0.60-0.60
        assert _inside_region("pouring", name, pose, (0.30, 1.00), (-0.60, 0.60)), name
    base = KBS["pouring"].pose("robot_arm")[:3, 3]
    grasp = symmetric_grasp(bottle, KBS["pouring"].grasps("bottle")[0].frame, base)
    assert KIN["pouring"].is_reachable(grasp)


TABLE = (0.80, 0.80)  # the table's top, from its corner frame (x 0.35-1.15, y -0.40-0.40 in the scene)
STEEP_PANE_DISTANCE = (0.55, 0.85)  # the 45-90° bands: the pane's centre from the base axis (m)
STEEP_FACING = (-30.0, 30.0)  # its glass turned this far from facing the arm (deg)


def _wiping(condition: str, p: Placement) -> None:
    window, wiper = p.pose("window"), p.pose("wiper")
    band = (0.0, 45.0) if condition.endswith("-0-45") else (45.0, 90.0)
    turn = _yaw_deg(window) * (1.0 if "-ccw-" in condition else -1.0)
    assert band[0] - 0.01 <= turn <= band[1] + 0.01
    assert -90.01 <= _yaw_deg(wiper) <= 90.01
    steep = band[0] == 45.0
    assert ("table" in p.poses) == steep  # only a steep window moves the table
    corner = p.pose("table")[:2, 3] if steep else np.array([0.35, -0.40])
    region = ((corner[0], corner[0] + TABLE[0]), (corner[1], corner[1] + TABLE[1]))
    for name, pose in (("window", window), ("wiper", wiper)):  # on the table, wherever it stands
        assert _inside_region("wiping", name, pose, *region), name
        assert _clear_of_the_hand_at_start("wiping", name, pose), name
    assert KIN["wiping"].is_reachable(wiper @ KBS["wiping"].grasps("wiper")[0].frame)
    if steep:
        _steep_window(window, wiper, corner)


def _steep_window(window: np.ndarray, wiper: np.ndarray, corner: np.ndarray) -> None:
    """A window turned 45-90°: its pane's centre 0.55-0.85 m from the base axis, the glass (the
    window's -x face) within 30° of facing the arm, the wiper within 45° of its heading and not
    behind the pane (10 cm in front of the glass or beyond an end), the moved table's near edge
    at least 0.30 m from the base axis, and the hand reaching the glass's
    four corners of the wiping path with the wiper flat on it."""
    centre = (window @ np.array([-0.01, 0.0, 0.25, 1.0]))[:2]
    distance = float(np.linalg.norm(centre))
    assert STEEP_PANE_DISTANCE[0] - 1e-3 <= distance <= STEEP_PANE_DISTANCE[1] + 1e-3
    glass_normal, to_base = -window[:2, 0], -centre / distance
    facing = math.degrees(math.acos(float(np.clip(glass_normal @ to_base, -1.0, 1.0))))
    assert facing <= STEEP_FACING[1] + 0.05
    assert abs(_yaw_deg(wiper) - _yaw_deg(window)) <= 45.01
    d = wiper[:2, 3] - window[:2, 3]  # not behind the pane: 10 cm in front of it, or 10 cm beyond an end
    assert float(d @ glass_normal) >= 0.10 - 1e-3 or abs(float(d @ window[:2, 1])) >= 0.30 + 0.10 - 1e-3
    nearest = np.clip(np.zeros(2), corner, corner + np.array(TABLE))  # the table's point nearest the axis
    assert float(np.linalg.norm(nearest)) >= 0.30 - 1e-3
    kb = KBS["wiping"]
    roi, tool = kb.roi("window"), kb.relative_pose("wiper", CARE.toolframe)
    grasp = kb.grasps("wiper")[0].frame
    assert roi is not None and tool is not None
    for u in (0.14, 0.86):  # the outer columns, at 20 % and 80 % of the glass's height
        for v in (0.2, 0.8):
            point = (window @ np.append(roi[0] + u * (roi[1] - roi[0]) + v * (roi[2] - roi[0]), 1.0))[:3]
            held = np.eye(4)
            held[:3, :3] = window[:3, :3]  # the wiper turned like the window: its edge flat on the glass
            held[:3, 3] = point - window[:3, :3] @ tool[:3, 3]
            assert KIN["wiping"].is_reachable(held @ grasp), (u, v)


def _drawer(condition: str, p: Placement) -> None:
    drawer = p.pose("drawer")
    front = drawer[:2, 3]  # the arm's base axis is at the origin
    distance, bearing = float(np.linalg.norm(front)), math.degrees(math.atan2(front[1], front[0]))
    to_base, normal = -front / distance, drawer[:2, 0]
    turn = math.degrees(math.atan2(to_base[0] * normal[1] - to_base[1] * normal[0], float(to_base @ normal)))
    for value, (lo, hi), tol in zip((distance, bearing, turn), DRAWER_RANGES[condition], (1e-3, 0.05, 0.05),
                                    strict=True):
        assert lo - tol <= value <= hi + tol
    eye = np.asarray(user_seat(KBS["drawer"].pose("robot_arm")).eye)[:2]
    if condition == "wide-away":
        assert float(normal @ (eye - front)) < 0.0  # its face hidden from the seat
    kb = KBS["drawer"]
    opened = kb.relative_pose("drawer", CARE.handleOpen)
    closed = kb.relative_pose("drawer", CARE.handleClosed)
    assert opened is not None and closed is not None
    shift = np.eye(4)
    shift[:3, 3] = opened[:3, 3] - closed[:3, 3]
    grasp = kb.grasps("drawer")[0].frame
    assert KIN["drawer"].is_reachable(drawer @ grasp) and KIN["drawer"].is_reachable(drawer @ shift @ grasp)


CHECKS = {"pour": _pouring, "wipe": _wiping, "drawer": _drawer}
WIDE_SPECS = (("pour", WIDE_POURING), ("wipe", WIDE_WIPING), ("drawer", WIDE_DRAWER))
CONDITIONS = [(task, c) for task, spec in WIDE_SPECS for c in spec["variants"]]


@pytest.mark.parametrize("task, condition", CONDITIONS)
@SETTINGS
@given(seed=SEEDS)
def test_wide_conditions_within_their_ranges_and_reachable(task: str, condition: str, seed: int) -> None:
    CHECKS[task](condition, placement_for(task, seed, variant=condition))


@pytest.mark.parametrize("task", ["pour", "wipe", "drawer"])
def test_deterministic_per_seed_whatever_the_set(task: str) -> None:
    wide = variants(task, "wide")
    first = [placement_for(task, s, placement_set="wide").to_dict() for s in (3, 10_007)]
    placements._cached_placement.cache_clear()  # drawn again, not read from the cache
    again = [placement_for(task, s, placement_set="wide").to_dict() for s in (3, 10_007)]
    assert first == again
    n_standard = len(variants(task))
    # "all" is the standard conditions, then the wide ones; a condition draws the same in any set
    seed = n_standard + 1
    via_all = placement_for(task, seed, placement_set="all")
    assert via_all.variant == variants(task, "all")[seed % len(variants(task, "all"))]
    if via_all.variant in wide:
        assert via_all.poses == placement_for(task, seed, variant=via_all.variant).poses


@pytest.mark.parametrize("condition", ["wide-window-ccw-45-90", "wide-window-cw-45-90"])
def test_the_steep_windows_are_drawn_up_to_90_degrees(condition: str) -> None:
    """Issue 18 item 3: over many draws the window's turn spans its band up to 90°, and every
    placement passes the checks above (ranges, the table, reach of the glass's corners)."""
    drawn = [placement_for("wipe", seed, variant=condition) for seed in range(16)]
    turns = [abs(_yaw_deg(p.pose("window"))) for p in drawn]
    assert max(turns) >= 85.0 and max(turns) - min(turns) >= 15.0  # the turn is drawn once per placement
    for p in drawn:
        _wiping(condition, p)


@pytest.mark.parametrize("condition", list(DRAWER_RANGES))
def test_the_night_stand_is_drawn_over_its_whole_band(condition: str) -> None:
    """The night stand turned up to ±60° at bearings up to ±40° is drawn, not cut away by the
    reach checks: over 40 seeds the drawn values come within 5° of their band's ends."""
    (_, (b_lo, b_hi), (t_lo, t_hi)) = DRAWER_RANGES[condition]
    drawn = [placement_for("drawer", seed, variant=condition).params for seed in range(40)]
    bearings, turns = [d["bearing_deg"] for d in drawn], [d["turn_deg"] for d in drawn]
    assert min(bearings) <= b_lo + 5.0 and max(bearings) >= b_hi - 5.0
    assert min(turns) <= t_lo + 5.0 and max(turns) >= t_hi - 5.0


def test_the_hand_check_by_hand() -> None:
    """The window's pane (z 0.72-1.22) in front of the hand is caught, beside it is not; the
    bottle (top at 0.96) stands below the hand."""
    window = np.eye(4)
    window[:3, 3] = [0.66, 0.0, 0.72]
    assert not _clear_of_the_hand_at_start("wiping", "window", window)
    window[:3, 3] = [0.80, 0.0, 0.72]  # 18 cm ahead, less the pane's 1 cm half-thickness
    assert _clear_of_the_hand_at_start("wiping", "window", window)
    bottle = np.eye(4)
    bottle[:3, 3] = [0.62, 0.0, 0.72]
    assert _clear_of_the_hand_at_start("pouring", "bottle", bottle)


def test_standard_is_the_default_and_unchanged() -> None:
    assert variants("pour") == ("near-bottle-front", "near-bowl-front", "far-bottle-front", "far-bowl-front")
    assert variants("wipe", "standard") == ("window-ccw", "window-cw")
    assert variants("drawer", "all")[:4] == variants("drawer")
    assert all(v.startswith("wide-") for v in variants("drawer", "wide"))
    assert placement_for("pour", 5).poses == placement_for("pour", 5, placement_set="standard").poses


def test_a_bad_placement_set_is_refused() -> None:
    with pytest.raises(UserError, match="--placements: unknown placement set 'huge'; expected one of: "
                                        "standard, wide, all"):
        placement_for("pour", 0, placement_set="huge")
    with pytest.raises(UserError, match="wide-nowhere"):
        placement_for("drawer", 0, variant="wide-nowhere")
