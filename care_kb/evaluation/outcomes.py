"""Did the trial do the task? One judge per task, the same in both modes, on simulator geometry.

Shared mode writes each completed activity's PDDL effects into the KB, but direct control —
the baseline — has no activities: its controller writes the pick and release effects of the
grip button and nothing else (no ``filled``, no ``clean``; and a drawer let go anywhere
counts as ``open``). A comparison needs one criterion for both, so a trial is scored the way
an experimenter watching the screen would score it, from the simulated objects' poses step
by step (a judge is stateful: "the bottle was tilted over the bowl" is remembered):

* ``pick-place`` — the bottle was held, and now stands upright (within :data:`UPRIGHT_ANGLE`)
  on the desk, let go, within :data:`PLACE_TOLERANCE` of its spot (12 cm to the freer side of
  where it stood, the task's rule);
* ``pour`` — the liquid (``care_kb.sim.liquid``): at least :data:`POURED_FRACTION` of a
  glass (``tasks.GLASS``) is in the bowl, at most :data:`SPILL_FRACTION` of what left the
  bottle was spilled, the bottle stands upright on a support again, let go, and the bowl
  still stands on its support;
* ``wipe`` — at least :data:`COVERAGE` of the glass's region of interest was swept by the
  wiper's contact face while it touched the glass (within :data:`CONTACT` of the plane) and
  lay flat on it (within :data:`FLAT`) — a grid of :data:`COVERAGE_CELL` cells
  (:mod:`.coverage`) —, and the wiper now lies upright on the table, let go (strokes are
  counted too, as a metric);
* ``drawer`` — the drawer was pulled out to at least :data:`OPEN_FRACTION` of its travel and
  the hand let go of it.

The task's own check (``care_kb.control.tasks``, KB facts and geometry) is reported next to
it for every trial (``kb_success``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from care_kb.control.tasks import GLASS, PLACED_WITHIN, pick_place_spot
from care_kb.errors import UserError
from care_kb.geometry import tilt_angle
from care_kb.kb import CARE, WORLD, KnowledgeBase
from care_kb.kb.placement import class_value, roi_plane
from care_kb.sim.world_facts import TIPPED_ANGLE, floor_of, resting_on, supports_of

from .coverage import CoverageGrid

Array = np.ndarray

SETTLE = 0.2
"""Seconds an outcome must hold before it counts."""
UPRIGHT_ANGLE = math.radians(8.0)
"""An object stands upright when its z axis is within this angle of world up."""
REST = 0.015
"""An object rests on its support when its frame is this close (m) to the support's top."""
PLACE_TOLERANCE = PLACED_WITHIN
"""pick-place: how near (m, horizontally) the bottle must end up to the spot asked for (the
task's own tolerance)."""
CONTACT = 0.015
"""wipe: the edge touches the glass when it is this close (m) to its plane, either side."""
MIN_STROKE = 0.15
"""wipe: the shortest sweep (m, along the glass) that counts as a stroke."""
REVERSAL = 0.02
"""wipe: a sweep ends when the edge comes back this far (m) from its furthest point."""
MAX_GAP = 0.3
"""wipe: a sweep survives the edge leaving the glass for at most this long (s): a wiper
lifted for a moment still wipes the stroke (the stroke count, a metric)."""
FLAT = math.radians(10.0)
"""wipe: the face wipes only while its contact normal is within this angle of the glass's."""
COVERAGE = 0.25
"""wipe: the fraction of the glass's region of interest that must have been wiped: a quarter
of the glass, which two swipes of the 8 cm face across the glass's 42 cm height (31 %) reach
with room to spare; the task asks for two swipes (thesis 5.1)."""
COVERAGE_CELL = 0.01
"""wipe: the side (m) of the coverage grid's cells."""
POURED_FRACTION = 0.8
"""pour: the fraction of the intended amount that must end up in the target."""
SPILL_FRACTION = 0.05
"""pour: the most of what left the source that may have missed the target."""
OPEN_FRACTION = 0.9
"""drawer: the fraction of its travel the drawer must be pulled out to."""


class Judge:
    """Scores one trial; called every step as ``judge(kb, sim)`` (the task's success check).

    The outcome must hold for :data:`SETTLE` seconds before the judge says so (an object let
    go must stay put; and the controller writes the effects of the step that released it to
    the KB a step later). :attr:`done_at` is when it first held: the completion time.
    """

    task = ""
    dt = 0.01
    steps = 0
    done_at: float | None = None
    knocks: KnockWatch | None = None

    def __call__(self, kb: KnowledgeBase, sim: Any) -> bool:
        self.steps += 1
        self.update(sim)
        if self.knocks is not None:
            self.knocks.update(sim)
        now = self.steps * self.dt
        if not self.verdict(sim):
            self.done_at = None
            return False
        if self.done_at is None:
            self.done_at = now
        return now - self.done_at >= SETTLE - 1e-9

    def update(self, sim: Any) -> None:
        """Remember what this step showed."""

    def verdict(self, sim: Any) -> bool:
        raise NotImplementedError

    def details(self) -> dict[str, Any]:
        """What the judge saw, for results.json: the task's own figures and, when watched
        (:func:`judge_for`), the objects knocked off their supports."""
        out = self.task_details()
        if self.knocks is not None:
            out["knocked_off"] = self.knocks.knocked_off()
        return out

    def task_details(self) -> dict[str, Any]:
        """The task's own figures."""
        return {}


