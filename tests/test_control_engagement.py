"""Engagement (care_kb.control.engagement): commitment, hysteresis, letting go, reach."""

from __future__ import annotations

import numpy as np
from test_activity_support import SIDE_GRASP, pouring_view, runner_for

from care_kb.activity.executor import PHASE_DWELL
from care_kb.control.engagement import COMMIT_PROGRESS, OUT_OF_REACH_AFTER, ReachWatch
from care_kb.control.motion import REACH_FRACTIONS
from care_kb.control.session import Session
from care_kb.inference import Belief
from care_kb.inference.posterior import key_of
from care_kb.terminal import status_line

DT = 0.01


def _hover(now_given: bool) -> list[float]:
    """A hand hovering across the pick's phase-2 threshold (15 cm from the grasp), 4 mm out
    and 4 mm in on alternate steps for 2 s; the times at which the phase changed."""
    kb, view = pouring_view()
    runner, _ = runner_for(kb, "pick", ("bottle", "desk", "robot_arm"), view)
    grasp = (kb.pose("bottle") @ SIDE_GRASP)[:3, 3]
    start = view.frame("ee")
    away = start[:3, 3] - grasp
    away /= np.linalg.norm(away)
    changes, phase, t = [], None, 0.0
    for i in range(200):
        t += DT
        frame = start.copy()
        frame[:3, 3] = grasp + away * (0.15 + (0.002 if i % 2 else -0.002))
        view.set_frames(frame)
        result = runner.step(frame, frame, now=t if now_given else None)
        if phase is not None and result.phase != phase:
            changes.append(t)
        phase = result.phase
        assert not result.cancelled
    return changes


def test_a_hand_hovering_at_a_phase_threshold_does_not_flip_the_phase_within_the_dwell():
    changes = _hover(now_given=True)
    assert changes, "the hand crosses the threshold: the phase changes at least once"
    gaps = np.diff(changes)
    assert (gaps >= PHASE_DWELL - 1e-9).all(), gaps
    # without the time the same hover flips the phase on every step (what the dwell prevents)
    assert len(_hover(now_given=False)) >= 150


def _pick_bottle(session: Session):
    return next(c.action for c in session.controller.ranking.candidates(session.controller.ee[:3, 3])
                if c.action.name == "pick" and "bottle" in c.action.args)


def test_commitment_needs_the_posterior_sure_and_the_user_moving_toward_it():
    with Session.from_scene("pouring", seed=0) as s:
        engagement = s.controller.engagement
        pick = _pick_bottle(s)
        evidence = engagement.posterior.filter.evidence
        beta = engagement.posterior.params.beta
        engagement.belief = Belief((pick,), (1.0,))  # the only candidate: probability 1
        evidence[key_of(pick)] = -beta * 0.05  # the hand moved 5 cm away from it
        assert not engagement.committed(pick, grasp=True) and not engagement.committed(pick)
        evidence[key_of(pick)] = -beta * 0.01  # a little away (a lift before a pour)
        assert engagement.committed(pick) and not engagement.committed(pick, grasp=True)
        evidence[key_of(pick)] = beta * COMMIT_PROGRESS * 0.5
        assert not engagement.committed(pick, grasp=True)
        evidence[key_of(pick)] = beta * COMMIT_PROGRESS * 2.0
        assert engagement.committed(pick, grasp=True)
        engagement.belief = Belief((pick,), (0.8,))  # selected, but a rival keeps 0.2
        assert engagement.committed(pick) and not engagement.committed(pick, grasp=True)
        engagement.belief = Belief((pick,), (0.5,))  # not even selected
        assert not engagement.committed(pick)


def test_an_approach_past_its_first_phase_needs_the_user_moving_toward_it():
    """The prior alone (a hand at rest over the nearer object) does not commit an approach:
    with no command yet the pick's fixture waits; a little progress toward it commits it; a
    held object's activity keeps the weaker test (not leaving it)."""
    with Session.from_scene("pouring", seed=0) as s:
        engagement = s.controller.engagement
        pick = _pick_bottle(s)
        evidence = engagement.posterior.filter.evidence
        beta = engagement.posterior.params.beta
        engagement.belief = Belief((pick,), (0.72,))
        evidence[key_of(pick)] = 0.0  # no command yet
        assert not engagement.committed(pick, approach=True)
        assert engagement.committed(pick)  # as a held object's activity would be
        evidence[key_of(pick)] = beta * COMMIT_PROGRESS * 1.5
        assert engagement.committed(pick, approach=True)
        engagement.belief = Belief((pick,), (0.5,))  # not selected: no progress commits it
        assert not engagement.committed(pick, approach=True)


def test_the_reach_watch_yields_only_after_its_time_and_forgets_on_success():
    watch = ReachWatch()
    steps = [watch.failed(i * DT) for i in range(40)]
    first = steps.index(True)
    assert abs(first * DT - OUT_OF_REACH_AFTER) <= DT + 1e-9
    watch.clear()
    assert not watch.failed(1.0)


