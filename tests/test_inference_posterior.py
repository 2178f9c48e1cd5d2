"""The command-history posterior (issue 8): hand-computed updates, the two-cups and sponge
cases on real KBs and graphs, infeasible candidates at zero, priors from the ODB, properties."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
import rdflib
from hypothesis import example, given, settings
from hypothesis import strategies as st

from care_kb.errors import UserError
from care_kb.geometry import roi_distance_point
from care_kb.inference import (
    Belief,
    ForgettingPosterior,
    IntentionEngine,
    IntentionPosterior,
    Motion,
    PosteriorParams,
)
from care_kb.inference.motion import Roi
from care_kb.kb import KnowledgeBase
from care_kb.kb.holding import put_in_hand
from care_kb.symbolic import GroundAction, apply_effects

DT = 0.01
A = ("pick", ("a", "s", "m"))
B = ("pick", ("b", "s", "m"))


def pose_at(xyz: Any) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = xyz
    return T


def named(engine: IntentionEngine, text: str) -> GroundAction:
    return next(a for a in engine.graph.paths if str(a) == text)


# --------------------------------------------------------------- the filter, by hand
def test_two_candidates_hand_computed() -> None:
    post = ForgettingPosterior(PosteriorParams(beta=10.0, length=0.1, tau=1e12))
    # step 1: E_A = 10·0.01 = 0.1, E_B = 10·(−0.005) = −0.05 → p_A = 1/(1 + e^(−0.15))
    p = post.step([A, B], [0.01, -0.005], DT, moved=0.01)
    assert p[0] == pytest.approx(0.537430, abs=1e-6)
    assert p[1] == pytest.approx(0.462570, abs=1e-6)
    # step 2: λ = e^(−0.01/0.1) = 0.904837; E_A = 0.0904837, E_B = −0.0452419 + 0.1 = 0.0547581
    #         p_A = 1/(1 + e^(E_B − E_A)) = 1/(1 + e^(−0.0357256)) = 0.508930
    p = post.step([A, B], [0.0, 0.01], DT, moved=0.01)
    assert post.evidence[A] == pytest.approx(0.0904837, abs=1e-7)
    assert post.evidence[B] == pytest.approx(0.0547581, abs=1e-7)
    assert p[0] == pytest.approx(0.508930, abs=1e-6)
    # step 3: holding still forgets nothing (path forgetting; τ huge); a prior 3:1 for B
    #         p_A = e^0.0904837 / (e^0.0904837 + 3·e^0.0547581) = 1/(1 + 3·e^(−0.0357256))
    #             = 1/(1 + 2.894715) = 0.256758
    p = post.step([A, B], [0.0, 0.0], DT, moved=0.0, log_priors=[0.0, math.log(3.0)])
    assert p[0] == pytest.approx(0.256758, abs=1e-6)
    assert post.evidence[A] == pytest.approx(0.0904837, abs=1e-7)


def test_time_forgetting_and_infeasible_keys_decay_to_nothing() -> None:
    post = ForgettingPosterior(PosteriorParams(beta=100.0, length=0.1, tau=2.0))
    post.step([A, B], [0.01, 0.0], DT, moved=0.0)  # E_A = 1
    p = post.step([B], [0.0], 1.0, moved=0.0)  # A infeasible now: only B, p = 1
    assert p == [1.0]
    assert post.evidence[A] == pytest.approx(math.exp(-0.5))  # decayed by e^(−1 s / 2 s)
    for _ in range(100):
        post.step([B], [0.0], 1.0)
    assert A not in post.evidence  # pruned


def test_a_straight_reversal_flips_the_posterior_after_l_ln2_of_path() -> None:
    params = PosteriorParams(tau=1e12)  # the default β = 150 /m, L = 0.2 m
    assert (params.beta, params.length) == (150.0, 0.2)
    post = ForgettingPosterior(params)
    step = 0.001  # 1 mm a step, straight at A (away from B: progress −1 mm)
    for _ in range(4000):  # 4 m: the steady state E = ±β·step/(1 − λ), λ = e^(−step/L)
        post.step([A, B], [step, -step], DT, moved=step)
    lam = math.exp(-step / params.length)
    assert post.evidence[A] == pytest.approx(150.0 * step / (1.0 - lam), rel=1e-8)  # 30.075
    # reverse: E_A − E_B = 2E*·(2λ^n − 1) < 0 from λ^n < 1/2, n > ln 2 / (step/L) = 138.6
    flipped = next(n for n in range(1, 1000) if post.step([A, B], [-step, step], DT, moved=step)[0] < 0.5)
    assert flipped == 139  # 13.9 cm of path (6.9 cm at L = 0.1 m)


def test_parameters_are_checked() -> None:
    with pytest.raises(UserError, match="beta"):
        PosteriorParams(beta=0.0)
    with pytest.raises(UserError, match="length"):
        PosteriorParams(length=math.nan)
    with pytest.raises(ValueError, match="moved"):
        ForgettingPosterior().step([A], [0.0], DT, moved=-1.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.lists(st.sampled_from("abcdef"), min_size=0, max_size=6, unique=True),
                          st.lists(st.floats(-0.05, 0.05), min_size=6, max_size=6),
                          st.floats(0.0, 0.5), st.floats(0.0, 0.05)),
                min_size=1, max_size=30))
def test_probabilities_are_a_distribution_over_the_feasible(steps: list) -> None:
    post = ForgettingPosterior(PosteriorParams(beta=400.0, length=0.05, tau=5.0))
    for names, progress, dt, moved in steps:
        keys = [("pick", (n,)) for n in names]
        p = post.step(keys, progress[: len(keys)], dt, moved)
        assert len(p) == len(keys)
        if keys:
            assert all(v >= 0.0 and math.isfinite(v) for v in p)
            assert sum(p) == pytest.approx(1.0, abs=1e-9)


# ------------------------------------------------------------- geometry on real KBs
def stream(engine: IntentionEngine, post: IntentionPosterior, start: Any, goal: Any, *, speed: float = 0.08,
           noise: float = 0.0, seed: int = 0, steps: int = 300, grip: np.ndarray | None = None,
           held: str | None = None) -> list[tuple[list[Any], Belief]]:
    """Move the hand from ``start`` (a position, or a 4×4 frame) toward ``goal`` (a straight
    line, plus direction noise) and update the posterior every step; (candidates, belief) per
    step. ``grip``: the held object's pose in the hand frame."""
    rng = np.random.default_rng(seed)
    hand = np.array(start, dtype=float) if np.shape(start) == (4, 4) else pose_at(start)
    out = []
    for _ in range(steps):
        to = np.asarray(goal, dtype=float) - hand[:3, 3]
        if np.linalg.norm(to) < 0.01:
            break
        direction = to / np.linalg.norm(to) + noise * rng.standard_normal(3)
        commanded = hand.copy()
        commanded[:3, 3] += speed * DT * direction / np.linalg.norm(direction)
        held_pose = hand @ grip if grip is not None else None
        candidates = engine.candidates(ee=hand[:3, 3])
        belief = post.update(candidates, Motion(hand, commanded, held, held_pose), DT)
        out.append((candidates, belief))
        hand = commanded
    return out


