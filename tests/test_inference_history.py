"""`care-kb infer --history LOG.jsonl`: a teleop log replayed into the posterior (issue 8)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from care_kb.cli.main import main
from care_kb.control.run import run
from care_kb.control.session import Session
from care_kb.control.tasks import task
from care_kb.devices.scripted import ScriptedOperator


@pytest.fixture(scope="module")
def pour_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    """A shared-mode pour, logged as teleop --log does, up to just after the pick."""
    path = tmp_path_factory.mktemp("history") / "pour.jsonl"
    the_task = task("pour")
    with Session.from_scene("pouring", seed=1) as session, path.open("w") as log:
        operator = ScriptedOperator(the_task.subgoals(session.world), seed=1)
        # the pick completes at 7.48 s (the joints within the URDF's velocity limits, issue 16)
        run(session, the_task, operator, seconds=8.0, log=log)
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    return path, rows


def test_the_replay_follows_the_world_and_ends_where_the_run_did(pour_log, capsys) -> None:
    path, rows = pour_log
    assert main(["infer", "--world", "pouring", "--history", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["steps"] == len(rows)
    assert data["completed"] == ["(pick bottle desk robot_arm)"]  # its effects were applied
    live = rows[-1]["posterior"]
    assert live[0]["action"] == "(pour bottle bowl water robot_arm)"
    assert data["posterior"][0]["action"] == live[0]["action"]
    assert data["posterior"][0]["p"] == pytest.approx(live[0]["p"], abs=0.05)
    assert sum(c["p"] for c in data["posterior"]) == pytest.approx(1.0, abs=1e-5)
    # the top: the bottle while reaching for it, then the pour once it is in hand
    tops = [s["action"] for s in data["top"]]
    assert tops[0] == "(pick bottle desk robot_arm)" and tops[-1] == "(pour bottle bowl water robot_arm)"
    live_tops = [r["posterior"][0]["action"] for r in rows if r["posterior"]]
    agree = sum(a == b for a, b in zip(live_tops, _replayed_tops(data, rows), strict=True))
    assert agree >= 0.97 * len(live_tops)


def _replayed_tops(data: dict, rows: list[dict]) -> list[str]:
    out = []
    spans = data["top"]
    for r in rows:
        if not r["posterior"]:
            continue
        t = round(r["t"], 4)
        out.append(next((s["action"] for s in spans if s["from"] <= t <= s["to"]), ""))
    return out


def test_the_table_output_names_the_top(pour_log, capsys) -> None:
    path, _ = pour_log
    assert main(["infer", "--history", str(path)]) == 0
    out = capsys.readouterr().out
    assert "replayed" in out and "(pour bottle bowl water robot_arm)" in out


def test_a_malformed_history_is_refused_with_its_line(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"t": 0.01, "commanded": {"position": [0, 0, 1], "quaternion": [0, 0, 0, 1]}}\n'
                   "not json\n")
    assert main(["infer", "--history", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "line 2" in err and "error" in err
    assert main(["infer", "--history", str(tmp_path / "missing.jsonl")]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert main(["infer", "--history", str(bad), "--ee", "0,0,1"]) == 2
    assert "--ee" in capsys.readouterr().err
