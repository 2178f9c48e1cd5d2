"""The put-down's preference for spots from which the next action stays reachable
(``care_kb.activity.spot_reach``, the place activity's ``prefer_reachable_spot``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_activity_support import SIDE_GRASP, along, drive, holding, pouring_kb, runner_for

from care_kb.activity.spot_reach import MARGIN, Ring, ring_for, spot_bias, spot_frames_of
from care_kb.geometry import make_pose, rot_z, translation
from care_kb.robot import Kinematics, load_robot

RING = Ring(0.66, 1.00)  # band 0.675 .. 0.985 with MARGIN 0.015
BASE = (0.0, 0.0)


# ------------------------------------------------------------ the bias, by hand
def test_margin_is_the_one_these_hand_checked_cases_assume():
    assert MARGIN == 0.015
    assert RING.band() == pytest.approx((0.675, 0.985))


def test_a_spot_past_the_outer_edge_is_shifted_inward_by_half_the_commanded_motion():
    here = np.array([1.02, 0.0, 0.75])
    there = here + [0.0, 0.0, -0.01]  # straight down, 1 cm
    assert spot_bias(RING, BASE, here, there) == pytest.approx([-0.005, 0.0])


def test_a_spot_inside_the_inner_edge_is_shifted_outward_along_its_bearing():
    here = np.array([0.40, 0.30, 0.75])  # r = 0.50, bearing atan2(0.3, 0.4)
    there = here + [0.0, 0.0, -0.004]
    shift = spot_bias(RING, BASE, here, there)
    assert shift == pytest.approx(0.002 * np.array([0.8, 0.6]))


def test_the_shift_stops_at_the_band():
    here = np.array([0.99, 0.0, 0.75])  # 5 mm past the band's outer edge 0.985
    there = here + [0.0, 0.0, -0.04]  # half of 4 cm would be 2 cm: only 5 mm are needed
    assert spot_bias(RING, BASE, here, there) == pytest.approx([-0.005, 0.0])


def test_a_preferred_spot_is_unchanged():
    here = np.array([0.80, 0.10, 0.75])
    assert spot_bias(RING, BASE, here, here + [0.01, 0.0, -0.01]) == pytest.approx([0.0, 0.0])


def test_no_shift_while_the_person_heads_further_out_nor_without_a_ring_or_a_command():
    here = np.array([1.02, 0.0, 0.75])
    assert spot_bias(RING, BASE, here, here + [0.01, 0.0, -0.01]) == pytest.approx([0.0, 0.0])
    assert spot_bias(None, BASE, here, here + [0.0, 0.0, -0.01]) == pytest.approx([0.0, 0.0])
    assert spot_bias(RING, BASE, here, here) == pytest.approx([0.0, 0.0])


@given(st.floats(0.2, 1.3), st.floats(-math.pi, math.pi),
       st.tuples(*(st.floats(-0.02, 0.02) for _ in range(3))))
def test_the_bias_never_opposes_the_command_and_never_overshoots_the_band(r, bearing, step):
    here = np.array([r * math.cos(bearing), r * math.sin(bearing), 0.75])
    there = here + np.array(step)
    shift = spot_bias(RING, BASE, here, there)
    d = np.array(step)
    assert float(shift @ d[:2]) >= -1e-9 * float(np.linalg.norm(shift))  # never against the command
    assert float(np.linalg.norm(shift)) <= 0.5 * float(np.linalg.norm(d)) + 1e-12
    lo, hi = RING.band()
    r0 = float(np.hypot(*there[:2]))
    r1 = float(np.hypot(*(there[:2] + shift)))
    if r0 > 1e-6:
        assert min(r0, lo) - 1e-9 <= r1 <= max(r0, hi) + 1e-9  # toward the band, never past it


# ------------------------------------------------------------ the ring, with the real IK
def _grasp_reachable(kin: Kinematics, r: float) -> bool:
    """The bottle's side grasp (hand between the base and the bottle) at radius ``r`` on +x,
    on the test world's desk (0.72 m), and 10 cm above: the solver's own restarts."""
    grasp = translation([r, 0.0, 0.72]) @ SIDE_GRASP
    lift = grasp.copy()
    lift[2, 3] += 0.10
    return all(kin.ik(T, time_budget=0.5).success for T in (grasp, lift))


def test_the_bottles_ring_is_where_its_grasp_and_lift_are_reachable():
    kb = pouring_kb()
    base = kb.pose("robot_arm")
    ring = ring_for(spot_frames_of(kb, "bottle"), "Bottle", base, 0.72, 0.0)
    assert ring is not None and 0.5 < ring.inner < ring.outer < 1.2
    kin = Kinematics(load_robot(base_pose=base), seed=3)
    assert _grasp_reachable(kin, ring.inner + 0.01) and _grasp_reachable(kin, ring.outer - 0.01)
    assert not _grasp_reachable(kin, ring.outer + 0.02)


def test_the_bowls_ring_asks_for_the_pour_into_it():
    kb = pouring_kb()
    frames = spot_frames_of(kb, "bowl")
    assert frames.pour is not None  # a bottle is in the world, the bowl has pouring frames
    base = kb.pose("robot_arm")
    ring = ring_for(frames, "Bowl", base, 0.72, 0.0)
    no_pour = ring_for(frames.__class__(frames.grasps, frames.symmetric, None), "Bowl", base, 0.72, 0.0)
    assert ring is not None and no_pour is not None
    # the pour is a requirement beside the grasp: the ring can only shrink, and here it does
    # (a bottle tilted over a bowl near the base needs the arm folded past its reach)
    assert no_pour.inner < ring.inner and ring.outer <= no_pour.outer


# ------------------------------------------------------------ in the place activity
BEARING = math.radians(30.0)  # a spot 1.05 m out at 30° is still on the desk (x ≤ 1.0, y ≤ 0.6)


def _put_down(r: float, steps: int = 40) -> np.ndarray:
    """Where the bottle, held 7 cm above the desk at radius ``r`` (bearing :data:`BEARING`),
    is let go after a straight-down command of 2 mm a step."""
    kb = pouring_kb()
    spot = [r * math.cos(BEARING), r * math.sin(BEARING), 0.79]
    view = holding(kb, "bottle", make_pose(rot_z(BEARING), spot), SIDE_GRASP)
    runner, _ = runner_for(kb, "place", ("bottle", "desk", "robot_arm"), view)
    results = drive(runner, view, along([0, 0, -1], 0.002), steps)
    assert results[-1].done and view.held() is None
    return view.pose("bottle")[:3, 3]


def _polar(p: np.ndarray) -> tuple[float, float]:
    return float(np.hypot(p[0], p[1])), math.atan2(p[1], p[0])


def test_a_put_down_at_the_edge_of_reach_is_shifted_inward_and_a_reachable_one_is_not():
    kb = pouring_kb()
    ring = ring_for(spot_frames_of(kb, "bottle"), "Bottle", kb.pose("robot_arm"), 0.72, 0.0)
    assert ring is not None
    # 1 cm past the edge: 34 steps of 2 mm down before it rests, up to 34 mm inward — the
    # 25 mm to the band's edge are taken, along its bearing, and no more
    r, bearing = _polar(_put_down(ring.outer + 0.01))
    assert bearing == pytest.approx(BEARING, abs=1e-9)
    assert r == pytest.approx(ring.band()[1], abs=1e-6)
    inside = 0.5 * (ring.inner + ring.outer)
    r, bearing = _polar(_put_down(inside))
    assert (r, bearing) == pytest.approx((inside, BEARING), abs=1e-9)


# ------------------------------------------------------------ searched before the loop
def test_the_rings_are_searched_at_start_up_and_not_on_the_put_downs_steps(monkeypatch):
    """The search (~24 ms of IK a ring) would stall the put-down's first control step."""
    from care_kb import Session
    from care_kb.activity import spot_reach

    searched: list[str] = []
    real = spot_reach.search_ring

    def counted(frames, base, z, heading, reachable):
        searched.append(f"z={z} pour={frames.pour is not None}")
        return real(frames, base, z, heading, reachable)

    monkeypatch.setattr(spot_reach, "_RINGS", {})
    monkeypatch.setattr(spot_reach, "search_ring", counted)
    with Session.from_scene("pouring", mode="shared"):
        # the bottle and the bowl, each on the desk (0.72 m): the bowl's asks for the pour
        assert sorted(searched) == ["z=0.72 pour=False", "z=0.72 pour=True"]
    with Session.from_scene("pouring", mode="direct"):
        pass  # direct mode runs no activity: nothing to prepare
    assert len(searched) == 2

    kb = pouring_kb()
    r = 0.9
    spot = [r * math.cos(BEARING), r * math.sin(BEARING), 0.79]
    view = holding(kb, "bottle", make_pose(rot_z(BEARING), spot), SIDE_GRASP)
    runner, _ = runner_for(kb, "place", ("bottle", "desk", "robot_arm"), view)
    searched.clear()
    spot_reach._RINGS.clear()
    runner.prepare()
    assert searched == ["z=0.72 pour=False"]
    results = drive(runner, view, along([0, 0, -1], 0.002), 40)
    assert results[-1].done and searched == ["z=0.72 pour=False"]  # every step found it ready