def two_cups_symmetric() -> tuple[KnowledgeBase, IntentionEngine, IntentionPosterior]:
    kb = KnowledgeBase.from_scene("two_cups_symmetric")
    engine = IntentionEngine(kb)
    return kb, engine, engine.posterior()


def centre(kb: KnowledgeBase, name: str) -> np.ndarray:
    return kb.pose(name)[:3, 3] + [0.0, 0.0, 0.05]


def test_progress_is_the_distance_gained_toward_the_interaction_point() -> None:
    kb, engine, post = two_cups_symmetric()
    # pick's interaction point is the grasp (its last distance test): a bottle is symmetric about
    # z, so its side grasp (0.10 m from the axis, 0.10 m up) is a circle about (0.72, 0, 0.82)
    bottle = kb.pose("bottle")[:3, 3]  # (0.72, 0, 0.72)
    hand = pose_at(bottle + [-0.30, 0.0, 0.10])  # 0.20 m from the circle's nearest point
    commanded = pose_at(bottle + [-0.29, 0.0, 0.10])  # 1 cm straight at it
    motion = Motion(hand, commanded)
    pick_bottle = named(engine, "(pick bottle desk robot_arm)")
    assert post.model.progress(pick_bottle, motion) == pytest.approx(0.01, abs=1e-12)
    # a cup's grasp circle: radius 0.10 about (0.84, 0.18, 0.77); from (0.42, 0, 0.82) to (0.43, 0, 0.82)
    def to_circle(x: float) -> float:
        radial = math.hypot(0.84 - x, 0.18)
        return math.hypot(radial - 0.10, 0.82 - 0.77)

    pick_left = named(engine, "(pick cup_left desk robot_arm)")
    expected = to_circle(0.42) - to_circle(0.43)
    assert post.model.progress(pick_left, motion) == pytest.approx(expected, abs=1e-12)
    engine.close()


