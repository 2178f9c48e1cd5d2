"""KB transactions beside the control loop (care_kb.kb.commits): validated on a shadow, committed
on time, in order, never half-applied; and the controller that uses it."""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest
from rdflib import XSD, Literal
from rdflib.compare import isomorphic

from care_kb import Session
from care_kb.control.session import observe
from care_kb.control.tasks import task
from care_kb.devices.scripted import ScriptedOperator
from care_kb.errors import ValidationError
from care_kb.kb import CARE, WORLD, Change, KnowledgeBase
from care_kb.kb.commits import BackgroundCommits, Job, Prepared


@pytest.fixture
def kb() -> KnowledgeBase:
    return KnowledgeBase.from_scene("two_cups")


def fill_cup(kb: KnowledgeBase) -> None:
    """A valid change: the empty cup filled with water (empty false, filled water)."""
    cup = WORLD.cup_empty
    kb.graph.remove((cup, CARE.empty, None))
    kb.graph.add((cup, CARE.empty, Literal(False)))
    kb.graph.add((cup, CARE.filled, WORLD.water))


def unfree_hand(kb: KnowledgeBase) -> None:
    """An invalid change: a manipulator must state care:free."""
    kb.graph.remove((WORLD.robot_arm, CARE.free, None))


def prepared(job: Job, validate: bool = True, tag: object = None) -> Prepared:
    return job, validate, tag


def test_a_job_commits_at_its_due_time_and_not_before(kb: KnowledgeBase) -> None:
    commits = BackgroundCommits(kb, latency=0.05)
    seen: list[Change] = []
    kb.subscribe(seen.append)
    commits.submit("effects", lambda: prepared(fill_cup, tag="mine"))
    assert commits.pump(0.0) == []  # dispatched at t=0, due at 0.05
    assert commits.pending("effects") and commits.pending() and not commits.pending("read_back")
    assert commits.pump(0.04) == [] and kb.value("cup_empty", CARE.empty) is True and seen == []
    (outcome,) = commits.pump(0.05)
    assert outcome.committed and outcome.kind == "effects" and outcome.tag == "mine"
    assert kb.value("cup_empty", CARE.empty) is False
    assert (WORLD.cup_empty, CARE.filled, WORLD.water) in kb.graph
    assert seen == [outcome.change]  # one change event, the net change
    assert (WORLD.cup_empty, CARE.filled, WORLD.water) in outcome.change.added
    assert not commits.pending()
    commits.close()


def test_a_slow_worker_delays_no_commit_and_a_fast_one_advances_none(kb: KnowledgeBase) -> None:
    """Commits fall at the same simulated times whatever the worker's speed (reproducible runs)."""
    def slow(k: KnowledgeBase) -> None:
        time.sleep(0.2)
        fill_cup(k)

    for job in (slow, fill_cup):
        fresh = KnowledgeBase.from_scene("two_cups")
        commits = BackgroundCommits(fresh, latency=0.05)
        commits.submit("effects", lambda job=job: prepared(job))
        commits.pump(0.0)
        time.sleep(0.01)  # the fast job is done by now, the slow one is not
        assert commits.pump(0.04) == [] and fresh.value("cup_empty", CARE.empty) is True
        (outcome,) = commits.pump(0.05)  # the slow one is waited for here
        assert outcome.committed and fresh.value("cup_empty", CARE.empty) is False
        commits.close()


def test_the_change_committed_is_the_one_a_direct_transaction_makes(kb: KnowledgeBase) -> None:
    direct = KnowledgeBase.from_scene("two_cups")
    with direct.transaction():
        fill_cup(direct)
    commits = BackgroundCommits(kb)
    commits.submit("effects", lambda: prepared(fill_cup))
    commits.flush()
    commits.close()
    assert isomorphic(kb.world_graph(), direct.world_graph())


def test_a_refused_job_changes_neither_copy_and_later_jobs_still_commit(kb: KnowledgeBase) -> None:
    before = set(kb.graph)
    commits = BackgroundCommits(kb)
    commits.submit("effects", lambda: prepared(unfree_hand))
    commits.submit("effects", lambda: prepared(fill_cup))
    commits.flush()
    refused, committed = commits.pump(1.0)
    assert isinstance(refused.error, ValidationError) and not refused.committed
    assert "free" in str(refused.error) and not refused.change
    assert committed.committed
    assert set(kb.graph) - before == {(WORLD.cup_empty, CARE.empty, Literal(False)),
                                      (WORLD.cup_empty, CARE.filled, WORLD.water)}
    assert kb.value("robot_arm", CARE.free) is True
    commits.close()


def test_an_unvalidated_job_is_not_checked(kb: KnowledgeBase) -> None:
    commits = BackgroundCommits(kb)
    commits.submit("read_back", lambda: prepared(unfree_hand, validate=False))
    commits.flush()
    (outcome,) = commits.pump(0.0)
    assert outcome.committed and kb.value("robot_arm", CARE.free) is None
    commits.close()


