"""``care-kb plan`` and ``care-kb apply`` as a user runs them."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from care_kb.cli.main import main
from care_kb.kb import KnowledgeBase
from care_kb.kb.loading import scene_path
from care_kb.symbolic.facts import state


@pytest.fixture
def world(tmp_path: Path) -> Path:
    path = tmp_path / "world.ttl"
    shutil.copy(scene_path("two_cups"), path)
    return path


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def facts_of(path: Path) -> set[str]:
    return {str(f) for f in state(KnowledgeBase.from_file(path))}


# ------------------------------------------------------------------------------- plan
def test_plan_prints_the_plan_its_length_and_the_planner(capsys, world):
    code, out, err = run(capsys, "plan", "--world", str(world), "--goal", "(filled cup_empty water)")
    assert code == 0, err
    assert "2 action(s)" in out
    assert "1. (pick bottle desk robot_arm)" in out
    assert "2. (pour bottle cup_empty water robot_arm)" in out
    assert "pyperplan (astar + lmcut)" in out


def test_plan_json(capsys, world):
    code, out, _ = run(capsys, "plan", "--world", str(world), "--goal", "(filled cup_empty water)", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["plan"] == ["(pick bottle desk robot_arm)", "(pour bottle cup_empty water robot_arm)"]
    assert data["length"] == 2
    assert data["planner"] == "pyperplan (astar + lmcut)"
    assert data["status"] == "solved"


def test_plan_on_the_default_scene(capsys):
    code, out, _ = run(capsys, "plan", "--goal", "(filled bowl water)", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["world"] == "built-in scene pouring (read-only)"
    assert data["plan"] == ["(pick bottle desk robot_arm)", "(pour bottle bowl water robot_arm)"]


def test_plan_on_a_built_in_scene_by_name_as_every_world_command_takes_it(capsys):
    code, out, _ = run(capsys, "plan", "--world", "two_cups", "--goal", "(filled cup_empty water)", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["world"] == "built-in scene two_cups (read-only)"
    assert data["plan"] == ["(pick bottle desk robot_arm)", "(pour bottle cup_empty water robot_arm)"]
    code, _, err = run(capsys, "apply", "--world", "two_cups", "(pick bottle desk robot_arm)")
    assert code == 2 and "read-only" in err and "--world PATH" in err


def test_plan_without_a_plan_exits_1(capsys, world):
    code, out, _ = run(capsys, "plan", "--world", str(world), "--goal", "(filled cereal_bowl water)")
    assert code == 1
    assert "no plan" in out and "unsolvable" in out
    code, out, _ = run(capsys, "plan", "--world", str(world), "--goal", "(filled cup_full water)", "--json")
    assert code == 1
    assert json.loads(out)["status"] == "unsolvable"


# ------------------------------------------------------------------------------ apply
def test_apply_changes_the_world_file_as_the_effects_say(capsys, world):
    before = facts_of(world)
    code, out, err = run(capsys, "apply", "--world", str(world), "(pick bottle desk robot_arm)", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["added"] == ["(bound bottle robot_arm)"]
    assert data["removed"] == ["(free robot_arm)", "(on bottle desk)"]
    after = facts_of(world)
    assert after == (before - {"(free robot_arm)", "(on bottle desk)"}) | {"(bound bottle robot_arm)"}
    code, out, _ = run(capsys, "apply", "--world", str(world), "(pour bottle cup_empty water robot_arm)")
    assert code == 0
    assert "+(filled cup_empty water)" in out and "-(empty cup_empty)" in out
    assert "(filled cup_empty water)" in facts_of(world)


def test_apply_dry_run_changes_nothing(capsys, world):
    original = world.read_bytes()
    code, out, _ = run(capsys, "apply", "--world", str(world), "--dry-run", "(pick bottle desk robot_arm)")
    assert code == 0 and "hold" in out
    assert world.read_bytes() == original
    code, out, _ = run(capsys, "apply", "--dry-run", "(pick bottle desk robot_arm)")
    assert code == 0


def test_apply_without_world_says_to_pass_one(capsys):
    code, out, err = run(capsys, "apply", "(pick bottle desk robot_arm)")
    assert code == 2
    assert "pass --world PATH" in err
    assert out == ""


# ---------------------------------------------------------------------------- bad input
BAD = [
    (
        ["plan", "--goal", "(fillled cup_empty water)"],
        "unknown predicate 'fillled'",
    ),
    (["plan", "--goal", "(filled cup_empti water)"], "unknown object 'cup_empti'"),
    (["plan", "--goal", "(filled desk water)"], "must be a container"),
    (["plan", "--goal", "(filled cup_empty"], "malformed goal"),
    (["apply", "(place bottle desk robot_arm)"], "precondition(s) do not hold: (bound bottle robot_arm)"),
    (
        ["apply", "(pour bottle cup_full juice robot_arm)"],
        "(bound bottle robot_arm), (filled bottle juice), (empty cup_full)",
    ),
    (["apply", "pick bottle desk robot_arm"], "malformed action"),
    (["apply", "(pick bottle desk"], "malformed action"),
    (["apply", "(pick bottle desk)"], "action 'pick' takes 3 argument(s)"),
    (["apply", "(fly bottle)"], "unknown action 'fly'"),
    (["apply", "(pick table desk robot_arm)"], "unknown object 'table'"),
]


@pytest.mark.parametrize(("argv", "message"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_one_message_nonzero_exit_world_unchanged(capsys, world, argv, message):
    original = world.read_bytes()
    code, _, err = run(capsys, argv[0], "--world", str(world), *argv[1:])
    assert code != 0
    assert message in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("care-kb: error: ")
    assert world.read_bytes() == original


def test_apply_refusal_as_a_subprocess(world):
    """The console entry point, as a user runs it: exit code, stderr, file untouched."""
    original = world.read_bytes()
    proc = subprocess.run(
        [sys.executable, "-m", "care_kb", "apply", "--world", str(world), "(place cup_empty desk robot_arm)"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "precondition(s) do not hold: (bound cup_empty robot_arm)" in proc.stderr
    assert proc.stdout == ""
    assert world.read_bytes() == original
