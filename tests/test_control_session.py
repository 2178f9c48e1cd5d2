"""The Session's safety guarantees on any command stream, the deadman, replay, and teleop."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from care_kb.control.session import Session
from care_kb.control.tasks import task
from care_kb.devices.replay import ReplayDevice
from care_kb.errors import UserError
from care_kb.geometry import rotation_angle
from care_kb.teleop import main as teleop

DT = 0.01


@pytest.fixture(scope="module")
def session() -> Session:
    s = Session.from_scene("pouring", mode="direct", seed=3)
    yield s
    s.close()


special = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e9, 0.0])
component = st.one_of(st.floats(-3.0, 3.0), special)
twist = st.one_of(st.none(), st.lists(component, min_size=6, max_size=6))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(twist, min_size=1, max_size=40))
def test_no_command_stream_breaks_the_limits(session: Session, commands: list) -> None:
    robot = session.kinematics.robot
    limits = session.controller.limits
    for command in commands:
        before = session.controller.ee.copy()
        report = session.step(command, DT)
        q = report.q
        assert np.all(q >= robot.lower - 1e-9) and np.all(q <= robot.upper + 1e-9)
        moved = float(np.linalg.norm(report.ee_pose[:3, 3] - before[:3, 3]))
        assert moved <= limits.max_linear_velocity * DT + 1e-9
        assert rotation_angle(report.ee_pose, before) <= limits.max_angular_velocity * DT + 1e-9
        assert np.all(np.isfinite(report.ee_pose))


def test_bad_commands_are_rejected_with_an_event_and_no_motion() -> None:
    with Session.from_scene("pouring", seed=4) as s:
        start = s.controller.ee.copy()
        report = s.step([math.nan, 0, 0, 0, 0, 0], DT)
        assert any(e["kind"] == "rejected_command" for e in report.events)
        assert np.allclose(report.ee_pose, start)
        report = s.step([50.0, 0, 0, 0, 0, 0], DT)
        assert any(e["kind"] == "rejected_command" for e in report.events)
        assert np.allclose(report.ee_pose, start)


def test_the_deadman_holds_the_arm() -> None:
    with Session.from_scene("pouring", seed=5) as s:
        for _ in range(30):
            s.step([0.1, 0.0, 0.0, 0, 0, 0], DT)
        events = []
        for _ in range(120):  # silence: the last command is held for the timeout, then a stop
            report = s.step(None, DT)
            events += [e["kind"] for e in report.events]
        assert "deadman_hold" in events
        still = s.controller.ee.copy()
        for _ in range(20):
            report = s.step(None, DT)
        assert np.allclose(report.ee_pose, still)


def test_a_replayed_log_reproduces_the_executed_frames(tmp_path: Path) -> None:
    log = tmp_path / "run.jsonl"
    assert teleop(["--scene", "drawer", "--input", "scripted", "--seconds", "4", "--seed", "2",
                   "--log", str(log)]) == 1  # 4 s is too short to open the drawer: a failure
    recorded = [json.loads(line) for line in log.read_text().splitlines()]
    assert len(recorded) >= 399
    with Session.from_scene("drawer", seed=2) as s, ReplayDevice(log) as device:
        for row in recorded:
            report = s.step(device.read(s.t), DT)
            assert np.allclose(report.ee_pose[:3, 3], row["executed"]["position"], atol=1e-6)
            assert np.allclose(np.abs(report.to_dict()["executed"]["quaternion"]),
                               np.abs(row["executed"]["quaternion"]), atol=1e-5)


def test_teleop_refuses_unknown_scene_task_and_input(capsys: pytest.CaptureFixture[str]) -> None:
    for argv, word in ((["--scene", "kitchen"], "pouring"), (["--task", "juggle"], "pour"),
                       (["--input", "telepathy"], "scripted"), (["--mode", "auto"], "shared")):
        assert teleop(argv) == 2
        err = capsys.readouterr().err
        assert "error" in err and word in err, err


def test_teleop_default_run_succeeds_with_a_json_summary(capsys: pytest.CaptureFixture[str]) -> None:
    assert teleop(["--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["success"] is True
    assert summary["task"] == "pour" and summary["scene"] == "pouring" and summary["mode"] == "shared"
    for key in ("seconds", "path_length", "effort", "events"):
        assert key in summary
    assert 0 < summary["seconds"] < 120


def test_session_rejects_unknown_scene_and_mode() -> None:
    with pytest.raises(UserError, match="unknown scene"):
        Session.from_scene("kitchen")
    with pytest.raises(UserError, match="unknown mode"):
        Session.from_scene("pouring", mode="auto")
    assert task("pour").scene == "pouring"
