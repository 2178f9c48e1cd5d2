"""The pick-place, wipe and drawer judges on hand-made simulator states: real PyBullet scenes
(the scene loader), objects and the hand's grip put where each case needs them, the judge
asked step after step. Every criterion gets a case that passes and one that fails it."""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from care_kb.control.tasks import pick_place_spot
from care_kb.evaluation.outcomes import (
    COVERAGE,
    OPEN_FRACTION,
    PLACE_TOLERANCE,
    SETTLE,
    DrawerJudge,
    Judge,
    PickPlaceJudge,
    WipeJudge,
)
from care_kb.geometry import make_pose, rot_x, rot_y, rot_z
from care_kb.kb import CARE, KnowledgeBase
from care_kb.sim.executor import Executor

HOLD = round(SETTLE / 0.01) + 5  # judge calls on one state: more than the settle time


@contextmanager
def world(scene: str) -> Iterator[tuple[KnowledgeBase, Executor]]:
    kb = KnowledgeBase.from_scene(scene)
    with Executor(kb, mode="kinematic") as sim:
        yield kb, sim


def settled(judge: Judge, kb: KnowledgeBase, sim: Executor) -> bool:
    """The judge's verdict after the same state held for longer than the settle time."""
    ok = False
    for _ in range(HOLD):
        ok = judge(kb, sim)
    return ok


# ------------------------------------------------------------------------------ pick-place
def placed(offset: tuple[float, float] = (0.0, 0.0), tilt_deg: float = 0.0, lift: float = 0.0,
           held: bool = True, release: bool = True) -> tuple[bool, dict]:
    """Hold the bottle (or not), then stand it at its spot moved by ``offset`` (m), tilted,
    raised by ``lift``, let go (or not), and ask the judge."""
    with world("breakfast") as (kb, sim):
        judge = PickPlaceJudge(kb)
        home = sim.object_pose("bottle")
        if held:
            sim.bind("bottle")
            judge(kb, sim)
        spot = pick_place_spot(kb, kb.pose)
        T = make_pose(home[:3, :3] @ rot_x(math.radians(tilt_deg))[:3, :3],
                      [spot[0] + offset[0], spot[1] + offset[1], home[2, 3] + lift])
        if release:
            sim.release()
        sim.set_object_pose("bottle", T)
        return settled(judge, kb, sim), judge.details()


def test_a_bottle_placed_upright_at_its_spot_and_let_go_passes() -> None:
    ok, details = placed()
    assert ok, details
    assert details["distance_to_spot"] == pytest.approx(0.0, abs=1e-6)


def test_pick_place_tolerance_is_the_stated_distance_from_the_spot() -> None:
    inside, _ = placed(offset=(PLACE_TOLERANCE - 0.005, 0.0))
    outside, details = placed(offset=(0.0, PLACE_TOLERANCE + 0.02))
    assert inside
    assert not outside and details["distance_to_spot"] == pytest.approx(PLACE_TOLERANCE + 0.02, abs=1e-6)


def test_a_bottle_tilted_past_the_stated_angle_fails_within_it_passes() -> None:
    assert placed(tilt_deg=5.0)[0]
    assert not placed(tilt_deg=12.0)[0]


def test_a_bottle_still_held_fails() -> None:
    ok, details = placed(release=False)
    assert not ok and details["held"]


def test_a_bottle_never_picked_fails_even_at_the_spot() -> None:
    ok, details = placed(held=False)
    assert not ok and not details["held"]


def test_a_bottle_above_the_desk_does_not_rest_on_it_and_fails() -> None:
    assert not placed(lift=0.05)[0]


