"""Inverse kinematics: round trips, joint limits, clean failure."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.robot import IKOptions, IKSolver, Kinematics, load_robot, pose_from_pos_quat

TOL = 1e-5
BUDGET = 0.05  # generous: these tests check answers, not speed


@pytest.fixture(scope="module")
def kin() -> Kinematics:
    return Kinematics(load_robot())


def _errors(kin: Kinematics, q: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    pose = kin.fk(q)
    pos = float(np.linalg.norm(pose[:3, 3] - target[:3, 3]))
    cos = (np.trace(pose[:3, :3].T @ target[:3, :3]) - 1.0) / 2.0
    return pos, float(np.arccos(np.clip(cos, -1.0, 1.0)))


def test_cold_round_trip_from_random_configurations(kin: Kinematics) -> None:
    solver = IKSolver(kin.robot, IKOptions(time_budget=BUDGET), seed=1)
    rng = np.random.default_rng(5)
    for _ in range(60):
        target = kin.fk(rng.uniform(kin.robot.lower, kin.robot.upper))
        result = solver.solve(target)
        assert result.success, result.message
        assert kin.robot.within_limits(result.q)
        pos, rot = _errors(kin, result.q, target)
        assert pos <= TOL and rot <= 2 * TOL  # the solver's own measure is ≤ TOL
        assert result.position_error == pytest.approx(pos, abs=1e-9)


def test_warm_start_converges_in_few_iterations(kin: Kinematics) -> None:
    solver = IKSolver(kin.robot, IKOptions(time_budget=BUDGET))
    rng = np.random.default_rng(6)
    iterations = []
    for _ in range(100):
        q_true = rng.uniform(kin.robot.lower, kin.robot.upper) * 0.9
        seed = q_true + rng.uniform(-0.15, 0.15, 7)
        result = solver.solve(kin.fk(q_true), seed)
        assert result.success, result.message
        assert result.restarts == 0
        iterations.append(result.iterations)
    assert np.mean(iterations) < 6


def test_target_in_base_frame(kin: Kinematics) -> None:
    q = np.array([0.4, 0.3, -0.2, -1.3, 0.5, 0.8, -0.4])
    result = kin.ik(kin.fk(q, in_base=True), in_base=True, time_budget=BUDGET)
    assert result.success
    np.testing.assert_allclose(kin.fk(result.q), kin.fk(q), atol=3e-5)


def test_unreachable_pose_fails_cleanly(kin: Kinematics) -> None:
    target = pose_from_pos_quat(kin.robot.base_pose[:3, 3] + [2.0, 0.0, 0.0], [0, 0, 0, 1])
    result = kin.ik(target, time_budget=0.01)
    assert not result.success
    assert result.restarts > 0
    assert kin.robot.within_limits(result.q)
    assert result.position_error > 1.0
    pos, rot = _errors(kin, result.q, target)
    assert result.position_error == pytest.approx(pos, abs=1e-9)
    assert result.rotation_error == pytest.approx(rot, abs=1e-6)
    assert "error" in result.message


def test_bad_targets_are_refused(kin: Kinematics) -> None:
    with pytest.raises(ValueError, match="4×4"):
        kin.ik(np.eye(3))
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        kin.ik(bad)
    with pytest.raises(ValueError, match="7 finite"):
        kin.ik(np.eye(4), seed=[0.0] * 6)


def test_seed_outside_limits_is_clamped(kin: Kinematics) -> None:
    q = np.array([2.9, 2.0, 0.0, -2.0, 0.0, 2.0, 3.0])
    result = kin.ik(kin.fk(q), seed=q + 0.5, time_budget=BUDGET)
    assert kin.robot.within_limits(result.q)
    assert result.success


quaternions = st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(
    lambda v: sum(x * x for x in v) > 1e-3)
positions = st.tuples(*[st.floats(-2.0, 2.0)] * 3)
seeds = st.none() | st.tuples(*[st.floats(-4.0, 4.0)] * 7)

_fast = IKSolver(load_robot(), IKOptions(time_budget=0.002), seed=3)


@settings(max_examples=150, deadline=None)
@given(position=positions, quaternion=quaternions, seed=seeds)
def test_ik_never_leaves_the_joint_limits(position, quaternion, seed) -> None:
    target = pose_from_pos_quat(np.add(position, (0.0, 0.0, 0.6)), quaternion)
    result = _fast.solve(target, None if seed is None else np.array(seed))
    robot = _fast.robot
    assert result.q.shape == (7,)
    assert np.all(result.q >= robot.lower) and np.all(result.q <= robot.upper)
    assert result.success == (result.position_error <= TOL and result.rotation_error <= TOL)


def test_the_budget_is_counted_on_the_wall_clock_when_asked(kin: Kinematics,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """``wall_clock``: the deadline follows ``time.perf_counter``. A wall clock that moves a
    second at each reading ends an unreachable solve after its first attempt (no restart) when
    the budget is wall-clock time, and does not touch it when the budget is CPU time."""
    import itertools
    import time as real_time
    from types import SimpleNamespace

    from care_kb.robot import ik as ik_module

    ticks = itertools.count()
    monkeypatch.setattr(ik_module, "time", SimpleNamespace(perf_counter=lambda: float(next(ticks)),
                                                           thread_time=real_time.thread_time))
    target = pose_from_pos_quat(kin.robot.base_pose[:3, 3] + [2.0, 0.0, 0.0], [0, 0, 0, 1])
    wall = IKSolver(kin.robot, IKOptions(time_budget=0.5, wall_clock=True), seed=0).solve(target)
    assert not wall.success and wall.restarts == 0 and wall.message.startswith("time budget exhausted")
    cpu = IKSolver(kin.robot, IKOptions(time_budget=0.01), seed=0).solve(target)
    assert not cpu.success and cpu.restarts > 0
