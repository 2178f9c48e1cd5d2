"""The keyboard device: PyBullet GUI key events (faked) and a real pseudo-terminal."""

from __future__ import annotations

import os
import pty
import termios

import numpy as np
import pybullet as p
import pytest

from care_kb.devices import KeyboardDevice, open_device
from care_kb.errors import UserError

DOWN = p.KEY_IS_DOWN
TRIG = p.KEY_WAS_TRIGGERED


# -- GUI ------------------------------------------------------------------------------------------


@pytest.fixture
def gui_keys(monkeypatch):
    """Replace pybullet.getKeyboardEvents; the test sets the held keys."""
    held: dict[int, int] = {}
    seen = {}

    def fake(physicsClientId=0):
        seen["client"] = physicsClientId
        return dict(held)

    monkeypatch.setattr(p, "getKeyboardEvents", fake)
    held_seen = (held, seen)
    return held_seen


def test_gui_arrows_and_up_down(gui_keys):
    held, seen = gui_keys
    dev = KeyboardDevice(gui=True, physics_client=7)
    assert dev.read(0.0).tolist() == [0.0] * 6 and seen["client"] == 7
    held[p.B3G_UP_ARROW] = DOWN
    assert np.allclose(dev.read(0.1), [0.1, 0, 0, 0, 0, 0])  # away = world +x
    held[p.B3G_LEFT_ARROW] = DOWN
    held[ord("r")] = DOWN | TRIG
    assert np.allclose(dev.read(0.2), [0.1, 0.1, 0.1, 0, 0, 0])  # left = world +y, r = up
    held.clear()
    held[p.B3G_UP_ARROW] = DOWN
    held[p.B3G_DOWN_ARROW] = DOWN  # opposite keys cancel
    assert np.allclose(dev.read(0.3), 0.0)


def test_gui_rotations_need_the_mask_and_q_quits(gui_keys):
    held, _ = gui_keys
    held[ord("5")] = DOWN
    assert np.allclose(KeyboardDevice(gui=True, physics_client=0).read(0.0), 0.0)
    dev = KeyboardDevice(gui=True, physics_client=0, dof="xyzrpy")
    assert np.allclose(dev.read(0.0), [0, 0, 0, 0, 0, 0.4])
    assert not dev.finished
    held[ord("q")] = TRIG
    dev.read(0.1)
    assert dev.finished


def test_gui_without_a_client_is_an_error():
    with pytest.raises(UserError, match="no PyBullet GUI client"):
        KeyboardDevice(gui=True)


def test_gui_with_a_real_direct_client():
    cid = p.connect(p.DIRECT)
    try:
        dev = KeyboardDevice(gui=True, physics_client=cid)
        assert np.allclose(dev.read(0.0), 0.0)  # DIRECT has no key events
    finally:
        p.disconnect(cid)


# -- terminal -------------------------------------------------------------------------------------


@pytest.fixture
def tty_pair():
    master, slave = pty.openpty()
    yield master, slave
    os.close(master)
    os.close(slave)


def test_terminal_keys(tty_pair):
    master, slave = tty_pair
    before = termios.tcgetattr(slave)
    dev = KeyboardDevice(fd=slave, hold=0.5)
    assert not termios.tcgetattr(slave)[3] & termios.ICANON  # cbreak: no line buffering
    assert np.allclose(dev.read(0.0), 0.0)
    os.write(master, b"w")
    assert np.allclose(dev.read(0.1), [0.1, 0, 0, 0, 0, 0])
    assert np.allclose(dev.read(0.5), [0.1, 0, 0, 0, 0, 0])  # held for `hold` seconds
    assert np.allclose(dev.read(0.7), 0.0)  # no auto-repeat: released
    os.write(master, b"\x1b[D")  # left arrow
    os.write(master, b"r")
    assert np.allclose(dev.read(1.0), [0, 0.1, 0.1, 0, 0, 0])
    os.write(master, b"\x1b[C")  # right arrow replaces left at once
    assert np.allclose(dev.read(1.1), [0, -0.1, 0.1, 0, 0, 0])
    os.write(master, b" ")
    assert np.allclose(dev.read(1.2), 0.0)
    os.write(master, b"+s")
    assert np.allclose(dev.read(1.3), [-0.15, 0, 0, 0, 0, 0])
    os.write(master, b"\x1b[")  # an incomplete escape sequence waits for the rest
    dev.read(1.4)
    os.write(master, b"6~")  # PageDown
    assert np.allclose(dev.read(1.5), [-0.15, 0, -0.15, 0, 0, 0])
    os.write(master, b"q")
    dev.read(1.6)
    assert dev.finished
    dev.close()
    assert termios.tcgetattr(slave) == before  # terminal restored


def test_terminal_rotations_with_mask(tty_pair):
    master, slave = tty_pair
    with KeyboardDevice(fd=slave, dof="xyzrpy") as dev:
        # roll is about the viewer's right (world −y for view_yaw = 0), pitch about "away" (+x)
        os.write(master, b"1")
        assert np.allclose(dev.read(0.0), [0, 0, 0, 0, -0.4, 0])
        os.write(master, b" 3")
        assert np.allclose(dev.read(0.1), [0, 0, 0, 0.4, 0, 0])


def test_not_a_terminal_is_a_clear_error():
    r, w = os.pipe()
    try:
        with pytest.raises(UserError, match="needs a terminal"):
            KeyboardDevice(fd=r)
    finally:
        os.close(r)
        os.close(w)


def test_factory_keyboard_through_gui(gui_keys):
    dev = open_device("keyboard", gui=True, physics_client=3, seed=1)
    assert isinstance(dev, KeyboardDevice) and dev.name == "keyboard:gui"
