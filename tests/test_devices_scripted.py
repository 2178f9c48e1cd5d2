"""The scripted operator in a kinematic loop (position += twist·dt)."""

from __future__ import annotations

import numpy as np
import pytest

from care_kb.devices import DofMask, Observation, ScriptedOperator, SubGoal
from care_kb.errors import UserError

DT = 0.01


def pose_at(p):
    T = np.eye(4)
    T[:3, 3] = p
    return T


def simulate(op, start, objects=None, seconds=20.0, stop_when_finished=True, t0=0.0):
    """Kinematic hand: the operator sees the hand and the objects; returns positions and commands."""
    p = np.array(start, dtype=float)
    objects = objects or {}
    path, commands = [p.copy()], []
    t = t0
    while t < t0 + seconds:
        t += DT
        op.observe(Observation(ee_position=p.copy(), objects=objects), t)
        u = op.read(t)
        assert u is not None
        commands.append(u)
        p = p + u[:3] * DT
        path.append(p.copy())
        if stop_when_finished and op.finished:
            break
    return np.array(path), np.array(commands), t


def test_reaches_a_goal_in_time():
    goal = np.array([0.3, -0.2, 0.1])
    op = ScriptedOperator([SubGoal(goal, tolerance=0.01, label="reach")], seed=3)
    path, cmds, t = simulate(op, [0.0, 0.0, 0.0])
    assert op.finished
    assert np.linalg.norm(path[-1] - goal) < 0.015  # within tolerance (+ drift during the dwell)
    # 0.37 m at ≤ 0.08 m/s is ≥ 4.6 s; a careful person with noise needs well under 15 s
    assert 4.0 < t < 15.0
    assert op.history[0].status == "reached" and op.history[0].label == "reach"
    assert np.max(np.linalg.norm(cmds[:, :3], axis=1)) <= op.params.max_speed + 1e-12


def test_sequence_of_subgoals_with_callables_and_latch():
    objects = {"bottle": pose_at([0.4, 0.1, 0.05])}
    goals = [
        SubGoal(lambda o: o.position_of("bottle") + np.array([0, 0, 0.1]), label="above bottle"),
        SubGoal(lambda o: o.position_of("bottle"), label="at bottle"),
        SubGoal(lambda o: o.ee_position + np.array([0, 0, 0.15]), latch=True, label="lift"),
    ]
    op = ScriptedOperator(goals, seed=1)
    path, _, _ = simulate(op, [0.0, 0.0, 0.3], objects, seconds=40)
    assert op.finished
    assert [r.status for r in op.history] == ["reached"] * 3
    assert path[-1][2] == pytest.approx(0.05 + 0.15, abs=0.03)


def test_deterministic_for_a_seed_and_different_across_seeds():
    goal = [0.2, 0.2, 0.0]
    a = simulate(ScriptedOperator([goal], seed=7), [0, 0, 0], seconds=3, stop_when_finished=False)[1]
    b = simulate(ScriptedOperator([goal], seed=7), [0, 0, 0], seconds=3, stop_when_finished=False)[1]
    c = simulate(ScriptedOperator([goal], seed=8), [0, 0, 0], seconds=3, stop_when_finished=False)[1]
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("dof", ["xyz", "xy", "z", "xyzrpy"])
def test_respects_the_dof_mask(dof):
    mask = DofMask.parse(dof)
    op = ScriptedOperator([[0.3, 0.3, 0.3]], seed=2, dof=dof, wrong_move_rate=2.0)  # many wrong moves
    _, cmds, _ = simulate(op, [0, 0, 0], seconds=3, stop_when_finished=False)
    disabled = ~np.array(mask.axes)
    assert np.all(cmds[:, disabled] == 0.0)
    assert np.any(cmds[:, np.array(mask.axes)] != 0.0)