def test_a_stream_at_the_farther_cup_ends_with_it_on_top() -> None:
    kb, engine, post = two_cups_symmetric()
    start = (0.55, 0.12, 0.95)  # nearer cup_left than cup_right
    far = centre(kb, "cup_right")
    trace = stream(engine, post, start, far, noise=0.2, seed=3)
    first, last = trace[0], trace[-1]
    assert str(first[0][1].action) == "(pick cup_left desk robot_arm)"  # the nearer cup ranks first
    ranked = [str(c.action) for c in last[0]]
    assert ranked.index("(pick cup_right desk robot_arm)") < len(ranked)
    assert str(last[1].top) == "(pick cup_right desk robot_arm)"
    assert last[1].top_probability > 0.9
    # the closest-object rule still names the other cup a good part of the way
    closest_wrong = sum(str(c[0].action) != "(pick cup_right desk robot_arm)" for c, _ in trace)
    assert closest_wrong > len(trace) // 4
    engine.close()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_stream_at_the_nearer_cup_is_never_overtaken_by_the_farther(seed: int) -> None:
    kb, engine, post = two_cups_symmetric()
    trace = stream(engine, post, (0.55, 0.12, 0.95), centre(kb, "cup_left"), noise=0.2, seed=seed)
    assert len(trace) > 50
    for _, belief in trace:
        near = belief.probability(named(engine, "(pick cup_left desk robot_arm)"))
        far = belief.probability(named(engine, "(pick cup_right desk robot_arm)"))
        assert far <= near
    assert str(trace[-1][1].top) == "(pick cup_left desk robot_arm)"
    engine.close()


Held = tuple[KnowledgeBase, IntentionEngine, IntentionPosterior, np.ndarray, np.ndarray]


def holding_bottle(scene: str) -> Held:
    """A world with the bottle in hand 15 cm above its spot; (kb, engine, posterior, hand, grip)."""
    kb = KnowledgeBase.from_scene(scene)
    bottle = kb.pose("bottle")
    bottle[2, 3] += 0.15
    put_in_hand(kb, "bottle", bottle)
    grasp = kb.grasps("bottle")[0].frame
    hand = bottle @ grasp
    engine = IntentionEngine(kb)
    return kb, engine, engine.posterior(), hand, np.linalg.inv(grasp)


