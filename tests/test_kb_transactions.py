"""KB transactions, change events, Turtle round trips and atomic writes."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from rdflib import BNode, Graph, Literal
from rdflib.compare import isomorphic

from care_kb.errors import UserError, ValidationError
from care_kb.kb import CARE, WORLD, Change, KnowledgeBase, fastshacl, loading
from care_kb.kb.validation import Validator


@pytest.fixture
def kb() -> KnowledgeBase:
    return KnowledgeBase.from_scene("two_cups")


def triples(kb: KnowledgeBase) -> set[tuple[object, object, object]]:
    return set(kb.graph)


def test_a_change_that_fails_validation_is_rolled_back_and_not_announced(kb: KnowledgeBase) -> None:
    seen: list[Change] = []
    kb.subscribe(seen.append)
    before = triples(kb)
    with pytest.raises(ValidationError) as err:
        kb.update("INSERT DATA { world:cup_empty care:filled world:water }")  # still care:empty true
    assert "empty exactly when" in str(err.value)
    assert triples(kb) == before
    assert seen == []
    with pytest.raises(ValidationError), kb.transaction() as g:
        g.remove((WORLD.robot_arm, CARE.free, None))  # a manipulator must state care:free
        g.add((WORLD.bottle, CARE.opened, Literal(False)))  # a valid part of the same change
    assert triples(kb) == before
    assert seen == []


def test_an_exception_in_the_transaction_body_rolls_back(kb: KnowledgeBase) -> None:
    seen: list[Change] = []
    kb.subscribe(seen.append)
    before = triples(kb)
    with pytest.raises(RuntimeError), kb.transaction() as g:
        g.add((WORLD.bottle, CARE.opened, Literal(False)))
        g.remove((WORLD.bottle, CARE.opened, Literal(True)))
        raise RuntimeError("boom")
    assert triples(kb) == before and seen == []
    assert kb.value("bottle", CARE.opened) is True  # caches were invalidated too


def test_subscribers_receive_exactly_the_added_and_removed_triples(kb: KnowledgeBase) -> None:
    seen: list[Change] = []
    kb.subscribe(seen.append)
    change = kb.update(
        "DELETE { world:cup_empty care:empty true } "
        "INSERT { world:cup_empty care:empty false ; care:filled world:water } WHERE {}"
    )
    expected_added = {
        (WORLD.cup_empty, CARE.empty, Literal(False)),
        (WORLD.cup_empty, CARE.filled, WORLD.water),
    }
    expected_removed = {(WORLD.cup_empty, CARE.empty, Literal(True))}
    assert len(seen) == 1
    assert set(seen[0].added) == expected_added
    assert set(seen[0].removed) == expected_removed
    assert change == seen[0]


def test_a_net_empty_change_is_not_announced(kb: KnowledgeBase) -> None:
    seen: list[Change] = []
    kb.subscribe(seen.append)
    with kb.transaction() as g:
        g.add((WORLD.bottle, CARE.opened, Literal(False)))
        g.remove((WORLD.bottle, CARE.opened, Literal(False)))
        g.add((WORLD.bottle, CARE.opened, Literal(True)))  # already there: no change
    assert seen == []


def test_nested_transactions_commit_once(kb: KnowledgeBase) -> None:
    seen: list[Change] = []
    kb.subscribe(seen.append)
    with kb.transaction() as g:
        g.set((WORLD.bottle, CARE.opened, Literal(False)))
        with kb.transaction() as inner:
            inner.set((WORLD.desk, CARE.clean, Literal(True)))
    assert len(seen) == 1
    assert {t[0] for t in seen[0].added} == {WORLD.bottle, WORLD.desk}


def test_unsubscribed_listeners_hear_nothing(kb: KnowledgeBase) -> None:
    seen: list[Change] = []
    kb.subscribe(seen.append)
    kb.unsubscribe(seen.append)
    kb.update("DELETE { world:bottle care:opened true } INSERT { world:bottle care:opened false } WHERE {}")
    assert seen == []


def test_save_and_load_round_trip(kb: KnowledgeBase, tmp_path: Path) -> None:
    kb.update("DELETE { world:bottle care:opened true } INSERT { world:bottle care:opened false } WHERE {}")
    kb.set_pose("cup_empty", kb.pose("cup_empty") @ _shift(0.01, 0.02))
    path = tmp_path / "w.ttl"
    kb.save(path)
    again = KnowledgeBase.from_file(path)
    assert isomorphic(again.world_graph(), kb.world_graph())
    assert again.pose("cup_empty") == pytest.approx(kb.pose("cup_empty"))
    assert again.value("bottle", CARE.opened) is False
    # saving what was loaded changes nothing
    path2 = tmp_path / "w2.ttl"
    again.save(path2)
    assert isomorphic(KnowledgeBase.from_file(path2).world_graph(), again.world_graph())
    # the saved world holds world triples only, never the ODB
    assert (CARE.Cup, CARE.radius, None) not in again.world_graph()


def _shift(dx: float, dy: float):  # type: ignore[no-untyped-def]
    import numpy as np

    T = np.eye(4)
    T[0, 3], T[1, 3] = dx, dy
    return T


def test_atomic_write_keeps_the_old_file_when_serialisation_fails(
    kb: KnowledgeBase, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "w.ttl"
    kb.save(path)
    before = path.read_bytes()
    kb.update("DELETE { world:bottle care:opened true } INSERT { world:bottle care:opened false } WHERE {}")

    def broken(self: Graph, *args: object, **kwargs: object) -> str:
        raise RuntimeError("serializer exploded")

    monkeypatch.setattr(Graph, "serialize", broken)
    with pytest.raises(RuntimeError, match="exploded"):
        kb.save(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.ttl"]


def test_atomic_write_keeps_the_old_file_when_the_write_fails(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "w.ttl"
    path.write_text("old\n")

    def no_replace(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", no_replace)
    with pytest.raises(OSError, match="disk full"):
        loading.write_atomically(path, "new\n")
    assert path.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.ttl"]


def test_removing_class_data_is_refused(kb: KnowledgeBase) -> None:
    before = triples(kb)
    with pytest.raises(UserError, match="ontology/ODB"):
        kb.update("DELETE DATA { care:Cup care:radius 0.04 }")
    assert triples(kb) == before


def test_malformed_world_file_is_one_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "bad.ttl"
    path.write_text("@prefix care: <https://care-kb.org/ontology#> .\n:x a care:Cup ;;; .")
    with pytest.raises(UserError, match=r"malformed Turtle in .*bad\.ttl"):
        KnowledgeBase.from_file(path)


def test_a_world_violating_the_shapes_is_refused_on_load(tmp_path: Path) -> None:
    text = loading.scene_path("pouring").read_text().replace("care:free true", "care:free false")
    path = tmp_path / "w.ttl"
    path.write_text(text)
    with pytest.raises(ValidationError, match="manipulator is free exactly when"):
        KnowledgeBase.from_file(path)


# ------------------------------------------------------------------ fast SHACL validation
def test_fast_validation_reports_what_pyshacl_reports_and_nested_nodes_too(kb: KnowledgeBase) -> None:
    pose = kb.graph.value(CARE.Bottle, CARE.toolframe)
    with kb.transaction(validate=False) as g:
        g.add((pose, CARE.qx, Literal(0.5)))  # no longer a unit quaternion
        g.add((CARE.Cup, CARE.height, Literal("tall")))
        g.set((WORLD.cup_full, CARE.empty, Literal(True)))
    focus = [CARE.Bottle, CARE.Cup, WORLD.cup_full, WORLD.bottle]
    slow = Validator().validate(kb.graph, focus)
    fast = fastshacl.describe(fastshacl.violations(kb.graph, focus))
    full = fastshacl.describe(fastshacl.violations(kb.graph))
    assert set(slow) <= set(fast)
    assert "Cup height: care:height is one positive length in metres" in fast
    assert "cup_full: a container is empty exactly when it is filled with nothing" in fast
    # the Bottle's toolframe is a blank node reached through sh:node: checked in focus mode too
    assert "Bottle toolframe: a pose's quaternion (qx qy qz qw) must have unit length" in fast
    assert fast == full


def test_fast_focus_validation_checks_a_world_pose(tmp_path: Path) -> None:
    kb = KnowledgeBase.from_scene("pouring")
    with kb.transaction(validate=False) as g:
        pose = g.value(WORLD.bowl, CARE.pose)
        g.remove((pose, CARE.z, None))
    found = fastshacl.describe(fastshacl.violations(kb.graph, [WORLD.bowl]))
    assert found == ["bowl pose z: a pose needs exactly one numeric care:z (m)"]
    assert fastshacl.violations(kb.graph, [WORLD.desk]) == []
    assert fastshacl.violations(kb.graph, []) == []


def test_fast_validation_of_the_shipped_graph_is_clean() -> None:
    assert fastshacl.violations(KnowledgeBase.from_scene("pouring").graph) == []


def test_nodes_of_collects_subjects_and_objects() -> None:
    g = Graph()
    b = BNode()
    g.add((CARE.Mug, CARE.toolframe, b))
    g.add((b, CARE.x, Literal(0.0)))
    assert fastshacl.nodes_of(g) == {CARE.Mug, b}
