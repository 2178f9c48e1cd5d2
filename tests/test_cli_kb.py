"""The KB commands of ``care-kb``, run in-process as a user would type them.

Worlds live in ``tmp_path``; ``CARE_KB_HOME`` points there too, so user classes never leak
between tests. Every bad input must give one clear message on stderr, exit code 2 and leave the
world file byte-identical.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from rdflib import RDF

from care_kb.cli.main import main
from care_kb.kb import CARE, KnowledgeBase, editing, loading

MUG = """\
@prefix care: <https://care-kb.org/ontology#> .
@prefix owl:  <http://www.w3.org/2002/07/owl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .

# A mug: a wider, taller cup; picked and poured into like any cup.
care:Mug a owl:Class ; rdfs:subClassOf care:Cup ; rdfs:label "mug" ;
    care:radius 0.05 ; care:height 0.11 ;
    care:toolframe [ a care:Pose ; care:x 0.0 ; care:y 0.0 ; care:z 0.11 ] ;
    care:pouringFrame [ a care:Pose ; care:x 0.0 ; care:y 0.0 ; care:z 0.17 ] .
"""


@pytest.fixture(autouse=True)
def home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    monkeypatch.setenv("CARE_KB_HOME", str(tmp_path / "home"))
    loading.reset_static()
    yield tmp_path / "home"
    loading.reset_static()


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def world(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    path = tmp_path / "world.ttl"
    code, _, err = run(capsys, "world", "new", str(path), "--scene", "two_cups")
    assert code == 0, err
    return path


def refused(capsys: pytest.CaptureFixture[str], world: Path, *argv: str) -> str:
    """Run a command that must fail: exit 2, one message on stderr, the world untouched."""
    before = world.read_bytes()
    code, out, err = run(capsys, *argv)
    assert code == 2, (out, err)
    assert err.startswith("care-kb: error: "), err
    assert world.read_bytes() == before
    return err


# ------------------------------------------------------------------------- scenes, world
def test_scenes_lists_every_builtin_scene_with_description_and_instances(capsys) -> None:
    code, out, _ = run(capsys, "scenes", "--json")
    assert code == 0
    scenes = {s["name"]: s for s in json.loads(out)}
    assert set(scenes) == set(loading.scene_names())
    pouring = scenes["pouring"]
    assert pouring["description"].startswith("Pouring")
    assert {o["name"] for o in pouring["objects"]} == {"bottle", "bowl", "desk", "floor", "robot_arm"}
    assert "water" in {c["name"] for c in pouring["contents"]}
    code, out, _ = run(capsys, "scenes")
    assert "two_cups" in out and "cup_empty (Cup)" in out


def test_world_new_copies_the_scene_and_refuses_to_overwrite(tmp_path: Path, capsys) -> None:
    path = tmp_path / "w.ttl"
    assert run(capsys, "world", "new", str(path), "--scene", "drawer")[0] == 0
    assert KnowledgeBase.from_file(path).has_instance("nightstand")
    path.write_text("# mine\n")
    err = refused(capsys, path, "world", "new", str(path), "--scene", "pouring")
    assert "exists" in err and "--force" in err
    assert run(capsys, "world", "new", str(path), "--scene", "pouring", "--force")[0] == 0
    assert KnowledgeBase.from_file(path).has_instance("bowl")


def test_world_new_unknown_scene(tmp_path: Path, capsys) -> None:
    code, _, err = run(capsys, "world", "new", str(tmp_path / "w.ttl"), "--scene", "kitchen")
    assert code == 2 and "unknown scene 'kitchen'" in err and "pouring" in err
    assert not (tmp_path / "w.ttl").exists()


# ---------------------------------------------------------------------------- objects
def test_objects_list_shows_class_pose_and_facts(world: Path, capsys) -> None:
    code, out, _ = run(capsys, "objects", "list", "--world", str(world), "--json")
    assert code == 0
    objects = {o["name"]: o for o in json.loads(out)["objects"]}
    assert objects["cup_full"]["class"] == "care:Cup"
    assert objects["cup_full"]["facts"] == {"empty": False, "filled": "juice", "on": "desk", "volume": 0.0003}
    T = KnowledgeBase.from_file(world).pose("bottle")
    assert objects["bottle"]["pose"] == pytest.approx({"x": T[0, 3], "y": T[1, 3], "z": T[2, 3], "yaw": 0.0})
    code, out, _ = run(capsys, "objects", "list", "--world", str(world))
    assert "cup_empty" in out and "on=desk" in out


def test_objects_list_defaults_to_the_pouring_scene(capsys) -> None:
    code, out, _ = run(capsys, "objects", "list")
    assert code == 0 and "pouring (read-only)" in out and "bowl" in out


def test_objects_add_on_a_support_picks_a_free_spot(world: Path, capsys) -> None:
    code, out, err = run(
        capsys, "objects", "add", "cup2", "--class", "Cup", "--on", "desk", "--world", str(world)
    )
    assert code == 0, err
    assert "free spot" in out
    kb = KnowledgeBase.from_file(world)
    assert kb.value("cup2", CARE.on) == kb.iri("desk")
    assert kb.value("cup2", CARE.empty) is True
    z = kb.pose("cup2")[2, 3]
    assert z == pytest.approx(editing.roi_plane(kb, "desk").point(0.5, 0.5)[2])
    # deterministic: the same command on the same world chooses the same spot
    again = world.parent / "again.ttl"
    run(capsys, "world", "new", str(again), "--scene", "two_cups")
    run(capsys, "objects", "add", "cup2", "--class", "Cup", "--on", "desk", "--world", str(again))
    assert KnowledgeBase.from_file(again).pose("cup2") == pytest.approx(kb.pose("cup2"))


def test_objects_add_required_facts_per_class(world: Path, capsys) -> None:
    w = str(world)
    assert (
        run(
            capsys,
            "objects",
            "add",
            "b2",
            "--class",
            "Bottle",
            "--on",
            "desk",
            "--filled-with",
            "milk",
            "--world",
            w,
        )[0]
        == 0
    )
    assert run(capsys, "objects", "add", "t2", "--class", "Tray", "--at", "2.0,2.0,0.0", "--world", w)[0] == 0
    assert (
        run(capsys, "objects", "add", "d2", "--class", "Drawer", "--at", "3.0,0.0,0.4,1.5708", "--world", w)[
            0
        ]
        == 0
    )
    kb = KnowledgeBase.from_file(world)
    assert kb.value("b2", CARE.filled) == kb.iri("milk") and kb.value("b2", CARE.empty) is False
    assert kb.value("b2", CARE.opened) is True
    assert kb.value("t2", CARE.clean) is False
    assert kb.value("d2", CARE.open) is False
    assert kb.pose("d2")[:3, 0] == pytest.approx([0.0, 1.0, 0.0], abs=1e-4)  # yaw pi/2


def at(x: float, y: float, z: float) -> str:
    return f"{x:.4f},{y:.4f},{z:.4f}"


def desk_point(world: Path, a: float, b: float, dz: float = 0.0) -> str:
    """A point of the desk's top, ``a, b`` in its ROI coordinates (0..1), ``dz`` above it."""
    p = editing.roi_plane(KnowledgeBase.from_file(world), "desk").point(a, b)
    return at(p[0], p[1], p[2] + dz)


