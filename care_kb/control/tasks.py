"""The tasks of the thesis's study (5.3) as a person would go about them, and their success tests.

A task gives the scripted operator its sub-goals — functions of what a person sees (object
poses, what the hand holds, the level in a container, the stream out of it, how far a drawer
is out) — and a success test on the simulator's geometry and the KB's facts. The operator
never sees the controller: it aims where a person would, at points of an object's visible
shape (:mod:`care_kb.control.sight`: the bottle's middle, its mouth, the wiper's blade, the
glass's surface), never at the object database's grasp, tool or pouring frames; the
shared-autonomy constraints make the motion precise.

One thing the person does know about shared autonomy, because the thesis's participants were
told it (4.5.2): moving the bottle on toward the bowl tilts it (``steady_pour``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from care_kb.control.sight import far_end, line_up_point, near_end, visible_centre, visible_top
from care_kb.devices.base import Observation
from care_kb.devices.scripted import SubGoal
from care_kb.errors import UserError
from care_kb.geometry import rodrigues, rotation_vector
from care_kb.kb import CARE, KnowledgeBase

Array = np.ndarray
Check = Callable[[KnowledgeBase, Any], bool]
PATIENCE = 3.0
"""Seconds a person moving the hand somewhere — in front of the bottle, to a grasp, carrying
the bottle over — pushes on a hand that does not move before backing off (up, over what
stopped it) and trying again (``SubGoal.patience``). Not while putting down (a hand stopped at
the desk is where it should be) nor while pouring (the person watches the stream)."""
Goal = Callable[[Observation], Array]


@dataclass(frozen=True)
class Task:
    name: str
    scene: str
    description: str
    subgoals: Callable[[KnowledgeBase], list[SubGoal]]
    success: Check


def holding(name: str) -> Callable[[Observation], bool]:
    """Whether the person sees ``name`` in the hand (a sub-goal's ``done`` or ``skip``)."""
    return lambda o: o.facts.get("holding") == name


def seen_opening(o: Observation, name: str) -> float:
    """How far out (a fraction of its travel) the person sees drawer ``name``."""
    table = o.facts.get("opening", {})
    return float(table.get(name, 0.0)) if isinstance(table, dict) else 0.0


def seen_volume(o: Observation, name: str) -> float:
    """How much (m³) the person sees in container ``name`` (its level)."""
    table = o.facts.get("volume", {})
    return float(table.get(name, 0.0)) if isinstance(table, dict) else 0.0


def seen_flow(o: Observation, name: str) -> float:
    """How strongly (m³/s) the person sees ``name`` pour (the stream out of it)."""
    table = o.facts.get("pouring", {})
    return float(table.get(name, 0.0)) if isinstance(table, dict) else 0.0


def poured_enough(goal: str, wanted: float) -> Callable[[Observation], bool]:
    """Whether the person sees ``goal`` hold :data:`POUR_STOP` of the ``wanted`` volume: they
    start tilting back then, knowing a little more runs out while they do."""
    return lambda o: seen_volume(o, goal) >= POUR_STOP * wanted


def not_holding(o: Observation) -> bool:
    """Whether the hand is empty, as the person sees it."""
    return o.facts.get("holding") is None


def _object_centre(kb: KnowledgeBase, name: str) -> Callable[[Observation], Array]:
    """Where a person aims to take an object: at the object, the middle of what they see."""
    centre = visible_centre(kb, name)
    return _point_in(name, centre)


def in_front_of(kb: KnowledgeBase, name: str, distance: float = 0.16) -> Callable[[Observation], Array]:
    """A point level with the object's middle, ``distance`` from it toward the arm's base (the
    person's side): a person brings the open hand level with the object before moving in, so
    that the fingers do not come down on it from above. Where another object stands in that way
    (a bowl in front of the bottle) they come in from the nearest open side instead
    (:func:`~care_kb.control.sight.line_up_point`), as they see the objects."""
    height = float(visible_centre(kb, name)[2])

    def target(o: Observation) -> Array:
        seen = {n: np.asarray(T, dtype=float)[:3, 3] for n, T in o.objects.items()}
        return line_up_point(kb, name, seen, distance, height)

    return target


def carried_to(name: str, where: Array) -> Callable[[Observation], Array]:
    """The hand position that puts the held object's frame at ``where`` (the offset between
    object and hand is seen, not known)."""
    return lambda o: where - (o.position_of(name) - np.asarray(o.ee_position, dtype=float))


def _point_in(name: str, local: Array) -> Callable[[Observation], Array]:
    return lambda o: (np.asarray(o.objects[name]) @ np.append(local, 1.0))[:3]


def take(kb: KnowledgeBase, name: str, lift: float) -> list[SubGoal]:
    """A person taking ``name``: level in front of it, in to take it (backing off and going over
    what stops the hand, ``PATIENCE``), then up by ``lift`` (m)."""
    return [
        SubGoal(in_front_of(kb, name), tolerance=0.03, dwell=0.1, skip=holding(name),
                patience=PATIENCE, label=f"in front of {name}"),
        SubGoal(_object_centre(kb, name), tolerance=0.005, done=holding(name),
                patience=PATIENCE, label=f"reach {name}"),
        SubGoal(lambda o: o.ee_position + [0.0, 0.0, lift], latch=True, tolerance=0.02,
                dwell=0.1, label="lift"),
    ]


def put_down(name: str, spot: Array, above: float, below: float, tolerance: float, dwell: float,
             carry: str = "carry", down: str = "put down") -> list[SubGoal]:
    """A person putting the held ``name`` at ``spot``: over it (``above`` m higher), then down
    toward ``below`` m under it until the hand is empty (they watch the object, not the palm)."""
    return [
        SubGoal(carried_to(name, spot + [0.0, 0.0, above]), tolerance=tolerance, dwell=dwell,
                patience=PATIENCE, label=carry),
        SubGoal(carried_to(name, spot - [0.0, 0.0, below]), done=not_holding, label=down),
    ]


def retreat() -> SubGoal:
    """The hand back and up, away from what it let go."""
    return SubGoal(lambda o: o.ee_position + [-0.12, 0.0, 0.10], latch=True, tolerance=0.03,
                   label="retreat")


# ------------------------------------------------------------------------ pick and place
PICK_PLACE_SHIFT = 0.12
"""The pick-and-place task puts the bottle this far (m) to the left or right of where it
stood: on the side farther from the other portable objects."""
PLACED_WITHIN = 0.03
"""The bottle counts as put at its spot within this horizontal distance (m)."""


def pick_place_spot(kb: KnowledgeBase, start: Callable[[str], Array]) -> Array:
    """Where the bottle goes, from the objects' start poses (``start(name)``, 4×4)."""
    here = start("bottle")[:3, 3]
    others = [start(o)[:3, 3] for o in kb.instances(CARE.Portable) if o != "bottle"]
    sides = [here + [0.0, side * PICK_PLACE_SHIFT, 0.0] for side in (1.0, -1.0)]

    def room(p: Array) -> float:
        return min((float(np.hypot(*(p - q)[:2])) for q in others), default=np.inf)

    return max(sides, key=room)


def _pick_place_goals(kb: KnowledgeBase) -> list[SubGoal]:
    spot = pick_place_spot(kb, kb.pose)
    # Down onto the spot itself: slowing as it nears the desk, the person corrects sideways.
    return [*take(kb, "bottle", lift=0.10),
            *put_down("bottle", spot, above=0.05, below=0.0, tolerance=0.01, dwell=0.2), retreat()]


def _pick_place_done(kb: KnowledgeBase, sim: Any) -> bool:
    """On the desk (KB), upright, the hand free, within 3 cm of its spot (simulator)."""
    free = kb.value("robot_arm", CARE.free) is True
    on_desk = free and (kb.iri("bottle"), CARE.on, kb.iri("desk")) in kb.graph
    pose = sim.object_pose("bottle")
    spot = pick_place_spot(kb, lambda name: sim.start_poses[name])
    at_spot = float(np.hypot(*(pose[:2, 3] - spot[:2]))) < PLACED_WITHIN
    upright = pose[2, 2] > 0.99
    return bool(on_desk and at_spot and upright and sim.bound is None)


# ------------------------------------------------------------------------------ pouring
GLASS = 2.0e-4
"""The amount (m³) the pour task asks for: a glass of water (200 mL) into the bowl."""
POUR_STOP = 0.9
"""The fraction of the wanted amount at which a person pouring starts to tilt back."""
STEADY_FLOW = 4.0e-5
"""A stream a person is content with (m³/s, 40 mL/s): while none runs they tilt on; once a
thin one runs, slowly; as strong or stronger, they hold the bottle where it is and watch."""
SLOW_FROM = math.radians(65.0)
"""Past this tilt a person pouring tilts on slowly: the stream will come soon."""
GUSH = 2.5
SLOW_STEP = 0.01
SLOW_TURN = 0.05
"""How far ahead (m; rad for a turn) a person tilting on slowly aims: the scripted person's
speed follows the distance to the aim (``OperatorParams.gain``)."""
Aim = Callable[[Observation, Array], Array]


def seen_stream(o: Observation, source: str) -> Array | None:
    """Where the person sees the stream out of ``source`` land (None: it does not pour)."""
    table = o.facts.get("stream", {})
    point = table.get(source) if isinstance(table, dict) else None
    return None if point is None else np.asarray(point, dtype=float)


def steady_pour(source: str, tilt_on: Goal, back: Goal, aim: Aim | None = None) -> Goal:
    """A person pouring out of ``source``, as they see the bottle and its stream: toward
    ``tilt_on`` (its first answer kept: where they set out to) while nothing pours — slowly
    once the bottle is tilted past :data:`SLOW_FROM` —, slowly while a thin stream runs,
    holding still while it is steady (:data:`STEADY_FLOW`), and a little back toward ``back``
    when it gushes (over :data:`GUSH` times steady); ``aim`` then moves the target so that the
    stream lands where they want it (direct control: nothing else does)."""
    latched: list[Array] = []

    def target(o: Observation) -> Array:
        if not latched:
            latched.append(np.asarray(tilt_on(o), dtype=float))
        push = latched[0]
        pose = push.shape == (4, 4) and o.ee_pose is not None
        here = np.asarray(o.ee_pose if pose else o.ee_position, dtype=float)
        if not pose and push.shape == (4, 4):
            push = push[:3, 3]
        flow = seen_flow(o, source)
        tilted = float(np.asarray(o.objects[source])[2, 2]) < math.cos(SLOW_FROM)
        if flow > GUSH * STEADY_FLOW:
            goal = toward(here, _shaped(back(o), pose), SLOW_STEP, SLOW_TURN)
        elif flow >= STEADY_FLOW:
            goal = here.copy()
        elif flow > 0.0 or tilted:
            goal = toward(here, push, SLOW_STEP, SLOW_TURN)
        else:
            goal = push
        return aim(o, goal) if aim is not None else goal

    return target


def _shaped(target: Array, pose: bool) -> Array:
    target = np.asarray(target, dtype=float)
    return target if pose or target.shape == (3,) else target[:3, 3]


def toward(here: Array, there: Array, step: float, turn: float) -> Array:
    """A point (or pose) at most ``step`` (m) and ``turn`` (rad) from ``here`` toward ``there``."""
    if here.shape != (4, 4):
        d = there - here
        n = float(np.linalg.norm(d))
        return there.copy() if n <= step else here + d * (step / n)
    out = np.array(here, dtype=float)
    out[:3, 3] = toward(here[:3, 3], there[:3, 3], step, turn)
    w = rotation_vector(there[:3, :3] @ here[:3, :3].T)
    angle = float(np.linalg.norm(w))
    if angle > turn:
        out[:3, :3] = rodrigues(w, turn) @ here[:3, :3]
    else:
        out[:3, :3] = there[:3, :3]
    return out


def _pour_goals(kb: KnowledgeBase) -> list[SubGoal]:
    home = kb.pose("bottle")[:3, 3].copy()
    # Lifted well clear of the desk (the autonomous lift stops at the place clearance).
    return [*take(kb, "bottle", lift=0.12), *pour_into(kb, "bottle", "bowl"),
            *put_down("bottle", home, above=0.10, below=0.02, tolerance=0.02, dwell=0.1, carry="carry back"),
            retreat()]


def pour_into(kb: KnowledgeBase, source: str, goal: str) -> list[SubGoal]:
    """The held ``source``'s mouth toward ``goal`` and on past it: with shared autonomy pushing
    toward the goal tilts the bottle (pour.py); the person tilts on until it pours steadily,
    holds while it does, and stops when they see the glass's worth inside. Then they pull the
    bottle back from the goal (which tilts it back) until they see it upright in the hand."""
    return [
        SubGoal(steady_pour(source, pour_toward(kb, source, goal), pulled_back_from(goal)),
                tolerance=0.001, done=poured_enough(goal, GLASS), timeout=40.0,
                label=f"pour into {goal}"),
        SubGoal(pulled_back_from(goal), latch=True, tolerance=0.001, done=seen_upright(source),
                timeout=10.0, label="tilt back"),
    ]


def pulled_back_from(goal: str, distance: float = 0.20) -> Goal:
    """A hand position ``distance`` back from ``goal``, level: away from it, horizontally."""
    def target(o: Observation) -> Array:
        here = np.asarray(o.ee_position, dtype=float)
        away = here - o.position_of(goal)
        away[2] = 0.0
        n = float(np.linalg.norm(away))
        return here + (distance * away / n if n > 1e-6 else np.zeros(3))

    return target


def seen_upright(name: str, within: float = math.radians(10.0)) -> Callable[[Observation], bool]:
    """Whether the person sees ``name`` stand upright (its axis within ``within`` of up)."""
    return lambda o: float(np.asarray(o.objects[name])[2, 2]) >= math.cos(within)


def pour_toward(kb: KnowledgeBase, source: str, goal: str, past: float = 0.20) -> Goal:
    """Where a person pouring heads: the mouth of the held ``source`` (the middle of its top, as
    they see it) over the middle of ``goal``'s opening and on, ``past`` beyond it along the line
    they see from the mouth to the goal, at the mouth's height (at least 15 cm above the goal's
    base). The hand target carries the mouth's offset from the hand as it is when they set off
    (the sub-goal latches it: following the offset as the bottle tilts made 5 of 20
    placements miss the bowl, against 2 latched)."""
    top = np.append(visible_top(kb, source), 1.0)
    opening = np.append(visible_top(kb, goal), 1.0)

    def target(o: Observation) -> Array:
        mouth = (np.asarray(o.objects[source]) @ top)[:3]
        centre = (np.asarray(o.objects[goal]) @ opening)[:3]
        centre[2] = o.position_of(goal)[2]
        on = centre - mouth
        on[2] = 0.0
        n = float(np.linalg.norm(on))
        aim = centre + (past * on / n if n > 1e-6 else np.zeros(3))
        aim[2] = max(mouth[2], centre[2] + 0.15)
        return aim - (mouth - o.ee_position)

    return target


def _pour_done(kb: KnowledgeBase, sim: Any) -> bool:
    """The bowl filled with water and the bottle back on the desk, upright, let go (KB facts,
    which follow the simulated world)."""
    filled = (kb.iri("bowl"), CARE.filled, kb.iri("water")) in kb.graph
    placed = (kb.iri("bottle"), CARE.on, kb.iri("desk")) in kb.graph
    upright = sim.object_pose("bottle")[2, 2] > 0.99
    return bool(filled and placed and upright and sim.bound is None)


# ------------------------------------------------------------------------------- wiping


def _tool_at(kb: KnowledgeBase, tool: str, where: Goal) -> Goal:
    """Move the hand so that the held tool's blade (its far end, :func:`~care_kb.control.sight.far_end`)
    goes to ``where``: a person watches the blade, not the palm (the offset between them is
    seen, not known)."""
    blade = np.append(far_end(kb, tool), 1.0)

    def target(o: Observation) -> Array:
        edge = (np.asarray(o.objects[tool]) @ blade)[:3]
        return where(o) - (edge - o.ee_position)

    return target


WIPE_COLUMNS = (0.14, 0.38, 0.62, 0.86)
"""Where (fractions of the glass's width) a person wiping the window draws their strokes: down
and up in turn, the blade's 8 cm square to the stroke, a little apart, as one wipes a pane."""
WIPE_ROWS = (0.8, 0.2)
"""Where (fractions of the glass's height) each stroke starts and ends: clear of the frame."""


def wipe_path(kb: KnowledgeBase, window: Array | None = None) -> tuple[list[Array], Array]:
    """``(points, toward_robot)``: the blade's path over the window's glass — down the first
    column, across, up the next, and so on (:data:`WIPE_COLUMNS`, :data:`WIPE_ROWS`) — and
    the glass's normal on the arm's side, in the window's frame, or in the world with the
    window at pose ``window``. A person cleans the pane, not one strip across it: the judge
    asks for a quarter of the glass swept (``evaluation.coverage``)."""
    roi = kb.roi("window")
    assert roi is not None
    W = np.eye(4) if window is None else np.asarray(window, dtype=float)
    p1, p2, p3 = ((W @ np.append(p, 1.0))[:3] for p in roi)
    normal = np.cross(p2 - p1, p3 - p1)
    normal /= np.linalg.norm(normal)
    toward_robot = -normal if (W[:3, :3].T @ normal)[0] > 0 else normal  # the ROI: the -x face
    points = []
    for i, u in enumerate(WIPE_COLUMNS):
        rows = WIPE_ROWS if i % 2 == 0 else WIPE_ROWS[::-1]
        points += [p1 + u * (p2 - p1) + v * (p3 - p1) for v in rows]
    return points, toward_robot


def _wipe_goals(kb: KnowledgeBase) -> list[SubGoal]:
    path, toward_robot = wipe_path(kb)
    home = kb.pose("wiper")[:3, 3].copy()
    blade = _tool_at  # shorthand; the sweep runs on the glass's surface, as the person sees it
    strokes = [SubGoal(blade(kb, "wiper", _point_in("window", point)), tolerance=0.03, dwell=0.1,
                       timeout=15.0, label=f"stroke {i}")
               for i, point in enumerate(path[1:], start=1)]
    return [
        SubGoal(_point_in("wiper", near_end(kb, "wiper")),
                tolerance=0.005, done=holding("wiper"), patience=PATIENCE,
                label="reach wiper"),
        SubGoal(lambda o: o.ee_position + [0.0, 0.0, 0.15], latch=True, tolerance=0.02, dwell=0.1,
                label="lift"),
        SubGoal(blade(kb, "wiper", _point_in("window", path[0] + 0.15 * toward_robot)), tolerance=0.02,
                dwell=0.1, label="approach"),
        SubGoal(blade(kb, "wiper", _point_in("window", path[0])), tolerance=0.03, dwell=0.2,
                timeout=15.0, label="touch"),
        *strokes,
        SubGoal(blade(kb, "wiper", _point_in("window", path[-1] + 0.20 * toward_robot)), tolerance=0.02,
                dwell=0.1, label="leave"),
        SubGoal(carried_to("wiper", home + [0.0, 0.0, 0.10]), tolerance=0.02, dwell=0.1,
                label="carry back"),
        SubGoal(carried_to("wiper", home - [0.0, 0.0, 0.03]), done=not_holding, label="put down"),
        SubGoal(lambda o: o.ee_position + [0.0, 0.0, 0.15], latch=True, tolerance=0.03, label="retreat"),
    ]


def _wipe_done(kb: KnowledgeBase, sim: Any) -> bool:
    clean = kb.value("window", CARE.clean) is True
    placed = (kb.iri("wiper"), CARE.on, kb.iri("table")) in kb.graph
    return bool(clean and placed and sim.bound is None)


# ------------------------------------------------------------------------------- drawer
SEEN_OUT = 0.95
"""A person pulling a drawer stops when they see it this far out (a fraction of its travel):
as far as it goes."""
PULL = 0.42
"""How far (m) past the closed handle a person pulls: on past the drawer's end, which stops it."""


def _drawer_goals(kb: KnowledgeBase) -> list[SubGoal]:
    """A person comes at the handle (the bar they see on the drawer's front, where it is when
    closed) from the front, then pulls it out along the way the front faces until they see it
    all the way out."""
    closed = kb.relative_pose("drawer", CARE.handleClosed)
    opened = kb.relative_pose("drawer", CARE.handleOpen)
    assert closed is not None and opened is not None
    out = opened[:3, 3] - closed[:3, 3]
    out /= np.linalg.norm(out)  # the way the drawer's front faces, in the drawer frame
    handle = closed[:3, 3]
    beyond = handle + PULL * out
    drawer0 = kb.pose("drawer")

    def at(local: Array) -> Callable[[Observation], Array]:
        return lambda o: (drawer0 @ np.append(local, 1.0))[:3]

    return [
        SubGoal(at(handle + 0.22 * out), tolerance=0.03, dwell=0.1, skip=holding("drawer"),
                label="in front of handle"),
        SubGoal(at(handle + 0.06 * out), tolerance=0.003, done=holding("drawer"),
                patience=PATIENCE, label="reach handle"),
        SubGoal(at(beyond), tolerance=0.003, done=lambda o: seen_opening(o, "drawer") >= SEEN_OUT,
                timeout=30.0, label="pull open"),
        SubGoal(lambda o: o.ee_position + [-0.10, 0.0, 0.10], latch=True, tolerance=0.03, label="retreat"),
    ]


def _drawer_done(kb: KnowledgeBase, sim: Any) -> bool:
    return bool(kb.value("drawer", CARE.open) is True and sim.bound is None
                and kb.value("robot_arm", CARE.free) is True)


TASKS: dict[str, Task] = {
    "pick-place": Task("pick-place", "pouring", "pick the bottle and place it 12 cm to one side",
                       _pick_place_goals, _pick_place_done),
    "pour": Task("pour", "pouring", "pick the bottle, pour into the bowl, place the bottle back",
                 _pour_goals, _pour_done),
    "wipe": Task("wipe", "wiping", "pick the wiper, wipe the window's glass in strokes, place it back",
                 _wipe_goals, _wipe_done),
    "drawer": Task("drawer", "drawer", "grasp the drawer handle, open the drawer, release it",
                   _drawer_goals, _drawer_done),
}

DEFAULT_TASK_OF_SCENE = {"pouring": "pour", "breakfast": "pick-place", "wiping": "wipe", "drawer": "drawer"}


def task(name: str) -> Task:
    try:
        return TASKS[name]
    except KeyError:
        raise UserError(f"unknown task {name!r}; expected one of: {', '.join(TASKS)}") from None