def test_the_full_cup_keeps_probability_zero_whatever_the_commands() -> None:
    kb, engine, post, hand, grip = holding_bottle("two_cups")
    full = named(engine, "(pour bottle cup_full juice robot_arm)")
    into_full = named(engine, "(pour bottle cup_full water robot_arm)")
    # not even grounded: a cereal bowl takes no water (a static precondition)
    bowl = GroundAction("pour", ("bottle", "cereal_bowl", "water", "robot_arm"))
    over_full = kb.pose("cup_full")[:3, 3] + [0.0, 0.0, 0.35]
    trace = stream(engine, post, hand, over_full, grip=grip, held="bottle", noise=0.3, seed=5)
    assert len(trace) > 50
    for candidates, belief in trace:
        assert {str(c.action) for c in candidates} >= {"(pour bottle cup_empty water robot_arm)"}
        for infeasible in (full, into_full, bowl):
            assert belief.probability(infeasible) == 0.0
        assert sum(belief.probabilities) == pytest.approx(1.0)
    # the same commands, with the juice gone: now that cup is a candidate and wins
    kb.update("DELETE DATA { world:cup_full care:filled world:juice ; care:empty false } ; "
              "INSERT DATA { world:cup_full care:empty true }")
    trace = stream(engine, post, hand, over_full, grip=grip, held="bottle", noise=0.3, seed=5)
    assert str(trace[-1][1].top) == str(into_full)
    engine.close()


def test_carrying_over_the_desk_toward_a_cup_is_not_taken_for_place() -> None:
    kb, engine, post, hand, grip = holding_bottle("two_cups_symmetric")
    goal = kb.pose("cup_left")[:3, 3] + [0.0, 0.0, 0.25]  # where a person aims to pour
    trace = stream(engine, post, hand, goal, grip=grip, held="bottle")
    closest = [str(c[0].action) for c, _ in trace]
    assert closest[0] == "(place bottle desk robot_arm)"  # the desk is nearest all along
    assert str(trace[-1][1].top) == "(pour bottle cup_left water robot_arm)"
    engine.close()


# ---------------------------------------------------------------------- sponge over a table
def sponge() -> Held:
    kb = KnowledgeBase.from_scene("sponge_table")
    grasp = kb.grasps("sponge")[0].frame
    engine = IntentionEngine(kb)
    return kb, engine, engine.posterior(), kb.pose("sponge") @ grasp, np.linalg.inv(grasp)


def test_sponge_moving_along_the_table_means_wiping_and_straight_down_means_placing() -> None:
    _kb, engine, post, hand, grip = sponge()
    place, wipe = (named(engine, f"({a} sponge table robot_arm)") for a in ("place", "wipe"))
    top = 0.72
    # from 14 cm above, straight down to 2.5 cm above the table: place
    trace = stream(engine, post, hand, hand[:3, 3] - [0.0, 0.0, 0.125], grip=grip, held="sponge")
    far_up = trace[20][1]  # 12 cm above the table: above wiping's sweep band (10 cm), in its fade
    assert 0.5 < far_up.probability(place) < trace[-1][1].probability(place)  # already leaning to place
    assert trace[-1][1].probability(place) > 0.9
    # then along the table, 2 cm above it: wipe
    low = hand.copy()
    low[2, 3] = top + 0.02 + float(np.linalg.inv(grip)[2, 3])
    trace = stream(engine, post, low, low[:3, 3] + [0.0, 0.25, 0.0], grip=grip, held="sponge")
    assert trace[-1][1].probability(wipe) > 0.9
    engine.close()


def stroke(post: IntentionPosterior, at: np.ndarray, grip: np.ndarray, step: Any, n: int = 10) -> None:
    """Give the model a stroke so far: ``n`` commanded steps of ``step`` (m) from ``at``."""
    for _ in range(n):
        commanded = at.copy()
        commanded[:3, 3] += step
        post.model.advance(Motion(at, commanded, "sponge", at @ grip))


