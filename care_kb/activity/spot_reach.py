"""Where a put-down is preferred: spots from which the next likely action stays reachable.

The thesis (7, future work): "placing the bowl in a location where pouring would be easier,
i.e. a pouring frame would be reachable". Once an object is put down, the likely next actions
on it are to grasp it again and, for a container with pouring frames, to pour into it. A spot
is *preferred* when the hand frames of those actions are reachable by IK from it:

* **re-grasp**: one of the object's grasps at the spot (a symmetric object's turned toward the
  arm, as the pick turns it), and that grasp raised by :data:`LIFT`;
* **pour into it** (its class has ``care:pouringFrame`` and the world holds a bottle): the
  bottle, held by its grasp, tilted by :data:`POUR_TILT` with its toolframe at the container's
  pouring frame nearest the arm, from the arm's side (thesis Fig. 18's frame).

**A ring about the base.** For an upright object at height ``z`` these frames, for a spot at
distance ``r`` from the arm's base axis, are the frames of the spot at bearing 0 turned about
that axis, and the arm's first joint turns the arm about the same axis (the desk lies within
its ±170°). So whether a spot is preferred depends on ``r`` alone (and, for an asymmetric
object, on its heading relative to its bearing, in :data:`HEADING_BUCKET` buckets): the
preferred spots are a ring ``inner ≤ r ≤ outer``. It is found once per (arm base, class,
height, heading bucket) and process (:func:`ring_for`): a scan every :data:`SCAN_STEP` m over
``[SCAN_MIN, SCAN_MAX]``, then bisection at both ends of the longest reachable run — ~24 ms,
paid when the controller starts (the place activity's preparer, ``functions/place.py``, for each
object as it stands), not on the put-down's first step; an asymmetric object put down at
another heading bucket than it started in still pays it then. The IK is
the robot's own Pinocchio kinematics, cold from fixed seeds without time-based restarts (as
``care_kb.evaluation.reach`` does), so the ring never depends on the machine's load. The
control step afterwards only compares a radius with the ring (microseconds).

**A bias, never against the command** (:func:`spot_bias`): while the person moves the object
over a non-preferred spot, the spot is shifted toward the ring by at most :data:`BIAS_GAIN`
times the commanded motion, never past the ring's band, and not at all while the person's
horizontal command heads further from the ring (they chose that spot; the release there is
theirs).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from care_kb.geometry import invert, make_pose, pour_axis, rot_z, rotate_about_line, symmetric_grasp
from care_kb.kb import CARE, KnowledgeBase
from care_kb.robot import Kinematics, Workspace, load_robot

Array = np.ndarray

LIFT = 0.10
"""How far (m) the re-grasp's lift must reach above the grasp."""
POUR_TILT = math.pi / 2
"""The bottle's tilt (rad) at the pouring frame checked for reach (as the intention graph's)."""
SCAN_MIN, SCAN_MAX, SCAN_STEP = 0.30, 1.20, 0.04
"""Radii (m from the base axis) the ring search scans."""
BISECTIONS = 4
"""Bisections at each end of the ring: SCAN_STEP / 2⁴ = 2.5 mm."""
MARGIN = 0.015
"""The preferred band keeps this far (m) inside the ring: a spot just inside the edge of reach
is shifted inward too, so the next grasp is not at the IK's very limit."""
BIAS_GAIN = 0.5
"""Metres of shift per metre of commanded motion of the carried object."""
HEADING_BUCKET = math.radians(30.0)
"""Heading buckets (rad) of an asymmetric object relative to its bearing from the base."""
COLD_SEEDS = 4
"""Cold IK attempts per frame: mid-limits, then seeded random configurations."""


@dataclass(frozen=True)
class Ring:
    """The preferred radii (m from the arm's base axis): ``inner`` ≤ r ≤ ``outer``."""

    inner: float
    outer: float

    def band(self, margin: float = MARGIN) -> tuple[float, float]:
        """The band a put-down is biased into (its middle, if the ring is narrower than 2·margin)."""
        lo, hi = self.inner + margin, self.outer - margin
        if lo > hi:
            lo = hi = 0.5 * (self.inner + self.outer)
        return lo, hi