def test_objects_add_at_infers_the_support_and_accepts_a_resting_pose(world: Path, capsys) -> None:
    spot = editing.free_spot(KnowledgeBase.from_file(world), CARE.Cup, "desk")
    where = at(spot[0, 3], spot[1, 3], spot[2, 3] + 0.005)
    code, _, err = run(capsys, "objects", "add", "c3", "--class", "Cup", "--at", where, "--world", str(world))
    assert code == 0, err
    kb = KnowledgeBase.from_file(world)
    assert kb.value("c3", CARE.on) == kb.iri("desk")


def test_objects_add_content_not_accepted_is_added_with_a_warning(world: Path, capsys) -> None:
    code, _, err = run(
        capsys,
        "objects",
        "add",
        "bowl2",
        "--class",
        "CerealBowl",
        "--on",
        "desk",
        "--filled-with",
        "juice",
        "--world",
        str(world),
    )
    assert code == 0
    assert "warning" in err and "does not accept juice" in err


def test_objects_remove_drops_the_instance_its_pose_and_facts(world: Path, capsys) -> None:
    code, _, err = run(capsys, "objects", "remove", "cup_full", "--world", str(world))
    assert code == 0, err
    text = world.read_text()
    assert "cup_full" not in text
    kb = KnowledgeBase.from_file(world)
    assert not kb.has_instance("cup_full")
    # the pose node went too: every Pose left in the world belongs to an instance
    own = kb.world_graph()
    assert set(own.subjects(RDF.type, CARE.Pose)) == set(own.objects(None, CARE.pose))
    assert len(set(own.objects(None, CARE.pose))) == len(kb.instances(CARE.Object))