def test_pressing_into_the_surface_while_sweeping_counts_for_wiping() -> None:
    _kb, engine, post, hand, grip = sponge()
    wipe = named(engine, "(wipe sponge table robot_arm)")
    on = hand.copy()
    on[2, 3] -= 0.14  # the sponge's bottom on the table top
    stroke(post, on, grip, [0.0, 0.001, 0.0])  # a stroke along y so far
    commanded = on.copy()
    commanded[:3, 3] += [0.0, 0.008, -0.004]  # along and into the table
    motion = Motion(on, commanded, "sponge", on @ grip)
    assert post.model.progress(wipe, motion) == pytest.approx(0.008, abs=1e-9)
    place = named(engine, "(place sponge table robot_arm)")
    # putting down counts the 4 mm pressed on into the table (the floor stops the distance,
    # not the descent): wipe 8 mm ahead of place 4 mm
    assert post.model.progress(place, motion) == pytest.approx(0.004, abs=1e-9)
    commanded[:3, 3] = on[:3, 3] + [0.0, 0.008, 0.004]  # along and up: 4 mm against
    motion = Motion(on, commanded, "sponge", on @ grip)
    assert post.model.progress(wipe, motion) == pytest.approx(0.004, abs=1e-9)
    engine.close()


def test_pressing_down_with_jitter_counts_for_putting_down() -> None:
    # On the table, a person who pushes down to put the sponge down jitters sideways: 8 mm down,
    # 2 and 1 mm across. Putting down counts the 8 mm; wiping only the sideways motion along the
    # stroke so far: none without one, the 1 mm along y after a stroke along y (not √5 mm).
    _kb, engine, post, hand, grip = sponge()
    wipe, place = (named(engine, f"({a} sponge table robot_arm)") for a in ("wipe", "place"))
    on = hand.copy()
    on[2, 3] -= 0.14  # the sponge's bottom on the table top
    commanded = on.copy()
    commanded[:3, 3] += [0.002, 0.001, -0.008]
    motion = Motion(on, commanded, "sponge", on @ grip)
    assert post.model.progress(wipe, motion) == 0.0
    stroke(post, on, grip, [0.0, 0.001, 0.0])
    assert post.model.progress(wipe, motion) == pytest.approx(0.001, abs=1e-9)
    assert post.model.progress(place, motion) == pytest.approx(0.008, abs=1e-9)
    # pressed in 8 mm, lifting 3 mm is 3 mm back up, away from putting it down
    pressed = on.copy()
    pressed[2, 3] -= 0.008
    up = pressed.copy()
    up[2, 3] += 0.003
    lifted = post.model.progress(place, Motion(pressed, up, "sponge", pressed @ grip))
    assert lifted == pytest.approx(-0.003, abs=1e-9)
    engine.close()


def test_above_the_sweep_band_the_sweep_fades_into_the_approach() -> None:
    _kb, engine, post, hand, grip = sponge()
    wipe, place = (named(engine, f"({a} sponge table robot_arm)") for a in ("wipe", "place"))
    on = hand.copy()
    on[2, 3] -= 0.14  # the sponge's bottom (wiping's toolframe) on the table top
    stroke(post, on, grip, [0.0, 0.001, 0.0])

    def progresses(height: float) -> tuple[float, float]:
        at = on.copy()
        at[2, 3] += height
        commanded = at.copy()
        commanded[:3, 3] += [0.0, 0.008, -0.004]  # 8 mm along, 4 mm down
        motion = Motion(at, commanded, "sponge", at @ grip)
        return post.model.progress(wipe, motion), post.model.progress(place, motion)

    # band B = 0.10 m; at 15 cm w = (0.20 − 0.15)/0.10 = 0.5: wipe = 0.5·0.004 (approach: the
    # descent) + 0.5·0.008 (sweep: along, pressing free) = 0.006; place counts the descent only
    w, p = progresses(0.15)
    assert w == pytest.approx(0.006, abs=1e-9) and p == pytest.approx(0.004, abs=1e-9)
    w, _ = progresses(0.18)  # w = 0.2: 0.8·0.004 + 0.2·0.008 = 0.0048
    assert w == pytest.approx(0.0048, abs=1e-9)
    w, p = progresses(0.25)  # above the fade (0.20): the approach alone, as place
    assert w == pytest.approx(0.004, abs=1e-9) and w == pytest.approx(p, abs=1e-12)
    w, _ = progresses(0.09)  # inside the band: the sweep alone
    assert w == pytest.approx(0.008, abs=1e-9)
    engine.close()