def test_translation_only_by_default_even_for_a_pose_target():
    target = pose_at([0.1, 0, 0])
    target[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    op = ScriptedOperator([target], seed=0)
    _, cmds, _ = simulate(op, [0, 0, 0], seconds=2, stop_when_finished=False)
    assert np.all(cmds[:, 3:] == 0.0)


def test_rotation_towards_a_pose_when_enabled():
    target = pose_at([0.0, 0, 0])
    target[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # yaw +90°
    op = ScriptedOperator([target], seed=0, dof="xyzrpy", direction_noise=0.0, wrong_move_rate=0.0)
    ee = np.eye(4)
    t = 0.0
    while t < 15 and not op.finished:
        t += DT
        op.observe(Observation(ee_position=ee[:3, 3].copy(), ee_pose=ee.copy()), t)
        u = op.read(t)
        w = u[3:]
        n = np.linalg.norm(w)
        if n > 0:
            k = w / n
            K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
            R = np.eye(3) + np.sin(n * DT) * K + (1 - np.cos(n * DT)) * K @ K
            ee[:3, :3] = R @ ee[:3, :3]
    assert op.finished
    assert np.allclose(ee[:3, :3], target[:3, :3], atol=0.08)


def test_reaction_delay_and_no_command_before_seeing():
    op = ScriptedOperator([[1.0, 0, 0]], seed=0, reaction_delay=0.3)
    assert np.all(op.read(0.0) == 0.0)  # has seen nothing
    op.observe(Observation(ee_position=np.zeros(3)), 0.0)
    assert np.all(op.read(0.2) == 0.0)  # saw it 0.2 s ago: not yet reacting
    assert np.linalg.norm(op.read(0.31)) > 0.0


def test_it_acts_on_the_delayed_observation():
    op = ScriptedOperator([[1.0, 0, 0]], seed=0, reaction_delay=0.2, direction_noise=0.0,
                          wrong_move_rate=0.0, gain=100.0)  # fmt: skip
    op.observe(Observation(ee_position=np.array([0.0, 0.0, 0.0])), 0.0)
    op.observe(Observation(ee_position=np.array([2.0, 0.0, 0.0])), 0.1)  # it overshot, not seen yet
    u = op.read(0.25)
    assert u[0] > 0  # still heads +x: the observation of t = 0.0 (target ahead)
    u = op.read(0.35)
    assert u[0] < 0  # now reacts to t = 0.1


def test_done_predicate_and_timeout():
    calls = []

    def tilted(obs):
        calls.append(obs)
        return len(calls) > 50

    op = ScriptedOperator(
        [SubGoal([1, 0, 0], done=tilted, label="pour"), SubGoal([5, 5, 5], timeout=1.0, label="far")],
        seed=0,
    )
    simulate(op, [0, 0, 0], seconds=5)
    assert [(r.label, r.status) for r in op.history] == [("pour", "done"), ("far", "timeout")]
    assert op.finished
    assert np.all(op.read(100.0) == 0.0)


def test_skip_predicate_moves_on_without_going_there():
    # The first sub-goal is far away; once the observation says "moot" the operator moves on
    # at once (no motion toward it afterwards) and records it as skipped.
    moot = {"now": False}
    op = ScriptedOperator(
        [SubGoal([5, 0, 0], skip=lambda o: moot["now"], label="far"), SubGoal([0, 0.1, 0], label="near")],
        seed=0, direction_noise=0.0, wrong_move_rate=0.0,
    )
    path, _, t = simulate(op, [0, 0, 0], seconds=1)
    assert op.current_index == 0 and path[-1][0] > 0.01  # heading for the far one
    moot["now"] = True
    simulate(op, path[-1], seconds=5, t0=t)
    assert [(r.label, r.status) for r in op.history] == [("far", "skipped"), ("near", "reached")]


def test_observe_callable_is_polled():
    state = {"p": np.zeros(3)}
    op = ScriptedOperator(
        [[0.2, 0, 0]], observe=lambda now: Observation(ee_position=state["p"].copy()), seed=0
    )
    t = 0.0
    while t < 10 and not op.finished:
        t += DT
        state["p"] = state["p"] + op.read(t)[:3] * DT
    assert op.finished


def test_parameters_are_checked():
    with pytest.raises(UserError, match="unknown parameter"):
        ScriptedOperator([], max_sped=1.0)
    with pytest.raises(UserError, match="max_speed"):
        ScriptedOperator([], max_speed=-1.0)
    op = ScriptedOperator([np.zeros((2, 2))], seed=0)
    op.observe(Observation(ee_position=np.zeros(3)), 0.0)
    with pytest.raises(UserError, match="expected a position"):
        op.read(1.0)


def test_patience_backs_off_from_a_stuck_hand_then_tries_again():
    # The hand never moves (an arm held at a joint limit): after `patience` seconds of pushing
    # toward the target the person backs off — up, and a little away from it — then pushes
    # again.
    from care_kb.devices.scripted import BACK_OFF_SECONDS

    op = ScriptedOperator([SubGoal([0.3, 0, 0], patience=1.0)], seed=0, direction_noise=0.0,
                          wrong_move_rate=0.0, reaction_delay=0.0)
    t, commands = 0.0, []
    while t < 1.0 + BACK_OFF_SECONDS + 0.5:
        t += DT
        op.observe(Observation(ee_position=np.zeros(3)), t)
        commands.append((t, op.read(t)[:3]))
    before = [u for t_, u in commands if t_ < 0.9]
    during = [u for t_, u in commands if 1.1 < t_ < 1.0 + BACK_OFF_SECONDS - 0.1]
    after = [u for t_, u in commands if t_ > 1.0 + BACK_OFF_SECONDS + 0.1]
    assert all(u[0] > 0 for u in before) and all(u[0] < 0 for u in during)
    # up four times as fast as back (BACK_OFF_LIFT), nothing sideways
    assert all(u[2] == pytest.approx(4.0 * -u[0]) and u[1] == 0.0 for u in during)
    assert all(u[0] > 0 for u in after) and op.back_offs == 1


def test_a_back_off_rises_over_what_stopped_the_hand_and_draws_a_little_back():
    from care_kb.devices.scripted import back_off_direction

    # heading +x along the table: back is −x, up dominates 4 : 1 (by hand: (−1, 0, 4)/√17)
    assert back_off_direction([0.2, 0.0, 0.0]) == pytest.approx(np.array([-1.0, 0.0, 4.0]) / 17 ** 0.5)
    # heading diagonally down onto something: the horizontal part only sets where "back" is
    d = back_off_direction([0.1, 0.1, -0.3])
    assert d == pytest.approx(np.array([-(0.5 ** 0.5), -(0.5 ** 0.5), 4.0]) / 17 ** 0.5)
    # the target straight below: straight up
    assert back_off_direction([0.0, 0.0, -0.1]) == pytest.approx([0.0, 0.0, 1.0])


def _reach_past_a_bowl(patience: float | None) -> tuple[ScriptedOperator, list[np.ndarray], bool]:
    """A hand-made scene at the person's level: the hand at (0, 0, 0.10) heads for a point
    (0.40, 0, 0.05) with a bowl (a cylinder of radius 0.08 m, 0.10 m tall, centre x = 0.20) in
    the way; a step that would put the hand inside the bowl is not taken (the arm held at it).
    Returns the person, the hand's path and whether it got within 1 cm of the point in 30 s."""
    target = np.array([0.40, 0.0, 0.05])

    def inside(p: np.ndarray) -> bool:
        return bool(np.hypot(p[0] - 0.20, p[1]) < 0.08 and p[2] < 0.10)

    op = ScriptedOperator([SubGoal(target, tolerance=0.01, patience=patience)], seed=3,
                          wrong_move_rate=0.0, reaction_delay=0.0, direction_noise=0.1)
    ee, t, path = np.array([0.0, 0.0, 0.10]), 0.0, []
    while t < 30.0 and not op.finished:
        t += DT
        op.observe(Observation(ee_position=ee.copy()), t)
        step = op.read(t)[:3] * DT
        if not inside(ee + step):
            ee = ee + step
        path.append(ee.copy())
    return op, path, bool(np.linalg.norm(path[-1] - target) < 0.015 or op.finished)


def test_a_hand_stopped_by_a_bowl_backs_off_and_goes_over_it():
    op, path, arrived = _reach_past_a_bowl(patience=1.0)
    assert arrived and op.back_offs >= 1
    # it went over the bowl: above its rim while passing its middle
    over = [p for p in path if abs(p[0] - 0.20) < 0.02]
    assert over and max(p[2] for p in over) > 0.10
    # without patience the same person pushes against the bowl to the end
    op, _path, arrived = _reach_past_a_bowl(patience=None)
    assert not arrived and op.back_offs == 0


def test_the_detour_over_ends_near_the_target_and_with_the_sub_goal():
    from care_kb.devices.scripted import OVER_HEIGHT, OVER_RADIUS

    op = ScriptedOperator([SubGoal([0.3, 0.0, 0.0]), SubGoal([0.0, 0.0, 0.0])], seed=0)
    op._over = 0.02 + OVER_HEIGHT
    ee = np.array([0.0, 0.0, 0.02])
    # far from the target: aim up to the detour's height, straight on horizontally
    aim = op._over_it(np.array([0.3, 0.0, -0.02]), ee)
    assert aim == pytest.approx([0.3, 0.0, OVER_HEIGHT])
    # a target higher than the detour: the target
    assert op._over_it(np.array([0.3, 0.0, 0.2]), ee) == pytest.approx([0.3, 0.0, 0.2])
    # within OVER_RADIUS horizontally: down to the target, and the detour is over
    near = np.array([OVER_RADIUS - 0.01, 0.0, -0.05])
    assert op._over_it(near, ee) == pytest.approx(near) and op._over is None
    op._over = 0.1
    op._advance(0.0, "reached")
    assert op._over is None