def test_a_put_down_releases_on_contact_and_the_retreating_hand_does_not_take_it_again():
    with Session.from_scene("sponge_table", seed=0) as s:
        start = s.sim.object_pose("sponge")[:3, 3]
        reports = []
        for _ in range(400):  # straight down at 4 cm/s until it lets go
            reports.append(s.step([0.0, 0.0, -0.04, 0.0, 0.0, 0.0], DT))
            if s.sim.bound is None:
                break
        assert s.sim.bound is None, "the put-down never let go"
        assert abs(s.sim.gap("sponge", "table")) <= 0.002  # let go resting on the table
        assert s.sim.object_pose("sponge")[2, 3] > start[2] - 0.2
        let_go_at = s.controller.ee[:3, 3].copy()
        # up and back, as a person leaving it: no bind, no engagement past the first phase
        after = [s.step([-0.04, 0.0, 0.04, 0.0, 0.0, 0.0], DT) for _ in range(200)]
        assert s.sim.bound is None
        assert not any(e["kind"] == "skill" for r in after for e in r.events)
        assert all(r.phase <= 1 for r in after if r.activity and "pick" in r.activity)
        # and back down to where the hand let go of it: the person means to take it again
        back = []
        for _ in range(600):
            to = let_go_at - s.controller.ee[:3, 3]
            speed = min(0.05, 2.0 * float(np.linalg.norm(to)))
            back.append(s.step(list(speed * to / np.linalg.norm(to)) + [0.0, 0.0, 0.0], DT))
            if s.sim.bound is not None:
                break
        assert s.sim.bound == "sponge"


def test_the_status_line_says_what_is_out_of_reach():
    with Session.from_scene("pouring", seed=0) as s:
        report = s.step([0.0] * 6, DT)
    from dataclasses import replace

    shown = replace(report, out_of_reach="(pick bottle desk robot_arm) phase 2 approach")
    assert "out of reach: pick bottle desk" in status_line(shown, 200, manipulator="robot_arm")
    assert "out of reach" not in status_line(report, 200, manipulator="robot_arm")


def test_an_activity_out_of_reach_is_said_once_and_yields_to_the_user():
    """The bottle at the desk's far corner (0.95, 0.45): the hand pushed toward it engages the
    pick of the object on the way, whose frame the arm cannot reach. The assistance says so
    once, names the frame, shows it, and stops trying while the hand stays there."""
    from care_kb.geometry import translation
    from care_kb.kb import KnowledgeBase

    kb = KnowledgeBase.from_scene("pouring")
    with kb.transaction():
        kb.set_pose("bottle", translation([0.95, 0.45, 0.72]))
    with Session(kb, mode="shared", seed=0, name="pouring") as s:
        reports = []
        for _ in range(800):
            to = s.sim.object_pose("bottle")[:3, 3] + [0.0, 0.0, 0.1] - s.controller.ee[:3, 3]
            reports.append(s.step(list(0.06 * to / np.linalg.norm(to)) + [0.0, 0.0, 0.0], DT))
    said = [(r, e) for r in reports for e in r.events if e["kind"] == "out_of_reach"]
    assert len(said) == 1, [e for _, e in said]
    # before it is said, the frame was followed part of the way where the whole was not
    # reachable (REACH_FRACTIONS), the hand still moving toward it on those steps
    limited = [(i, e) for i, r in enumerate(reports) for e in r.events if e["kind"] == "reach_limited"]
    assert limited and all(e["fraction"] in REACH_FRACTIONS for _, e in limited)
    moved = [float(np.linalg.norm(reports[i].ee_pose[:3, 3] - reports[i - 1].ee_pose[:3, 3]))
             for i, _ in limited]
    assert sum(m > 1e-6 for m in moved) >= 0.9 * len(moved), moved
    report, event = said[0]
    assert event["frame"].startswith("(pick ") and " phase " in event["frame"]
    assert len(event["position"]) == 3
    after = reports[reports.index(report):]
    assert after[0].out_of_reach and "out of reach" in status_line(after[0], 200, manipulator="robot_arm")
    # yielded: nothing is engaged past its first phase again while the hand stays there
    assert all(r.phase <= 1 for r in after[1:])
    engaged_failures = [e for r in after[1:] for e in r.events if e["kind"] == "ik_failure" and r.phase > 0]
    assert not engaged_failures


def test_an_activity_with_the_held_object_out_of_reach_is_suspended_not_cancelled():
    """A pour whose tilt the arm cannot reach is suspended (the person moves the hand, its
    frame is tried again), not cancelled: cancelled, it left the bottle tilted in the hand with
    nothing to bring it upright. An activity that does not use the held object — picking the
    bowl while the bottle is held — is cancelled and held off, as before."""
    from care_kb.symbolic import GroundAction

    with Session.from_scene("pouring", seed=0) as s:
        engagement = s.controller.engagement
        s.sim.bind("bottle")
        ee = s.controller.ee
        pour = GroundAction("pour", ("bottle", "bowl", "water", "robot_arm"))
        engagement.active = engagement._runner_for(pour)
        name = engagement.out_of_reach(ee, 1.0)
        assert name.startswith("(pour bottle bowl water robot_arm)")
        assert engagement.suspended == name and engagement.active is not None
        assert engagement.active.action == pour
        engagement.resumed()
        assert engagement.suspended is None and engagement.active.action == pour

        pick_bowl = GroundAction("pick", ("bowl", "desk", "robot_arm"))
        engagement.active = engagement._runner_for(pick_bowl)
        engagement.out_of_reach(ee, 2.0)
        assert engagement.suspended is None and engagement.active is None
        assert engagement._is_held_off(pick_bowl, ee, 2.1)