def test_a_sweep_counts_the_motion_along_the_stroke_so_far() -> None:
    _kb, engine, post, hand, grip = sponge()
    wipe = named(engine, "(wipe sponge table robot_arm)")
    on = hand.copy()
    on[2, 3] -= 0.14 - 0.02  # 2 cm above the table: inside the sweep band

    def progress(step: Any) -> float:
        commanded = on.copy()
        commanded[:3, 3] += step
        return post.model.progress(wipe, Motion(on, commanded, "sponge", on @ grip))

    stroke(post, on, grip, [0.0, 0.001, 0.0])  # stroking along +y
    assert progress([0.0, 0.008, 0.0]) == pytest.approx(0.008, abs=1e-12)  # on along it
    assert progress([0.008, 0.0, 0.0]) == pytest.approx(0.0, abs=1e-12)  # across it: no stroke
    assert progress([0.0, -0.008, 0.0]) == pytest.approx(-0.008, abs=1e-12)  # back against it
    # along the diagonal: cos 45° of it; a new stroke along +x takes over within a few cm
    assert progress([0.004, 0.004, 0.0]) == pytest.approx(0.004, abs=1e-12)
    stroke(post, on, grip, [0.001, 0.0, 0.0], n=60)  # 6 cm along +x: the y stroke forgotten
    assert progress([0.008, 0.0, 0.0]) == pytest.approx(0.008, rel=1e-3)
    # the stroke's own memory: 1 cm along +y from rest is 1 cm forgetting 2 cm per metre
    post.model.reset()
    stroke(post, on, grip, [0.0, 0.001, 0.0])
    keep = math.exp(-0.001 / 0.02)
    assert post.model.stroke[1] == pytest.approx(0.001 * sum(keep ** i for i in range(10)), abs=1e-15)


def test_beside_the_roi_a_sweep_is_no_wipe_only_an_approach() -> None:
    # The sponge 5 cm beyond the table's edge, 2 cm above its top, stroking along the edge:
    # over the table that is 8 mm of wiping; beside it, the distance to the table top does not
    # change (0), and 8 mm toward the edge is the distance gained, √(5² + 2²) − √(4.2² + 2²) cm.
    kb, engine, post, hand, grip = sponge()
    wipe = named(engine, "(wipe sponge table robot_arm)")
    roi = kb.pose("table") @ np.vstack([np.asarray(kb.roi("table")).T, np.ones(3)])
    p1, p2, p3 = (roi[:3, i] for i in range(3))
    u, v = (p2 - p1) / np.linalg.norm(p2 - p1), (p3 - p1) / np.linalg.norm(p3 - p1)
    tool = np.linalg.inv(grip)  # the sponge's frame (its toolframe's origin) in the hand frame

    def progress(at_tool: np.ndarray, step: np.ndarray) -> float:
        at = hand.copy()
        at[:3, 3] = at_tool - at[:3, :3] @ tool[:3, 3]
        post.model.reset()
        stroke(post, at, grip, 0.001 * v)
        commanded = at.copy()
        commanded[:3, 3] += step
        return post.model.progress(wipe, Motion(at, commanded, "sponge", at @ grip))

    middle = p1 + 0.5 * (p2 - p1) + 0.5 * (p3 - p1) + [0.0, 0.0, 0.02]
    assert progress(middle, 0.008 * v) == pytest.approx(0.008, abs=1e-9)
    beside = p1 - 0.05 * u + 0.4 * (p3 - p1) + [0.0, 0.0, 0.02]
    assert progress(beside, 0.008 * v) == pytest.approx(0.0, abs=1e-9)
    assert progress(beside, 0.008 * u) == pytest.approx(math.hypot(0.05, 0.02) - math.hypot(0.042, 0.02),
                                                       abs=1e-9)
    engine.close()


