"""Checking a change by the constraints that read its predicates (kb/shape_reads.py).

The reference is the check it replaces: every shape of the touched nodes. On a world that
conforms, any change must give the same violations either way (a property test), and the
shapes it keeps for a pick's effects are the ones worked out by hand below.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rdflib import RDF, Literal, URIRef

from care_kb.kb import CARE, WORLD, Change, KnowledgeBase, fastshacl
from care_kb.kb.namespaces import SH
from care_kb.kb.shape_reads import components, reads, targeting_predicates


@pytest.fixture(scope="module")
def kb() -> KnowledgeBase:
    return KnowledgeBase.from_scene("pouring")


def _component(shape: URIRef, link: URIRef, path: URIRef | None = None) -> Any:
    shapes = fastshacl._shapes()
    for kind, c in components(shapes, shape):
        if kind == link and (path is None or (c, SH.path, path) in shapes):
            return c
    raise AssertionError(f"no {link} of {shape} with path {path}")


def test_what_constraints_read_by_hand() -> None:
    shapes = fastshacl._shapes()
    # FILTER (EXISTS { $this care:on ?s } = EXISTS { $this care:bound ?m })
    assert reads(shapes, _component(CARE.PortableShape, SH.sparql)) == {CARE.on, CARE.bound}
    # the quaternion's unit length reads the four quaternion values, not the position
    assert reads(shapes, _component(CARE.PoseShape, SH.sparql)) == {CARE.qx, CARE.qy, CARE.qz, CARE.qw}
    # sh:path care:on ; sh:class care:Support: the values' types and the class hierarchy
    assert reads(shapes, _component(CARE.PortableShape, SH.property, CARE.on)) == {
        CARE.on, RDF.type, URIRef("http://www.w3.org/2000/01/rdf-schema#subClassOf")}
    # sh:path care:pose ; sh:node care:PoseShape: the link and all a pose shape reads
    assert reads(shapes, _component(CARE.PlacedShape, SH.property, CARE.pose)) == {
        CARE.pose, CARE.x, CARE.y, CARE.z, CARE.qx, CARE.qy, CARE.qz, CARE.qw}
    # a sequence path with a zeroOrMorePath inside: ( care:range [ sh:zeroOrMorePath rdf:rest ] rdf:first )
    integer = URIRef("http://www.w3.org/2001/XMLSchema#integer")  # not rdflib's XSD: pytest probes
    range_shape = next(c for _, c in components(shapes, CARE.ConstraintShape)  # module globals
                       if (c, SH.datatype, integer) in shapes and (c, SH.maxInclusive, None) in shapes)
    assert reads(shapes, range_shape) == {CARE.range, RDF.rest, RDF.first}
    # what a change may retarget: types, subclass axioms and the targetObjectsOf predicates
    assert {RDF.type, CARE.pose, CARE.grasp, CARE.constraint} <= targeting_predicates(shapes)
    assert CARE.on not in targeting_predicates(shapes)


def test_a_picks_effects_are_checked_by_the_shapes_that_read_them() -> None:
    # (pick bottle desk robot_arm): bottle care:on desk removed, bottle care:bound robot_arm
    # added, robot_arm care:free true → false.
    changed = frozenset({CARE.on, CARE.bound, CARE.free})
    in_use = frozenset({CARE.PlacedShape, CARE.PortableShape, CARE.GraspableShape,
                        CARE.BottleShape, CARE.ManipulatorShape, CARE.ContainerShape})
    pruned = fastshacl._pruned(in_use, changed)
    assert pruned is not None
    kept = {(s, link) for s in in_use for link, _ in components(pruned, s)}
    # care:on: Portable's property and SPARQL; care:bound: that SPARQL, Graspable's property and
    # Manipulator's SPARQL; care:free: Manipulator's property. Not the pose, the bottle's
    # care:opened, the container's facts.
    assert kept == {(CARE.PortableShape, SH.property), (CARE.PortableShape, SH.sparql),
                    (CARE.GraspableShape, SH.property), (CARE.ManipulatorShape, SH.property),
                    (CARE.ManipulatorShape, SH.sparql)}
    assert (None, SH.targetClass, None) not in pruned  # targets are the caller's (sh:targetNode)
    assert fastshacl._pruned(in_use, frozenset({CARE.clean})) is None  # nothing reads it


def test_a_violating_effect_is_still_caught(kb: KnowledgeBase) -> None:
    # The hand declared not free while nothing is bound: ManipulatorShape's SPARQL constraint.
    with _changed(kb, add=[(WORLD.robot_arm, CARE.free, Literal(False))],
                  remove=[(WORLD.robot_arm, CARE.free, Literal(True))]) as (focus, changed):
        found = fastshacl.describe(fastshacl.violations(kb.graph, focus, changed))
        assert found == fastshacl.describe(fastshacl.violations(kb.graph, focus))
        assert any("free exactly when nothing is bound" in v for v in found)


@contextmanager
def _changed(kb: KnowledgeBase, add: list[Any], remove: list[Any]) -> Iterator[tuple[list[URIRef], set[Any]]]:
    """Apply a raw change to the graph (no transaction), yield its focus and predicates, undo it."""
    graph = kb.graph
    added = [t for t in add if t not in graph]
    removed = [t for t in remove if t in graph]
    for t in removed:
        graph.remove(t)
    for t in added:
        graph.add(t)
    change = Change(frozenset(added), frozenset(removed))
    try:
        yield kb._focus_nodes(change), {p for _, p, _ in change.added | change.removed}
    finally:
        for t in added:
            graph.remove(t)
        for t in removed:
            graph.add(t)


SUBJECTS = ["bottle", "bowl", "desk", "robot_arm", "water"]
FACTS = [CARE.on, CARE.bound, CARE.free, CARE.empty, CARE.filled, CARE.opened, CARE.clean,
         CARE.intentionPrior, CARE.pose, RDF.type]
VALUES = [Literal(True), Literal(False), Literal(0.5), Literal(-1.0), Literal(2), Literal("x"),
          CARE.Container, CARE.Support, *(WORLD[s] for s in SUBJECTS)]
POSE_VALUES = [CARE.x, CARE.z, CARE.qx, CARE.qw]
NUMBERS = [Literal("x"), Literal(0.0), Literal(0.7), Literal(5.0)]

fact_ops = st.tuples(st.booleans(), st.sampled_from(SUBJECTS), st.just(False),
                     st.sampled_from(FACTS), st.sampled_from(VALUES))
pose_ops = st.tuples(st.booleans(), st.sampled_from(SUBJECTS), st.just(True),
                     st.sampled_from(POSE_VALUES), st.sampled_from(NUMBERS))
operations = st.lists(fact_ops | pose_ops, min_size=1, max_size=3)


def _subject(kb: KnowledgeBase, name: str, on_pose: bool) -> Any:
    iri = WORLD[name]
    pose = kb.graph.value(iri, CARE.pose)
    return pose if on_pose and pose is not None else iri


@settings(max_examples=80, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=operations)
def test_any_change_gets_the_violations_of_the_whole_check(kb: KnowledgeBase, ops: list[Any]) -> None:
    assert fastshacl.violations(kb.graph, [WORLD[s] for s in SUBJECTS]) == []  # conforms before
    add, remove = [], []
    for is_add, name, on_pose, predicate, obj in ops:
        s = _subject(kb, name, on_pose)
        if is_add:
            add.append((s, predicate, obj))
        else:  # remove what is there under that predicate (the object drawn is a fallback)
            remove.append(next(iter(kb.graph.triples((s, predicate, None))), (s, predicate, obj)))
    with _changed(kb, add, remove) as (focus, changed):
        whole = fastshacl.describe(fastshacl.violations(kb.graph, focus))
        by_reads = fastshacl.describe(fastshacl.violations(kb.graph, focus, changed))
        assert by_reads == whole