def test_objects_remove_a_held_object_frees_the_arm(world: Path, capsys) -> None:
    w = str(world)
    update = (
        "DELETE { world:cup_empty care:on world:desk . world:robot_arm care:free true } "
        "INSERT { world:cup_empty care:bound world:robot_arm . world:robot_arm care:free false } WHERE {}"
    )
    assert run(capsys, "update", "--world", w, update)[0] == 0
    err = refused(capsys, world, "objects", "remove", "robot_arm", "--world", w)
    assert "cup_empty care:bound robot_arm" in err
    code, out, _ = run(capsys, "objects", "remove", "cup_empty", "--world", w)
    assert code == 0 and "robot_arm is free now" in out
    assert KnowledgeBase.from_file(world).value("robot_arm", CARE.free) is True


# ------------------------------------------------------------------ objects: bad input
def test_add_unknown_class_lists_known_ones(world: Path, capsys) -> None:
    err = refused(
        capsys, world, "objects", "add", "x", "--class", "Teapot", "--on", "desk", "--world", str(world)
    )
    assert "unknown class 'Teapot'" in err and "Cup" in err and "Bottle" in err


def test_add_duplicate_name(world: Path, capsys) -> None:
    err = refused(
        capsys, world, "objects", "add", "bottle", "--class", "Cup", "--on", "desk", "--world", str(world)
    )
    assert "duplicate name 'bottle'" in err


def test_add_invalid_name(world: Path, capsys) -> None:
    err = refused(
        capsys, world, "objects", "add", "2cups", "--class", "Cup", "--on", "desk", "--world", str(world)
    )
    assert "invalid name '2cups'" in err


def test_add_on_a_non_surface(world: Path, capsys) -> None:
    err = refused(
        capsys, world, "objects", "add", "x", "--class", "Cup", "--on", "bottle", "--world", str(world)
    )
    assert "not a support" in err and "desk" in err


def test_add_on_an_unknown_support(world: Path, capsys) -> None:
    err = refused(
        capsys, world, "objects", "add", "x", "--class", "Cup", "--on", "shelf9", "--world", str(world)
    )
    assert "unknown object" in err and "desk" in err


def near_bottle(world: Path) -> str:
    T = KnowledgeBase.from_file(world).pose("bottle")
    return at(T[0, 3] + 0.03, T[1, 3], T[2, 3])


def test_add_colliding_at_is_refused(world: Path, capsys) -> None:
    err = refused(
        capsys,
        world,
        "objects",
        "add",
        "x",
        "--class",
        "Cup",
        "--at",
        near_bottle(world),
        "--world",
        str(world),
    )
    assert "collides with bottle" in err


