"""Issue 19: the knowledge base refuses what could harm it, as a careless user or an attacker
would try it through the CLI. Every refusal is one clear message, exit 2, and the world file
byte-identical afterwards (``refused``); ``docs/decisions.md`` "Guarded KB" says why each holds.
"""

from __future__ import annotations

import fcntl
import os
import stat
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest
import rdflib.plugins.sparql
import test_cli_kb
from test_cli_kb import MUG, refused, run

from care_kb.errors import UserError
from care_kb.kb import CARE, KnowledgeBase, loading, sparql_guard, worldlock
from care_kb.kb.knowledge_base import SAVED_HEADER

PREFIXES = (
    "@prefix care: <https://care-kb.org/ontology#> .\n"
    "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n"
    "@prefix : <https://care-kb.org/world#> .\n"
)
home = test_cli_kb.home  # CARE_KB_HOME in tmp_path (autouse)
world = test_cli_kb.world  # a two_cups world file
SECRET = "root:x:0:0:secret-first-line:/root:/bin/bash"


def update(capsys: pytest.CaptureFixture[str], world: Path, text: str) -> str:
    """An update that must be refused: its message (the world untouched, see ``refused``)."""
    return refused(capsys, world, "update", "--world", str(world), text)


def one_line(err: str) -> str:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


# ------------------------------------------------- 1. nothing outside the world is reached
@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("LOAD <file:///etc/passwd>", "SPARQL LOAD is refused"),
        ("LOAD <http://127.0.0.1:9/w.ttl> INTO GRAPH <http://g>", "SPARQL LOAD is refused"),
        ("INSERT { ?s ?p ?o } WHERE { SERVICE <http://127.0.0.1:9/sparql> { ?s ?p ?o } }",
         "SPARQL SERVICE is refused"),
        ("INSERT { ?s ?p ?o } WHERE { ?s ?p ?o"
         " FILTER EXISTS { SERVICE <http://127.0.0.1:9/> { ?s ?p ?o } } }", "SPARQL SERVICE is refused"),
        ("DELETE { ?s ?p ?o } USING <file:///etc/passwd> WHERE { ?s ?p ?o }", "USING"),
    ],
)
def test_an_update_reaches_no_file_or_network(world: Path, capsys, text: str, expected: str) -> None:
    assert expected in one_line(update(capsys, world, text))


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("SELECT * FROM <file:///etc/passwd> WHERE { ?s ?p ?o }", "FROM / FROM NAMED is refused"),
        ("SELECT * FROM NAMED <http://127.0.0.1:9/g> WHERE { GRAPH ?g { ?s ?p ?o } }", "FROM / FROM NAMED"),
        ("SELECT * WHERE { SERVICE <http://127.0.0.1:9/sparql> { ?s ?p ?o } }", "SPARQL SERVICE is refused"),
        ("ASK { OPTIONAL { SERVICE SILENT <http://127.0.0.1:9/> { ?s ?p ?o } } }",
         "SPARQL SERVICE is refused"),
        ("SELECT * WHERE { GRAPH <http://g> { ?s ?p ?o } }", "GRAPH patterns are not supported"),
        ("CONSTRUCT { ?s ?p ?o } FROM <file:///etc/passwd> WHERE { ?s ?p ?o }", "FROM / FROM NAMED"),
    ],
)
def test_a_query_reaches_no_file_or_network(world: Path, capsys, text: str, expected: str) -> None:
    err = refused(capsys, world, "query", "--world", str(world), text)
    assert expected in one_line(err)


def test_no_message_quotes_a_file_that_is_not_a_world(world: Path, tmp_path: Path, capsys) -> None:
    secret = tmp_path / "passwd"
    secret.write_text(SECRET + "\nline two\n")
    before = secret.read_bytes()
    err = update(capsys, world, f"LOAD <{secret.as_uri()}>")
    assert "LOAD is refused" in err and "secret" not in err
    err = refused(capsys, secret, "objects", "list", "--world", str(secret))
    assert "malformed Turtle" in one_line(err) and "at line 1" in err and "secret" not in err
    assert "root" not in err.replace(str(secret), "")
    err = refused(capsys, secret, "update", "--world", str(secret), "INSERT DATA { world:a a care:Water }")
    assert "secret" not in err and "root" not in err.replace(str(secret), "")
    assert secret.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["passwd", "world.ttl"]  # nothing beside it