# ------------------------------------------------------------ the likely plan decides
MILK_INTO_BOWL = ("pour", ("milk_bottle", "bowl", "milk", "robot_arm"))
BOWL_AGAIN = ("pick", ("bowl", "desk", "robot_arm"))


def _bowl_put_down(r: float, next_use: tuple[str, tuple[str, ...]] | None, steps: int = 40) -> float:
    """Where (radius) the bowl of the cereal scene, held 7 cm above the desk at radius ``r``
    straight out from the base, is let go after a straight-down command of 2 mm a step, with
    ``next_use`` the likely plan's next action on it (the session sets ``ctx.next_use``)."""
    from care_kb.kb import KnowledgeBase

    kb = KnowledgeBase.from_scene("cereal")
    view = holding(kb, "bowl", translation([r, 0.0, 0.79]), kb.grasps("bowl")[0].frame)
    runner, ctx = runner_for(kb, "place", ("bowl", "desk", "robot_arm"), view)
    if next_use is not None:
        ctx.next_use = {"bowl": next_use}
    results = drive(runner, view, along([0, 0, -1], 0.002), steps)
    assert results[-1].done and view.held() is None
    p = view.pose("bowl")[:3, 3]
    return float(np.hypot(p[0], p[1]))


def test_the_plans_next_action_on_the_bowl_decides_its_ring() -> None:
    from care_kb.kb import KnowledgeBase

    kb = KnowledgeBase.from_scene("cereal")
    base = kb.pose("robot_arm")
    rings = {use: ring_for(spot_frames_of(kb, "bowl", use), "Bowl", base, 0.72, 0.0)
             for use in (None, BOWL_AGAIN, MILK_INTO_BOWL)}
    again, pour, both = rings[BOWL_AGAIN], rings[MILK_INTO_BOWL], rings[None]
    assert again is not None and pour is not None and both is not None
    assert not spot_frames_of(kb, "bowl", MILK_INTO_BOWL).regrasp  # the pour alone
    # no plan: a spot must serve the grasp and a pour; either alone asks less (the ring is wider)
    assert again.inner <= both.inner and pour.outer > both.outer
    # the milk bottle tilted over the bowl reaches further out than the bowl's own rim grasp
    assert pour.outer > again.outer + 0.03


def test_a_spot_past_the_regrasp_ring_is_kept_when_the_plan_pours_into_it_next() -> None:
    from care_kb.kb import KnowledgeBase

    kb = KnowledgeBase.from_scene("cereal")
    base = kb.pose("robot_arm")
    again = ring_for(spot_frames_of(kb, "bowl", BOWL_AGAIN), "Bowl", base, 0.72, 0.0)
    pour = ring_for(spot_frames_of(kb, "bowl", MILK_INTO_BOWL), "Bowl", base, 0.72, 0.0)
    assert again is not None and pour is not None
    r = again.outer + 0.01  # past the re-grasp's band, inside the pour's
    assert pour.band()[0] < r < pour.band()[1]
    # taken again next: drawn in to the band's edge (25 mm, of up to 34 mm the command allows)
    assert _bowl_put_down(r, BOWL_AGAIN) == pytest.approx(again.band()[1], abs=1e-6)
    # poured into next: left where the person puts it
    assert _bowl_put_down(r, MILK_INTO_BOWL) == pytest.approx(r, abs=1e-9)