MOVED: dict[str, tuple[str, ...]] = {"pick-place": ("bottle",), "pour": ("bottle",), "wipe": ("wiper",),
                                     "drawer": ("drawer",)}
"""The objects each task moves: every other one should stay on its support, upright."""


class KnockWatch:
    """Issue 18's "no object knocked off its support in any trial", as its own figure: the
    objects other than those the task moves that stood on a support (or the floor) at the start
    and, at the end of the trial, no longer rest on that support, or were tipped past
    ``world_facts.TIPPED_ANGLE`` at any step (the read-back's own ``tipped``). Read from the
    simulator's poses every step (``update``), as the judges are."""

    def __init__(self, kb: KnowledgeBase, moved: tuple[str, ...] = ()) -> None:
        self.planes = supports_of(kb)
        self.floor = floor_of(kb)
        self.start: dict[str, str] = {}
        for name in kb.instances(CARE.Object):
            if name in moved or kb.graph.value(WORLD[name], CARE.pose) is None:
                continue
            support = resting_on(kb.pose(name), self.planes, self.floor)
            if support is not None and support != name:
                self.start[name] = support
        self.last: dict[str, str | None] = dict(self.start)
        self.tipped: set[str] = set()

    def update(self, sim: Any) -> None:
        objects = sim.objects
        for name in self.start:
            if name in objects:
                T = sim.object_pose(name)
                if tilt_angle(T) > TIPPED_ANGLE:
                    self.tipped.add(name)
                self.last[name] = resting_on(T, self.planes, self.floor)

    def knocked_off(self) -> list[str]:
        """The watched objects off their starting support, or tipped, sorted."""
        return sorted(n for n, s in self.start.items() if n in self.tipped or self.last[n] != s)


def _upright(T: Array) -> bool:
    return bool(tilt_angle(T) <= UPRIGHT_ANGLE)


class _RestsOn:
    """Whether a pose rests on a support's top, inside its region of interest."""

    def __init__(self, kb: KnowledgeBase, support: str) -> None:
        self.plane = roi_plane(kb, support)

    def __call__(self, T: Array) -> bool:
        a, b, d = self.plane.coordinates(T[:3, 3])
        return abs(d) <= REST and 0.0 <= a <= 1.0 and 0.0 <= b <= 1.0


class PickPlaceJudge(Judge):
    task = "pick-place"

    def __init__(self, kb: KnowledgeBase) -> None:
        self.spot = pick_place_spot(kb, kb.pose)
        self.rests = _RestsOn(kb, "desk")
        self.held = False
        self.miss = math.inf

    def update(self, sim: Any) -> None:
        self.held |= sim.bound == "bottle"

    def verdict(self, sim: Any) -> bool:
        if not self.held or sim.bound is not None:
            return False
        T = sim.object_pose("bottle")
        self.miss = float(np.linalg.norm(T[:2, 3] - self.spot[:2]))
        return _upright(T) and self.rests(T) and self.miss <= PLACE_TOLERANCE

    def task_details(self) -> dict[str, Any]:
        return {"held": self.held, "distance_to_spot": None if math.isinf(self.miss) else round(self.miss, 4)}


