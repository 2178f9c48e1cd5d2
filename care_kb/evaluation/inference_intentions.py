"""What the inference-accuracy study's simulated person may mean in each scene, and how they go
about it (:mod:`care_kb.evaluation.inference` runs the trials): the intentions, the noise levels,
the scenes built to be ambiguous and those that are not."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from care_kb.control.tasks import carried_to, holding, in_front_of, not_holding, pour_toward
from care_kb.devices.base import Observation
from care_kb.devices.scripted import SubGoal
from care_kb.kb import KnowledgeBase

Array = np.ndarray
Goal = Callable[[Observation], Array]

DT = 0.01
NOISE_LEVELS: tuple[float, ...] = (0.1, 0.25, 0.5)
"""Direction noise of the operator (relative to the unit direction; 0.25 is the default
person, ≈ 14° of wander)."""
QUICK_NOISE_LEVELS: tuple[float, ...] = (0.25,)
SEED_STRIDE = 1000
"""Seeds per intention: ``seed·100·SEED_STRIDE + SEED_STRIDE·k + index`` (``index`` < ``MAX_TRIALS``)."""
SKIP_FRACTION = 0.25
"""The first quarter of the approach is not scored: early on, nothing can tell the goals apart."""
LIFT = 0.15
"""A trial that starts holding the bottle has it this far (m) above its spot."""


# --------------------------------------------------------------------- what a person aims at
def _grasp_point(kb: KnowledgeBase, name: str) -> Goal:
    """Where the hand holds the object: its grasp's distance from it, on the side facing the
    arm's base (the person's side), at the grasp's height."""
    grasp = kb.grasps(name)[0].frame[:3, 3]
    return in_front_of(kb, name, distance=float(np.hypot(grasp[0], grasp[1])))


def _filled(name: str) -> Callable[[Observation], bool]:
    def filled(o: Observation) -> bool:
        table = o.facts.get("filled")
        return bool(table.get(name)) if isinstance(table, dict) else False

    return filled


# -------------------------------------------------------------------------------- intentions
@dataclass(frozen=True)
class Intention:
    """One thing a person may mean in a scene, and how they go about it."""

    scene: str
    label: str
    action: str
    goals: Callable[[KnowledgeBase], list[SubGoal]]
    hold: str | None = None
    seconds: float = 20.0
    until_phase: int | None = None
    """The approach ends when the intended activity reaches this phase (None: when it is done)."""


def _pick(scene: str, name: str) -> Intention:
    """Straight for where the hand will hold it (its side facing the person, at grasp height):
    the pick's own phases turn the hand and guide it in. (The task scripts line the hand up in
    front of the object first; a detour is no test of which object the person heads for.)"""
    return Intention(scene, f"pick {name}", f"(pick {name} desk robot_arm)", lambda kb: [
        SubGoal(_grasp_point(kb, name), tolerance=0.005, done=holding(name), label=f"reach {name}"),
    ])


def _pour(scene: str, cup: str) -> Intention:
    return Intention(scene, f"pour into {cup}", f"(pour bottle {cup} water robot_arm)", lambda kb: [
        SubGoal(pour_toward(kb, "bottle", cup), latch=True, tolerance=0.001, done=_filled(cup),
                label=f"pour into {cup}"),
    ], hold="bottle", until_phase=2)


def _place_bottle(scene: str) -> Intention:
    def goals(kb: KnowledgeBase) -> list[SubGoal]:
        spot = kb.pose("bottle")[:3, 3] + [-0.06, 0.0, -LIFT]  # back down, a little nearer
        return [SubGoal(carried_to("bottle", spot - [0.0, 0.0, 0.02]), done=not_holding,
                        label="put the bottle down")]

    return Intention(scene, "place bottle", "(place bottle desk robot_arm)", goals, hold="bottle")


def _place_sponge(scene: str) -> Intention:
    def goals(kb: KnowledgeBase) -> list[SubGoal]:
        top = _table_top(kb)
        spot = kb.pose("sponge")[:3, 3].copy()
        spot[2] = top - 0.02
        return [SubGoal(carried_to("sponge", spot), done=not_holding, label="put it down")]

    return Intention(scene, "place sponge", "(place sponge table robot_arm)", goals)


def _wipe_table(scene: str) -> Intention:
    """Glide down onto the table and along it — a person wiping lands the sponge moving (the
    thesis's cue: toward the table, or parallel to it) — then one stroke, pressing lightly."""

    def goals(kb: KnowledgeBase) -> list[SubGoal]:
        top = _table_top(kb)
        start = kb.pose("sponge")[:3, 3].copy()
        land = start + [0.0, 0.22, (top + 0.002) - start[2]]
        end = start + [0.0, 0.36, (top - 0.01) - start[2]]
        return [
            SubGoal(carried_to("sponge", land), tolerance=0.01, label="glide onto it"),
            SubGoal(carried_to("sponge", end), tolerance=0.02, timeout=10.0, label="stroke"),
        ]

    return Intention(scene, "wipe table", "(wipe sponge table robot_arm)", goals)


def _table_top(kb: KnowledgeBase) -> float:
    roi = kb.roi("table")
    assert roi is not None
    return float((kb.pose("table") @ np.append(roi[0], 1.0))[2])


INTENTIONS: dict[str, tuple[Intention, ...]] = {
    "two_cups_symmetric": (
        _pour("two_cups_symmetric", "cup_left"), _pour("two_cups_symmetric", "cup_right"),
        _pick("two_cups_symmetric", "cup_left"), _pick("two_cups_symmetric", "cup_right"),
        _pick("two_cups_symmetric", "bottle"),
    ),
    "two_cups": (
        _pour("two_cups", "cup_empty"), _place_bottle("two_cups"),
        _pick("two_cups", "cup_empty"), _pick("two_cups", "cup_full"), _pick("two_cups", "bottle"),
    ),
    "sponge_table": (_wipe_table("sponge_table"), _place_sponge("sponge_table")),
}
UNAMBIGUOUS: dict[str, tuple[Intention, ...]] = {
    # the task scenes, not built to confuse anyone: two objects 27 cm apart
    "pouring": (_pour("pouring", "bowl"), _pick("pouring", "bottle")),
    "breakfast": (_pour("breakfast", "cup"), _pick("breakfast", "bottle")),
}
INTENTIONS.update(UNAMBIGUOUS)  # after the ambiguous scenes: their trial seeds stay as they were
AMBIGUOUS = ("two_cups_symmetric", "two_cups", "sponge_table")
"""Scenes built to be ambiguous for the closest-object rule; the others (:data:`UNAMBIGUOUS`)
are the task scenes, scored too so that the baseline is also seen where it is not set up to
fail."""
QUICK_INTENTIONS = {"two_cups_symmetric": ("pour into cup_left", "pick cup_right"),
                    "two_cups": ("pour into cup_empty",), "sponge_table": ("wipe table", "place sponge"),
                    "pouring": ("pour into bowl",), "breakfast": ("pick bottle",)}