def test_add_floating_at_is_refused(world: Path, capsys) -> None:
    err = refused(
        capsys,
        world,
        "objects",
        "add",
        "x",
        "--class",
        "Cup",
        "--on",
        "desk",
        "--at",
        desk_point(world, 0.5, 0.9, dz=0.08),
        "--world",
        str(world),
    )
    assert "floats 0.080 m above" in err
    err = refused(
        capsys,
        world,
        "objects",
        "add",
        "x",
        "--class",
        "Cup",
        "--at",
        desk_point(world, 0.5, 0.9, dz=0.08),
        "--world",
        str(world),
    )
    assert "floats" in err


def test_add_outside_the_roi_is_refused(world: Path, capsys) -> None:
    err = refused(
        capsys,
        world,
        "objects",
        "add",
        "x",
        "--class",
        "Cup",
        "--on",
        "desk",
        "--at",
        desk_point(world, 1.3, 0.5),
        "--world",
        str(world),
    )
    assert "outside the region of interest" in err


def test_add_unknown_content_and_bad_at(world: Path, capsys) -> None:
    w = str(world)
    err = refused(
        capsys,
        world,
        "objects",
        "add",
        "x",
        "--class",
        "Cup",
        "--on",
        "desk",
        "--filled-with",
        "tea",
        "--world",
        w,
    )
    assert "unknown content 'tea'" in err and "water" in err
    err = refused(capsys, world, "objects", "add", "x", "--class", "Cup", "--at", "1,2", "--world", w)
    assert "X,Y,Z" in err
    err = refused(capsys, world, "objects", "add", "x", "--class", "Desk", "--on", "desk", "--world", w)
    assert "not portable" in err
    err = refused(capsys, world, "objects", "add", "x", "--class", "Container", "--on", "desk", "--world", w)
    assert "abstract" in err


def test_add_on_a_full_surface_says_so(tmp_path: Path, capsys) -> None:
    path = tmp_path / "tray.ttl"
    run(capsys, "world", "new", str(path), "--scene", "pouring")
    assert (
        run(capsys, "objects", "add", "tray", "--class", "Tray", "--at", "2,2,0", "--world", str(path))[0]
        == 0
    )
    names = []
    for i in range(20):
        code, _, err = run(
            capsys, "objects", "add", f"b{i}", "--class", "Bowl", "--on", "tray", "--world", str(path)
        )
        if code:
            assert "no free spot" in err
            break
        names.append(f"b{i}")
    assert 1 <= len(names) < 20  # a 0.3 x 0.4 tray holds a few bowls of radius 0.08
    kb = KnowledgeBase.from_file(path)
    assert editing.geometry_problems(kb) == []


def test_remove_unknown_and_a_support_with_objects_on_it(world: Path, capsys) -> None:
    err = refused(capsys, world, "objects", "remove", "teapot", "--world", str(world))
    assert "unknown object 'teapot'" in err
    err = refused(capsys, world, "objects", "remove", "desk", "--world", str(world))
    assert "cannot remove desk" in err and "bottle care:on desk" in err and "cup_full care:on desk" in err
    err = refused(capsys, world, "objects", "remove", "juice", "--world", str(world))
    assert "cup_full care:filled juice" in err


def test_changing_the_default_scene_asks_for_a_world(capsys) -> None:
    for argv in (
        ["objects", "add", "x", "--class", "Cup", "--on", "desk"],
        ["objects", "remove", "bowl"],
        ["update", "INSERT DATA { world:bowl care:clean true }"],
    ):
        code, _, err = run(capsys, *argv)
        assert code == 2 and "read-only" in err and "--world PATH" in err


def test_malformed_world_file(tmp_path: Path, capsys) -> None:
    path = tmp_path / "broken.ttl"
    path.write_text("@prefix care: <https://care-kb.org/ontology#> .\nworld:x a care:Cup")
    err = refused(capsys, path, "objects", "add", "x", "--class", "Cup", "--on", "desk", "--world", str(path))
    assert "malformed Turtle" in err and "broken.ttl" in err
    err = refused(capsys, path, "objects", "list", "--world", str(path))
    assert "malformed Turtle" in err
    code, out, _ = run(capsys, "validate", "--world", str(path))
    assert code == 1 and "malformed Turtle" in out


