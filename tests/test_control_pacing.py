"""The real-time loop: pacing against a clock, overruns, the real-time factor, physics kept
at its own rate, devices read in their own thread."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from care_kb.control.pacing import MAX_LAG_PERIODS, Pacer
from care_kb.control.run import run
from care_kb.control.session import Session
from care_kb.control.tasks import task
from care_kb.devices.base import InputDevice
from care_kb.devices.threaded import ThreadedDevice


class FakeClock:
    """Wall time that moves only when the loop sleeps or a step 'takes' time."""

    def __init__(self) -> None:
        self.now = 0.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += seconds


def test_a_paced_loop_sleeps_to_the_schedule_and_keeps_the_wall_clock() -> None:
    clock = FakeClock()
    pacer = Pacer(100.0, paced=True, clock=clock, sleep=clock.sleep)
    for k in range(1, 51):
        pacer.begin()
        clock.now += 0.004  # each step takes 4 ms of the 10 ms period
        pacer.end(k * 0.01)
    assert clock.slept == pytest.approx([0.006] * 50)
    timing = pacer.timing
    assert timing.wall_seconds == pytest.approx(0.5)
    assert timing.realtime_factor == pytest.approx(1.0)
    assert timing.overruns == 0
    assert timing.percentile(50) == pytest.approx(4.0)


class TickingClock(FakeClock):
    """A clock that also moves by ``tick`` each time it is read (a loop polling it)."""

    def __init__(self, tick: float) -> None:
        super().__init__()
        self.tick = tick
        self.reads = 0

    def __call__(self) -> float:
        self.reads += 1
        self.now += self.tick
        return self.now


def test_a_spinning_pacer_sleeps_short_of_the_deadline_and_polls_the_rest() -> None:
    clock = TickingClock(1e-4)
    pacer = Pacer(100.0, paced=True, clock=clock, sleep=clock.sleep, spin=0.002)
    for k in range(1, 51):
        pacer.begin()
        clock.now += 0.004
        pacer.end(k * 0.01)
    # each period: 4 ms of work and the clock's reads (0.1 ms each), a sleep to 2 ms before
    # the deadline (10 − 4 − 0.2 − 2 = 3.8 ms; the polls may overshoot the deadline by a read)
    assert len(clock.slept) == 50 and all(0.0036 - 1e-9 <= s <= 0.0038 + 1e-9 for s in clock.slept)
    assert clock.reads > 50 * 15  # ~20 polls of 0.1 ms per period
    assert pacer.timing.wall_seconds == pytest.approx(0.5, abs=2e-4)
    assert pacer.timing.overruns == 0
    late = Pacer(100.0, paced=True, clock=clock, sleep=clock.sleep, spin=0.002)
    clock.slept.clear()
    late.begin()
    clock.now += 0.009  # 1 ms left: less than the spin, so no sleep at all
    late.end(0.01)
    assert clock.slept == []


def test_a_slow_step_is_an_overrun_and_the_next_step_catches_up_without_sleeping() -> None:
    clock = FakeClock()
    pacer = Pacer(100.0, paced=True, clock=clock, sleep=clock.sleep)
    durations = [0.004, 0.015, 0.002, 0.004]  # the second overruns by 5 ms; the third makes it up
    for k, d in enumerate(durations, start=1):
        pacer.begin()
        clock.now += d
        pacer.end(k * 0.01)
    assert pacer.timing.overruns == 1
    # step 1 ends at 4 ms (sleeps 6), step 2 at 25 ms (due 20: no sleep), step 3 at 27 ms (due 30: 3)
    assert clock.slept == pytest.approx([0.006, 0.003, 0.006])
    assert pacer.timing.wall_seconds == pytest.approx(0.04)


def test_a_loop_far_behind_drops_its_lag_instead_of_racing() -> None:
    clock = FakeClock()
    pacer = Pacer(100.0, paced=True, clock=clock, sleep=clock.sleep)
    pacer.begin()
    clock.now += 0.01 * (MAX_LAG_PERIODS + 3)  # one step took 8 periods
    pacer.end(0.01)
    pacer.begin()
    clock.now += 0.001
    pacer.end(0.02)
    assert clock.slept == pytest.approx([0.009])  # a full period after the slow step, not 0
    assert pacer.timing.realtime_factor < 0.5


def test_an_unpaced_loop_never_sleeps() -> None:
    clock = FakeClock()
    pacer = Pacer(100.0, paced=False, clock=clock, sleep=clock.sleep)
    for k in range(1, 11):
        pacer.begin()
        clock.now += 0.001
        pacer.end(k * 0.01)
    assert clock.slept == []
    assert pacer.timing.realtime_factor == pytest.approx(10.0)


class Still(InputDevice):
    name = "still"

    def _read_raw(self, now: float) -> np.ndarray:
        return np.zeros(6)


def test_a_paced_run_follows_the_clock_and_physics_keeps_its_own_rate() -> None:
    clock = FakeClock()
    with Session.from_scene("pouring") as session:
        physics_steps = []
        step = session.sim.step
        session.sim.step = lambda n=1: (physics_steps.append(n), step(n))[1]  # type: ignore[method-assign]
        pacer = Pacer(100.0, paced=True, clock=clock, sleep=clock.sleep)
        summary = run(session, task("pour"), Still(), seconds=0.5, dt=0.01, paced=True, pacer=pacer)
    assert summary.timing is not None and summary.timing.paced
    assert summary.timing.wall_seconds == pytest.approx(summary.seconds, abs=0.011)
    # 50 control steps of 10 ms at the simulator's 240 Hz: 120 physics steps in all
    assert sum(physics_steps) == pytest.approx(120, abs=2)


def test_physics_keeps_its_own_rate_in_an_unpaced_run_too() -> None:
    """0.2 simulated seconds are 48 of the simulator's 1/240 s steps, however fast the loop."""
    with Session.from_scene("pouring") as session:
        physics_steps = []
        step = session.sim.step
        session.sim.step = lambda n=1: (physics_steps.append(n), step(n))[1]  # type: ignore[method-assign]
        summary = run(session, task("pour"), Still(), seconds=0.2, dt=0.01)
    assert summary.timing is not None and not summary.timing.paced
    assert len(summary.timing.step_ms) == 20
    assert sum(physics_steps) == round(0.2 * 240)