def test_rdflib_never_loads_from_graphs() -> None:
    assert rdflib.plugins.sparql.SPARQL_LOAD_GRAPHS is False  # rdflib's own switch, off


def test_sealed_sparql_opens_no_url_and_no_file(tmp_path: Path) -> None:
    """The second layer: while user SPARQL runs, the audit hook refuses I/O however it is tried."""
    data = tmp_path / "data.ttl"
    data.write_text("<a:b> <a:c> <a:d> .\n")
    with pytest.raises(UserError, match="may not reach the network"), sparql_guard.sealed():
        urllib.request.urlopen("http://127.0.0.1:9/")
    with pytest.raises(UserError, match="may not open files"), sparql_guard.sealed():
        rdflib.Graph().parse(data, format="turtle")
    assert len(rdflib.Graph().parse(data, format="turtle")) == 1  # outside: unchanged


# --------------------------------------------------------------------- 2. no lost update
ADDER = """
import sys
from care_kb.cli.main import main
tag, path = sys.argv[1], sys.argv[2]
for i in range(20):
    assert main(["objects", "add", f"{tag}{i}", "--class", "Water", "--world", path, "--json"]) == 0
"""


def test_two_writers_adding_20_instances_each_lose_none(world: Path, tmp_path: Path) -> None:
    script = tmp_path / "adder.py"
    script.write_text(ADDER)
    env = {**os.environ, "CARE_KB_HOME": str(tmp_path / "home"), "CARE_KB_LOCK_TIMEOUT": "120"}
    procs = [
        subprocess.Popen([sys.executable, str(script), tag, str(world)], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        for tag in ("a", "b")
    ]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
    names = set(KnowledgeBase.from_file(world).instances(CARE.Water))
    assert {f"{t}{i}" for t in "ab" for i in range(20)} <= names


def test_a_writer_waits_for_the_lock_then_says_who_holds_it(
    world: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CARE_KB_LOCK_TIMEOUT", "0.3")
    fd = os.open(world, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)  # another writer (another open file: flock excludes it)
    try:
        err = refused(capsys, world, "objects", "add", "tea", "--class", "Water", "--world", str(world))
        assert "is being changed by another care-kb command" in one_line(err) and "waited 0.3 s" in err
        assert sorted(p.name for p in world.parent.iterdir() if p.name.startswith(".")) == []
        err = update(capsys, world, "INSERT DATA { world:tea a care:Water }")
        assert "being changed by another care-kb command" in err
    finally:
        os.close(fd)
    code, _, err = run(capsys, "objects", "add", "tea", "--class", "Water", "--world", str(world))
    assert code == 0, err


def test_a_waiter_on_a_replaced_file_locks_the_new_one(world: Path) -> None:
    """A writer's rename gives the world a new inode; a waiter that had opened the old one must
    not go ahead on it (two writers at once) but lock the file as it is now."""
    holder = os.open(world, os.O_RDONLY)
    fcntl.flock(holder, fcntl.LOCK_EX)
    done = threading.Event()
    waiter = threading.Thread(target=lambda: (worldlock.acquire(world), done.set()))
    waiter.start()
    time.sleep(0.2)  # let it open the old file and wait (if it has not, it opens the new one)
    assert not done.is_set()
    new = world.with_name("new.ttl")
    new.write_bytes(world.read_bytes())
    os.replace(new, world)  # the holder's save
    os.close(holder)  # the holder's release
    waiter.join(timeout=30)
    assert done.is_set()
    fd, _ = worldlock._held[world.resolve()]
    assert os.fstat(fd).st_ino == os.stat(world).st_ino
    worldlock.release(world)
    assert world.resolve() not in worldlock._held


# ---------------------------------------------------- 3. the ODB is read-only to worlds
def world_file(tmp_path: Path, extra: str, scene: str = "two_cups") -> Path:
    path = tmp_path / "w.ttl"
    path.write_text(loading.scene_path(scene).read_text() + "\n" + PREFIXES + extra)
    return path


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        ("care:Bowl care:radius -0.1 .\n", "(care:Bowl care:radius -0.1): a world states facts"),
        ("care:Bottle rdfs:subClassOf care:Desk .\n", "(care:Bottle rdfs:subClassOf care:Desk)"),
        ("care:Teapot rdfs:subClassOf care:Cup .\n", "(care:Teapot rdfs:subClassOf care:Cup)"),
        (":cup9 rdfs:subClassOf care:Cup .\n", "a world may not state schema (rdfs:subClassOf)"),
        (":cup_empty a care:Bowl .\n", "world:cup_empty has 2 classes (care:Bowl, care:Cup)"),
        (":thing a care:Pose .\n", "(world:thing a care:Pose): not an object or content class"),
        ("care:free rdfs:range care:Desk .\n", "(care:free rdfs:range care:Desk)"),
    ],
)
def test_a_world_file_may_not_change_classes_properties_or_shapes(
    tmp_path: Path, capsys, extra: str, expected: str
) -> None:
    path = world_file(tmp_path, extra)
    err = refused(capsys, path, "objects", "list", "--world", str(path))
    assert "is not a world file care-kb accepts" in err and expected in err, err