def test_missing_world_file(tmp_path: Path, capsys) -> None:
    code, _, err = run(capsys, "objects", "list", "--world", str(tmp_path / "nope.ttl"))
    assert code == 2 and "no such world file" in err and "world new" in err


# ---------------------------------------------------------------------------- classes
def test_classes_list(capsys) -> None:
    code, out, _ = run(capsys, "classes", "list", "--json")
    assert code == 0
    rows = {r["class"]: r for r in json.loads(out)}
    assert rows["care:Cup"]["parents"] == ["care:Container"]
    assert rows["care:Cup"]["pddl_type"] == "cup"
    assert rows["care:Cup"]["shape"].startswith("Cylinder")
    assert rows["care:Cup"]["source"] == "objects/containers.ttl"


def test_a_class_file_is_accepted_and_usable_in_a_later_command(
    world: Path, home: Path, tmp_path: Path, capsys
) -> None:
    mug = tmp_path / "mug.ttl"
    mug.write_text(MUG)
    code, out, err = run(capsys, "classes", "add", str(mug))
    assert code == 0, err
    assert (home / "classes" / "mug.ttl").read_text() == MUG
    loading.reset_static()  # a later command: a fresh process would parse it anew
    code, out, _ = run(capsys, "classes", "list", "--json")
    mug_row = {r["class"]: r for r in json.loads(out)}["care:Mug"]
    assert mug_row["source"] == "user:mug.ttl" and mug_row["pddl_type"] == "cup"
    code, out, err = run(
        capsys, "objects", "add", "mug1", "--class", "Mug", "--on", "desk", "--world", str(world)
    )
    assert code == 0, err
    kb = KnowledgeBase.from_file(world)
    assert kb.class_of("mug1") == CARE.Mug
    assert kb.number("mug1", CARE.radius) == pytest.approx(0.05)
    assert kb.value("mug1", CARE.empty) is True  # a Cup, so a container
    # installing the same file again needs --replace
    code, _, err = run(capsys, "classes", "add", str(mug))
    assert code == 2 and "--replace" in err
    mug.write_text(MUG.replace("0.05", "0.048"))
    assert run(capsys, "classes", "add", str(mug), "--replace")[0] == 0
    assert run(capsys, "classes", "remove", "mug.ttl")[0] == 0
    assert not (home / "classes" / "mug.ttl").exists()


def test_a_class_file_violating_the_shapes_is_rejected_with_the_violations(
    home: Path, tmp_path: Path, capsys
) -> None:
    bad = tmp_path / "bad.ttl"
    bad.write_text(
        MUG.replace("care:radius 0.05", "care:radius -0.05 ; care:shape care:Sphere").replace(
            "care:z 0.11 ]", "care:z 0.11 ; care:qx 0.5 ]"
        )
    )
    code, _, err = run(capsys, "classes", "add", str(bad))
    assert code == 2
    assert "violates the shapes" in err
    assert "Mug radius: care:radius is one positive length in metres" in err
    assert "care:shape is one of" in err
    assert "unit length" in err
    assert not (home / "classes").exists() or not list((home / "classes").iterdir())


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (MUG.replace("care:Cup ;", "care:Teacup ;"), "unknown parent class"),
        (MUG + "care:Cup care:radius 0.07 .\n", "care:Cup already exists"),
        (MUG + "<https://care-kb.org/world#mug9> a care:Mug .\n", "world instance"),
        (MUG + 'care:Mug care:pddlType "mug" .\n', "care:pddlType"),
        (
            MUG + 'care:MugActivity a care:Activity ; care:action "sip" .\n',
            "'sip' is not an action of the PDDL domain",
        ),
        (
            MUG + 'care:Mug care:activity [ a care:Activity ; care:action "pick" ; care:subject "o" ;'
            ' care:target "s" ; care:focus "o" ; care:phase [ a care:Phase ; care:order 1 ;'
            ' care:constraint [ care:constraintType care:Geometric ; care:function "teleport" ;'
            ' care:args ( "o" ) ; care:range ( 0 ) ] ] ] .\n',
            "constraint function 'teleport'",
        ),
        (
            "@prefix care: <https://care-kb.org/ontology#> .\n care:Mug care:radius 0.05 .\n",
            "defines no class",
        ),
    ],
)
def test_class_file_rules(tmp_path: Path, home: Path, capsys, text: str, expected: str) -> None:
    path = tmp_path / "mug.ttl"
    path.write_text(text)
    code, _, err = run(capsys, "classes", "add", str(path))
    assert code == 2 and expected in err, err
    assert not (home / "classes" / "mug.ttl").exists()


