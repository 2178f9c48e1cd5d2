"""A spill the read-back writes is checked in Python (care_kb.kb.observed), not by pyshacl: the
verdicts are the shapes', and no other shape targets a spill or reads what it is written with."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from rdflib import RDF, XSD, BNode, Literal

from care_kb.errors import ValidationError
from care_kb.kb import CARE, WORLD, KnowledgeBase, fastshacl, observed
from care_kb.kb.namespaces import SH
from care_kb.kb.shape_reads import components, reads
from care_kb.sim.executor import WorldUpdate
from care_kb.sim.liquid import Spill
from care_kb.sim.world_facts import _spill_changes

Triples = list[tuple[Any, Any, Any]]
SPILL = WORLD.spill_on_desk


@pytest.fixture()
def kb() -> KnowledgeBase:
    return KnowledgeBase.from_scene("pouring")


def spill(kb: KnowledgeBase, volume: float = 2e-5, where: tuple[float, float, float] = (0.6, 0.1, 0.75)
          ) -> tuple[Triples, Triples]:
    """What the read-back writes for water spilt on the desk (world_facts' own changes)."""
    s = Spill("desk", "water")
    s.add(volume, np.array(where))
    add, remove = _spill_changes(kb, s)
    return list(add), list(remove)


def shacl_accepts(kb: KnowledgeBase, add: Triples, remove: Triples) -> bool:
    """The reference: the same triples in a transaction the SHACL shapes check (undone after)."""
    try:
        with kb.transaction(validate=True) as graph:
            for t in remove:
                graph.remove(t)
            for t in add:
                graph.add(t)
    except ValidationError:
        return False
    with kb.transaction(validate=False) as graph:
        for t in add:
            graph.remove(t)
        for t in remove:
            graph.add(t)
    return True


def test_a_new_spill_and_its_growth_skip_the_shapes_and_are_written(kb: KnowledgeBase) -> None:
    add, remove = spill(kb)
    assert (SPILL, RDF.type, CARE.Spill) in add and remove == []
    first = WorldUpdate((), tuple(add), tuple(remove))
    assert first.facts and not first.shapes  # fails before: the first spill ran the shapes whole
    first.write(kb)
    assert kb.graph.value(SPILL, CARE.content) == WORLD.water
    add, remove = spill(kb, volume=5e-5, where=(0.62, 0.1, 0.75))  # it grows: volume and position
    assert {p for _, p, _ in remove} == {CARE.volume, CARE.position, RDF.type, CARE.x, CARE.y, CARE.z}
    grown = WorldUpdate((), tuple(add), tuple(remove))
    assert not grown.shapes
    grown.write(kb)
    (node,) = kb.graph.objects(SPILL, CARE.position)
    assert float(kb.graph.value(node, CARE.x)) == pytest.approx(0.62)
    assert float(kb.graph.value(SPILL, CARE.volume)) == pytest.approx(5e-5)
    # the same subjects with a fact the read-back does not check itself: the shapes again
    assert WorldUpdate((), (*add, (SPILL, CARE.tipped, Literal(True))), tuple(remove)).shapes
    assert WorldUpdate((), ((WORLD.bowl, CARE.position, BNode()),), ()).shapes  # no new volume
    assert WorldUpdate((), ((BNode(), RDF.type, CARE.Vector),), ()).shapes  # a stray node


def _node(add: Triples) -> Any:
    return next(o for _, p, o in add if p == CARE.position)


def _replace(predicate: Any, value: Any, subject: Callable[[Triples], Any] = lambda add: SPILL
             ) -> Callable[[Triples], Triples]:
    def edit(add: Triples) -> Triples:
        s = subject(add)
        return [t for t in add if not (t[0] == s and t[1] == predicate)] + (
            [] if value is None else [(s, predicate, value)])
    return edit


BAD: dict[str, Callable[[Triples], Triples]] = {
    "content not a Content": _replace(CARE.content, WORLD.bottle),
    "two contents": lambda add: [*add, (SPILL, CARE.content, WORLD.bowl)],
    "negative volume": _replace(CARE.volume, Literal(-1e-6, datatype=XSD.double)),
    "volume a string": _replace(CARE.volume, Literal("1e-5")),
    "position without z": _replace(CARE.z, None, _node),
    "x a string": _replace(CARE.x, Literal("0.6"), _node),
    "two y": lambda add: [*add, (_node(add), CARE.y, Literal(0.2))],
}


@pytest.mark.parametrize("case", ["good", *BAD])
def test_the_verdicts_are_the_shapes(kb: KnowledgeBase, case: str) -> None:
    add, remove = spill(kb)
    if case != "good":
        add = BAD[case](add)
    update = WorldUpdate((), tuple(add), tuple(remove))
    assert not update.shapes
    before = set(kb.graph)
    try:
        update.write(kb)
        accepted = True
    except ValidationError:
        accepted = False
        assert set(kb.graph) == before  # refused: nothing changed
    assert accepted == (case == "good")
    if accepted:
        kb = KnowledgeBase.from_scene("pouring")
    assert shacl_accepts(kb, add, remove) == accepted


def test_an_infinite_position_is_refused_though_shacl_would_let_it_through(kb: KnowledgeBase) -> None:
    add, remove = spill(kb)
    add = _replace(CARE.x, Literal(float("inf"), datatype=XSD.double), _node)(add)
    assert shacl_accepts(kb, add, remove)
    with pytest.raises(ValidationError, match="spill_on_desk position x: expected one finite number"):
        WorldUpdate((), tuple(add), tuple(remove)).write(kb)


def test_only_the_spill_shape_targets_a_spill_or_reads_its_facts() -> None:
    """What a spill is written with is read by ``care:SpillShape`` alone (its x y z also by
    the pose and vector shapes, which target other nodes), and no other shape targets a
    ``care:Spill``, its position or anything by those facts: a new one must be added here."""
    shapes = fastshacl._shapes()
    spill_facts = observed.SPILL_FACTS - {RDF.type}
    for shape in set(shapes.subjects(None, None)):
        for _, component in components(shapes, shape):
            what = reads(shapes, component)
            assert what is not None, f"{shape} {component} reads anything: check it for the spill's facts"
            if what & spill_facts:
                assert shape == CARE.SpillShape, f"{shape} reads {what & spill_facts}"
    for shape, tests in fastshacl._shape_targets().items():
        for kind, value in tests:
            if kind == SH.targetClass and value in (CARE.Spill, CARE.Vector):
                assert shape == CARE.SpillShape
            if kind in (SH.targetSubjectsOf, SH.targetObjectsOf):
                assert value not in observed.SPILL_FACTS | observed.VECTOR_VALUES | {CARE.volume}, shape
