"""The SpaceMouse device through pyspacemouse's interface, with a fake HID device behind it."""

from __future__ import annotations

import math

import numpy as np
import pyspacemouse
import pytest

from care_kb.devices import SpaceMouseDevice, open_device
from care_kb.errors import UserError


class FakeMouse:
    """Stands in for ``pyspacemouse.SpaceMouseDevice``: ``read()`` → ``SpaceMouseState``."""

    def __init__(self, states):
        self.states = list(states)
        self.closed = False
        self.name = "SpaceMouse Compact"

    def read(self):
        return self.states.pop(0) if len(self.states) > 1 else self.states[0]

    def close(self):
        self.closed = True


def state(**axes):
    return pyspacemouse.SpaceMouseState(t=0.0, buttons=pyspacemouse.ButtonState([0, 1]), **axes)


@pytest.fixture
def fake(monkeypatch):
    calls = {}

    def install(states):
        mouse = FakeMouse(states)

        def fake_open(**kwargs):
            calls.update(kwargs)
            return mouse

        monkeypatch.setattr(pyspacemouse, "open", fake_open)
        return mouse

    install.calls = calls
    return install


def test_opens_with_the_z_up_convention_and_maps_axes(fake):
    mouse = fake([state(x=0.0, y=1.0, z=0.0)])
    dev = SpaceMouseDevice(deadband=0.0)
    assert fake.calls["axis_convention"] == pyspacemouse.AxisConvention.HID_Z_UP
    assert dev.name == "spacemouse:SpaceMouse Compact"
    # pushed away, view_yaw = 0: world +x at full scale 0.15 m/s
    assert np.allclose(dev.read(0.0), [0.15, 0, 0, 0, 0, 0])
    mouse.states = [state(x=1.0, z=-0.5)]
    assert np.allclose(dev.read(0.1), [0, -0.15, -0.075, 0, 0, 0])  # right → −y, down → −z
    assert dev.buttons == [0, 1]
    dev.close()
    assert mouse.closed and dev.read(0.2) is None


def test_rotations_only_with_the_mask_and_view_yaw(fake):
    fake([state(y=1.0, roll=0.5, yaw=1.0)])
    dev = SpaceMouseDevice(dof="xyzrpy", view_yaw=math.pi / 2, deadband=0.0)
    # looking along world +y: away → +y; roll about the viewer's right (world +x)
    assert np.allclose(dev.read(0.0), [0, 0.15, 0, 0.3, 0, 0.6])
    assert np.allclose(SpaceMouseDevice(deadband=0.0).read(0.0)[3:], 0.0)  # default "xyz"


def test_deadband_in_device_units(fake):
    fake([state(x=0.04, y=0.55)])
    u = SpaceMouseDevice(deadband=0.05).read(0.0)
    assert np.allclose(u, [0.5 * 0.15, 0, 0, 0, 0, 0])


def test_legacy_convention_is_converted(monkeypatch):
    mouse = FakeMouse([state(x=0.2, y=0.3, z=0.4, roll=0.1, pitch=0.2, yaw=0.3)])

    def old_open():  # an old pyspacemouse.open without axis_convention
        return mouse

    monkeypatch.setattr(pyspacemouse, "open", old_open)
    u = SpaceMouseDevice(dof="xyzrpy", deadband=0.0, scale_linear=1.0, scale_angular=1.0).read(0.0)
    # HID_Z_UP rotations from legacy: roll = −pitch, pitch = roll, yaw = −yaw; then the view map
    device = np.array([0.2, 0.3, 0.4, -0.2, 0.1, -0.3])
    expected = np.concatenate([[device[1], -device[0], device[2]], [device[4], -device[3], device[5]]])
    assert np.allclose(u, expected)


@pytest.mark.parametrize(
    "failure",
    [RuntimeError("No connected or supported devices found."), OSError("hidapi missing"), None],
)
def test_no_device_is_a_clear_error(monkeypatch, failure):
    def failing_open(**kwargs):
        if failure is None:
            return None
        raise failure

    monkeypatch.setattr(pyspacemouse, "open", failing_open)
    with pytest.raises(
        UserError, match=r"no SpaceMouse found: .*; connect one or use --input keyboard\|scripted"
    ):
        SpaceMouseDevice()


def test_real_open_without_hardware_is_a_clear_error():
    with pytest.raises(UserError, match="no SpaceMouse found"):
        SpaceMouseDevice()


def test_factory_and_auto(fake, monkeypatch):
    fake([state(z=1.0)])
    dev = open_device("spacemouse", seed=1, physics_client=0)  # options for other devices are dropped
    assert isinstance(dev, SpaceMouseDevice)
    auto = open_device("auto")
    assert isinstance(auto, SpaceMouseDevice)