def test_a_class_file_with_a_new_activity_reusing_known_functions_is_accepted(tmp_path: Path, capsys) -> None:
    path = tmp_path / "mug.ttl"
    path.write_text(
        MUG + 'care:Mug care:activity [ a care:Activity ; care:action "pick" ; care:subject "o" ;'
        ' care:target "s" ; care:focus "o" ; care:phase [ a care:Phase ; care:order 1 ;'
        ' care:constraint [ care:constraintType care:Geometric ; care:function "align_grasp" ;'
        ' care:args ( "o" "o.grasp" "o.symmetry_axis" "ee" ) ; care:range ( 3 4 5 ) ] ] ] .\n'
    )
    code, _, err = run(capsys, "classes", "add", str(path))
    assert code == 0, err


def test_a_malformed_class_file(tmp_path: Path, home: Path, capsys) -> None:
    path = tmp_path / "mug.ttl"
    path.write_text(MUG.replace("rdfs:subClassOf care:Cup ;", "rdfs:subClassOf care:Cup"))
    code, _, err = run(capsys, "classes", "add", str(path))
    assert code == 2 and "malformed Turtle" in err and "mug.ttl" in err
    assert not (home / "classes" / "mug.ttl").exists()


# ------------------------------------------------------------------------ query, update
def test_query_select_table_json_csv(world: Path, capsys) -> None:
    q = "SELECT ?o ?c WHERE { ?o care:on world:desk ; a ?c } ORDER BY ?o"
    code, out, _ = run(capsys, "query", "--world", str(world), q)
    assert code == 0
    assert "world:bottle" in out and "care:Bottle" in out and "(4 rows)" in out
    code, out, _ = run(capsys, "query", "--world", str(world), "--format", "json", q)
    data = json.loads(out)
    assert data["vars"] == ["o", "c"]
    assert data["rows"][0] == {
        "o": "https://care-kb.org/world#bottle",
        "c": "https://care-kb.org/ontology#Bottle",
    }
    code, out, _ = run(capsys, "query", "--world", str(world), "--format", "csv", q)
    lines = out.splitlines()
    assert (
        lines[0] == "o,c"
        and lines[1] == "https://care-kb.org/world#bottle,https://care-kb.org/ontology#Bottle"
    )


def test_query_ask_construct_and_file(world: Path, tmp_path: Path, capsys) -> None:
    code, out, _ = run(
        capsys, "query", "--world", str(world), "ASK { world:cup_full care:filled world:juice }"
    )
    assert (code, out.strip()) == (0, "true")
    code, out, _ = run(capsys, "query", "--world", str(world), "ASK { world:cup_empty care:filled ?x }")
    assert out.strip() == "false"
    code, out, _ = run(capsys, "query", "CONSTRUCT { ?o care:on ?s } WHERE { ?o care:on ?s }")
    assert code == 0 and "world:bottle care:on world:desk" in out
    f = tmp_path / "q.rq"
    f.write_text("SELECT (COUNT(?o) AS ?n) WHERE { ?o a care:Cup }")
    code, out, _ = run(capsys, "query", "--world", str(world), "--file", str(f), "--json")
    assert json.loads(out)["rows"] == [{"n": 2}]


