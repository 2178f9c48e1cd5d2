"""ActivityRunner semantics (thesis 4.3): phases, holds, cancel, completion, pass-through."""

from __future__ import annotations

import numpy as np
from test_activity_support import (
    SIDE_GRASP,
    along,
    drive,
    holding,
    pouring_kb,
    pouring_view,
    runner_for,
    toward,
    wiping_kb,
    zero,
)

from care_kb.activity import ActivityContext, ActivityRunner, Skill, kinematic_view
from care_kb.activity.model import Activity, Phase
from care_kb.geometry import make_pose, rot_z, translation
from care_kb.kb import CARE


def test_no_activity_and_an_empty_activity_pass_commands_through():
    kb, view = pouring_view()
    ctx = ActivityContext(view, kb)
    cmd = make_pose(rot_z(0.2), [0.3, 0.1, 0.9])
    for activity in (None, Activity("X", "x", "x", "o", "s", "o", (), "Thing")):
        runner = ActivityRunner(activity, {}, ctx)
        res = runner.step(cmd, np.eye(4))
        assert np.array_equal(res.frame, cmd) and res.phase == 0 and not res.done and not res.cancelled


def test_a_phase_without_constraints_passes_through():
    kb, view = pouring_view()
    ctx = ActivityContext(view, kb)
    runner = ActivityRunner(Activity("X", "x", "x", "o", "s", "o", (Phase(1, "free", ()),), "T"), {}, ctx)
    cmd = translation([0.1, 0.2, 0.3])
    res = runner.step(cmd, np.eye(4))
    assert res.phase == 1 and np.array_equal(res.frame, cmd) and not res.done


def test_far_from_the_object_the_runner_is_idle_and_passes_through():
    kb, view = pouring_view(translation([-0.5, -0.15, 0.82]))
    runner, _ = runner_for(kb, "pick", ("bottle", "desk", "robot_arm"), view)
    cur = view.frame("ee")
    cmd = make_pose(rot_z(0.3), cur[:3, 3] + [0.01, 0.0, 0.0])
    res = runner.step(cmd, cur)
    assert res.phase == 0 and np.array_equal(res.frame, cmd) and not res.cancelled


def test_skills_hold_all_motion_until_they_are_done():
    kb = pouring_kb()
    G = kb.pose("bottle") @ SIDE_GRASP
    view = kinematic_view(kb, G)
    runner, _ = runner_for(kb, "pick", ("bottle", "desk", "robot_arm"), view)
    cmd = G.copy()
    cmd[:3, 3] += [0.0, 0.05, 0.05]
    res = runner.step(cmd, G)
    assert res.phase == 3 and res.skills == (Skill("bind", "bottle"),)
    assert np.array_equal(res.frame, G)
    for _ in range(3):
        res = runner.step(cmd, G)
        assert np.array_equal(res.frame, G) and res.skills == () and runner.pending
    view.bind("bottle")
    runner.skill_done(Skill("bind", "bottle"))
    assert runner.world_changed and not runner.pending
    # Moving away now cannot cancel: the world changed. The lift runs, then the pick is done.
    results = drive(runner, view, along([-1, 0, 0], 0.05), 50)
    assert not any(r.cancelled for r in results) and results[-1].done


def test_wiping_completes_when_the_user_breaks_contact():
    kb = wiping_kb()
    tool_rel = kb.relative_pose("wiper", CARE.toolframe)
    assert tool_rel is not None
    F = translation(np.array([0.705, 0.20, 1.00]) - tool_rel[:3, 3])  # 5 mm in front of the pane
    view = holding(kb, "wiper", F, kb.grasps("wiper")[0].frame)
    runner, _ = runner_for(kb, "wipe", ("wiper", "window", "robot_arm"), view)
    stroke = drive(runner, view, along([0.0, 1.0, 0.2]), 30)
    assert all(r.phase == 1 for r in stroke) and not stroke[-1].done
    leave = drive(runner, view, along([-1.0, 0.0, 0.0]), 30)
    assert leave[-1].done and not leave[-1].cancelled


def test_pick_steps_back_a_phase_when_the_hand_backs_off_a_little():
    kb, view = pouring_view()
    runner, _ = runner_for(kb, "pick", ("bottle", "desk", "robot_arm"), view)
    target = (kb.pose("bottle") @ SIDE_GRASP)[:3, 3]
    drive(runner, view, toward(lambda: target), 200, until=lambda r: r.phase == 2)
    back = drive(runner, view, along([-1, 0, 0]), 60, until=lambda r: r.phase == 1)
    assert back[-1].phase == 1 and not back[-1].cancelled
    res = drive(runner, view, zero, 3)
    assert all(r.phase == 1 for r in res)
