"""The vessel model (care_kb.sim.vessel): what a container holds at a tilt, its critical
angle, the flow over its lip — hand-checked cases and properties."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.sim.vessel import DISCHARGE_COEFFICIENT, GRAVITY, MIN_HEAD, Vessel, exit_speed, weir_flow

BOTTLE = Vessel.of_capacity(0.032, 7.0e-4, 0.012)  # objects/containers.ttl's bottle
CUP = Vessel(0.037, 0.08, 0.037)  # an open cylinder: mouth = inner radius


def test_capacity_sets_the_inner_height() -> None:
    assert BOTTLE.height == pytest.approx(7.0e-4 / (math.pi * 0.032**2))
    assert BOTTLE.capacity == pytest.approx(7.0e-4)


def test_critical_angle_of_a_half_full_bottle() -> None:
    # Half full, the surface passes through the cylinder's centre (0, H/2) at any tilt (the
    # cylinder is symmetric about it); it reaches the lip (m, H) when tan θ = (H/2) / m.
    expected = math.atan(BOTTLE.height / (2 * 0.012))  # 83.7° for this bottle
    assert BOTTLE.critical_angle(BOTTLE.capacity / 2) == pytest.approx(expected, abs=math.radians(0.2))
    assert math.degrees(expected) == pytest.approx(83.7, abs=0.1)


def test_critical_angle_of_a_half_full_open_cup() -> None:
    assert CUP.critical_angle(CUP.capacity / 2) == pytest.approx(math.atan(0.08 / (2 * 0.037)),
                                                                 abs=math.radians(0.2))


def test_held_volume_of_a_slightly_tilted_open_cup() -> None:
    # At 20° the plane through the lip (R, H) meets the axis at H − R tan θ and the side wall
    # only: the cylinder below it holds π R² (H − R tan θ).
    theta = math.radians(20.0)
    expected = math.pi * 0.037**2 * (0.08 - 0.037 * math.tan(theta))
    assert CUP.held(theta) == pytest.approx(expected, rel=2e-3)


def test_full_upright_nothing_upside_down() -> None:
    for vessel in (BOTTLE, CUP):
        assert vessel.held(0.0) == pytest.approx(vessel.capacity)
        assert vessel.held(math.pi) == pytest.approx(0.0, abs=1e-12)
        assert vessel.critical_angle(0.0) == pytest.approx(math.pi)
        assert vessel.critical_angle(vessel.capacity * 1.01) == 0.0


@given(st.floats(0.0, math.pi), st.floats(0.0, math.pi))
def test_held_volume_falls_with_the_tilt(a: float, b: float) -> None:
    lo, hi = sorted((a, b))
    assert BOTTLE.held(lo) >= BOTTLE.held(hi) - 1e-12


@given(st.floats(0.02, 0.98))
@settings(max_examples=60)
def test_nothing_flows_below_the_critical_angle(fraction: float) -> None:
    volume = fraction * BOTTLE.capacity
    critical = BOTTLE.critical_angle(volume)
    assert BOTTLE.outflow(volume, max(0.0, critical - math.radians(0.5))) == 0.0
    assert BOTTLE.outflow(volume, min(math.pi, critical + math.radians(3.0))) > 0.0


def test_the_flow_grows_with_the_tilt() -> None:
    volume = BOTTLE.capacity / 2
    critical = BOTTLE.critical_angle(volume)
    flows = [BOTTLE.outflow(volume, critical + math.radians(d)) for d in (1.0, 2.0, 4.0, 8.0)]
    assert flows == sorted(flows) and flows[0] < flows[-1]


def test_weir_flow_hand_checked() -> None:
    # Q = C_d · 2/3 · √(2g) · (2m) · h^1.5 at h = 5 mm over a 12 mm-radius mouth
    expected = DISCHARGE_COEFFICIENT * (2 / 3) * math.sqrt(2 * GRAVITY) * 0.024 * 0.005**1.5
    assert weir_flow(0.005, 0.012) == pytest.approx(expected)
    assert expected == pytest.approx(1.503e-5, rel=1e-3)
    assert weir_flow(MIN_HEAD / 2, 0.012) == 0.0
    # continuous where the mouth drowns (head = its diameter)
    assert weir_flow(0.024 - 1e-9, 0.012) == pytest.approx(weir_flow(0.024 + 1e-9, 0.012), rel=1e-6)


def test_exit_speed_is_torricellis() -> None:
    assert exit_speed(0.05) == pytest.approx(math.sqrt(2 * 9.81 * 0.05))
    assert exit_speed(-1.0) == 0.0


def test_a_vessel_refuses_a_mouth_wider_than_itself() -> None:
    with pytest.raises(ValueError, match="mouth radius"):
        Vessel(0.03, 0.1, 0.05)
