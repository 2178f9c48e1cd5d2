"""What a BCI or a tremor adds to the scripted person's commands (care_kb.devices.impairments),
checked by hand: the hold at the update rate, the delay, the bias's angle, the tremor's
frequency, the pauses' length, the speed noise, and perception's constant errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.devices import Observation, ScriptedOperator, SubGoal
from care_kb.devices.scripted import OperatorParams
from care_kb.errors import UserError

DT = 0.01
FAR = np.array([100.0, 0.0, 0.0])
"""A target the person never reaches: the intended command always points along +x, full speed."""


def commands(op: ScriptedOperator, seconds: float, ee: np.ndarray | None = None,
             objects: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Times and commands of ``op`` watching a hand that stays at ``ee`` (no motion: each
    command is what the person means from the same place)."""
    ee = np.zeros(3) if ee is None else ee
    times, out = [], []
    t = 0.0
    while t < seconds - 1e-9:
        t = round(t + DT, 10)
        op.observe(Observation(ee_position=ee.copy(), objects=objects or {}), t)
        times.append(t)
        out.append(op.read(t).copy())
    return np.array(times), np.array(out)


def quiet(**kw: float) -> dict[str, float]:
    """A person without wander, wrong moves or delay, plus ``kw``."""
    return {"direction_noise": 0.0, "wrong_move_rate": 0.0, "reaction_delay": 0.0, **kw}


def test_a_bci_command_is_piecewise_constant_at_its_update_rate() -> None:
    op = ScriptedOperator([FAR], seed=3, update_rate=25.0, **{**quiet(), "direction_noise": 0.5})
    t, u = commands(op, 4.0)
    changes = t[1:][np.any(u[1:] != u[:-1], axis=1)]
    # the wander changes the intended command every step; it reaches the output only every 40 ms
    assert len(changes) == pytest.approx(4.0 * 25, abs=2)
    gaps = np.diff(changes)
    assert np.all(gaps >= 0.04 - 1e-9) and np.all(gaps <= 0.05 + 1e-9)  # the 100 Hz loop's grid
    assert np.mean(gaps) == pytest.approx(0.04, abs=0.001)


@pytest.mark.parametrize("rate", [20.0, 33.0, 50.0])
def test_updates_keep_the_rate_on_a_coarser_loop_grid(rate: float) -> None:
    op = ScriptedOperator([FAR], seed=1, update_rate=rate, **{**quiet(), "direction_noise": 0.5})
    _, u = commands(op, 6.0)
    n = 1 + int(np.sum(np.any(u[1:] != u[:-1], axis=1)))
    assert n == pytest.approx(6.0 * rate, rel=0.03)


def test_the_delay_shows() -> None:
    # The bottle the person aims at jumps from +x to +y at t = 1 s; with a 0.3 s delay and a
    # 50 Hz decoder the command turns between 1.3 s and 1.3 s + one update.
    op = ScriptedOperator([lambda o: o.position_of("bottle")], seed=0, update_rate=50.0,
                          **quiet(reaction_delay=0.3))
    t, ee = 0.0, np.zeros(3)
    turned = None
    while t < 2.5:
        t = round(t + DT, 10)
        where = [1.0, 0.0, 0.0] if t < 1.0 else [0.0, 1.0, 0.0]
        T = np.eye(4)
        T[:3, 3] = where
        op.observe(Observation(ee_position=ee, objects={"bottle": T}), t)
        u = op.read(t)
        if turned is None and u[1] > abs(u[0]):
            turned = t
    assert turned is not None
    assert 1.3 - 1e-9 <= turned <= 1.3 + 0.02 + DT + 1e-9


@given(bias=st.floats(-1.2, 1.2), heading=st.floats(-math.pi, math.pi))
@settings(max_examples=40, deadline=None)
def test_the_bias_turns_a_noiseless_command_by_exactly_its_angle(bias: float, heading: float) -> None:
    target = 10.0 * np.array([math.cos(heading), math.sin(heading), 0.0])
    op = ScriptedOperator([target], seed=0, direction_bias=bias, **quiet())
    _, u = commands(op, 0.05)
    got = math.atan2(u[-1][1], u[-1][0]) - heading
    assert math.remainder(got, 2 * math.pi) == pytest.approx(bias, abs=1e-9)
    assert np.linalg.norm(u[-1][:3]) == pytest.approx(0.08)  # the speed is kept
    assert u[-1][2] == pytest.approx(0.0, abs=1e-12)  # about the vertical: nothing up or down


def test_the_bias_shifts_the_mean_direction_by_the_stated_angle_under_noise() -> None:
    # The same person (seed) with and without the bias: the wander is the same draw (the
    # impairments have their own random stream), so the mean direction turns by the bias.
    bias = math.radians(10.0)
    noisy = {**quiet(), "direction_noise": 0.3}
    _, u = commands(ScriptedOperator([FAR], seed=7, direction_bias=bias, **noisy), 60.0)
    _, v = commands(ScriptedOperator([FAR], seed=7, **noisy), 60.0)
    assert not np.allclose(v[:, 1], 0.0)  # it does wander
    mean, mean0 = u[:, :2].mean(axis=0), v[:, :2].mean(axis=0)
    shift = math.atan2(mean[1], mean[0]) - math.atan2(mean0[1], mean0[0])
    assert shift == pytest.approx(bias, abs=1e-9)
    assert np.linalg.norm(mean) == pytest.approx(np.linalg.norm(mean0))


