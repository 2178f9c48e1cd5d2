"""teleop as a person meets it: a status line that fits, q stops it, direct mode succeeds,
care-kb teleop and --version."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import care_kb.teleop as teleop_module
from care_kb import __version__
from care_kb.cli.main import main as care_kb
from care_kb.control.report import IntentionReport, StepReport
from care_kb.devices.keyboard import KeyboardDevice
from care_kb.teleop import main as teleop
from care_kb.terminal import status_line

ACTIVE = "(pour bottle bowl water robot_arm)"


def _report(mode: str = "shared", activity: str | None = ACTIVE, held: str | None = "bottle") -> StepReport:
    return StepReport(
        t=12.34, mode=mode, command=np.zeros(6), commanded=np.eye(4), ee_pose=np.eye(4), q=np.zeros(7),
        activity=activity, phase=3, phase_label="upright", held=held,
        posterior=(IntentionReport(ACTIVE, 0.93), IntentionReport("(place bottle desk robot_arm)", 0.05),
                   IntentionReport("(pick bowl desk robot_arm)", 0.02)),
    )


@pytest.mark.parametrize("width", [30, 60, 80, 100, 200])
def test_the_status_line_fits_the_width_and_never_wraps(width: int) -> None:
    for simulated in (True, False):
        line = status_line(_report(), width, simulated, "robot_arm")
        assert len(line) <= width - 1
        assert "\n" not in line


def test_at_80_columns_the_active_activity_keeps_its_probability_and_phase() -> None:
    line = status_line(_report(), 80, True, "robot_arm")
    assert line == "sim person, sim time | t=12.34s | pour bottle bowl water 0.93 [3 upright]"
    wide = status_line(_report(), 200, True, "robot_arm")
    assert wide == ("simulated person, simulated time | t=12.34s | pour bottle bowl water 0.93 [3 upright]"
                    " | place bottle desk 0.05 | pick bowl desk 0.02")


def test_a_person_driving_is_not_called_simulated() -> None:
    assert "sim" not in status_line(_report(), 200, False, "robot_arm")


def test_direct_mode_says_so_and_what_the_hand_holds() -> None:
    line = status_line(_report("direct", None), 80, True, "robot_arm")
    assert "direct control | holding bottle" in line
    assert "hand empty" in status_line(_report("direct", None, None), 80, False)


def test_q_stops_with_exit_code_0_and_says_the_user_stopped(monkeypatch, capsys) -> None:
    master, slave = os.openpty()

    def keyboard_with_q_pressed(spec: str, **options: object) -> KeyboardDevice:
        device = KeyboardDevice(fd=slave)  # the terminal in cbreak mode, then the key
        os.write(master, b"q")
        return device

    monkeypatch.setattr(teleop_module, "open_device", keyboard_with_q_pressed)
    try:
        code = teleop(["--input", "keyboard", "--seconds", "30", "--json"])
    finally:
        os.close(master)
        os.close(slave)
    out = capsys.readouterr().out
    assert code == 0, out
    assert "stopped by the user" in out
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["stopped"] is True and summary["success"] is False
    assert summary["timing"]["paced"] is True  # a person's keyboard follows the wall clock


def test_direct_mode_with_the_simulated_person_succeeds_as_in_the_study(capsys) -> None:
    assert teleop(["--mode", "direct", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["success"] is True and summary["mode"] == "direct"
    assert summary["ik_failures"] < 50


def test_care_kb_teleop_is_the_same_program(capsys) -> None:
    assert care_kb(["teleop", "--seconds", "0.5", "--rate", "200", "--json"]) == 1  # time runs out
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["task"] == "pour" and summary["timing"]["rate_hz"] == 200.0
    assert summary["timing"]["steps"] == 100


def test_bad_rate_and_port_are_refused(capsys) -> None:
    for argv, word in ((["--rate", "0"], "--rate"), (["--rate", "5000"], "--rate"),
                       (["--view-port", "70000"], "--view-port")):
        assert teleop(argv) == 2
        assert word in capsys.readouterr().err


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        care_kb(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"care-kb {__version__}"


def test_view_and_sound_options_serve_the_view_and_say_when_there_is_no_audio(monkeypatch, capsys) -> None:
    import socket

    import care_kb.sound as sound

    monkeypatch.setattr(sound, "find_player", lambda: (None, "no audio device: --sound stays silent"))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert teleop(["--view", "--view-port", str(port), "--sound", "--seconds", "0.5", "--json"]) == 1
    err = capsys.readouterr().err
    assert f"teleop: live view at http://127.0.0.1:{port}/" in err
    assert err.count("no audio device: --sound stays silent") == 1