def test_each_job_is_prepared_only_after_the_one_before_it_committed(kb: KnowledgeBase) -> None:
    """The second job's snapshot reads the KB the first one left (one job in flight)."""
    commits = BackgroundCommits(kb, latency=0.05)
    observed: list[object] = []

    def second() -> Prepared:
        observed.append(kb.value("cup_empty", CARE.empty))
        return prepared(lambda k: None)

    commits.submit("effects", lambda: prepared(fill_cup))
    commits.submit("read_back", second)
    commits.pump(0.0)
    assert observed == []  # queued behind the first
    commits.pump(0.05)  # the first commits, then the second is dispatched
    assert observed == [False]
    commits.close()


def test_a_users_transaction_waits_for_the_job_in_flight_and_reaches_the_shadow(kb: KnowledgeBase) -> None:
    commits = BackgroundCommits(kb, latency=10.0)
    commits.submit("effects", lambda: prepared(fill_cup))
    commits.pump(0.0)
    # a user's update while the job is in flight: the job commits first (the barrier) …
    kb.update("DELETE { world:cup_empty care:filled ?c ; care:empty false } "
              "INSERT { world:cup_empty care:empty true } WHERE { world:cup_empty care:filled ?c }")
    assert not commits.pending()
    assert kb.value("cup_empty", CARE.empty) is True
    # … and reaches the shadow: there a cup filled while still empty violates the shapes
    # (without the user's update the shadow would say empty false, and it would pass)
    commits.submit("effects", lambda: prepared(lambda k: k.graph.add((WORLD.cup_empty, CARE.filled,
                                                                      WORLD.water))))
    commits.flush()
    first, second = commits.pump(20.0)
    assert first.committed and isinstance(second.error, ValidationError)
    assert "empty exactly when" in str(second.error)
    commits.close()


def test_the_switch_interval_is_lowered_while_the_worker_lives_and_restored(kb: KnowledgeBase) -> None:
    default = sys.getswitchinterval()
    commits = BackgroundCommits(kb)
    commits.submit("effects", lambda: prepared(fill_cup))
    commits.pump(0.0)
    assert sys.getswitchinterval() <= 0.0005
    commits.close()
    assert sys.getswitchinterval() == default
    kb.update("DELETE { world:bottle care:opened ?v } INSERT { world:bottle care:opened false } "
              "WHERE { world:bottle care:opened ?v }")  # no barrier left behind
    assert kb.value("bottle", CARE.opened) is False


def test_literal_types_survive_the_replay(kb: KnowledgeBase) -> None:
    commits = BackgroundCommits(kb)
    value = Literal(0.125, datatype=XSD.double)
    commits.submit("read_back", lambda: prepared(
        lambda k: k.graph.add((WORLD.cup_empty, CARE.volume, value)), validate=False))
    commits.flush()
    commits.close()
    assert (WORLD.cup_empty, CARE.volume, value) in kb.graph


# ------------------------------------------------------------------------ the controller
def test_a_completed_pick_reaches_the_kb_after_the_latency_and_nothing_engages_meanwhile() -> None:
    with Session.from_scene("pouring", seed=0) as session:
        controller = session.controller
        operator = ScriptedOperator(task("pour").subgoals(session.world), seed=0)
        changes: list[float] = []
        session.world.subscribe(lambda change: changes.append(session.t))
        done_at = None
        while done_at is None and session.t < 30.0:
            operator.observe(observe(session), session.t)
            report = session.step(operator.read(session.t))
            if any(e["kind"] == "activity_done" for e in report.events):
                done_at = session.t
        assert done_at is not None and "pick" in controller.completed[-1], controller.completed
        # not in the KB yet, and no activity engages meanwhile
        assert controller.commits.pending("effects")
        del changes[:]
        while controller.commits.pending("effects"):
            report = session.step(np.zeros(6))
            assert controller.active is None and not report.activity
        assert changes and max(changes) >= done_at + controller.commits.latency - 1e-9  # the last: effects
        assert (WORLD.bottle, CARE.bound, WORLD.robot_arm) in session.world.graph
        assert np.allclose(session.world.pose("bottle")[:3, 3], session.sim.object_pose("bottle")[:3, 3],
                           atol=0.01)


def test_a_session_flushed_says_what_the_last_step_did() -> None:
    with Session.from_scene("pouring", seed=0) as session:
        for _ in range(35):  # 0.35 s: the read-backs at 0.1, 0.2 s committed, the one at 0.3 s pending
            session.step(np.array([0.0, 0.05, 0.0, 0.0, 0.0, 0.0]))
        assert session.controller.commits.pending("read_back")
        session.flush()
        assert not session.controller.commits.pending()
        assert np.allclose(session.world.pose("bottle"), session.sim.object_pose("bottle"), atol=1e-6)