def test_the_tremor_spectrum_peaks_at_its_frequency() -> None:
    f, a = 6.0, 0.03
    # The person holds the hand at the target (no intended motion): what is left is the tremor.
    op = ScriptedOperator([SubGoal(np.zeros(3), dwell=1e9)], seed=2, tremor_frequency=f,
                          tremor_amplitude=a, **quiet())
    _, u = commands(op, 20.0)
    x = u[:, :3] @ op.impairments.tremor_axis
    spectrum = np.abs(np.fft.rfft(x)) * 2.0 / len(x)
    freqs = np.fft.rfftfreq(len(x), DT)
    assert freqs[np.argmax(spectrum)] == pytest.approx(f, abs=0.05)
    assert spectrum.max() == pytest.approx(a, rel=0.02)  # its amplitude, m/s
    assert np.allclose(u[:, :3] - np.outer(x, op.impairments.tremor_axis), 0.0, atol=1e-12)  # one direction


def test_a_tremor_on_top_of_a_reach_still_peaks_at_its_frequency() -> None:
    op = ScriptedOperator([FAR], seed=4, tremor_frequency=4.5, tremor_amplitude=0.02,
                          **{**quiet(), "direction_noise": 0.25})
    _, u = commands(op, 20.0)
    x = u[:, :3] @ op.impairments.tremor_axis
    x = x - x.mean()
    spectrum = np.abs(np.fft.rfft(x))
    freqs = np.fft.rfftfreq(len(x), DT)
    above = freqs > 1.0  # the wander is slow (tau 0.5 s)
    assert freqs[above][np.argmax(spectrum[above])] == pytest.approx(4.5, abs=0.05)


def test_pauses_give_zero_commands_for_their_duration() -> None:
    op = ScriptedOperator([FAR], seed=5, pause_rate=0.2, pause_duration=0.7, **quiet())
    _, u = commands(op, 60.0)
    zero = np.all(u == 0.0, axis=1)
    assert not zero[0]  # it commands from the first step (no delay)
    runs, n = [], 0
    for z in zero:
        if z:
            n += 1
        elif n:
            runs.append(n)
            n = 0
    cut_short = n > 0  # still pausing when the run ended
    assert op.impairments.pauses == len(runs) + cut_short >= 5  # ~12 expected in 60 s
    assert all(r == 70 for r in runs)  # 0.7 s at 100 Hz, every one
    assert np.all(np.linalg.norm(u[~zero][:, :3], axis=1) == pytest.approx(0.08))  # full speed otherwise


def test_speed_noise_changes_the_speed_not_the_direction() -> None:
    op = ScriptedOperator([FAR], seed=6, speed_noise=0.3, **quiet())
    _, u = commands(op, 120.0)
    speed = np.linalg.norm(u[:, :3], axis=1)
    assert np.allclose(u[:, 1:3], 0.0) and np.all(u[:, 0] >= 0.0)  # always straight at the target
    assert speed.mean() == pytest.approx(0.08, rel=0.1)
    assert speed.std() / 0.08 == pytest.approx(0.3, rel=0.25)


def test_perception_noise_misplaces_each_object_by_its_own_constant_error() -> None:
    T = np.eye(4)
    T[:3, 3] = [0.5, 0.2, 0.7]
    seen: list[Observation] = []

    class Watching(ScriptedOperator):
        def _perceived(self, now: float) -> Observation | None:
            o = super()._perceived(now)
            if o is not None:
                seen.append(o)
            return o

    op = Watching([FAR], seed=9, perception_noise=0.01, **quiet())
    commands(op, 0.5, objects={"bottle": T, "bowl": T})
    errors = {name: seen[-1].objects[name][:3, 3] - T[:3, 3] for name in ("bottle", "bowl")}
    assert all(np.allclose(o.objects["bottle"][:3, 3] - T[:3, 3], errors["bottle"]) for o in seen)
    assert not np.allclose(errors["bottle"], errors["bowl"])  # one error per object
    assert np.array_equal(seen[-1].objects["bottle"][:3, :3], T[:3, :3])  # orientation as it is
    # the same seed and name give the same error, whatever else is in view
    again = Watching([FAR], seed=9, perception_noise=0.01, **quiet())
    seen.clear()
    commands(again, 0.2, objects={"bottle": T})
    assert np.allclose(seen[-1].objects["bottle"][:3, 3] - T[:3, 3], errors["bottle"])
    # its spread is the stated one (many objects, one seed)
    many = {f"o{i}": T for i in range(400)}
    wide = Watching([FAR], seed=1, perception_noise=0.01, **quiet())
    seen.clear()
    commands(wide, 0.05, objects=many)
    spread = np.array([seen[-1].objects[k][:3, 3] - T[:3, 3] for k in many])
    assert spread.std() == pytest.approx(0.01, rel=0.1)


def test_everything_off_by_default_and_checked() -> None:
    p = OperatorParams()
    assert (p.update_rate, p.speed_noise, p.direction_bias, p.pause_rate, p.tremor_amplitude,
            p.perception_noise) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert OperatorParams(direction_bias=-0.2).direction_bias == -0.2  # either side
    with pytest.raises(UserError, match=r"direction_bias expected a finite angle within ±π"):
        OperatorParams(direction_bias=4.0)
    with pytest.raises(UserError, match="tremor_frequency expected a finite number >= 0"):
        OperatorParams(tremor_frequency=-6.0)