def test_a_world_has_exactly_one_manipulator(tmp_path: Path, capsys) -> None:
    empty = tmp_path / "empty.ttl"
    empty.write_text("")
    err = refused(capsys, empty, "objects", "list", "--world", str(empty))
    assert "Manipulator: a world has exactly one manipulator" in err
    two = world_file(tmp_path, ":arm2 a care:Manipulator ; care:free true ;"
                     " care:pose [ a care:Pose ; care:x 2.0 ; care:y 0.0 ; care:z 0.6 ] .\n")
    err = refused(capsys, two, "objects", "list", "--world", str(two))
    assert "a world has exactly one manipulator" in err


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("DELETE WHERE { world:robot_arm ?p ?o }", "Manipulator: a world has exactly one manipulator"),
        ("INSERT DATA { care:Bottle rdfs:subClassOf care:Desk }", "(care:Bottle rdfs:subClassOf care:Desk)"),
        ("INSERT DATA { care:Cup care:radius 0.5 }", "(care:Cup care:radius 0.5): a world states facts"),
        ("INSERT DATA { care:prefixes care:note 1 }", "(care:prefixes care:note 1)"),
        ("DELETE { world:cup_empty a care:Cup } INSERT { world:cup_empty a care:Bowl } WHERE {}",
         "an update does not change an object's class (world:cup_empty a care:Cup → care:Bowl)"),
        ("INSERT DATA { world:cup_empty a care:Bowl }", "world:cup_empty has 2 classes"),
        ("INSERT DATA { world:ghost care:on world:desk }", "world:ghost has facts but no class"),
        ("INSERT DATA { world:m1 a care:Mug }", "class care:Mug is not defined"),
        ("DELETE { world:bowl a care:Bowl } INSERT { world:bowl a care:Desk } WHERE {}", "bowl"),
    ],
)
def test_an_update_may_not_change_the_odb_or_an_objects_class(
    world: Path, capsys, text: str, expected: str
) -> None:
    assert expected in update(capsys, world, text)


NEG = '"-0.3"^^xsd:decimal'  # rdflib 7.6 with pyparsing 3.3 fails to parse -0.3 in INSERT DATA


