"""What a person must do with direct control (the thesis's baseline), task by task.

Without shared autonomy nothing turns the hand to the grasp, tilts the bottle, keeps the
wiper on the glass or guides the drawer: the person commands all six axes and presses a grip
button. Each task here is a list of :class:`~care_kb.evaluation.operator.DirectGoal`: a
**pose** the hand goes to (the scripted operator follows its rotation with ``dof xyzrpy``,
with the same noise as on the translations) and whether the grip is closed meanwhile.

The targets are what a person can see and aim at: object poses at the start (where the
bottle stands, where the bowl is, the glass, the handle) and, once something is held, where
the *held object* should go — "tilt the bottle over the bowl" is aimed by watching the
bottle, so those targets are functions of the observation: the hand pose that puts the
object, as it is held now, at the wanted pose (``wanted · object⁻¹ · hand``).

Nothing here reads the controller or the session: only the KB as it stands before the trial
(object poses and what a person sees of their shapes, :mod:`care_kb.control.sight` — the
bottle's mouth, the bowl's opening, the wiper's blade) and the observations during it. One ODB
frame is still used: how to hold a thing. Without shared autonomy the person must turn the
hand to a way of holding the bottle, the wiper or the handle, and the object's grasp frame
(the first by label) stands for the way a person knows.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from care_kb.control.goal_task import place_spot
from care_kb.control.sight import far_end, line_up_point, visible_top
from care_kb.control.tasks import (
    GLASS,
    PATIENCE,
    pick_place_spot,
    poured_enough,
    seen_stream,
    steady_pour,
    wipe_path,
)
from care_kb.devices.base import Observation
from care_kb.devices.scripted import SubGoal
from care_kb.errors import UserError
from care_kb.geometry import invert, make_pose, pour_axis, rotate_about_line, symmetric_grasp
from care_kb.kb import CARE, KnowledgeBase
from care_kb.symbolic import GroundAction

from .operator import DirectGoal

Array = np.ndarray
Goal = Callable[[Observation], Array]

POUR_HEIGHT = 0.27
"""How far (m) above the middle of the bowl's opening a direct-mode person holds the bottle's
mouth while tilting it: high enough that the upright bottle's base clears the bowl's wall and
the desk."""
POUR_TILT = math.radians(120.0)
"""How far a direct-mode person would tilt the bottle over the bowl, at most: they tilt toward
it until the stream is steady, hold, and stop when they see the glass's worth in the bowl
(``steady_pour``, the shared-mode person's own way of pouring)."""
GRASP_TOLERANCE = 0.006
"""How close (m) the person brings the hand to a grasp or put-down pose before pressing grip
(direct control closes on an object whose grasp frame is within 4 cm)."""
GIVE_UP = 15.0
"""Seconds a person keeps refining one pose before moving on (a pose the arm can only
approximate — near a joint limit — is never reached within tolerance)."""
LINE_UP = 0.16
"""Distance (m) in front of an object at which the person lines the hand up before moving in."""


def _g(target: Goal, label: str, grip: bool, **kw: Any) -> DirectGoal:
    """A direct-mode sub-goal: ``target`` (a pose, from the observation), the grip meanwhile;
    the person gives up refining it after :data:`GIVE_UP` seconds unless told otherwise."""
    kw.setdefault("timeout", GIVE_UP)
    return DirectGoal(SubGoal(target, label=label, **kw), grip)


def _held(name: str) -> Callable[[Observation], bool]:
    return lambda o: o.facts.get("holding") == name


def _free(o: Observation) -> bool:
    return o.facts.get("holding") is None


def _here(o: Observation) -> Array:
    """The hand's pose now."""
    return np.asarray(o.ee_pose, dtype=float)


def _fixed(T: Array) -> Goal:
    pose = np.array(T, dtype=float)
    return lambda o: pose


def _object_to(name: str, wanted: Array) -> Goal:
    """The hand pose that puts ``name``, as it is held now, at ``wanted``."""
    target = np.array(wanted, dtype=float)

    def goal(o: Observation) -> Array:
        assert o.ee_pose is not None, "direct-mode goals need the hand's pose"
        return np.asarray(target @ invert(np.asarray(o.objects[name])) @ np.asarray(o.ee_pose))

    return goal


def _stream_into(source: str, goal: str) -> Callable[[Observation, Array], Array]:
    """A person watching the stream out of ``source`` moves the hand level by how far it lands
    from the middle of ``goal``'s opening (its axis, as they see the bowl)."""
    def aim(o: Observation, target: Array) -> Array:
        landing = seen_stream(o, source)
        if landing is None:
            return target
        centre = np.asarray(o.objects[goal], dtype=float)[:3, 3]
        out = np.array(target, dtype=float)
        out[:2, 3] += centre[:2] - landing[:2]
        return out

    return aim


def _raised(T: Array, dz: float) -> Array:
    out = np.array(T, dtype=float)
    out[2, 3] += dz
    return out


def _pick(kb: KnowledgeBase, name: str) -> tuple[list[DirectGoal], Array]:
    """Line up in front of ``name``, move in, close, lift: the goals and the grasp pose."""
    obj = kb.pose(name)
    grasp_rel = kb.grasps(name)[0].frame
    height = float(grasp_rel[2, 3])
    seen = {o: kb.pose(o)[:3, 3] for o in kb.instances(CARE.Portable)}
    in_front = line_up_point(kb, name, seen, LINE_UP, height)  # the open side, as in shared mode
    if kb.value(name, CARE.symmetryAxis) is not None:
        grasp = symmetric_grasp(obj, grasp_rel, in_front)
    else:
        grasp = obj @ grasp_rel
    pre = make_pose(grasp[:3, :3], in_front) if kb.value(name, CARE.symmetryAxis) is not None \
        else _raised(grasp, 0.10)
    goals = [
        _g(_fixed(pre), f"line up with {name}", False, tolerance=0.02, dwell=0.1, patience=PATIENCE),
        _g(_fixed(grasp), f"reach {name}", False, tolerance=GRASP_TOLERANCE, dwell=0.1, patience=PATIENCE),
        _g(_fixed(grasp), f"grip {name}", True, done=_held(name), timeout=3.0),
        _g(_fixed(_raised(grasp, 0.15)), "lift", True, tolerance=0.02, dwell=0.1),
    ]
    return goals, grasp


def _put_down(name: str, at: Array, *, carry_height: float = 0.10) -> list[DirectGoal]:
    """Carry ``name`` above ``at``, lower it onto ``at``, let go, move the hand away."""
    return [
        _g(_object_to(name, _raised(at, carry_height)), "carry", True, tolerance=0.02, dwell=0.1,
           patience=PATIENCE),
        _g(_object_to(name, at), "put down", True, tolerance=GRASP_TOLERANCE, dwell=0.2),
        _g(_here, "let go", False, done=_free, timeout=3.0, latch=True),
        _g(lambda o: _raised(_here(o), 0.12), "retreat", False, latch=True, tolerance=0.03),
    ]


# ------------------------------------------------------------------------- the tasks
def pick_place_goals(kb: KnowledgeBase) -> list[DirectGoal]:
    """Pick the bottle and put it down 12 cm to the freer side (``tasks.py``'s pick-place)."""
    goals, _ = _pick(kb, "bottle")
    spot = kb.pose("bottle")
    spot[:2, 3] = pick_place_spot(kb, kb.pose)[:2]
    return goals + _put_down("bottle", spot)


def pour_goals(kb: KnowledgeBase) -> list[DirectGoal]:
    """Pick the bottle, tilt it over the bowl until a glass's worth is in, set it upright, put
    it back."""
    goals, _ = _pick(kb, "bottle")
    return goals + pour_over(kb, "bottle", "bowl") + _put_down("bottle", kb.pose("bottle"))


def pour_over(kb: KnowledgeBase, source: str, target: str) -> list[DirectGoal]:
    """With ``source`` held: beside ``target``, tilted over it until a glass's worth is in,
    upright again (the world ``kb`` as it stood before the trial)."""
    home = kb.pose(source)
    bowl = kb.pose(target)
    mouth = visible_top(kb, source)  # the bottle's mouth, in its frame
    opening = (bowl @ np.append(visible_top(kb, target), 1.0))[:3]  # the bowl's, in the world
    P = opening
    away = home[:3, 3] - bowl[:3, 3]
    away[2] = 0.0
    away /= np.linalg.norm(away)
    # Upright beside the bowl, the mouth 16 cm from the bowl's axis and POUR_HEIGHT above its
    # opening: the bottle's base clears the bowl's wall. Then the rim over the bowl at that
    # height, tilting about it: the person turns the bottle (slowly) and moves it (quickly) at
    # once, so a rim lowered while the bottle is still upright would put its base into the desk
    # (the motion safety's contact hold then stops the arm there).
    lift = np.array([0.0, 0.0, POUR_HEIGHT])
    beside = make_pose(np.eye(3), P + 0.16 * away + lift - mouth)
    axis = pour_axis(beside, bowl, opening)
    over = P + lift
    tilted = rotate_about_line(make_pose(np.eye(3), over - mouth), over, axis, POUR_TILT)
    return [
        _g(_object_to(source, beside), f"beside {target}", True, tolerance=0.02, dwell=0.1),
        _g(steady_pour(source, _object_to(source, tilted), _object_to(source, beside),
                       aim=_stream_into(source, target)),
           "tilt, pour", True, tolerance=0.015, done=poured_enough(target, GLASS), timeout=40.0),
        _g(_object_to(source, beside), "upright", True, tolerance=0.02, dwell=0.1),
    ]


def wipe_goals(kb: KnowledgeBase) -> list[DirectGoal]:
    """Pick the wiper, turn it flat against the glass, wipe it in strokes, put it back."""
    goals, _ = _pick(kb, "wiper")
    home = kb.pose("wiper")
    window = kb.pose("window")
    blade = far_end(kb, "wiper")
    path, toward_robot = wipe_path(kb, window)
    flat = window[:3, :3]  # the wiper's edge (its +x end) square to the glass

    def edge_at(point: Array) -> Array:
        return make_pose(flat, point - flat @ blade)

    def on_glass(point: Array, label: str, dwell: float = 0.1) -> DirectGoal:
        return _g(_object_to("wiper", edge_at(point)), label, True, tolerance=0.015, dwell=dwell,
                  timeout=20.0)

    def stroke(start: Array, end: Array, label: str) -> list[DirectGoal]:
        """A sweep, re-aimed at a third and two thirds of the way: the person watches the edge
        stay on the glass (there is nothing to press against in the simulation)."""
        between = [on_glass(start + f * (end - start), f"{label} ({i}/3)", 0.0)
                   for i, f in ((1, 1 / 3), (2, 2 / 3))]
        return [*between, on_glass(end, label)]

    strokes = [g for i, (start, end) in enumerate(itertools.pairwise(path), start=1)
               for g in stroke(start, end, f"stroke {i}")]
    goals += [
        _g(_object_to("wiper", edge_at(path[0] + 0.15 * toward_robot)), "approach, turn flat", True,
           tolerance=0.02, dwell=0.1),
        on_glass(path[0], "touch"), *strokes,
        _g(_object_to("wiper", edge_at(path[-1] + 0.20 * toward_robot)), "leave", True,
           tolerance=0.02, dwell=0.1),
    ]
    return goals + _put_down("wiper", home)


def drawer_goals(kb: KnowledgeBase) -> list[DirectGoal]:
    """Line up with the handle, grip it, pull the drawer out along its slide, let go."""
    drawer = kb.pose("drawer")
    closed = kb.relative_pose("drawer", CARE.handleClosed)
    opened = kb.relative_pose("drawer", CARE.handleOpen)
    assert closed is not None and opened is not None
    grasp = drawer @ kb.grasps("drawer")[0].frame
    out = drawer[:3, :3] @ (opened[:3, 3] - closed[:3, 3])  # the pull, world frame

    def moved(T: Array, by: Array) -> Array:
        M = np.array(T, dtype=float)
        M[:3, 3] += by
        return M

    unit = out / np.linalg.norm(out)
    opened_grasp = moved(grasp, out)
    return [
        _g(_fixed(moved(grasp, 0.09 * unit)), "line up with handle", False, tolerance=0.02, dwell=0.1),
        _g(_fixed(grasp), "reach handle", False, tolerance=GRASP_TOLERANCE, dwell=0.1),
        _g(_fixed(grasp), "grip handle", True, done=_held("drawer"), timeout=3.0),
        _g(_fixed(opened_grasp), "pull open", True, tolerance=0.01, dwell=0.2, timeout=30.0),
        _g(_here, "let go", False, done=_free, timeout=3.0, latch=True),
        _g(_fixed(moved(opened_grasp, 0.08 * unit + np.array([0.0, 0.0, 0.10]))), "retreat", False,
           tolerance=0.03),
    ]


def plan_goals(kb: KnowledgeBase, steps: Sequence[GroundAction]) -> list[DirectGoal]:
    """A goal's plan (``care-kb eval --goal``) as a direct-mode person carries it out: each
    pick, pour and place as the tasks above do them, the put-downs where the shared-mode
    person puts things (``goal_task.place_spot``), an object still held at the end put back."""
    out: list[DirectGoal] = []
    taken: dict[str, tuple[str, Array]] = {}
    held: str | None = None

    def put(name: str, support: str) -> list[DirectGoal]:
        at = kb.pose(name)
        at[:3, 3] = place_spot(kb, name, support, taken.get(name))
        return _put_down(name, at)

    for action in steps:
        if action.name == "pick":
            held = action.args[0]
            taken[held] = (action.args[1], kb.pose(held)[:3, 3].copy())
            out += _pick(kb, held)[0]
        elif action.name == "pour":
            out += pour_over(kb, action.args[0], action.args[1])
        elif action.name == "place":
            out += put(action.args[0], action.args[1])
            held = None
        else:
            raise UserError(f"no direct-mode sub-goals for {action}; a direct-mode person carries out "
                            "pick, pour and place")
    if held is not None:
        out += put(held, taken[held][0])
    return out


DIRECT_GOALS: dict[str, Callable[[KnowledgeBase], list[DirectGoal]]] = {
    "pick-place": pick_place_goals, "pour": pour_goals, "wipe": wipe_goals, "drawer": drawer_goals,
}


def direct_goals(task: str, kb: KnowledgeBase) -> list[DirectGoal]:
    """The direct-mode sub-goals of ``task`` in the world ``kb`` (as it stands before the trial)."""
    try:
        build = DIRECT_GOALS[task]
    except KeyError:
        raise UserError(f"no direct-mode sub-goals for task {task!r}; expected one of: "
                        f"{', '.join(DIRECT_GOALS)}") from None
    return build(kb)