def test_query_syntax_error_and_update_as_query(world: Path, capsys) -> None:
    err = refused(capsys, world, "query", "--world", str(world), "SELEC ?x WHERE { ?x ?p ?o }")
    assert "SPARQL syntax error" in err
    err = refused(capsys, world, "query", "--world", str(world), "INSERT DATA { world:a care:on world:b }")
    assert "care-kb update" in err


def test_update_prints_the_change_and_saves(world: Path, capsys) -> None:
    u = (
        "DELETE { world:cup_empty care:empty true } "
        "INSERT { world:cup_empty care:empty false ; care:filled world:water } WHERE {}"
    )
    code, out, err = run(capsys, "update", "--world", str(world), u)
    assert code == 0, err
    assert "2 added, 1 removed" in out
    assert "+ world:cup_empty care:filled world:water" in out
    kb = KnowledgeBase.from_file(world)
    assert kb.value("cup_empty", CARE.filled) == kb.iri("water")
    before = world.read_bytes()
    code, out, _ = run(
        capsys, "update", "--world", str(world), "DELETE DATA { world:nothing care:empty true }"
    )
    assert code == 0 and "no change" in out and world.read_bytes() == before


def test_update_violating_the_shapes_is_rolled_back(world: Path, capsys) -> None:
    err = refused(
        capsys,
        world,
        "update",
        "--world",
        str(world),
        "INSERT DATA { world:cup_empty care:filled world:water }",
    )
    assert "violates the shapes" in err and "cup_empty" in err and "empty exactly when" in err


def test_update_breaking_a_pose_is_rolled_back(world: Path, capsys) -> None:
    err = refused(
        capsys,
        world,
        "update",
        "--world",
        str(world),
        "DELETE { ?p care:z ?z } WHERE { world:bottle care:pose ?p . ?p care:z ?z }",
    )
    assert "bottle pose z: a pose needs exactly one numeric care:z" in err


def test_update_syntax_error_and_query_as_update(world: Path, capsys) -> None:
    err = refused(capsys, world, "update", "--world", str(world), "INSERT DATA { world:a care:on ")
    assert "SPARQL syntax error" in err
    err = refused(capsys, world, "update", "--world", str(world), "SELECT * WHERE { ?s ?p ?o }")
    assert "care-kb query" in err


def test_update_may_not_remove_class_data(world: Path, capsys) -> None:
    err = refused(capsys, world, "update", "--world", str(world), "DELETE DATA { care:Cup care:radius 0.04 }")
    assert "ontology/ODB" in err


# ---------------------------------------------------------------------------- validate
def test_validate_passes_on_a_good_world(world: Path, capsys) -> None:
    code, out, _ = run(capsys, "validate", "--world", str(world), "--json")
    report = json.loads(out)
    assert code == 0 and report["ok"], report
    assert [c["check"] for c in report["checks"]] == ["ontology", "object database", "domain", "world"]


def test_validate_fails_on_an_inconsistent_world(world: Path, capsys) -> None:
    from rdflib import Literal

    kb = KnowledgeBase.from_file(world)
    with kb.transaction(validate=False) as g:
        g.set((kb.iri("cup_empty"), CARE.empty, Literal(False)))  # empty false, filled with nothing
    T = kb.pose("bottle")
    T[0, 3] += 0.02
    kb.set_pose("cup_full", T)  # inside the bottle
    kb.save(world)
    code, out, _ = run(capsys, "validate", "--world", str(world), "--json")
    report = json.loads(out)
    assert code == 1 and not report["ok"]
    checks = {c["check"]: c for c in report["checks"]}
    assert checks["object database"]["ok"] and checks["domain"]["ok"]
    problems = " | ".join(checks["world"]["problems"])
    assert "empty exactly when" in problems
    assert "bottle and cup_full collide" in problems
    code, out, _ = run(capsys, "validate", "--world", str(world))
    assert code == 1 and "world            fail" in out
