"""The KB's read caches (names, classes, attribute values, poses) follow committed changes and
only those, and pose writes rewrite a pose node in place without touching anything else."""

from __future__ import annotations

import numpy as np
import pytest
from rdflib import RDF, RDFS, BNode, Literal

from care_kb.errors import UserError
from care_kb.geometry import pose_from_xyz_quat
from care_kb.kb import CARE, WORLD, Change, KnowledgeBase
from care_kb.kb.editing import add_object, remove_object
from care_kb.kb.objects import read_pose


@pytest.fixture
def kb() -> KnowledgeBase:
    return KnowledgeBase.from_scene("pouring")


def test_values_follow_committed_fact_changes(kb: KnowledgeBase) -> None:
    assert kb.value("bowl", CARE.filled) is None and kb.value("bowl", CARE.empty) is True
    fill = ("DELETE { world:bowl care:empty true } INSERT { world:bowl care:empty false ; "
            "care:filled world:water } WHERE {}")
    kb.update(fill)
    assert kb.value("bowl", CARE.filled) == WORLD.water and kb.value("bowl", CARE.empty) is False
    kb.update("DELETE { world:bowl care:filled world:water ; care:empty false } "
              "INSERT { world:bowl care:empty true } WHERE {}")
    assert kb.value("bowl", CARE.filled) is None and kb.value("bowl", CARE.empty) is True


def test_a_transaction_reads_its_own_changes_and_a_rollback_forgets_them(kb: KnowledgeBase) -> None:
    kb.value("bowl", CARE.filled)  # cached
    with pytest.raises(RuntimeError), kb.transaction(validate=False) as graph:
        graph.add((WORLD.bowl, CARE.filled, WORLD.water))
        graph.add((WORLD.jar, RDF.type, CARE.Bottle))
        assert kb.value("bowl", CARE.filled) == WORLD.water
        assert kb.iri("jar") == WORLD.jar
        raise RuntimeError("roll back")
    assert kb.value("bowl", CARE.filled) is None
    with pytest.raises(UserError, match="unknown object 'jar'"):
        kb.iri("jar")


def test_names_and_classes_follow_added_and_removed_objects(kb: KnowledgeBase) -> None:
    with pytest.raises(UserError):
        kb.iri("mug")
    add_object(kb, "mug", CARE.Cup, on="desk")
    assert kb.iri("mug") == WORLD.mug and kb.class_of("mug") == CARE.Cup
    remove_object(kb, "mug")
    with pytest.raises(UserError):
        kb.iri("mug")


def test_a_pose_write_keeps_the_pose_node_and_changes_only_what_moved(kb: KnowledgeBase) -> None:
    kb.set_poses([("bottle", kb.pose("bottle"))])  # the scene states x y z only: written whole once
    node = kb.graph.value(WORLD.bottle, CARE.pose)
    assert isinstance(node, BNode)
    before = set(kb.graph)
    T = kb.pose("bottle")
    T[0, 3] += 0.01
    changes: list[Change] = []
    kb.subscribe(changes.append)
    kb.set_poses([("bottle", T)])
    assert kb.graph.value(WORLD.bottle, CARE.pose) == node
    (change,) = changes
    assert {p for _, p, _ in change.added} == {CARE.x}  # the quaternion was written unchanged
    assert set(kb.graph) - before == set(change.added)
    assert (node, CARE.x, Literal(round(float(T[0, 3]), 9))) in kb.graph
    np.testing.assert_array_equal(kb.pose("bottle"), read_pose(kb.graph, node))  # cached as read


def test_the_cached_pose_after_a_write_is_what_reading_the_graph_gives(kb: KnowledgeBase) -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.normal(size=4)
        T = pose_from_xyz_quat(rng.normal(size=3), q / np.linalg.norm(q))
        kb.set_poses([("bottle", T)])
        cached = kb.pose("bottle")
        assert cached.tobytes() == read_pose(kb.graph, kb.graph.value(WORLD.bottle, CARE.pose)).tobytes()


def test_a_pose_node_with_more_than_a_pose_is_replaced_not_edited(kb: KnowledgeBase) -> None:
    kb.set_poses([("bottle", kb.pose("bottle"))])
    node = kb.graph.value(WORLD.bottle, CARE.pose)
    assert isinstance(node, BNode)
    with kb.transaction(validate=False) as graph:
        graph.add((node, RDFS.comment, Literal("measured by hand")))
    T = kb.pose("bottle")
    T[2, 3] += 0.05
    kb.set_poses([("bottle", T)])
    new = kb.graph.value(WORLD.bottle, CARE.pose)
    assert new != node and (node, None, None) not in kb.graph
    np.testing.assert_array_equal(kb.pose("bottle"), read_pose(kb.graph, new))


def test_a_pose_write_leaves_other_poses_right(kb: KnowledgeBase) -> None:
    for name in ("bottle", "bowl"):
        kb.set_poses([(name, kb.pose(name))])  # pose nodes in the written form
    bowl = kb.pose("bowl")  # cached
    T = kb.pose("bottle")
    T[1, 3] -= 0.02
    kb.set_poses([("bottle", T)])
    np.testing.assert_array_equal(kb.pose("bowl"), bowl)
    B = bowl.copy()
    B[0, 3] += 0.03
    kb.set_poses([("bowl", B)])
    assert kb.pose("bowl")[0, 3] == round(float(B[0, 3]), 9)
    stored = read_pose(kb.graph, kb.graph.value(WORLD.bottle, CARE.pose))
    np.testing.assert_array_equal(kb.pose("bottle"), stored)


