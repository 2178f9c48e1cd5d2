"""The read-back's own numbers checked in Python (care_kb.kb.observed), not by pyshacl: a bad
value is still refused, the verdicts are pyshacl's, and the shapes read nothing more of them."""

from __future__ import annotations

import math
from decimal import Decimal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rdflib import XSD, Literal

from care_kb.errors import ValidationError
from care_kb.kb import CARE, WORLD, KnowledgeBase, fastshacl, observed
from care_kb.kb.commits import BackgroundCommits
from care_kb.kb.namespaces import SH
from care_kb.kb.shape_reads import components, reads
from care_kb.sim.executor import WorldUpdate


@pytest.fixture(scope="module")
def kb() -> KnowledgeBase:
    return KnowledgeBase.from_scene("pouring")


def volume_update(kb: KnowledgeBase, name: str, value: Literal) -> WorldUpdate:
    """What the read-back writes when ``name``'s volume changes to ``value``."""
    iri = WORLD[name]
    old = tuple((iri, CARE.volume, o) for o in kb.graph.objects(iri, CARE.volume))
    return WorldUpdate((), ((iri, CARE.volume, value),), old)


def shacl_accepts(kb: KnowledgeBase, name: str, value: Literal) -> bool:
    """The reference: the same change in a transaction checked by the full SHACL shapes (put
    back afterwards when it was accepted)."""
    iri = WORLD[name]
    old = list(kb.graph.objects(iri, CARE.volume))
    try:
        with kb.transaction(validate=True) as graph:
            graph.remove((iri, CARE.volume, None))
            graph.add((iri, CARE.volume, value))
    except ValidationError:
        return False
    with kb.transaction(validate=False) as graph:
        graph.remove((iri, CARE.volume, None))
        for o in old:
            graph.add((iri, CARE.volume, o))
    return True


BAD_VOLUMES = [
    Literal(-1e-6, datatype=XSD.double),
    Literal(float("nan"), datatype=XSD.double),
    Literal("0.0001"),  # a string, not a number
    Literal("lots", datatype=XSD.double),  # ill-typed
    Literal(True),
    Literal(-1),
]
GOOD_VOLUMES = [Literal(0.0), Literal(1.25e-4), Literal(Decimal("0.00035")), Literal(0), Literal(2)]


def test_volumes_alone_skip_the_shapes_and_anything_else_keeps_them(kb: KnowledgeBase) -> None:
    assert not volume_update(kb, "bowl", Literal(1e-4)).shapes
    assert volume_update(kb, "bowl", Literal(1e-4)).facts
    filled = WorldUpdate((), ((WORLD.bowl, CARE.filled, WORLD.water),), ())
    assert filled.shapes  # a fact: the full shapes
    taken = WorldUpdate((), (), ((WORLD.bowl, CARE.volume, Literal(0.0)),))
    assert taken.shapes  # a volume taken away, none given: the full shapes
    other = WorldUpdate((), ((WORLD.bowl, CARE.volume, WORLD.water),), ())
    assert other.shapes  # not a literal
    assert not WorldUpdate(((("bowl", np.eye(4))),), (), ()).shapes  # a pose alone


@pytest.mark.parametrize("value", BAD_VOLUMES, ids=repr)
def test_a_bad_read_back_volume_is_refused_and_changes_nothing(kb: KnowledgeBase, value: Literal) -> None:
    before = set(kb.graph)
    update = volume_update(kb, "bowl", value)
    assert not update.shapes  # checked by kb.observed, not pyshacl …
    with pytest.raises(ValidationError, match="bowl volume"):
        update.write(kb)
    assert set(kb.graph) == before
    assert not shacl_accepts(kb, "bowl", value)  # … and pyshacl refuses it too


@pytest.mark.parametrize("value", GOOD_VOLUMES, ids=repr)
def test_a_good_read_back_volume_is_written(value: Literal) -> None:
    kb = KnowledgeBase.from_scene("pouring")
    assert shacl_accepts(kb, "bottle", value)
    volume_update(kb, "bottle", value).write(kb)
    assert list(kb.graph.objects(WORLD.bottle, CARE.volume)) == [value]


def test_an_infinite_volume_is_refused_though_shacl_would_let_it_through(kb: KnowledgeBase) -> None:
    value = Literal(float("inf"), datatype=XSD.double)
    assert shacl_accepts(kb, "bowl", value)  # sh:minInclusive 0 holds for INF
    with pytest.raises(ValidationError, match="not a finite volume"):
        volume_update(kb, "bowl", value).write(kb)