# ------------------------------------------------------------------------------ wipe
class Wiping:
    """The wiping scene with the wiper in the hand: its contact face put at points of the
    glass's region (``a`` along its width, ``b`` up its height, m)."""

    def __init__(self, kb: KnowledgeBase, sim: Executor) -> None:
        self.kb, self.sim = kb, sim
        self.judge = WipeJudge(kb)
        tool = kb.relative_pose("wiper", CARE.toolframe)
        assert tool is not None
        self.tool = tool
        self.window = kb.pose("window")
        self.home = sim.object_pose("wiper")
        j = self.judge
        self.p1, self.u, self.v, self.n = j.p1, j.u, j.v, j.n
        sim.bind("wiper")

    def at(self, a: float, b: float, off: float = 0.0, skew_deg: float = 0.0) -> None:
        """Put the face's centre at (a, b), ``off`` m out of the glass toward the robot, its
        normal ``skew_deg`` from the glass's (turned about the face's long side)."""
        R = self.window[:3, :3] @ rot_y(math.radians(skew_deg))[:3, :3]  # about the wiper's y
        edge = self.p1 + a * self.u + b * self.v - off * self.n
        wiper = make_pose(R, np.zeros(3))
        wiper[:3, 3] = edge - R @ self.tool[:3, 3]
        self.sim.set_object_pose("wiper", wiper)
        self.judge(self.kb, self.sim)

    def sweep(self, start: tuple[float, float], end: tuple[float, float], steps: int = 40,
              **kw: float) -> None:
        for k in range(steps + 1):
            s = k / steps
            self.at(start[0] + s * (end[0] - start[0]), start[1] + s * (end[1] - start[1]), **kw)

    def put_back(self, pose: np.ndarray | None = None, release: bool = True) -> bool:
        if release:
            self.sim.release()
        self.sim.set_object_pose("wiper", self.home if pose is None else pose)
        return settled(self.judge, self.kb, self.sim)


@contextmanager
def wiping() -> Iterator[Wiping]:
    with world("wiping") as (kb, sim):
        yield Wiping(kb, sim)


def columns(w: Wiping, **kw: float) -> None:
    """Four swipes up and down the glass, side by side: the face (8 cm along the glass's
    width with the window at yaw 0) sweeps 32 cm of the 52 cm width over its whole height."""
    for i, a in enumerate((0.08, 0.16, 0.24, 0.32)):
        bottom, top = (a, 0.02), (a, 0.40)
        w.sweep(bottom, top, **kw) if i % 2 == 0 else w.sweep(top, bottom, **kw)


def test_the_face_on_the_glass_is_eight_by_three_centimetres() -> None:
    with wiping() as w:
        w.at(0.202, 0.202)  # off the cell boundaries
        covered = w.judge.grid.covered
        a_cells, b_cells = np.nonzero(covered)
        assert covered.sum() == 8 * 3  # 1 cm cells: 8 along the width, 3 up the height
        assert (a_cells.min(), a_cells.max(), b_cells.min(), b_cells.max()) == (16, 23, 19, 21)


def test_a_vertical_swipe_covers_the_hand_checked_area() -> None:
    with wiping() as w:
        w.sweep((0.102, 0.052), (0.102, 0.352))
        # the face's centre 10.2 cm in, from 5.2 to 35.2 cm up: a 6.2–14.2 cm × 3.7–36.7 cm
        # rectangle, cell centres 6.5 … 13.5 (8) × 4.5 … 36.5 (33) of 52 × 42 cells
        assert w.judge.details()["coverage"] == pytest.approx(round(8 * 33 / (52 * 42), 4))


def test_four_flat_swipes_in_contact_and_the_wiper_put_back_pass() -> None:
    with wiping() as w:
        columns(w)
        coverage = w.judge.grid.fraction
        assert coverage >= COVERAGE and coverage == pytest.approx(32 * 42 / (52 * 42), abs=0.02)
        assert w.put_back(), w.judge.details()


