"""The PDDL domain parses and mirrors the ontology; ODB activities name real actions."""

from __future__ import annotations

import pytest
import rdflib
from rdflib import RDFS, URIRef

from care_kb.kb import CARE, KnowledgeBase
from care_kb.symbolic.domain import (
    ROOT_TYPE,
    domain,
    ontology_property_kinds,
    ontology_superclasses,
)
from care_kb.symbolic.types import Condition, Fact

ACTIONS = {"pick", "place", "pour", "wipe", "grasp", "open-drawer", "close-drawer", "open-door"}


@pytest.fixture(scope="module")
def dom():
    return domain()


@pytest.fixture(scope="module")
def kb():
    return KnowledgeBase.from_scene("pouring")


def test_domain_parses_with_the_expected_actions(dom):
    assert set(dom.actions) == ACTIONS
    pick = dom.action("pick")
    assert [(p.name, p.type) for p in pick.parameters] == [
        ("o", "portable"),
        ("s", "support"),
        ("m", "manipulator"),
    ]
    assert pick.preconditions == (
        Condition(Fact("free", ("?m",))),
        Condition(Fact("on", ("?o", "?s"))),
    )
    assert pick.add == (Fact("bound", ("?o", "?m")),)
    assert set(pick.delete) == {Fact("free", ("?m",)), Fact("on", ("?o", "?s"))}


def test_pour_is_snippet_6_as_the_errata_correct_it(dom):
    pour = dom.action("pour")
    pre = {str(c) for c in pour.preconditions}
    assert pre == {
        "(bound ?src ?m)",
        "(opened ?src)",
        "(filled ?src ?l)",
        "(empty ?goal)",
        "(accepts ?goal ?l)",
        "(pour-frame-reachable ?src ?goal)",
    }
    assert "(not (filled ?goal ?l))" not in pre


def test_negative_preconditions_are_negative_templates(dom):
    (neg,) = [c for c in dom.action("open-drawer").preconditions if not c.positive]
    assert neg == Condition(Fact("open", ("?d",)), positive=False)
    assert str(neg) == "(not (open ?d))"


def test_predicate_kinds(dom):
    assert dom.geometric == {"pour-frame-reachable", "handle-reachable"}
    assert dom.static == {"accepts"}
    assert dom.fluent == {"on", "bound", "free", "filled", "empty", "open", "opened", "clean"}
    # unified-planning's static fluents also include `opened` (no action changes it)
    assert dom.effect_free == {"accepts", "opened", "pour-frame-reachable", "handle-reachable"}
    changed = {f.predicate for a in dom for f in (*a.add, *a.delete)}
    assert not changed & (dom.geometric | dom.static)


def test_type_hierarchy_helpers(dom):
    assert dom.ancestors("cerealbowl") == (
        "cerealbowl",
        "bowl",
        "container",
        "portable",
        "graspable",
        ROOT_TYPE,
    )
    assert dom.is_subtype("cup", "portable")
    assert not dom.is_subtype("table", "portable")
    assert dom.subtypes("bowl") == {"bowl", "cerealbowl"}


def _activities(kb):
    out = []
    for act in kb.graph.subjects(CARE.action, None):
        out.append(
            (
                act,
                str(kb.graph.value(act, CARE.action)),
                {role: str(kb.graph.value(act, CARE[role])) for role in ("subject", "target", "focus")},
            )
        )
    return out


def test_every_odb_activity_names_an_action_and_its_parameters(kb, dom):
    activities = _activities(kb)
    assert {name for _, name, _ in activities} == ACTIONS  # and every action has an activity
    for act, name, roles in activities:
        assert name in dom.actions, f"{act} names unknown action {name}"
        params = dom.action(name).parameter_names
        for role, param in roles.items():
            assert param in params, f"{act}: care:{role} {param!r} is not a parameter of {name} {params}"


def test_activity_classes_match_parameter_types(kb, dom):
    """The class defining an activity fits the type of the parameter its subject names
    (or, for the hand's activities, the target's)."""
    for cls, act in kb.graph.subject_objects(CARE.activity):
        name = str(kb.graph.value(act, CARE.action))
        schema = dom.action(name)
        types = {p.name: p.type for p in schema.parameters}
        cls_type = str(kb.graph.value(cls, CARE.pddlType))
        roles = [str(kb.graph.value(act, CARE[r])) for r in ("subject", "target")]
        assert any(dom.is_subtype(cls_type, types[r]) for r in roles), (cls, name)


def test_every_type_maps_to_an_ontology_class_and_back(dom):
    assert set(dom.type_classes) == set(dom.parents)
    for t, cls in dom.type_classes.items():
        assert str(cls).startswith(str(CARE)), t


def test_type_hierarchy_matches_subclass_of(dom):
    supers = ontology_superclasses()
    class_types = {cls: t for t, cls in dom.type_classes.items()}

    def nearest_typed_parent(cls: URIRef) -> str:
        queue = list(supers.get(cls, []))
        while queue:
            c = queue.pop(0)
            if c in class_types:
                return class_types[c]
            queue.extend(supers.get(c, []))
        return ROOT_TYPE

    for t, cls in dom.type_classes.items():
        assert dom.parents[t] == nearest_typed_parent(cls), t


def test_every_predicate_maps_to_an_ontology_property_and_back(dom):
    assert set(dom.predicate_properties) == set(dom.predicates)
    kinds = ontology_property_kinds()
    for name, prop in dom.predicate_properties.items():
        arity = dom.arity(name)
        kind = kinds[prop]
        # unary predicates are boolean datatype properties, binary ones object properties
        assert (arity, kind) in {(1, "datatype"), (2, "object")}, (name, arity, kind)


def test_predicate_signatures_match_domain_and_range(kb, dom):
    class_types = {cls: t for t, cls in dom.type_classes.items()}
    for name, prop in dom.predicate_properties.items():
        signature = dom.predicates[name]
        d = kb.graph.value(prop, RDFS.domain)
        r = kb.graph.value(prop, RDFS.range)
        if d is not None:
            assert signature[0].type == class_types[d], name
        if r is not None and len(signature) == 2:
            assert signature[1].type == class_types[r], name
        if len(signature) == 1 and r is not None:
            assert r == rdflib.XSD.boolean, name


def test_geometric_predicates_come_from_the_ontology(kb, dom):
    marked = {
        str(kb.graph.value(p, CARE.pddlPredicate))
        for p, v in kb.graph.subject_objects(CARE.geometric)
        if v.toPython() is True
    }
    assert marked == dom.geometric


def test_domain_is_parsed_once(dom):
    assert domain() is dom