def test_a_hand_trembling_at_the_table_is_not_taken_for_wiping() -> None:
    # Straight down onto the table, then held there with a tremor (zero-mean steps in every
    # direction, 0.5 mm each): a tremor strokes nowhere, so it is no evidence for wiping.
    _kb, engine, post, hand, grip = sponge()
    place = named(engine, "(place sponge table robot_arm)")
    trace = stream(engine, post, hand, hand[:3, 3] - [0.0, 0.0, 0.13], grip=grip, held="sponge")
    assert trace[-1][1].probability(place) > 0.9
    at = hand.copy()
    at[:3, 3] = hand[:3, 3] - [0.0, 0.0, 0.13]
    rng = np.random.default_rng(3)
    for _ in range(600):
        commanded = at.copy()
        commanded[:3, 3] += 0.0005 * rng.standard_normal(3) / math.sqrt(3)
        belief = post.update(engine.candidates(ee=at[:3, 3]), Motion(at, commanded, "sponge", at @ grip), DT)
    assert belief.probability(place) > 0.5
    engine.close()


# ---------------------------------------------------------------------------------- priors
def test_priors_come_from_the_focus_nearest_first() -> None:
    kb = KnowledgeBase.from_scene("two_cups_symmetric")
    kb.update("INSERT DATA { care:Cup care:intentionPrior 2.0 . world:cup_left care:intentionPrior 6.0 }")
    engine = IntentionEngine(kb)
    post = engine.posterior(PosteriorParams(proximity=0.0))
    belief = post.update(engine.candidates(ee=[0.5, 0.0, 0.95]), None, DT)
    p = {str(a): v for a, v in belief.items()}
    # bottle 1 (Bottle: default), cup_right 2 (class), cup_left 6 (instance) → 1/9, 2/9, 6/9
    assert p["(pick bottle desk robot_arm)"] == pytest.approx(1 / 9)
    assert p["(pick cup_right desk robot_arm)"] == pytest.approx(2 / 9)
    assert p["(pick cup_left desk robot_arm)"] == pytest.approx(6 / 9)
    engine.close()
    with pytest.raises(UserError):
        kb.update("INSERT DATA { world:cup_right care:intentionPrior 0 }")


def test_the_proximity_prior_is_the_closest_object_rule_softened() -> None:
    _kb, engine, _ = two_cups_symmetric()
    post = engine.posterior(PosteriorParams(proximity=5.0))
    candidates = engine.candidates(ee=[0.5, 0.05, 0.95])
    belief = post.update(candidates, None, DT)
    # p ∝ exp(−5·d): hand-computed from the ranking's distances
    weights = [math.exp(-5.0 * c.distance) for c in candidates]
    for c, w in zip(candidates, weights, strict=True):
        assert belief.probability(c.action) == pytest.approx(w / sum(weights))
    near, far = candidates[0], candidates[-1]
    assert math.log(belief.probability(near.action) / belief.probability(far.action)) == pytest.approx(
        5.0 * (far.distance - near.distance))


def test_no_evidence_keeps_the_closest_first() -> None:
    _kb, engine, post = two_cups_symmetric()
    candidates = engine.candidates(ee=[0.5, 0.05, 0.95])
    belief = post.update(candidates, None, DT)
    assert belief.actions == tuple(c.action for c in candidates)