def cup_at(x: str, y: str = "0.0", z: str = "0.72") -> str:
    return (
        "INSERT DATA { world:mug a care:Cup ; care:on world:desk ; care:empty true ;"
        f" care:pose [ a care:Pose ; care:x {x} ; care:y {y} ; care:z {z} ] }}"
    )


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (cup_at("0.7"), "bottle and mug collide (their footprints overlap)"),
        (cup_at("0.8", "0.22"), "cup_full and mug collide"),
        (cup_at("0.5", NEG, "0.95"), "mug (on desk)"),  # floats over the desk
        (cup_at('"NaN"^^xsd:double'), '([] care:x "NaN"^^xsd:double): NaN is not a finite number'),
        (cup_at('"INF"^^xsd:double'), "is not a finite number"),
        (cup_at("1e300"), "a pose coordinate is at most 1000 m from the origin"),
        ("DELETE { ?p care:x ?x ; care:y ?y } INSERT { ?p care:x 0.7 ; care:y 0.0 }"
         " WHERE { world:cup_empty care:pose ?p . ?p care:x ?x ; care:y ?y }",
         "bottle and cup_empty collide"),
    ],
)
def test_an_update_is_held_to_the_geometry_objects_add_checks(
    world: Path, capsys, text: str, expected: str
) -> None:
    assert expected in update(capsys, world, text)


def test_a_good_update_of_a_new_object_still_saves(world: Path, capsys) -> None:
    code, out, err = run(capsys, "update", "--world", str(world), cup_at("0.5", NEG))
    assert code == 0, err
    assert "saved" in out and KnowledgeBase.from_file(world).class_of("mug") == CARE.Cup


# ------------------------------------- 4. names, sizes, every SPARQL form in one line
@pytest.mark.parametrize("name", ["mug\n", "mug\nworld:x", "a" * 100_000, "a" * 65, "9cup", "cup cup"])
def test_names_match_the_pattern_to_the_end_within_the_limit(world: Path, capsys, name: str) -> None:
    err = refused(capsys, world, "objects", "add", name, "--class", "Water", "--world", str(world))
    assert "invalid name" in err and "at most 64 characters" in err and len(err) < 400


def test_a_64_character_name_is_accepted(world: Path, capsys) -> None:
    code, _, err = run(capsys, "objects", "add", "a" * 64, "--class", "Water", "--world", str(world))
    assert code == 0, err


def test_a_world_file_with_an_invalid_name_is_refused(tmp_path: Path, capsys) -> None:
    extra = "<https://care-kb.org/world#tea%0A> a care:Water .\n:" + "t" * 70 + " a care:Water .\n"
    path = world_file(tmp_path, extra)
    err = refused(capsys, path, "objects", "list", "--world", str(path))
    assert "'tea%0A' is not a valid instance name" in err and "is not a valid instance name" in err


