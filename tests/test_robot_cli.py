"""``care-kb robot`` through ``care_kb.cli.main.main`` (valid and bad input)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from care_kb.cli.main import main
from care_kb.robot import Kinematics, pos_quat_from_pose


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(["robot", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_info_json(capsys) -> None:
    code, out, _ = run(capsys, "info", "--json")
    assert code == 0
    info = json.loads(out)
    assert info["urdf"].endswith("sim/robot/iiwa_hand.urdf") and info["urdf"].startswith("/")
    assert [j["name"] for j in info["joints"]] == [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]
    assert info["joints"][1]["upper"] == pytest.approx(2.0943951)
    assert all(j["velocity"] > 0 for j in info["joints"])
    assert info["base_pose"]["position"] == pytest.approx([0.0, 0.0, 0.6])
    assert info["base_pose"]["quaternion"] == pytest.approx([0, 0, 0, 1])
    assert info["ee_frame"] == "ee"


def test_info_text(capsys) -> None:
    code, out, _ = run(capsys, "info")
    assert code == 0 and "lbr_iiwa_joint_7" in out and "iiwa_hand.urdf" in out


Q = ["0.1", "-0.5", "0.2", "1.0", "0.0", "-1.0", "0.3"]


def test_fk_json_is_in_the_base_frame(capsys) -> None:
    code, out, _ = run(capsys, "fk", *Q, "--json")
    assert code == 0
    pose = json.loads(out)
    pos, quat = pos_quat_from_pose(Kinematics().fk([float(v) for v in Q], in_base=True))
    assert pose["position"] == pytest.approx(pos.tolist(), abs=1e-12)
    assert pose["quaternion"] == pytest.approx(quat.tolist(), abs=1e-12)
    assert np.linalg.norm(pose["quaternion"]) == pytest.approx(1.0)


def test_fk_text(capsys) -> None:
    code, out, _ = run(capsys, "fk", *Q)
    assert code == 0 and "position" in out and "quaternion" in out


@pytest.mark.parametrize("argv, needle", [
    (["fk", "0.1", "0.2"], "expected 7 numbers, got 2"),
    (["fk", *Q[:6], "9"], "lbr_iiwa_joint_7"),
    (["fk", *Q[:6], "abc"], "'abc' is not a number"),
    (["fk", *Q[:6], "nan"], "not a finite number"),
    (["ik", "0.5", "0", "0.5", "0", "0", "0", "0"], "quaternion"),
    (["ik", "0.5", "0", "0.5"], "expected 7 numbers, got 3"),
    (["ik", "0.5", "0", "0.5", "0", "1", "0", "0", "--seed", "0", "0"], "--seed"),
])
def test_bad_input_is_one_clear_error(capsys, argv, needle) -> None:
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert needle in err and err.count("\n") == 1


def test_ik_round_trip(capsys) -> None:
    _, out, _ = run(capsys, "fk", *Q, "--json")
    pose = json.loads(out)
    args = [str(v) for v in (*pose["position"], *pose["quaternion"])]
    code, out, _ = run(capsys, "ik", *args, "--seed", *Q, "--json")
    assert code == 0
    result = json.loads(out)
    assert result["success"] is True
    assert result["position_error"] <= 1e-5 and result["rotation_error"] <= 1e-5
    got = Kinematics().fk(result["q"], in_base=True)
    np.testing.assert_allclose(got[:3, 3], pose["position"], atol=1e-5)


def test_ik_cold_text(capsys) -> None:
    code, out, _ = run(capsys, "ik", "0.5", "0", "0.3", "0", "1", "0", "0")
    assert code == 0 and out.startswith("q = [")


def test_ik_unreachable_exits_1(capsys) -> None:
    code, out, err = run(capsys, "ik", "2.5", "0", "0.3", "0", "1", "0", "0", "--json")
    assert code == 1
    result = json.loads(out)
    assert result["success"] is False and result["q"] is None
    code, out, err = run(capsys, "ik", "2.5", "0", "0.3", "0", "1", "0", "0")
    assert code == 1 and "no solution" in err