def test_an_instances_own_fact_drops_only_its_own_cached_value(kb: KnowledgeBase) -> None:
    """The read-back's volumes (every 0.1 s while a bottle pours) keep the other cached reads;
    what they changed is read again. The graph is edited behind the cache's back to tell a
    cached answer from a fresh one."""
    assert kb.value("bowl", CARE.volume) == 0 and kb.value("bottle", CARE.empty) is False
    bottle_pose = kb.pose("bottle")
    assert kb.value("bottle", CARE.clean) is None  # cached: the bottle states none …
    kb.graph.add((WORLD.bottle, CARE.clean, Literal(True)))  # … and this, behind the cache, unseen
    assert kb.value("bottle", CARE.clean) is None
    with kb.transaction(validate=False) as graph:
        graph.remove((WORLD.bowl, CARE.volume, None))
        graph.add((WORLD.bowl, CARE.volume, Literal(1e-4)))
    assert kb.value("bowl", CARE.volume) == 1e-4  # what changed: read again
    assert kb.value("bottle", CARE.clean) is None  # the bottle's reads kept …
    assert np.array_equal(kb.pose("bottle"), bottle_pose)
    with kb.transaction(validate=False) as graph:  # … until a change that is not an instance's
        graph.add((CARE.Bottle, RDFS.comment, Literal("a class's triple")))
    assert kb.value("bottle", CARE.clean) is True


def test_a_class_memo_lasts_until_class_data_or_a_type_changes(kb: KnowledgeBase) -> None:
    calls: list[int] = []

    def compute() -> int:
        calls.append(1)
        return len(calls)

    assert kb.class_memo("k", compute) == 1 and kb.class_memo("k", compute) == 1
    with kb.transaction(validate=False) as graph:  # an instance's fact, a pose: kept
        graph.remove((WORLD.bowl, CARE.volume, None))
        graph.add((WORLD.bowl, CARE.volume, Literal(1e-4)))
    kb.set_pose("bowl", kb.pose("bowl") @ np.diag([1.0, 1.0, 1.0, 1.0]))
    assert kb.class_memo("k", compute) == 1
    with kb.transaction(validate=False) as graph:
        assert kb.class_memo("k", compute) == 2  # inside a transaction: computed as it stands
        graph.add((CARE.Bowl, RDFS.comment, Literal("class data")))
    assert kb.class_memo("k", compute) == 3  # a class's data changed: computed again
    with kb.transaction(validate=False) as graph:
        graph.add((WORLD.spill_on_desk, RDF.type, CARE.Spill))
    assert kb.class_memo("k", compute) == 3  # a world instance's type: not class data
    with kb.transaction(validate=False) as graph:
        graph.add((CARE.Mug, RDFS.subClassOf, CARE.Cup))
    assert kb.class_memo("k", compute) == 4  # a subclass axiom is


def test_a_classs_activities_are_loaded_once_until_its_data_changes(kb: KnowledgeBase) -> None:
    from care_kb.activity import activities_of_class, loading

    first = activities_of_class(kb, CARE.Bottle)
    assert activities_of_class(kb, CARE.Bottle)["pour"] is first["pour"]  # not loaded again
    with kb.transaction(validate=False) as graph:
        graph.add((CARE.Bottle, RDFS.comment, Literal("class data")))
    again = activities_of_class(kb, CARE.Bottle)
    assert again["pour"] is not first["pour"] and again["pour"] == first["pour"]
    assert loading.activities_of_class(kb, CARE.Bowl).keys() != first.keys()


def test_a_spill_the_read_back_writes_keeps_the_class_memo(kb: KnowledgeBase) -> None:
    """The first spill (a typed world instance with a blank position node) is world data: a
    class's activities are not loaded again on the loop for it (they were, 2.5 ms, at the next
    engagement); a blank node no instance of the change links to still counts as class data."""
    from care_kb.sim.liquid import Spill
    from care_kb.sim.world_facts import _spill_changes

    calls: list[int] = []

    def compute() -> int:
        calls.append(1)
        return len(calls)

    assert kb.class_memo("k", compute) == 1
    spill = Spill("desk", "water")
    spill.add(2e-5, np.array([0.6, 0.1, 0.75]))
    add, _ = _spill_changes(kb, spill)
    assert any(isinstance(s, BNode) and p == RDF.type for s, p, _ in add)  # its position node
    with kb.transaction(validate=False) as graph:
        for t in add:
            graph.add(t)
    assert kb.class_memo("k", compute) == 1
    assert kb.value("spill_on_desk", CARE.content) == WORLD.water  # and its facts read right
    node = kb.graph.value(WORLD.spill_on_desk, CARE.position)
    with kb.transaction(validate=False) as graph:  # a value node edited on its own
        graph.add((node, RDFS.comment, Literal("unowned in this change")))
    assert kb.class_memo("k", compute) == 2