class PourJudge(Judge):
    """The pour as the liquid shows it: at least :data:`POURED_FRACTION` of the intended
    amount (a glass, ``tasks.GLASS``) in the bowl, at most :data:`SPILL_FRACTION` of what left
    the bottle spilled, the bottle back upright on a support, let go, and the bowl standing
    (a toppled bowl also pours its content out)."""

    task = "pour"

    def __init__(self, kb: KnowledgeBase, source: str = "bottle", target: str = "bowl",
                 intended: float = GLASS) -> None:
        self.source, self.target, self.intended = source, target, intended
        self.planes = supports_of(kb)
        self.max_tilt = 0.0
        self.flow_steps = 0
        self.max_flow = 0.0
        self.first_flow: float | None = None
        self.last_flow: float | None = None
        self._liquids: Any = None

    def update(self, sim: Any) -> None:
        liquids = self._liquids = sim.liquids
        self.max_tilt = max(self.max_tilt, tilt_angle(sim.object_pose(self.source)))
        flow = liquids.flowing(self.source)
        if flow > 0.0:
            now = self.steps * self.dt
            self.flow_steps += 1
            self.max_flow = max(self.max_flow, flow)
            self.first_flow = now if self.first_flow is None else self.first_flow
            self.last_flow = now

    def amounts(self) -> tuple[float, float, float]:
        """(in the target, spilled, left the source), m³."""
        liquids = self._liquids
        if liquids is None:
            return 0.0, 0.0, 0.0
        return liquids.volume(self.target), liquids.spilled, liquids.left[self.source]

    def verdict(self, sim: Any) -> bool:
        inside, spilled, left = self.amounts()
        if inside < POURED_FRACTION * self.intended or spilled > SPILL_FRACTION * max(left, 1e-12):
            return False
        if sim.bound is not None:
            return False
        source = sim.object_pose(self.source)
        return (_upright(source) and resting_on(source, self.planes, None) is not None
                and resting_on(sim.object_pose(self.target), self.planes, None) is not None)

    def task_details(self) -> dict[str, Any]:
        inside, spilled, left = self.amounts()
        ml = 1e6
        return {"poured_ml": round(inside * ml, 1), "spilled_ml": round(spilled * ml, 1),
                "left_source_ml": round(left * ml, 1), "intended_ml": round(self.intended * ml, 1),
                "spill_fraction": round(spilled / left, 4) if left > 0 else 0.0,
                "pour_seconds": round(self.flow_steps * self.dt, 2),
                "pour_span_seconds": round(self.last_flow - self.first_flow, 2)
                if self.first_flow is not None and self.last_flow is not None else 0.0,
                "max_flow_ml_s": round(self.max_flow * ml, 1),
                "max_tilt_deg": round(math.degrees(self.max_tilt), 1)}


class WipeJudge(Judge):
    """Wiping as the glass shows it: the fraction of its region of interest the wiper's contact
    face swept while touching (within :data:`CONTACT` of the plane) and flat (within
    :data:`FLAT` of the glass), at least :data:`COVERAGE`, then the wiper lying on the table
    again, upright and let go. Strokes are still counted, as a metric (``strokes``)."""

    task = "wipe"

    def __init__(self, kb: KnowledgeBase, dt: float = 0.01) -> None:
        self.max_gap_steps = round(MAX_GAP / dt)
        self._gap = 0
        self.breaks = 0
        tool = kb.relative_pose("wiper", CARE.toolframe)
        roi = kb.roi("window")
        assert tool is not None and roi is not None
        self.tool = tool
        window = kb.pose("window")
        p1, p2, p3 = ((window @ np.append(p, 1.0))[:3] for p in roi)
        self.p1 = p1
        self.width = float(np.linalg.norm(p2 - p1))
        self.height = float(np.linalg.norm(p3 - p1))
        self.u = (p2 - p1) / self.width
        self.v = (p3 - p1) / self.height
        n = np.cross(self.u, self.v)
        self.n = n / np.linalg.norm(n)
        self.face = contact_face(kb, "wiper")
        self.grid = CoverageGrid(self.width, self.height, COVERAGE_CELL)
        self._last_face: Array | None = None  # the face's corners (region coordinates) last step
        self.rests = _RestsOn(kb, "table")
        self.held = False
        self.strokes: list[float] = []
        self.skews: list[float] = []  # the edge's angle to the glass at each step in contact
        self.flat_steps = 0
        self._anchor: float | None = None
        self._extreme: float | None = None

    def _close_sweep(self) -> None:
        if self._anchor is not None and self._extreme is not None:
            length = abs(self._extreme - self._anchor)
            if length >= MIN_STROKE:
                self.strokes.append(round(length, 4))

    def _end_sweep(self) -> None:
        self._close_sweep()
        self._anchor = self._extreme = None
        self._gap = 0

    def _sweep_face(self, edge_frame: Array, skew: float, touching: bool) -> None:
        """Mark the glass the face swept since the last step, if it touches and lies flat."""
        if not touching or skew > FLAT:
            self._last_face = None
            return
        self.flat_steps += 1
        corners = (edge_frame[:3, :3] @ self.face.T).T + edge_frame[:3, 3] - self.p1
        face = np.column_stack((corners @ self.u, corners @ self.v))
        self.grid.mark(face if self._last_face is None else np.vstack((self._last_face, face)))
        self._last_face = face

    def update(self, sim: Any) -> None:
        if sim.bound != "wiper":
            self._end_sweep()
            self._last_face = None
            return
        self.held = True
        edge_frame = sim.object_pose("wiper") @ self.tool
        q = edge_frame[:3, 3] - self.p1
        a, b, d = float(q @ self.u), float(q @ self.v), float(q @ self.n)
        # the edge's contact normal (its z) against the glass's: 0 flat
        skew = math.acos(min(1.0, abs(float(edge_frame[:3, 2] @ self.n))))
        touching = abs(d) <= CONTACT and -0.01 <= a <= self.width + 0.01 and -0.01 <= b <= self.height + 0.01
        self._sweep_face(edge_frame, skew, touching)
        if not touching:
            if self._anchor is not None:
                self._gap += 1
                if self._gap == 1:
                    self.breaks += 1
                if self._gap > self.max_gap_steps:
                    self._end_sweep()
            return
        self._gap = 0
        self.skews.append(skew)
        if self._anchor is None or self._extreme is None:
            self._anchor = self._extreme = a
            return
        direction = math.copysign(1.0, self._extreme - self._anchor) if self._extreme != self._anchor else 0.0
        if direction == 0.0 or (a - self._extreme) * direction > 0.0:
            self._extreme = a  # the sweep goes on
        elif abs(a - self._extreme) >= REVERSAL:  # turned back: the sweep ends at its extreme
            self._close_sweep()
            self._anchor, self._extreme = self._extreme, a

    def _strokes_now(self) -> int:
        ongoing = (self._anchor is not None and self._extreme is not None
                   and abs(self._extreme - self._anchor) >= MIN_STROKE)
        return len(self.strokes) + int(ongoing)

    def verdict(self, sim: Any) -> bool:
        if sim.bound is not None or self.grid.fraction < COVERAGE:
            return False
        T = sim.object_pose("wiper")
        return _upright(T) and self.rests(T)

    def task_details(self) -> dict[str, Any]:
        # thesis 5.3: how flat the edge lay on the glass (0°: flat), over the steps in contact
        skew = [round(math.degrees(v), 2) for v in (float(np.median(self.skews)), self.skews[-1])] \
            if self.skews else [None, None]
        return {"held": self.held, "coverage": round(self.grid.fraction, 4),
                "flat_contact_steps": self.flat_steps,
                "strokes": self._strokes_now(), "stroke_lengths": list(self.strokes),
                "contact_steps": len(self.skews), "contact_breaks": self.breaks,
                "edge_skew_median_deg": skew[0], "edge_skew_last_deg": skew[1]}