def spot_bias(ring: Ring | None, base_xy: Sequence[float] | Array, here: Array, there: Array,
              gain: float = BIAS_GAIN) -> Array:
    """The horizontal shift (m, world xy) added to a carried object commanded from ``here`` to
    ``there`` (world points): toward the ring's band, by at most ``gain``·‖there − here‖ and
    never past the band; zero over a preferred spot, with no ring, without a command, or when
    the horizontal command heads away from the band."""
    zero = np.zeros(2)
    if ring is None:
        return zero
    d = np.asarray(there, dtype=float)[:3] - np.asarray(here, dtype=float)[:3]
    motion = float(np.linalg.norm(d))
    radial = np.asarray(there, dtype=float)[:2] - np.asarray(base_xy, dtype=float)[:2]
    r = float(np.linalg.norm(radial))
    if motion == 0.0 or r < 1e-9:
        return zero
    lo, hi = ring.band()
    need = min(max(r, lo), hi) - r
    if need == 0.0:
        return zero
    toward = math.copysign(1.0, need) * radial / r
    if float(d[:2] @ toward) < -1e-9:  # heading away (not a rounding error of a vertical command)
        return zero
    return np.asarray(min(abs(need), gain * motion) * toward)


# ------------------------------------------------------------------ the ring search
@dataclass(frozen=True)
class SpotFrames:
    """What the next actions need of an object put down on a support at height ``z``: its
    grasps (relative to it), symmetry axis, and the pour into it (None: nothing pours into it)."""

    grasps: tuple[Array, ...]
    symmetric: bool
    pour: tuple[Array, Array, Array, tuple[Array, ...]] | None
    """(its pouring frame, its toolframe, the bottle's toolframe, the bottle's grasps)"""
    regrasp: bool = True
    """Whether the spot must let the arm grasp it again (False: only the pour into it)."""
    tag: str = ""
    """Which next actions these are (the ring cache's key): ``grasp``, ``pour:BOTTLE``, both."""


NextUse = tuple[str, tuple[str, ...]]
"""The next action that uses the object on the likely plan: ``(name, args)``."""


def spot_frames_of(kb: KnowledgeBase, name: str, next_use: NextUse | None = None) -> SpotFrames:
    """The class data of ``name`` the ring needs, for the next action the likely plan does
    with it (``next_use``, from the goal posterior) or, without a plan, for either next action
    a put-down object usually sees: grasped again and, if it has pouring frames, poured into by
    the world's first bottle. A plan's next ``pour`` into it asks for that pour alone, with the
    bottle the plan pours from; a plan's next ``pick`` (or a pour out of it, which needs one)
    asks for the re-grasp alone."""
    grasps = tuple(g.frame for g in kb.grasps(name))
    symmetric = kb.relative_vector(name, CARE.symmetryAxis) is not None
    regrasp, source = True, None
    if next_use is not None:
        action, args = next_use
        if action == "pour" and len(args) >= 2 and args[1] == name:
            regrasp, source = False, args[0]
        elif action == "pick" or (action == "pour" and args and args[0] == name):
            regrasp, source = True, ""
    pour = None
    pouring = kb.relative_pose(name, CARE.pouringFrame)
    own_tool = kb.relative_pose(name, CARE.toolframe)
    bottles = sorted(b for b in kb.instances(CARE.Bottle) if b != name)
    if source is None:
        source = bottles[0] if bottles else ""
    if pouring is not None and own_tool is not None and source:
        tool = kb.relative_pose(source, CARE.toolframe)
        bottle_grasps = tuple(g.frame for g in kb.grasps(source))
        if tool is not None and bottle_grasps:
            pour = (pouring, own_tool, tool, bottle_grasps)
    if pour is None:
        regrasp = True
    parts = (["grasp"] if regrasp else []) + ([f"pour:{kb.class_of(source)}"] if pour is not None else [])
    return SpotFrames(grasps, symmetric, pour, regrasp, "+".join(parts))


def action_frames(frames: SpotFrames, spot: Array, base: Array) -> list[list[Array]]:
    """For the object standing at ``spot`` (4×4 world) and the arm's base at ``base``: the
    frames of each next action, one list an alternative (any grasp will do), the pour's
    frame appended to each (the pour is needed as well as the grasp)."""
    axis_point = np.array([base[0, 3], base[1, 3], 0.0])
    alternatives = []
    for G in frames.grasps if frames.regrasp else ():
        grasp = spot @ G
        if frames.symmetric:
            axis_point[2] = grasp[2, 3]
            grasp = symmetric_grasp(spot, G, axis_point)
        lift = grasp.copy()
        lift[2, 3] += LIFT
        alternatives.append([grasp, lift])
    if frames.pour is not None:
        pour = _pour_frame(frames.pour, spot, base)
        alternatives = [[*alt, pour] for alt in alternatives] or [[pour]]
    return alternatives


