"""The posterior's arrival term (issue 15): a hand held at the goal it reached, the person's
command creeping a few millimetres' correction sideways, stays that goal's; a push at full
speed toward another still takes it there. Hand-checked filter steps, the case traced in
the inference study (dev trial 5000, two_cups_symmetric, pick bottle) on the real KB, and
properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.errors import UserError
from care_kb.inference import ForgettingPosterior, IntentionEngine, Motion, PosteriorParams
from care_kb.kb import KnowledgeBase

DT = 0.01
A = ("pick", ("a", "s", "m"))
B = ("pick", ("b", "s", "m"))
BOTTLE, LEFT = "(pick bottle desk robot_arm)", "(pick cup_left desk robot_arm)"


def pose_at(xyz: list[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = xyz
    return T


# ------------------------------------------------------------------------ the filter, by hand
def test_arrival_evidence_adds_up_to_the_cap_of_a_straight_approach() -> None:
    post = ForgettingPosterior(PosteriorParams(beta=10.0, length=0.1, tau=1e12))  # cap β·L = 1 nat
    for _ in range(3):
        p = post.step([A, B], [0.0, 0.0], DT, 0.0, None, [0.4, 0.0])
    assert post.arrived[A] == pytest.approx(1.0)  # 0.4 + 0.4 + 0.2: capped at 1
    assert A not in post.evidence  # the commands' own progress stays apart (nothing here)
    assert p[0] == pytest.approx(math.e / (math.e + 1.0))
    post.step([A, B], [0.15, 0.0], DT, 0.0, None, [0.4, 0.0])  # progress may pass the cap …
    assert post.evidence[A] == pytest.approx(1.5)  # … (1.5 nats), the arrival then adds nothing
    assert post.arrived[A] == pytest.approx(1.0)


def test_no_arrival_is_the_old_filter() -> None:
    old, new = ForgettingPosterior(), ForgettingPosterior()
    for progress in ([0.001, -0.0005], [0.0008, 0.0002], [-0.001, 0.0009]):
        none = new.step([A, B], progress, DT, 0.001, None, [0.0, 0.0])
        assert old.step([A, B], progress, DT, 0.001) == none


def test_parameters_are_checked() -> None:
    with pytest.raises(UserError, match="cruise"):
        PosteriorParams(cruise=-0.01)
    with pytest.raises(UserError, match="arrival"):
        PosteriorParams(arrival=0.0)
    PosteriorParams(cruise=0.0)  # 0: the term is off


# --------------------------------------------------------------------------- on the real KB
def _approach_then_creep(params: PosteriorParams | None, push: np.ndarray | None = None
                         ) -> list[dict[str, float]]:
    """The traced trial: straight down onto the bottle's side (the hand ends 2 cm above its grasp,
    where a person sees the bottle's middle, 6 mm to the side), then held there by the grasp's
    fixture while the command creeps 1 cm/s sideways toward the aim (or, with ``push``, goes at
    8 cm/s that way); the posterior per step of the held part."""
    kb = KnowledgeBase.from_scene("two_cups_symmetric")
    engine = IntentionEngine(kb)
    post = engine.posterior(params)
    hand = pose_at([0.62, -0.006, 1.0])
    while hand[2, 3] > 0.84:
        commanded = hand.copy()
        commanded[2, 3] -= 0.08 * DT
        post.update(engine.candidates(ee=hand[:3, 3]), Motion(hand, commanded), DT)
        hand = commanded
    out = []
    velocity = np.array([0.0, 0.01, 0.0]) if push is None else 0.08 * push / np.linalg.norm(push)
    for _ in range(1500 if push is None else 300):
        commanded = hand.copy()
        commanded[:3, 3] += velocity * DT  # commanded, never executed: the hand stays
        belief = post.update(engine.candidates(ee=hand[:3, 3]), Motion(hand, commanded), DT)
        out.append({str(a): p for a, p in belief.items()})
    engine.close()
    return out


def test_a_creeping_correction_at_the_goal_keeps_the_goal() -> None:
    steps = _approach_then_creep(None)
    assert min(s[BOTTLE] for s in steps) > 0.9  # 15 s of creep: the bottle all along
    # without the arrival term (the model before issue 15) the cup on that side took over —
    # as in the study, where the posterior moved to cup_left after 4–8 s
    old = _approach_then_creep(PosteriorParams(cruise=0.0))
    assert old[-1][LEFT] > 0.9 and old[-1][BOTTLE] < 0.1


def test_a_push_toward_the_other_goal_still_takes_it_there() -> None:
    toward_cup = np.array([0.76, 0.12, 0.77]) - [0.62, -0.006, 0.84]  # cup_left's grasp, roughly
    steps = _approach_then_creep(None, push=toward_cup)
    first = next(i for i, s in enumerate(steps) if max(s, key=s.__getitem__) == LEFT)
    assert first * DT < 2.0  # within two seconds of pushing at 8 cm/s, the hand still held
    assert steps[-1][LEFT] > 0.9


def test_only_point_targets_arrive() -> None:
    kb = KnowledgeBase.from_scene("two_cups_symmetric")
    engine = IntentionEngine(kb)
    at = pose_at([0.62, 0.0, 0.84])
    candidates = engine.candidates(ee=at[:3, 3])
    _, distances = engine.posterior().model.scores(candidates, Motion(at, at))
    d = dict(zip((str(c.action) for c in candidates), distances, strict=True))
    assert d[BOTTLE] == pytest.approx(0.02, abs=1e-3)  # the grasp's circle, 10 cm up the bottle
    assert d[LEFT] is not None and d[LEFT] > 0.15
    engine.close()
    kb = KnowledgeBase.from_scene("sponge_table")  # the sponge in hand over a surface (place)
    pose = kb.pose("sponge")                         # and a sweep (wipe): neither arrives
    engine = IntentionEngine(kb)
    at = pose_at(list(pose[:3, 3] + [0.0, 0.0, 0.05]))
    candidates = engine.candidates(ee=at[:3, 3])
    _, distances = engine.posterior().model.scores(candidates, Motion(at, at, "sponge", pose))
    kinds = {str(c.action).split()[0]: dist for c, dist in zip(candidates, distances, strict=True)}
    assert kinds["(place"] is None and kinds["(wipe"] is None
    engine.close()


# ------------------------------------------------------------------------------ properties
@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.002, 0.002), st.floats(-0.002, 0.002), st.floats(0.0, 5.0),
                          st.floats(0.0, 5.0), st.floats(0.0, 0.002)), min_size=1, max_size=40))
def test_arrival_never_lifts_evidence_past_the_cap(steps: list[tuple[float, ...]]) -> None:
    params = PosteriorParams()
    cap = params.beta * params.length
    post = ForgettingPosterior(params)
    plain = ForgettingPosterior(params)
    for pa, pb, ra, rb, moved in steps:
        before = dict(post.arrived)
        probs = post.step([A, B], [pa, pb], DT, moved, None, [ra, rb])
        plain.step([A, B], [pa, pb], DT, moved)
        assert sum(probs) == pytest.approx(1.0)
        assert post.evidence == plain.evidence  # the commands' progress: as without arrival
        decay = math.exp(-moved / params.length - DT / params.tau)
        for k, r in ((A, ra), (B, rb)):
            e, a = post.evidence.get(k, 0.0), post.arrived.get(k, 0.0)
            old = before.get(k, 0.0) * decay
            assert old - 1e-9 <= a <= old + r + 1e-9  # arrival only adds, at most this step's …
            assert e + a <= max(cap, e + old) + 1e-9  # … and never past the cap