def contact_face(kb: KnowledgeBase, tool: str) -> Array:
    """The corners (4×3, in the tool's toolframe) of the face a box-shaped tool wipes with: the
    box's side through the toolframe, across the contact normal (the toolframe's z). The wiper's
    toolframe sits on its end face (8 × 3 cm)."""
    cls = kb.class_of(tool)
    half = np.array([float(class_value(kb, cls, p)) / 2.0 for p in (CARE.sizeX, CARE.sizeY, CARE.sizeZ)])
    tool_pose = kb.relative_pose(tool, CARE.toolframe)
    assert tool_pose is not None
    R = tool_pose[:3, :3]  # the toolframe's axes in the tool's frame: its x and y span the face
    ex, ey = (float(np.abs(R[:, k]) @ half) for k in (0, 1))
    return np.array([[sx * ex, sy * ey, 0.0] for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


class DrawerJudge(Judge):
    task = "drawer"

    def __init__(self, kb: KnowledgeBase) -> None:
        closed = kb.relative_pose("drawer", CARE.handleClosed)
        opened = kb.relative_pose("drawer", CARE.handleOpen)
        assert closed is not None and opened is not None
        self.travel = float(np.linalg.norm(opened[:3, 3] - closed[:3, 3]))
        self.held = False
        self.slide = 0.0

    def update(self, sim: Any) -> None:
        self.held |= sim.bound == "drawer"
        self.slide = float(sim.joint_value("drawer"))

    def verdict(self, sim: Any) -> bool:
        return self.held and sim.bound is None and self.slide >= OPEN_FRACTION * self.travel

    def task_details(self) -> dict[str, Any]:
        return {"held": self.held, "slide": round(self.slide, 4), "travel": round(self.travel, 4)}


JUDGES: dict[str, Callable[[KnowledgeBase], Judge]] = {
    "pick-place": PickPlaceJudge, "pour": PourJudge, "wipe": WipeJudge, "drawer": DrawerJudge,
}


def judge_for(task: str, kb: KnowledgeBase) -> Judge:
    """A fresh judge for one trial of ``task`` in the world ``kb`` as it stands before the trial,
    watching the objects the task does not move (:class:`KnockWatch`)."""
    try:
        judge = JUDGES[task](kb)
    except KeyError:
        raise UserError(f"no judge for task {task!r}; expected one of: {', '.join(JUDGES)}") from None
    judge.knocks = KnockWatch(kb, MOVED[task])
    return judge