# ------------------------------------------------------------------------------ hot path
def test_updates_run_no_sparql_and_follow_the_kb(monkeypatch: pytest.MonkeyPatch) -> None:
    kb, engine, post = two_cups_symmetric()
    calls = {"n": 0}
    real = rdflib.Graph.query

    def counting(self: rdflib.Graph, *args: Any, **kwargs: Any) -> Any:
        calls["n"] += 1
        return real(self, *args, **kwargs)

    stream(engine, post, (0.55, 0.0, 0.95), centre(kb, "bottle"), steps=3)  # warm: priors, frames
    monkeypatch.setattr(rdflib.Graph, "query", counting)
    stream(engine, post, (0.55, 0.0, 0.95), centre(kb, "bottle"), steps=50)
    assert calls["n"] == 0
    monkeypatch.undo()
    apply_effects(kb, named(engine, "(pick bottle desk robot_arm)"))
    candidates = engine.candidates(ee=[0.6, 0.0, 1.0])
    belief = post.update(candidates, None, DT)
    assert {str(a) for a in belief.actions} == {str(c.action) for c in candidates}
    assert all(a.name in ("place", "pour") for a in belief.actions)
    engine.close()


# ----------------------------------------------------------------------------- properties
vec = st.tuples(*(st.floats(-1.0, 1.0) for _ in range(3)))


@settings(max_examples=80, deadline=None)
@given(vec, vec)
def test_roi_projection_agrees_with_the_geometry_module(q: tuple, offset: tuple) -> None:
    roi = np.array([[0.3, -0.6, 0.72], [1.0, -0.6, 0.72], [0.3, 0.6, 0.72]]) + np.asarray(offset) * 0.1
    fast = Roi.of(roi)
    assert fast is not None
    assert np.allclose(fast.point(q), roi_distance_point(roi, np.asarray(q)), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(vec, vec, st.sampled_from(["two_cups_symmetric", "sponge_table"]))
@example((-1.0, 0.0, -0.75), (-1.0, 0.0, -1.0), "sponge_table")  # below the table, beside it
def test_progress_never_exceeds_the_distance_moved(start: tuple, step: tuple, scene: str) -> None:
    kb = KNOWN[scene]
    engine, post = kb
    hand = pose_at(np.array([0.6, 0.0, 0.9]) + 0.3 * np.asarray(start))
    commanded = hand.copy()
    commanded[:3, 3] += 0.01 * np.asarray(step)
    moved = float(np.linalg.norm(commanded[:3, 3] - hand[:3, 3]))
    held = engine.live.holding()
    held_pose = hand @ np.linalg.inv(engine.kb.grasps(held)[0].frame) if held else None
    motion = Motion(hand, commanded, held, held_pose)
    for c in engine.candidates(ee=hand[:3, 3]):
        assert abs(post.model.progress(c.action, motion)) <= moved + 1e-12


def _engines() -> dict[str, tuple[IntentionEngine, IntentionPosterior]]:
    out = {}
    for scene in ("two_cups_symmetric", "sponge_table"):
        engine = IntentionEngine(KnowledgeBase.from_scene(scene), subscribe=False)
        out[scene] = (engine, engine.posterior())
    return out


KNOWN = _engines()


@settings(max_examples=60, deadline=None)
@given(vec, vec, vec, st.floats(-1.0, 1.0))
def test_motion_carries_held_points_rigidly(p: tuple, axis: tuple, shift: tuple, angle: float) -> None:
    from care_kb.geometry import rodrigues

    hand = pose_at([0.6, 0.1, 0.9])
    hand[:3, :3] = rodrigues([0.3, -0.2, 0.9], 0.7)
    commanded = hand.copy()
    commanded[:3, 3] += 0.01 * np.asarray(shift)
    if np.linalg.norm(axis) > 1e-3:
        commanded[:3, :3] = rodrigues(axis, 0.05 * angle) @ hand[:3, :3]
    expected = (commanded @ np.linalg.inv(hand) @ np.append(p, 1.0))[:3]
    assert np.allclose(Motion(hand, commanded).carry(p), expected, atol=1e-12)
