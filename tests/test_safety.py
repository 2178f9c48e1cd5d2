"""The safety filter: hand-checked cases and hypothesis properties over any command stream."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.control.frame_motion import clamp_joint_step, frame_twist
from care_kb.control.safety import SafetyFilter, SafetyLimits

LIM = SafetyLimits(
    max_linear_velocity=0.2,
    max_angular_velocity=1.0,
    max_linear_acceleration=2.0,
    max_angular_acceleration=5.0,
    workspace=((-0.5, -0.5, 0.0), (0.5, 0.5, 1.0)),
    deadman_timeout=0.5,
    max_command_norm=10.0,
)
TOL = 1e-9
EXAMPLES = int(os.environ.get("SAFETY_EXAMPLES", "200"))


def kinds(events):
    return [e.kind for e in events]


def run(filt, commands, dt=0.01, t0=0.0):
    outs, evs = [], []
    for i, u in enumerate(commands):
        out, ev = filt.filter(u, dt, t0 + (i + 1) * dt)
        outs.append(out)
        evs.extend(ev)
    return outs, evs


# -- hand-checked ---------------------------------------------------------------------------------


def test_small_command_passes_after_ramp():
    f = SafetyFilter(LIM)
    u = np.array([0.05, 0, 0, 0, 0, 0.2])
    outs, _ = run(f, [u] * 10)
    # 2 m/s² · 0.01 s = 0.02 m/s per step: 0.05 reached on the third step
    assert outs[0][0] == pytest.approx(0.02)
    assert outs[1][0] == pytest.approx(0.04)
    assert np.allclose(outs[-1], u)


def test_velocity_limit_keeps_direction():
    f = SafetyFilter(LIM)
    u = np.array([3.0, 4.0, 0, 0, 0, 0])  # 5 m/s, accepted (< 10) but over 0.2
    outs, evs = run(f, [u] * 50)
    assert np.allclose(outs[-1][:3], [0.12, 0.16, 0.0])
    assert kinds(evs).count("velocity_limited") == 1  # reported when it begins, not every step
    assert "acceleration_limited" in kinds(evs)


@pytest.mark.parametrize(
    "bad",
    [
        [math.nan, 0, 0, 0, 0, 0],
        [0, 0, math.inf, 0, 0, 0],
        [0, 0, 0, 0, -math.inf, 0],
        [11.0, 0, 0, 0, 0, 0],  # linear norm over max_command_norm
        [0, 0, 0, 8.0, 8.0, 0],  # angular norm 11.3 over max_command_norm
        [0.1, 0.0, 0.0],  # wrong shape
        "fast",
    ],
)
def test_rejected_commands_hold(bad):
    f = SafetyFilter(LIM)
    out, ev = f.filter(bad, 0.01, 0.01)
    assert np.all(out == 0.0)  # from rest: no motion at all
    assert kinds(ev) == ["rejected_command"]
    assert f.holding


def test_rejection_while_moving_is_a_controlled_stop():
    f = SafetyFilter(LIM)
    run(f, [np.array([0.2, 0, 0, 0, 0, 0])] * 20)
    out, ev = f.filter([math.nan] * 6, 0.01, 0.3)
    assert "rejected_command" in kinds(ev)
    assert out[0] == pytest.approx(0.18)  # decelerates at the acceleration limit
    outs, _ = run(f, [None] * 20, t0=0.3)
    assert np.all(outs[-1] == 0.0)


def test_zero_order_hold_then_deadman():
    f = SafetyFilter(LIM)
    u = np.array([0.1, 0, 0, 0, 0, 0])
    run(f, [u] * 10)  # last command at t = 0.1
    outs, evs = run(f, [None] * 100, t0=0.1)  # silence from t = 0.11 to 1.1
    held = outs[: int(0.5 / 0.01) - 1]
    assert all(np.allclose(o, u) for o in held)  # held while within the timeout
    assert kinds(evs).count("deadman_hold") == 1
    assert np.all(outs[-1] == 0.0)
    hold_event = next(e for e in evs if e.kind == "deadman_hold")
    assert hold_event.silent_for > 0.5
    out, ev = f.filter(u, 0.01, 1.2)
    assert kinds(ev)[0] == "deadman_released" and out[0] > 0


def test_no_command_yet_holds_quietly():
    f = SafetyFilter(LIM)
    outs, evs = run(f, [None] * 100)
    assert all(np.all(o == 0) for o in outs) and evs == []


def test_rejected_commands_do_not_feed_the_deadman():
    f = SafetyFilter(LIM)
    run(f, [np.array([0.1, 0, 0, 0, 0, 0])])
    outs, _ = run(f, [[math.nan] * 6] * 100, t0=0.01)
    assert np.all(outs[-1] == 0.0)


def test_dt_zero_cannot_change_output_and_bad_dt_raises():
    f = SafetyFilter(LIM)
    out, _ = f.filter([0.1, 0, 0, 0, 0, 0], 0.0, 0.0)
    assert np.all(out == 0.0)
    for dt in (-0.01, math.nan, math.inf):
        with pytest.raises(ValueError, match="dt"):
            f.filter(None, dt, 0.0)


def test_events_are_json_serialisable():
    f = SafetyFilter(LIM)
    _, e1 = f.filter([math.nan] * 6, 0.01, 0.01)
    _, e2 = f.filter([5.0, 0, 0, 0, 0, 0], 0.01, 0.02)
    _, e3 = f.clamp_to_workspace(np.eye(4) + np.pad(np.array([[2.0], [0], [0]]), ((0, 1), (3, 0))), 0.02)
    text = json.dumps([e.to_dict() for e in e1 + e2 + e3])
    back = json.loads(text)
    assert {d["kind"] for d in back} == {
        "rejected_command",
        "velocity_limited",
        "acceleration_limited",
        "workspace_clamped",
    }
    assert all("t" in d for d in back)


def test_workspace_clamp():
    f = SafetyFilter(LIM)
    T = np.eye(4)
    T[:3, :3] = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    T[:3, 3] = [0.7, -0.1, -0.2]
    out, ev = f.clamp_to_workspace(T)
    assert np.allclose(out[:3, 3], [0.5, -0.1, 0.0])
    assert np.array_equal(out[:3, :3], T[:3, :3])
    assert kinds(ev) == ["workspace_clamped"]
    assert ev[0].requested == (0.7, -0.1, -0.2)
    _, ev2 = f.clamp_to_workspace(T)  # still outside: not reported again
    assert ev2 == []
    inside = np.eye(4)
    inside[:3, 3] = [0.1, 0.1, 0.5]
    same, ev3 = f.clamp_to_workspace(inside)
    assert np.array_equal(same, inside) and ev3 == []
    with pytest.raises(ValueError, match="frame"):
        f.clamp_to_workspace(np.full((4, 4), math.nan))
    free = SafetyFilter(SafetyLimits())
    far = np.eye(4)
    far[:3, 3] = [9, 9, 9]
    assert np.array_equal(free.clamp_to_workspace(far)[0], far)


def test_clamp_joint_step():
    q0 = np.zeros(3)
    assert np.allclose(clamp_joint_step(q0, [0.01, -0.02, 0.0], 0.05), [0.01, -0.02, 0.0])
    # scaled by one factor: direction kept, the largest joint step equals the bound
    out = clamp_joint_step(q0, [0.2, -0.1, 0.0], 0.05)
    assert np.allclose(out, [0.05, -0.025, 0.0])
    per_joint = clamp_joint_step(q0, [0.2, 0.2, 0.2], [0.1, 0.05, 0.2])
    assert np.allclose(per_joint, [0.05, 0.05, 0.05])
    assert np.array_equal(clamp_joint_step(q0, [math.nan, 0, 0], 0.05), q0)
    with pytest.raises(ValueError):
        clamp_joint_step(q0, [0, 0], 0.05)
    with pytest.raises(ValueError):
        clamp_joint_step(q0, q0, 0.0)


def test_limits_validated():
    with pytest.raises(ValueError, match="max_linear_velocity"):
        SafetyLimits(max_linear_velocity=-1.0)
    with pytest.raises(ValueError, match="workspace"):
        SafetyLimits(workspace=((1, 0, 0), (0, 1, 1)))


# -- properties ------------------------------------------------------------------------------------

finite = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False)
weird = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, 1e-300])
component = st.one_of(finite, finite, finite, weird)
command = st.one_of(
    st.none(),  # silence
    st.lists(component, min_size=6, max_size=6),
    st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6),  # jitter around the limits
    st.lists(finite, min_size=0, max_size=8),  # wrong shapes
)
stream = st.lists(st.tuples(command, st.sampled_from([0.001, 0.004, 0.01, 0.02, 0.1, 0.0])), max_size=120)


@settings(max_examples=EXAMPLES, deadline=None)
@given(stream)
def test_property_never_over_velocity_or_acceleration(steps):
    f = SafetyFilter(LIM)
    prev = np.zeros(6)
    now = 0.0
    for u, dt in steps:
        now += dt
        out, events = f.filter(u, dt, now)
        assert out.shape == (6,) and np.all(np.isfinite(out))
        assert np.linalg.norm(out[:3]) <= LIM.max_linear_velocity + TOL
        assert np.linalg.norm(out[3:]) <= LIM.max_angular_velocity + TOL
        assert np.linalg.norm(out[:3] - prev[:3]) <= LIM.max_linear_acceleration * dt + TOL
        assert np.linalg.norm(out[3:] - prev[3:]) <= LIM.max_angular_acceleration * dt + TOL
        json.dumps([e.to_dict() for e in events])
        prev = out


@settings(max_examples=EXAMPLES, deadline=None)
@given(st.lists(command, min_size=1, max_size=40), st.floats(0.0, 0.5))
def test_property_deadman_holds(steps, silence):
    """Whatever came before, silence longer than the timeout (plus the stopping time) ends at rest."""
    f = SafetyFilter(LIM)
    dt, now = 0.01, 0.0
    for u in steps:
        now += dt
        f.filter(u, dt, now)
    stop_time = max(
        LIM.max_linear_velocity / LIM.max_linear_acceleration,
        LIM.max_angular_velocity / LIM.max_angular_acceleration,
    )
    n = int((LIM.deadman_timeout + stop_time + silence) / dt) + 2
    out = f.output
    for _ in range(n):
        now += dt
        out, _ = f.filter(None, dt, now)
    assert np.all(out == 0.0)
    assert f.holding


@settings(max_examples=EXAMPLES, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=3, max_size=3))
def test_property_workspace_clamp_inside(p):
    f = SafetyFilter(LIM)
    T = np.eye(4)
    T[:3, 3] = p
    out, _ = f.clamp_to_workspace(T)
    lo, hi = (np.array(b) for b in LIM.workspace)
    assert np.all(out[:3, 3] >= lo) and np.all(out[:3, 3] <= hi)


@settings(max_examples=EXAMPLES, deadline=None)
@given(
    st.lists(st.floats(-3, 3), min_size=7, max_size=7),
    st.lists(st.one_of(st.floats(-10, 10), weird), min_size=7, max_size=7),
    st.floats(0.001, 0.5),
)
def test_property_joint_step_bounded(q0, q1, m):
    out = clamp_joint_step(q0, q1, m)
    assert np.all(np.isfinite(out))
    assert np.max(np.abs(out - np.array(q0))) <= m + 1e-9


@settings(max_examples=EXAMPLES, deadline=None)
@given(
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.floats(0.0, 3.1),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.floats(0.001, 0.1),
)
def test_property_frame_twist_inverts_apply_twist(p0, axis, angle, dp, dt):
    from care_kb.geometry import apply_twist, rodrigues

    k = np.array(axis)
    if np.linalg.norm(k) < 1e-3:
        k = np.array([0.0, 0.0, 1.0])
    k = k / np.linalg.norm(k)
    T = np.eye(4)
    T[:3, :3] = rodrigues([0.3, -0.5, 0.8], 1.1)
    T[:3, 3] = p0
    u = np.concatenate([np.array(dp) / dt, k * angle / dt])
    T2 = apply_twist(T, u, dt)
    back = frame_twist(T, T2, dt)
    assert np.allclose(apply_twist(T, back, dt), T2, atol=1e-7)


def test_frame_twist_cases():
    T = np.eye(4)
    T2 = np.eye(4)
    T2[:3, 3] = [0.01, 0, 0]
    T2[:3, :3] = [[-1, 0, 0], [0, -1, 0], [0, 0, 1]]  # yaw by π
    u = frame_twist(T, T2, 0.1)
    assert np.allclose(u[:3], [0.1, 0, 0])
    assert np.allclose(np.abs(u[3:]), [0, 0, math.pi / 0.1])
    bad = np.full((4, 4), math.nan)
    assert not np.all(np.isfinite(frame_twist(T, bad, 0.1)))
    with pytest.raises(ValueError, match="dt"):
        frame_twist(T, T2, 0.0)


def test_hold_by_the_caller_stops_and_ramps_up_from_rest():
    f = SafetyFilter(LIM)
    run(f, [np.array([0.2, 0, 0, 0, 0, 0])] * 20)
    ev = f.hold(0.25, "ik_failure")
    assert ev.to_dict() == {"kind": "hold", "t": 0.25, "reason": "ik_failure"}
    assert f.holding and np.all(f.output == 0.0)
    out, _ = f.filter(None, 0.01, 0.26)
    assert np.all(out == 0.0)  # holds without a new command
    out, _ = f.filter([0.2, 0, 0, 0, 0, 0], 0.01, 0.27)
    assert out[0] == pytest.approx(0.02)