def test_world_and_class_files_have_a_size_limit(
    world: Path, tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    big = tmp_path / "big.ttl"
    with big.open("wb") as f:
        f.truncate(loading.MAX_FILE_BYTES + 1)  # sparse: refused before it is read
    err = refused(capsys, big, "objects", "list", "--world", str(big))
    assert f"world and class files are limited to {loading.MAX_FILE_BYTES:,} bytes" in one_line(err)
    monkeypatch.setattr(loading, "MAX_FILE_TRIPLES", 20)  # the pouring world has more than 20
    err = refused(capsys, world, "objects", "list", "--world", str(world))
    assert "world and class files are limited to 20 triples" in one_line(err)
    mug = tmp_path / "mug.ttl"
    mug.write_text(MUG)
    monkeypatch.setattr(loading, "MAX_FILE_TRIPLES", 5)
    err = refused(capsys, mug, "classes", "add", str(mug))
    assert "limited to 5 triples" in err


@pytest.mark.parametrize(
    "text",
    [
        "CLEAR ALL", "CLEAR DEFAULT", "CLEAR NAMED", "CLEAR GRAPH <http://g>", "CLEAR SILENT ALL",
        "DROP ALL", "DROP DEFAULT", "DROP GRAPH <http://g>", "DROP SILENT NAMED",
        "CREATE GRAPH <http://g>", "ADD DEFAULT TO <http://g>", "MOVE DEFAULT TO <http://g>",
        "COPY <http://a> TO DEFAULT",
        "INSERT DATA { GRAPH <http://g> { world:a a care:Water } }",
        "DELETE DATA { GRAPH <http://g> { world:a a care:Water } }",
        "DELETE WHERE { GRAPH <http://g> { ?s ?p ?o } }",
        "INSERT { GRAPH <http://g> { ?s ?p ?o } } WHERE { ?s a care:Cup ; ?p ?o }",
        "WITH <http://g> DELETE { ?s ?p ?o } WHERE { ?s ?p ?o }",
        "DELETE { ?s ?p ?o } USING NAMED <http://g> WHERE { GRAPH ?g { ?s ?p ?o } }",
        "INSERT { ?s ?p ?o } WHERE { GRAPH ?g { ?s ?p ?o } }",
        "INSERT DATA { world:cup_empty care:clean true } ; DROP ALL",
    ],
)
def test_every_sparql_update_form_is_one_line(world: Path, capsys, text: str) -> None:
    err = one_line(update(capsys, world, text))
    assert "is refused" in err or "not supported" in err, err


def test_an_evaluation_error_is_one_line(world: Path, capsys) -> None:
    err = refused(capsys, world, "query", "--world", str(world), 'SELECT (REGEX("a", "[") AS ?x) WHERE {}')
    assert "the SPARQL query failed: unterminated character set" in one_line(err)
    bad = 'INSERT { world:cup_empty rdfs:label ?x } WHERE { BIND (REGEX("a", "[") AS ?x) }'
    err = update(capsys, world, bad)
    assert "the SPARQL update failed" in one_line(err) and "nothing was changed" in err


# -------------------------------------------------------------- 5. mode, temps, comments
def test_saving_keeps_the_files_mode_and_new_files_follow_the_umask(
    world: Path, tmp_path: Path, capsys
) -> None:
    os.chmod(world, 0o664)
    code, _, err = run(capsys, "objects", "add", "tea", "--class", "Water", "--world", str(world))
    assert code == 0, err
    assert stat.S_IMODE(world.stat().st_mode) == 0o664
    old = os.umask(0o027)
    try:
        new = tmp_path / "new.ttl"
        assert run(capsys, "world", "new", str(new))[0] == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE(new.stat().st_mode) == 0o640


def test_stale_temp_files_of_a_dead_writer_are_cleaned(world: Path, capsys) -> None:
    stale = world.with_name(f".{world.name}.k1ll3d.tmp")
    stale.write_text("half a world")
    other = world.with_name(".other.ttl.x.tmp")
    other.write_text("another world's")
    update(capsys, world, "CLEAR ALL")  # refused, the world unchanged; the lock was taken
    assert not stale.exists() and other.exists()


def test_the_world_file_says_that_comments_are_not_kept(world: Path, capsys) -> None:
    assert world.read_text().startswith(SAVED_HEADER)  # world new
    assert "comments and layout are not kept" in SAVED_HEADER
    code, _, err = run(
        capsys, "update", "--world", str(world), "INSERT DATA { world:cup_empty care:clean true }"
    )
    assert code == 0, err
    text = world.read_text()
    assert text.startswith(SAVED_HEADER) and "# Contents reasoning" not in text  # as it says


# ------------------------------------------------------ 6. a class that is no longer there
def test_a_world_using_a_removed_class_fails_naming_the_class_and_its_objects(
    world: Path, tmp_path: Path, capsys
) -> None:
    mug = tmp_path / "mug.ttl"
    mug.write_text(MUG)
    assert run(capsys, "classes", "add", str(mug))[0] == 0
    loading.reset_static()
    for name in ("mug1", "mug2"):
        code, _, err = run(
            capsys, "objects", "add", name, "--class", "Mug", "--on", "desk", "--world", str(world)
        )
        assert code == 0, err
    assert run(capsys, "classes", "remove", "mug.ttl")[0] == 0
    for argv in (["objects", "list"], ["query", "ASK {}"], ["objects", "add", "tea", "--class", "Water"]):
        err = refused(capsys, world, *argv, "--world", str(world))
        assert "class care:Mug is not defined" in err and "2 object(s) of it: mug1, mug2" in err, err
    code, out, _ = run(capsys, "validate", "--world", str(world))
    assert code == 1 and "class care:Mug is not defined" in out
