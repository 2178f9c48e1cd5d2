"""Replay of a recorded JSON-Lines log."""

from __future__ import annotations

import json

import numpy as np
import pytest

from care_kb.devices import Observation, ReplayDevice, ScriptedOperator, load_log, open_device
from care_kb.errors import UserError

DT = 0.01


def record(path, seconds=2.0, t0=0.0):
    """A run of the scripted operator, logged one JSON line per step as teleop's --log does."""
    op = ScriptedOperator([[0.2, 0.1, 0.0]], seed=5)
    p = np.zeros(3)
    lines, commands = [], []
    t = t0
    for _ in range(int(seconds / DT)):
        t += DT
        op.observe(Observation(ee_position=p.copy()), t)
        u = op.read(t)
        p = p + u[:3] * DT
        commands.append(u)
        lines.append(json.dumps({"t": t, "command": u.tolist(), "ee": p.tolist(), "activity": None}))
    path.write_text("\n".join(lines) + "\n")
    return np.array(commands)


def test_replay_reproduces_the_recorded_commands(tmp_path):
    log = tmp_path / "run.jsonl"
    recorded = record(log, t0=3.0)
    dev = ReplayDevice(log)
    # a different clock origin: the first read is aligned with the first record
    now, out = 100.0, []
    while not dev.finished:
        now += DT
        u = dev.read(now)
        assert u is not None
        out.append(u)
    assert np.array_equal(np.array(out), recorded)
    assert dev.read(now + 1.0) is None


def test_replay_at_a_faster_loop_returns_none_between_records(tmp_path):
    log = tmp_path / "slow.jsonl"
    log.write_text(
        "\n".join(json.dumps({"t": 0.1 * i, "command": [i, 0, 0, 0, 0, 0]}) for i in range(5)) + "\n"
    )
    dev = ReplayDevice(log)
    got = [dev.read(0.05 * k) for k in range(9)]  # 20 Hz loop, 10 Hz log
    assert [None if g is None else g[0] for g in got] == [0, None, 1, None, 2, None, 3, None, 4]


def test_slower_loop_gets_the_latest_command_and_null_is_no_command(tmp_path):
    log = tmp_path / "x.jsonl"
    rows = [{"t": 0.0, "command": [1, 0, 0, 0, 0, 0]}, {"t": 0.01, "command": [2, 0, 0, 0, 0, 0]},
            {"t": 0.02, "command": [3, 0, 0, 0, 0, 0]}, {"t": 0.03, "command": None}]  # fmt: skip
    log.write_text("\n".join(json.dumps(r) for r in rows) + "\n\n")
    dev = ReplayDevice(log)
    assert dev.read(0.0)[0] == 1
    assert dev.read(0.025)[0] == 3  # 2 was skipped: the latest wins
    assert dev.read(0.05) is None and dev.finished


def test_replay_keeps_rotations_and_mask_is_applied_when_asked(tmp_path):
    log = tmp_path / "r.jsonl"
    log.write_text(json.dumps({"t": 0, "command": [0.1, 0, 0, 0, 0, 0.3]}) + "\n")
    assert ReplayDevice(log).read(0.0)[5] == 0.3
    assert ReplayDevice(log, dof="xyz").read(0.0)[5] == 0.0


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("{not json", "line 2: not valid JSON"),
        ("[1, 2]", "line 2: got a JSON list"),
        ('{"t": 1.0}', "line 2: missing 'command'"),
        ('{"command": [0,0,0,0,0,0]}', "line 2: missing 't'"),
        ('{"t": "soon", "command": [0,0,0,0,0,0]}', 'line 2: "t" is'),
        ('{"t": 1.0, "command": [0,0,0]}', "expected 6 numbers"),
        ('{"t": 1.0, "command": [0,0,0,0,0,"x"]}', "expected 6 numbers"),
        ('{"t": -1.0, "command": [0,0,0,0,0,0]}', "goes back in time"),
    ],
)
def test_malformed_lines_are_rejected_with_line_number(tmp_path, line, message):
    log = tmp_path / "bad.jsonl"
    log.write_text(json.dumps({"t": 0.0, "command": [0] * 6}) + "\n" + line + "\n")
    with pytest.raises(UserError, match=r"bad\.jsonl") as err:
        ReplayDevice(log)
    assert message in str(err.value)


def test_missing_file_and_factory(tmp_path):
    with pytest.raises(UserError, match="cannot read"):
        load_log(tmp_path / "nope.jsonl")
    log = tmp_path / "ok.jsonl"
    log.write_text(json.dumps({"t": 0.0, "command": [0] * 6}) + "\n")
    dev = open_device(f"replay:{log}")
    assert isinstance(dev, ReplayDevice) and dev.name == f"replay:{log}"
    with pytest.raises(UserError, match="replay:FILE"):
        open_device("replay")
