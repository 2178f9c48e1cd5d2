"""`care-kb infer` and `care-kb graph`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from care_kb.cli.main import main
from care_kb.kb import KnowledgeBase
from care_kb.kb.loading import scene_names, scene_path
from care_kb.symbolic.facts import apply_effects
from care_kb.symbolic.grounding import ground


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_infer_default_scene_json(capsys):
    code, out, _ = run(capsys, "infer", "--json")
    assert code == 0
    data = json.loads(out)
    assert "pouring" in data["world"]
    assert data["reference"]["kind"] == "default"
    assert {c["action"] for c in data["candidates"]} == {
        "(pick bottle desk robot_arm)",
        "(pick bowl desk robot_arm)",
    }
    assert [c["rank"] for c in data["candidates"]] == [1, 2]
    assert data["candidates"][0]["distance"] <= data["candidates"][1]["distance"]


def test_infer_ee_changes_the_order(capsys):
    world = str(scene_path("two_cups"))
    kb = KnowledgeBase.from_file(world)
    for target in ("cereal_bowl", "cup_full"):
        x, y, z = (float(v) for v in kb.pose(target)[:3, 3] + [0.0, 0.0, 0.1])
        code, out, _ = run(capsys, "infer", "--world", world, "--ee", f"{x},{y},{z}", "--json")
        assert code == 0
        data = json.loads(out)
        assert data["reference"] == {"kind": "ee", "point": [round(v, 6) for v in (x, y, z)]}
        assert data["candidates"][0]["action"] == f"(pick {target} desk robot_arm)"
    base = kb.pose("robot_arm")[:3, 3]
    within = float(np.linalg.norm(kb.pose("bottle")[:3, 3] + [0, 0, 0.12] - base)) + 0.01
    code, out, _ = run(capsys, "infer", "--world", world, "--within", str(within))
    assert code == 0 and "(pick bottle desk robot_arm)" in out and "cup_full" not in out


def test_infer_text_table(capsys):
    code, out, _ = run(capsys, "infer", "--world", str(scene_path("breakfast")))
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("reference: default end effector")
    assert "(pick bottle desk robot_arm)" in lines[2] and "(pick cup desk robot_arm)" in lines[3]


@pytest.mark.parametrize("bad", ["1,2", "a,b,c", "1,2,3,4", "nan,0,0", ""])
def test_infer_bad_ee_is_one_clear_line(capsys, bad):
    code, out, err = run(capsys, "infer", "--ee", bad)
    assert code == 2 and out == ""
    assert err.startswith("care-kb: error: --ee") and "X,Y,Z" in err and err.count("\n") == 1


def test_infer_bad_within_and_missing_world(capsys, tmp_path):
    code, _, err = run(capsys, "infer", "--within", "-1")
    assert code == 2 and "--within" in err
    code, _, err = run(capsys, "infer", "--world", str(tmp_path / "nope.ttl"))
    assert code == 2 and "nope.ttl" in err


def test_graph_json_keyed_by_condition(capsys):
    code, out, _ = run(capsys, "graph", "--world", str(scene_path("breakfast")), "--format", "json")
    assert code == 0
    data = json.loads(out)
    assert set(data["tables"]) == {"enabled", "disabled", "always"}
    free = data["tables"]["enabled"]["(free robot_arm)"]
    assert {e["for"] for e in free} == {"(pick bottle desk robot_arm)", "(pick cup desk robot_arm)"}
    assert all(set(e) == {"from", "to", "for", "cond"} for e in free)
    assert {"(bound bottle robot_arm)", "(bound cup robot_arm)"} <= set(data["tables"]["disabled"])
    objects = {n["id"] for n in data["nodes"] if n["kind"] == "object"}
    assert {"bottle", "cup", "desk", "robot_arm"} <= objects
    assert data["stats"]["edges"] <= data["stats"]["n_a_p"]


def test_graph_dot(capsys):
    code, out, _ = run(capsys, "graph", "--format", "dot")
    assert code == 0
    assert out.startswith("digraph intention {")
    assert '"bottle" -> "desk"' in out and "style=dashed" in out


def test_graph_unknown_format(capsys):
    code, out, err = run(capsys, "graph", "--format", "xml")
    assert code == 2 and out == ""
    assert err == "care-kb: error: --format 'xml': expected one of json, dot\n"


@pytest.mark.parametrize("scene", scene_names())
def test_every_builtin_scene(capsys, scene):
    world = str(scene_path(scene))
    code, out, _ = run(capsys, "infer", "--world", world, "--json")
    assert code == 0 and json.loads(out)["candidates"]
    code, out, _ = run(capsys, "graph", "--world", world)
    assert code == 0 and json.loads(out)["tables"]["enabled"]


def test_a_world_changed_with_objects_add_remove_and_update(capsys, tmp_path: Path):
    world = str(tmp_path / "w.ttl")
    assert run(capsys, "world", "new", world, "--scene", "breakfast")[0] == 0
    code, _, err = run(capsys, "objects", "add", "glass", "--class", "Cup", "--on", "desk", "--world", world)
    assert code == 0, err
    code, out, _ = run(capsys, "infer", "--world", world, "--json")
    actions = {c["action"] for c in json.loads(out)["candidates"]}
    assert actions == {f"(pick {o} desk robot_arm)" for o in ("bottle", "cup", "glass")}
    code, _, err = run(capsys, "objects", "remove", "cup", "--world", world)
    assert code == 0, err
    update = (
        "DELETE { world:bottle care:opened true } INSERT { world:bottle care:opened false } WHERE {}"
    )
    assert run(capsys, "update", update, "--world", world)[0] == 0
    code, out, _ = run(capsys, "graph", "--world", world)
    data = json.loads(out)
    assert "(opened bottle)" in data["tables"]["disabled"]
    assert not any("cup " in e["for"] for t in data["tables"]["enabled"].values() for e in t)
    code, out, _ = run(capsys, "infer", "--world", world, "--json")
    actions = {c["action"] for c in json.loads(out)["candidates"]}
    assert actions == {f"(pick {o} desk robot_arm)" for o in ("bottle", "glass")}


def test_a_changed_world_file(capsys, tmp_path: Path):
    """A world changed and saved (as `care-kb update` / `apply` do): the bottle is picked."""
    kb = KnowledgeBase.from_scene("two_cups")
    pick = next(a for a in ground(kb) if str(a) == "(pick bottle desk robot_arm)")
    apply_effects(kb, pick)
    world = tmp_path / "w.ttl"
    kb.save(world)
    code, out, _ = run(capsys, "infer", "--world", str(world), "--json")
    assert code == 0
    data = json.loads(out)
    assert data["holding"] == "bottle" and data["reference"]["kind"] == "held"
    assert {c["action"] for c in data["candidates"]} == {
        "(place bottle desk robot_arm)",
        "(pour bottle cup_empty water robot_arm)",
    }