def test_two_strokes_along_the_edge_are_counted_but_cover_too_little() -> None:
    """What the stroke count accepted: back and forth across the glass, the face sliding along
    its own 8 cm side — two strokes of 32 cm, a 3 cm strip of the glass wiped (face centre
    from 10.2 to 42.2 cm: cell centres 6.5 … 45.5 cm, 40 of them, × 3 rows)."""
    with wiping() as w:
        w.sweep((0.102, 0.252), (0.422, 0.252))
        w.sweep((0.422, 0.252), (0.102, 0.252))
        details = w.judge.details()
        assert details["strokes"] == 2
        assert details["coverage"] == pytest.approx(40 * 3 / (52 * 42), abs=1e-4)
        assert not w.put_back()


def test_swipes_with_the_face_tilted_beyond_the_tolerance_wipe_nothing() -> None:
    with wiping() as w:
        columns(w, skew_deg=20.0)
        assert w.judge.grid.fraction == 0.0
        assert not w.put_back()
    with wiping() as w:  # within the tolerance they count
        columns(w, skew_deg=5.0)
        assert w.judge.grid.fraction >= COVERAGE


def test_swipes_off_the_glass_wipe_nothing() -> None:
    with wiping() as w:
        columns(w, off=0.03)  # 3 cm out: beyond the contact distance
        assert w.judge.grid.fraction == 0.0 and w.judge.details()["contact_steps"] == 0
        assert not w.put_back()
    with wiping() as w:  # in the glass's plane but beside the glass (on the frame and beyond)
        w.sweep((-0.10, 0.02), (-0.10, 0.40))
        assert w.judge.grid.fraction == 0.0 and w.judge.details()["flat_contact_steps"] == 0


def test_a_good_wipe_with_the_wiper_still_held_fails() -> None:
    with wiping() as w:
        columns(w)
        assert not w.put_back(release=False)


def test_a_good_wipe_with_the_wiper_left_standing_on_end_fails() -> None:
    with wiping() as w:
        columns(w)
        on_end = make_pose(rot_y(math.pi / 2)[:3, :3], w.home[:3, 3] + [0.0, 0.0, 0.11])
        assert not w.put_back(on_end)


def test_a_good_wipe_with_the_wiper_left_off_the_table_fails() -> None:
    with wiping() as w:
        columns(w)
        beside = w.home.copy()
        beside[:3, 3] += [0.0, 0.0, 0.20]  # above the table, not on it
        assert not w.put_back(beside)


def test_coverage_follows_a_turned_window() -> None:
    """The grid is the glass's own: with the window turned, the same swipes cover the same."""
    kb = KnowledgeBase.from_scene("wiping")
    window = kb.pose("window")
    turned = window.copy()
    turned[:3, :3] = rot_z(math.radians(35.0))[:3, :3] @ window[:3, :3]
    kb.set_pose("window", turned)
    with Executor(kb, mode="kinematic") as sim:
        w = Wiping(kb, sim)
        w.sweep((0.102, 0.052), (0.102, 0.352))
        assert w.judge.details()["coverage"] == pytest.approx(round(8 * 33 / (52 * 42), 4))


# ------------------------------------------------------------------------------ drawer
def drawer(fraction: float, held: bool = True, release: bool = True) -> tuple[bool, dict]:
    with world("drawer") as (kb, sim):
        judge = DrawerJudge(kb)
        if held:
            sim.bind("drawer")
            judge(kb, sim)
        sim.set_joint_value("drawer", fraction * judge.travel)
        if release:
            sim.release()
        return settled(judge, kb, sim), judge.details()


def test_a_drawer_pulled_past_the_stated_fraction_and_let_go_passes() -> None:
    ok, details = drawer(OPEN_FRACTION + 0.05)
    assert ok, details
    assert details["slide"] == pytest.approx((OPEN_FRACTION + 0.05) * details["travel"], abs=1e-3)


def test_a_drawer_pulled_short_of_the_stated_fraction_fails() -> None:
    assert not drawer(OPEN_FRACTION - 0.1)[0]


def test_a_drawer_still_held_fails() -> None:
    assert not drawer(1.0, release=False)[0]


def test_a_drawer_never_grasped_fails_even_when_open() -> None:
    assert not drawer(1.0, held=False)[0]
