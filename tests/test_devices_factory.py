"""open_device: specs, options, the auto choice."""

from __future__ import annotations

import os
import pty

import pybullet as p
import pyspacemouse
import pytest

from care_kb.devices import DEVICE_SPECS, KeyboardDevice, ScriptedOperator, open_device
from care_kb.devices import factory as factory_module
from care_kb.errors import UserError


@pytest.fixture
def no_spacemouse(monkeypatch):
    def fail(**kwargs):
        raise RuntimeError("No connected or supported devices found.")

    monkeypatch.setattr(pyspacemouse, "open", fail)


def test_unknown_spec_lists_the_valid_ones():
    with pytest.raises(UserError) as err:
        open_device("joystick")
    for spec in DEVICE_SPECS:
        assert spec in str(err.value)
    with pytest.raises(UserError, match="unknown input 'scripted:x'"):
        open_device("scripted:x")


def test_unknown_option_is_refused():
    with pytest.raises(UserError, match=r"unknown option\(s\) \['sped'\]"):
        open_device("scripted", sped=1.0)


def test_scripted_options_reach_the_operator():
    dev = open_device("scripted", subgoals=[[0.1, 0, 0]], seed=9, max_speed=0.05, dof="xy", timeout=2.0)
    assert isinstance(dev, ScriptedOperator)
    assert dev.seed == 9 and dev.params.max_speed == 0.05 and str(dev.dof) == "xy"


def test_auto_without_spacemouse_or_terminal_is_scripted(no_spacemouse, monkeypatch):
    monkeypatch.setattr(factory_module, "_has_terminal", lambda: False)
    dev = open_device("auto", subgoals=[[0, 0, 0.1]], seed=2)
    assert isinstance(dev, ScriptedOperator) and dev.seed == 2


def test_auto_with_gui_is_keyboard(no_spacemouse, monkeypatch):
    monkeypatch.setattr(factory_module, "_has_terminal", lambda: False)
    monkeypatch.setattr(p, "getKeyboardEvents", lambda physicsClientId=0: {})
    dev = open_device("auto", gui=True, physics_client=0, seed=2)
    assert isinstance(dev, KeyboardDevice) and dev.name == "keyboard:gui"


def test_auto_with_terminal_is_keyboard(no_spacemouse, monkeypatch):
    monkeypatch.setattr(factory_module, "_has_terminal", lambda: True)
    master, slave = pty.openpty()
    try:
        dev = open_device("auto", fd=slave, gui=True)  # gui without a client: the terminal
        assert isinstance(dev, KeyboardDevice) and dev.name == "keyboard:terminal"
        dev.close()
    finally:
        os.close(master)
        os.close(slave)