def test_the_set_up_is_frozen_out_of_the_collector_during_the_run_and_thawed_after() -> None:
    """A full collection walks every object the set-up built (0.3-0.8 s): not mid-run."""
    import gc

    with Session.from_scene("pouring") as session:
        during: list[int] = []
        run(session, task("pour"), Still(), seconds=0.05, dt=0.01,
            on_step=lambda report: during.append(gc.get_freeze_count()))
        assert min(during) > 50_000  # the KB, its shadow, the intention graph, the robot …
        assert gc.get_freeze_count() == 0


class Gated(InputDevice):
    """A device whose read blocks until the test opens the gate."""

    name = "gated"

    def __init__(self) -> None:
        super().__init__(dof="xyz")
        self.gate = threading.Event()
        self.reads = 0

    def _read_raw(self, now: float) -> np.ndarray:
        self.gate.wait()
        self.reads += 1
        return np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])


def test_a_blocked_device_never_blocks_the_loop_and_its_newest_command_arrives() -> None:
    device = Gated()
    threaded = ThreadedDevice(device, poll=0.001)
    try:
        assert threaded.read(0.0) is None  # the device is stuck in its read: nothing new, no wait
        device.gate.set()
        while device.reads < 2:
            threading.Event().wait(0.001)
        u = threaded.read(0.01)
        assert u is not None and u[0] == pytest.approx(0.1)
    finally:
        threaded.close()


class Broken(InputDevice):
    name = "broken"

    def _read_raw(self, now: float) -> np.ndarray:
        raise RuntimeError("the cable came out")


def test_a_device_error_reaches_the_loop() -> None:
    threaded = ThreadedDevice(Broken(), poll=0.001)
    threaded._thread.join(timeout=5.0)
    with pytest.raises(RuntimeError, match="cable"):
        threaded.read(0.0)
    threaded.close()
