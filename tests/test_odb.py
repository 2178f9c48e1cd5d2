"""The ontology, the object database and the built-in scenes: complete and consistent."""

from __future__ import annotations

import pytest
from rdflib import RDF, RDFS, Literal
from rdflib.collection import Collection

from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.loading import scene_names

SCENE_INSTANCES = {
    "pouring": {"bottle", "bowl", "desk"},
    "wiping": {"wiper", "table", "window"},
    "drawer": {"nightstand", "drawer"},
    "breakfast": {"bottle", "cup", "desk"},
    "two_cups": {"bottle", "cup_empty", "cup_full", "cereal_bowl", "desk"},
}

# Phases per activity, as issue 2 and thesis Figs. 19, 26, 28, 31 give them.
PHASES = {
    "pick": 3, "place": 2, "pour": 3, "wipe": 1, "grasp": 3,
    "open-drawer": 2, "close-drawer": 2, "open-door": 2,
}


@pytest.fixture(scope="module")
def kb() -> KnowledgeBase:
    return KnowledgeBase.from_scene("pouring")


def test_whole_graph_conforms_to_the_shapes(kb: KnowledgeBase) -> None:
    kb.check_all()  # raises ValidationError listing the violations


@pytest.mark.parametrize("scene", sorted(SCENE_INSTANCES))
def test_scene_has_its_named_instances_and_a_free_arm(scene: str) -> None:
    world = KnowledgeBase.from_scene(scene)
    names = set(world.instances())
    assert SCENE_INSTANCES[scene] <= names
    assert {"robot_arm", "water"} <= names
    assert world.is_a("robot_arm", CARE.Manipulator)
    assert world.value("robot_arm", CARE.free) is True


def test_every_builtin_scene_is_listed() -> None:
    assert set(SCENE_INSTANCES) <= set(scene_names())


def _activities(kb: KnowledgeBase) -> dict[str, object]:
    return {str(kb.graph.value(a, CARE.action)): a for a in kb.graph.subjects(RDF.type, CARE.Activity)}


def test_activities_have_the_thesis_phases(kb: KnowledgeBase) -> None:
    activities = _activities(kb)
    assert set(PHASES) <= set(activities)
    for action, count in PHASES.items():
        phases = list(kb.graph.objects(activities[action], CARE.phase))
        indices = sorted(int(kb.graph.value(p, CARE.order)) for p in phases)
        assert indices == list(range(1, count + 1)), action


def test_every_phase_has_a_phase_shift_and_typed_constraints(kb: KnowledgeBase) -> None:
    for activity in kb.graph.subjects(RDF.type, CARE.Activity):
        for phase in kb.graph.objects(activity, CARE.phase):
            types = [kb.graph.value(c, CARE.constraintType) for c in kb.graph.objects(phase, CARE.constraint)]
            assert types.count(CARE.PhaseShift) >= 1, (activity, phase)  # all must pass to enter
            assert set(types) <= {CARE.PhaseShift, CARE.Geometric, CARE.EndEffector}


def test_end_effector_constraints_hold_all_six_axes(kb: KnowledgeBase) -> None:
    for c in kb.graph.subjects(CARE.constraintType, CARE.EndEffector):
        axes = [int(v) for v in Collection(kb.graph, kb.graph.value(c, CARE.range))]
        assert axes == [0, 1, 2, 3, 4, 5]


def test_pick_uses_finger_distance_then_binds(kb: KnowledgeBase) -> None:
    pick = _activities(kb)["pick"]
    phases = kb.graph.objects(pick, CARE.phase)
    last = next(p for p in phases if kb.graph.value(p, CARE.order) == Literal(3))
    constraints = kb.graph.objects(last, CARE.constraint)
    functions = {str(kb.graph.value(c, CARE.function)) for c in constraints}
    assert {"finger_distance", "bind"} <= functions


def test_cereal_bowl_accepts_only_cereal_and_milk(kb: KnowledgeBase) -> None:
    accepted = set(kb.graph.objects(CARE.CerealBowl, CARE.accepts))
    assert accepted == {CARE.Cereal, CARE.Milk}
    assert CARE.Water in set(kb.graph.objects(CARE.Bowl, CARE.accepts))


def test_every_class_has_a_pddl_type_and_descends_from_object_or_content(kb: KnowledgeBase) -> None:
    for cls in kb.graph.subjects(RDFS.subClassOf, None):
        chain = kb.class_chain(cls)
        assert CARE.Object in chain or CARE.Content in chain, cls
        # its own PDDL type or, for a class that only refines one (the cereal box, a Bottle;
        # a class added by `care-kb classes add`), its nearest superclass's
        assert any(kb.graph.value(c, CARE.pddlType) is not None for c in chain), cls


def test_properties_declare_units_for_lengths(kb: KnowledgeBase) -> None:
    qudt_unit = "http://qudt.org/schema/qudt/unit"
    for prop in (CARE.radius, CARE.height, CARE.sizeX, CARE.thumbDistance, CARE.x):
        units = [str(o) for p, o in kb.graph.predicate_objects(prop) if str(p) == qudt_unit]
        assert units == ["http://qudt.org/vocab/unit/M"], prop
