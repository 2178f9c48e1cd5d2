"""The joint-step rule, rewritten for speed (min and max written out, the braking room
inlined), gives bit for bit what the straightforward code it replaced gave: the reference
below is that code, and any difference in a configuration, a velocity or a limit named fails."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.robot import load_robot
from care_kb.robot.limits import JointLimits, JointStep, _brake, _caps, _room_speed, limit_joint_step

ROBOT = load_robot()
LIMITS = JointLimits.of(ROBOT.lower, ROBOT.upper, ROBOT.velocity)


def reference_step(q: np.ndarray, v_prev: list[float], q_want: np.ndarray, dt: float,
                   limits: JointLimits, accept: Callable[[np.ndarray], bool] | None = None) -> JointStep:
    """``limit_joint_step`` as it was written before (care_kb/robot/limits.py at f53e14f)."""
    a = q.tolist()
    want = q_want.tolist()
    if not all(map(math.isfinite, want)):
        want = a
    bound: list[str] = []
    v = [(w - x) / dt for x, w in zip(a, want, strict=True)]
    caps = [(_room_speed(x - lo, acc, dt), _room_speed(hi - x, acc, dt))
            for x, lo, hi, acc in zip(a, limits.lower, limits.upper, limits.acceleration, strict=True)]
    r = 1.0
    for vi, vmax, (down, up) in zip(v, limits.velocity, caps, strict=True):
        cap = min(vmax, up if vi > 0.0 else down)
        if abs(vi) > cap:
            r = max(r, abs(vi) / cap) if cap > 0.0 else math.inf
    if r > 1.0:
        bound.append("joint_velocity")
        v = [0.0] * len(v) if math.isinf(r) else [vi / r for vi in v]
    delta = [vi - pi for vi, pi in zip(v, v_prev, strict=True)]
    k = 1.0
    for d, acc in zip(delta, limits.acceleration, strict=True):
        if abs(d) > acc * dt:
            k = min(k, acc * dt / abs(d))
    if k < 1.0:
        bound.append("joint_acceleration")
    k_lo, k_hi = 0.0, k
    for pi, d, (down, up) in zip(v_prev, delta, caps, strict=True):
        if d == 0.0:
            if not -down - 1e-12 <= pi <= up + 1e-12:
                k_lo = math.inf
            continue
        e1, e2 = (-down - pi) / d, (up - pi) / d
        k_lo, k_hi = max(k_lo, min(e1, e2)), min(k_hi, max(e1, e2))
    if k_lo > k_hi:
        bound.append("joint_braking")
        q_new, vel = _brake(a, v_prev, dt, limits)
        return _reference_clamped(a, q_new, vel, dt, limits, bound)
    k = k_hi

    def candidate(kk: float) -> tuple[np.ndarray, list[float]]:
        if kk == 1.0 and r == 1.0:
            return np.array(want), v
        vel = [pi + kk * d for pi, d in zip(v_prev, delta, strict=True)]
        return np.array([x + vi * dt for x, vi in zip(a, vel, strict=True)]), vel

    q_new, vel = candidate(k)
    if accept is not None and not accept(q_new):
        bound.append("hand_speed")
        hi_k, lo_k = k, 0.0
        found = False
        for _ in range(8):
            mid = 0.5 * (hi_k + lo_k)
            q_mid, v_mid = candidate(mid)
            if accept(q_mid):
                lo_k, q_new, vel, found = mid, q_mid, v_mid, True
            else:
                hi_k = mid
        if not found:
            q_new, vel = _brake(a, v_prev, dt, limits)
    return _reference_clamped(a, q_new, vel, dt, limits, bound)


def _reference_clamped(a: list[float], q_new: np.ndarray, vel: list[float], dt: float,
                       limits: JointLimits, bound: list[str]) -> JointStep:
    clamped = [min(max(x, lo), hi)
               for x, lo, hi in zip(q_new.tolist(), limits.lower, limits.upper, strict=True)]
    if clamped != q_new.tolist():
        bound.append("joint_position")
        q_new = np.array(clamped)
        vel = [(c - x) / dt for x, c in zip(a, clamped, strict=True)]
    return JointStep(q_new, vel, tuple(dict.fromkeys(bound)))


def _same(a: JointStep, b: JointStep) -> bool:
    return (a.q.tobytes() == b.q.tobytes() and a.bound == b.bound
            and np.array(a.velocity).tobytes() == np.array(b.velocity).tobytes())


span = [hi - lo for lo, hi in zip(LIMITS.lower, LIMITS.upper, strict=True)]
fractions = st.lists(st.floats(-0.02, 1.02) | st.sampled_from([0.0, 1.0, -0.0]), min_size=7, max_size=7)
speeds = st.lists(st.floats(-3.0, 3.0) | st.sampled_from([0.0, -0.0]), min_size=7, max_size=7)
moves = st.lists(st.floats(-0.5, 0.5) | st.sampled_from([0.0, 1e-9, math.nan]), min_size=7, max_size=7)


@settings(max_examples=400, deadline=None, derandomize=True)
@given(fractions, speeds, moves, st.sampled_from([1e-3, 0.01, 1 / 240, 0.1]),
       st.none() | st.floats(1e-4, 0.05))
def test_the_fast_joint_step_is_the_reference_bit_for_bit(where: list[float], v_prev: list[float],
                                                          move: list[float], dt: float,
                                                          reach: float | None) -> None:
    q = np.array([lo + f * s for lo, f, s in zip(LIMITS.lower, where, span, strict=True)])
    q_want = q + np.array(move)

    def accept(q_new: np.ndarray) -> bool:  # a hand-speed test's stand-in: how far the step goes
        return reach is None or float(np.abs(q_new - q).max()) <= reach

    fast = limit_joint_step(q, v_prev, q_want, dt, LIMITS, accept=accept)
    assert _same(fast, reference_step(q, v_prev, q_want, dt, LIMITS, accept=accept))
    plain = limit_joint_step(q, v_prev, q_want, dt, LIMITS)
    assert _same(plain, reference_step(q, v_prev, q_want, dt, LIMITS))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(fractions, st.sampled_from([1e-3, 0.01, 0.1]))
def test_the_inlined_braking_room_is_the_functions(where: list[float], dt: float) -> None:
    a = [lo + f * s for lo, f, s in zip(LIMITS.lower, where, span, strict=True)]
    expected = [(_room_speed(x - lo, acc, dt), _room_speed(hi - x, acc, dt))
                for x, lo, hi, acc in zip(a, LIMITS.lower, LIMITS.upper, LIMITS.acceleration, strict=True)]
    assert np.array(_caps(a, dt, LIMITS)).tobytes() == np.array(expected).tobytes()


def test_a_hand_checked_step() -> None:
    # from rest at mid-range, 0.5 rad wanted on joint 1 in 10 ms (50 rad/s, over its velocity
    # limit): the acceleration limit binds, 8.57 rad/s² · 0.01 s = 0.0857 rad/s, so joint 1
    # moves 0.0857 rad/s · 0.01 s = 8.57e-4 rad and the others not at all
    q = np.array([0.5 * (lo + hi) for lo, hi in zip(LIMITS.lower, LIMITS.upper, strict=True)])
    want = q.copy()
    want[0] += 0.5
    step = limit_joint_step(q, [0.0] * 7, want, 0.01, LIMITS)
    assert step.bound == ("joint_velocity", "joint_acceleration")
    assert math.isclose(step.velocity[0], 8.57 * 0.01, rel_tol=1e-12)
    assert math.isclose(step.q[0] - q[0], 8.57 * 0.01 * 0.01, rel_tol=1e-9)
    assert all(v == 0.0 for v in step.velocity[1:])