def _pour_frame(pour: tuple[Array, Array, Array, tuple[Array, ...]], spot: Array, base: Array) -> Array:
    """The hand holding the bottle tilted at ``spot``'s pouring frame, from the arm's side."""
    pouring, own_tool, tool, grasps = pour
    P = (spot @ pouring)[:3, 3]
    inward = base[:3, 3] - spot[:3, 3]
    inward[2] = 0.0
    inward /= max(float(np.linalg.norm(inward)), 1e-9)
    bottle_upright = make_pose(np.eye(3), P - tool[:3, 3])
    approach = bottle_upright.copy()
    approach[:3, 3] += 0.15 * inward  # where a bottle is carried from (the axis: thesis (35)-(37))
    axis = pour_axis(approach, spot, (spot @ own_tool)[:3, 3])
    hand = symmetric_grasp(bottle_upright, grasps[0], P + inward)
    in_bottle = invert(bottle_upright) @ hand
    return np.asarray(rotate_about_line(bottle_upright, P, axis, POUR_TILT) @ in_bottle)


class _ColdIK:
    """Reachable by ``ee``? The closed-form workspace test, then cold IK from fixed seeds."""

    def __init__(self, base: Array) -> None:
        robot = load_robot(base_pose=base)
        self.kinematics = Kinematics(robot, seed=0)
        self.workspace = Workspace(robot)
        rng = np.random.default_rng(0)
        lower, upper = np.array(robot.lower), np.array(robot.upper)
        self.seeds: list[Array | None] = [None, *(rng.uniform(lower, upper) for _ in range(COLD_SEEDS - 1))]

    def __call__(self, T: Array) -> bool:
        if not self.workspace.contains(T):
            return False
        return any(self.kinematics.ik(T, seed=q0, restarts=False, time_budget=1.0).success
                   for q0 in self.seeds)


def search_ring(frames: SpotFrames, base: Array, z: float, heading: float,
                reachable: _ColdIK) -> Ring | None:
    """The ring of preferred radii for the object at height ``z``, turned ``heading`` from its
    bearing (None: no spot on the scan is preferred)."""
    def ok(r: float) -> bool:
        spot = base @ make_pose(rot_z(heading)[:3, :3], [r, 0.0, 0.0])
        spot[2, 3] = z
        return any(all(reachable(T) for T in alt) for alt in action_frames(frames, spot, base))

    radii = np.arange(SCAN_MIN, SCAN_MAX + 1e-9, SCAN_STEP)
    good = [ok(float(r)) for r in radii]
    best: tuple[int, int] | None = None
    i = 0
    while i < len(good):
        if good[i]:
            j = i
            while j + 1 < len(good) and good[j + 1]:
                j += 1
            if best is None or j - i > best[1] - best[0]:
                best = (i, j)
            i = j + 1
        else:
            i += 1
    if best is None:
        return None

    def edge(inside: float, outside: float) -> float:
        for _ in range(BISECTIONS):
            mid = 0.5 * (inside + outside)
            inside, outside = (mid, outside) if ok(mid) else (inside, mid)
        return inside

    lo, hi = float(radii[best[0]]), float(radii[best[1]])
    inner = edge(lo, lo - SCAN_STEP) if best[0] > 0 else lo
    outer = edge(hi, hi + SCAN_STEP) if best[1] + 1 < len(radii) else hi
    return Ring(inner, outer)


@functools.cache
def _cold_ik(base_key: bytes) -> _ColdIK:
    return _ColdIK(np.frombuffer(base_key).reshape(4, 4).copy())


_RINGS: dict[tuple[object, ...], Ring | None] = {}


def ring_for(frames: SpotFrames, cls: str, base: Array, z: float, heading: float) -> Ring | None:
    """The ring for an object of class ``cls`` (its :class:`SpotFrames`) put down at height
    ``z`` with relative heading ``heading``, searched once per process per (base, class, height
    to 1 mm, heading bucket, next actions)."""
    bucket = 0 if frames.symmetric else round(heading / HEADING_BUCKET)
    base = np.ascontiguousarray(np.round(base, 6), dtype=float)
    key = (base.tobytes(), cls, round(z, 3), bucket, frames.tag)
    if key not in _RINGS:
        _RINGS[key] = search_ring(frames, base, round(z, 3), bucket * HEADING_BUCKET,
                                  _cold_ik(base.tobytes()))
    return _RINGS[key]