@settings(max_examples=30, deadline=None)
@given(st.floats(allow_infinity=False), st.sampled_from([XSD.double, XSD.decimal]))
def test_the_verdicts_are_pyshacls(kb: KnowledgeBase, number: float, datatype: object) -> None:
    value = Literal(Decimal(repr(number)) if datatype == XSD.decimal and math.isfinite(number) else number,
                    datatype=datatype)
    graph_problems = None
    try:
        volume_update(kb, "bowl", value).write(kb)
        graph_problems = []
    except ValidationError as error:
        graph_problems = error.violations
    accepted = not graph_problems
    if accepted:  # put the bowl back as it was
        volume_update(kb, "bowl", Literal(0.0)).write(kb)
    assert accepted == shacl_accepts(kb, "bowl", value)


def test_a_bad_read_back_pose_is_refused(kb: KnowledgeBase) -> None:
    before = set(kb.graph)
    for row, col, bad in ((0, 3, float("nan")), (1, 1, float("inf")), (2, 3, -float("inf"))):
        T = kb.pose("bottle").copy()
        T[row, col] = bad
        with pytest.raises(ValidationError, match="bottle care:pose: a read-back pose must be finite"):
            WorldUpdate((("bottle", T),), (), ()).write(kb)
    assert set(kb.graph) == before
    assert observed.pose_problems([("bottle", kb.pose("bottle"))]) == []


def test_a_bad_volume_beside_the_loop_is_rejected_on_the_shadow_and_never_reaches_the_kb() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    before = list(kb.graph.objects(WORLD.bowl, CARE.volume))
    commits = BackgroundCommits(kb, latency=0.05)
    update = volume_update(kb, "bowl", Literal(-0.5))
    commits.submit("read_back", lambda: (update.write, update.shapes, update))
    commits.pump(0.0)
    (outcome,) = commits.pump(0.05)
    assert not outcome.committed and "bowl volume" in str(outcome.error)
    assert list(kb.graph.objects(WORLD.bowl, CARE.volume)) == before
    good = volume_update(kb, "bowl", Literal(1e-4))
    commits.submit("read_back", lambda: (good.write, good.shapes, good))
    commits.pump(0.1)
    (outcome,) = commits.pump(0.2)  # the shadow was rolled back: the next one commits
    assert outcome.committed and list(kb.graph.objects(WORLD.bowl, CARE.volume)) == [Literal(1e-4)]
    commits.close()


def test_the_shapes_read_a_volume_only_as_this_module_checks_it() -> None:
    """Every constraint of the shapes that reads ``care:volume`` is a property shape of one
    numeric value ≥ 0: a new one (a SPARQL rule, a bound by capacity) must be added here too."""
    shapes = fastshacl._shapes()
    checked = {SH.path, SH["or"], SH.maxCount, SH.minCount, SH.minInclusive, SH.message}
    found = 0
    for shape in set(shapes.subjects(None, None)):
        for _, component in components(shapes, shape):
            what = reads(shapes, component)
            if what is not None and CARE.volume not in what:
                continue
            assert what is not None, f"{shape} {component} reads anything: check it for care:volume"
            assert (component, SH.path, CARE.volume) in shapes, f"{shape} reads care:volume in {component}"
            assert {p for p, _ in shapes.predicate_objects(component)} <= checked
            assert shapes.value(component, SH.minInclusive).toPython() == 0
            types = {shapes.value(m, SH.datatype) for m in shapes.items(shapes.value(component, SH["or"]))}
            assert types == set(observed.NUMERIC)
            found += 1
    assert found == 2  # care:ContainerShape and care:SpillShape


def test_a_read_backs_facts_keep_their_shapes_beside_its_checked_poses() -> None:
    """A read-back with poses and facts: the shapes check the facts (a bad one refused), not
    the poses again; anyone else's pose values get the full shapes."""
    kb = KnowledgeBase.from_scene("pouring")
    moved = kb.pose("bottle")
    moved[0, 3] += 0.01
    bad_fact = ((WORLD.bottle, CARE.on, WORLD.bowl),)  # a bowl is no support
    update = WorldUpdate((("bottle", moved),), bad_fact, ((WORLD.bottle, CARE.on, WORLD.desk),))
    assert update.shapes
    before = set(kb.graph)
    with pytest.raises(ValidationError, match="care:on names one support"):
        update.write(kb)
    assert set(kb.graph) == before
    good = WorldUpdate((("bottle", moved),), ((WORLD.bottle, CARE.tipped, Literal(False)),), ())
    good.write(kb)
    assert kb.pose("bottle")[0, 3] == pytest.approx(moved[0, 3])
    node = kb.graph.value(WORLD.bottle, CARE.pose)
    with pytest.raises(ValidationError, match="unit length"), kb.transaction() as graph:
        graph.set((node, CARE.qw, Literal(0.5)))  # a person's change: the shapes check it
    with pytest.raises(RuntimeError, match="outside a transaction"):
        kb.prechecked(observed.POSE_VALUES)
