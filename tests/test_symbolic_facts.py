"""KB <-> facts: the state by SPARQL, change events as facts (no SPARQL), effects written back."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rdflib import RDF, BNode, Literal

from care_kb.errors import ValidationError
from care_kb.kb import CARE, WORLD, Change, KnowledgeBase
from care_kb.kb.loading import scene_names
from care_kb.symbolic.facts import (
    apply_effects,
    effect_triples,
    fact_triples,
    facts_of_change,
    failing_preconditions,
    object_types,
    state,
)
from care_kb.symbolic.grounding import ground
from care_kb.symbolic.types import Condition, Fact, GroundAction


def F(text: str) -> Fact:
    name, *args = text.strip("()").split()
    return Fact(name, tuple(args))


def facts(*texts: str) -> set[Fact]:
    return {F(t) for t in texts}


ACCEPTS_CUP = ("water", "juice", "coffee", "milk")


@pytest.fixture
def two_cups() -> KnowledgeBase:
    return KnowledgeBase.from_scene("two_cups")


def test_state_of_two_cups(two_cups):
    expected = facts(
        "(free robot_arm)",
        "(on bottle desk)",
        "(on cup_empty desk)",
        "(on cup_full desk)",
        "(on cereal_bowl desk)",
        "(filled bottle water)",
        "(filled cup_full juice)",
        "(empty cup_empty)",
        "(empty cereal_bowl)",
        "(opened bottle)",
        "(accepts cereal_bowl cereal)",
        "(accepts cereal_bowl milk)",
    )
    for c in ("bottle", "cup_empty", "cup_full"):
        expected |= {Fact("accepts", (c, content)) for content in ACCEPTS_CUP}
    assert state(two_cups) == expected


def test_false_literals_and_absence_are_not_facts(two_cups):
    s = state(two_cups)
    assert F("(empty bottle)") not in s  # stated false
    assert F("(clean desk)") not in s  # stated false
    assert not any(f.predicate == "bound" for f in s)  # absent


def test_object_types(two_cups):
    types = object_types(two_cups)
    assert types["cereal_bowl"] == "cerealbowl"
    assert types["desk"] == "desk"
    assert types["water"] == "water"
    assert types["robot_arm"] == "manipulator"
    assert list(types) == sorted(types)


@pytest.mark.parametrize("scene", scene_names())
def test_no_geometric_fact_is_ever_in_the_state(scene):
    s = state(KnowledgeBase.from_scene(scene))
    assert s
    assert not {f.predicate for f in s} & {"pour-frame-reachable", "handle-reachable"}


def test_fact_triples():
    assert fact_triples(F("(on bottle desk)")) == [(WORLD.bottle, CARE.on, WORLD.desk)]
    assert fact_triples(F("(on bottle desk)"), False) == []
    assert fact_triples(F("(free robot_arm)"), False) == [(WORLD.robot_arm, CARE.free, Literal(False))]
    with pytest.raises(ValueError, match="geometric"):
        fact_triples(F("(pour-frame-reachable bottle cup)"))
    with pytest.raises(ValueError, match="static"):
        fact_triples(F("(accepts cup water)"))


def test_facts_of_change_maps_triples_both_ways():
    change = Change(
        added=frozenset(
            [*fact_triples(F("(bound bottle robot_arm)")), *fact_triples(F("(free robot_arm)"), False)]
        ),
        removed=frozenset([*fact_triples(F("(on bottle desk)")), *fact_triples(F("(free robot_arm)"))]),
    )
    kb = KnowledgeBase.from_scene("breakfast")
    added, removed = facts_of_change(kb, change)
    assert added == facts("(bound bottle robot_arm)")
    assert removed == facts("(on bottle desk)", "(free robot_arm)")


def test_unary_false_to_true_is_one_added_fact(two_cups):
    with two_cups.transaction(validate=False) as g:
        g.remove((WORLD.desk, CARE.clean, Literal(False)))
        g.add((WORLD.desk, CARE.clean, Literal(True)))
    # announced change: remove false + add true
    events: list[Change] = []
    two_cups.subscribe(events.append)
    with two_cups.transaction(validate=False) as g:
        g.remove((WORLD.desk, CARE.clean, Literal(True)))
        g.add((WORLD.desk, CARE.clean, Literal(False)))
    (change,) = events
    assert facts_of_change(two_cups, change) == (set(), facts("(clean desk)"))


def test_facts_of_change_runs_no_sparql(two_cups, monkeypatch):
    events: list[Change] = []
    two_cups.subscribe(events.append)
    pick = GroundAction(
        "pick",
        ("bottle", "desk", "robot_arm"),
        add=(F("(bound bottle robot_arm)"),),
        delete=(F("(free robot_arm)"), F("(on bottle desk)")),
    )
    apply_effects(two_cups, pick)

    def no_sparql(*args, **kwargs):
        raise AssertionError("facts_of_change ran SPARQL")

    monkeypatch.setattr(two_cups, "query", no_sparql)
    monkeypatch.setattr(two_cups.graph, "query", no_sparql)
    added, removed = facts_of_change(two_cups, events[0])
    assert added == facts("(bound bottle robot_arm)")
    assert removed == facts("(free robot_arm)", "(on bottle desk)")


def _action(kb: KnowledgeBase, text: str) -> GroundAction:
    (a,) = [a for a in ground(kb) if str(a) == text]
    return a


def test_apply_effects_changes_the_kb_exactly_as_the_effects_say(two_cups):
    before = state(two_cups)
    events: list[Change] = []
    two_cups.subscribe(events.append)
    pick = _action(two_cups, "(pick bottle desk robot_arm)")
    change = apply_effects(two_cups, pick)
    assert state(two_cups) == (before - set(pick.delete)) | set(pick.add)
    # one event, carrying exactly the effect triples
    assert events == [change]
    assert change.added == {
        (WORLD.bottle, CARE.bound, WORLD.robot_arm),
        (WORLD.robot_arm, CARE.free, Literal(False)),
    }
    assert change.removed == {
        (WORLD.bottle, CARE.on, WORLD.desk),
        (WORLD.robot_arm, CARE.free, Literal(True)),
    }
    assert facts_of_change(two_cups, change) == (set(pick.add), set(pick.delete))

    pour = _action(two_cups, "(pour bottle cup_empty water robot_arm)")
    mid = state(two_cups)
    change = apply_effects(two_cups, pour)
    assert state(two_cups) == (mid - set(pour.delete)) | set(pour.add)
    assert facts_of_change(two_cups, change) == (set(pour.add), set(pour.delete))


def test_effect_triples_add_wins_over_delete():
    a = GroundAction("x", (), add=(F("(free arm)"),), delete=(F("(free arm)"),))
    to_add, to_remove = effect_triples(a)
    assert to_add == [(WORLD.arm, CARE.free, Literal(True))]
    assert to_remove == [(WORLD.arm, CARE.free, Literal(False))]


def test_an_effect_that_violates_the_shapes_is_rolled_back(two_cups):
    apply_effects(two_cups, _action(two_cups, "(pick bottle desk robot_arm)"))
    before = state(two_cups)
    triples_before = set(two_cups.graph)
    events: list[Change] = []
    two_cups.subscribe(events.append)
    # effects of a second pick while the hand holds the bottle: two things held
    second = _action(two_cups, "(pick cup_empty desk robot_arm)")
    with pytest.raises(ValidationError):
        apply_effects(two_cups, second)
    assert set(two_cups.graph) == triples_before
    assert state(two_cups) == before
    assert events == []


def test_failing_preconditions(two_cups):
    s = state(two_cups)
    place = _action(two_cups, "(place bottle desk robot_arm)")
    assert failing_preconditions(place, s) == [Condition(F("(bound bottle robot_arm)"))]
    pour = _action(two_cups, "(pour bottle cup_empty water robot_arm)")
    # geometric preconditions hold without an evaluator; with one they are evaluated
    assert failing_preconditions(pour, s) == [Condition(F("(bound bottle robot_arm)"))]
    calls: list[Fact] = []

    def unreachable(fact: Fact) -> bool:
        calls.append(fact)
        return False

    failing = failing_preconditions(pour, s, geometric=unreachable)
    assert Condition(F("(pour-frame-reachable bottle cup_empty)")) in failing
    assert calls == [F("(pour-frame-reachable bottle cup_empty)")]


# ------------------------------------------------------------------ objects added and removed
def _object_triples(g, name: str, cls, on: str = "desk") -> None:
    iri = WORLD[name]
    g.add((iri, RDF.type, cls))
    pose = BNode()
    g.add((iri, CARE.pose, pose))
    g.add((pose, RDF.type, CARE.Pose))
    for p, v in ((CARE.x, 0.5), (CARE.y, -0.4), (CARE.z, 0.72)):
        g.add((pose, p, Literal(v)))
    g.add((iri, CARE.on, WORLD[on]))
    g.add((iri, CARE.empty, Literal(True)))


def _add_cup(kb: KnowledgeBase, name: str, cls=CARE.Cup, on: str = "desk") -> Change:
    events: list[Change] = []
    kb.subscribe(events.append)
    with kb.transaction() as g:
        _object_triples(g, name, cls, on)
    kb.unsubscribe(events.append)
    return events[0]


def _remove(kb: KnowledgeBase, name: str) -> Change:
    events: list[Change] = []
    kb.subscribe(events.append)
    iri = WORLD[name]
    with kb.transaction() as g:
        for pose in list(g.objects(iri, CARE.pose)):
            g.remove((pose, None, None))
        g.remove((iri, None, None))
    kb.unsubscribe(events.append)
    return events[0]


def test_an_added_object_brings_its_facts_and_accepts(two_cups):
    before = state(two_cups)
    added, removed = facts_of_change(two_cups, _add_cup(two_cups, "mug"))
    assert removed == set()
    assert added == facts("(on mug desk)", "(empty mug)") | {
        Fact("accepts", ("mug", content)) for content in ACCEPTS_CUP
    }
    assert state(two_cups) == before | added
    added, removed = facts_of_change(two_cups, _remove(two_cups, "mug"))
    assert added == set()
    assert state(two_cups) == before


def test_an_added_cereal_bowl_accepts_only_cereal_and_milk(two_cups):
    added, _ = facts_of_change(two_cups, _add_cup(two_cups, "bowl2", CARE.CerealBowl))
    assert {f for f in added if f.predicate == "accepts"} == facts(
        "(accepts bowl2 cereal)", "(accepts bowl2 milk)"
    )


def test_instance_level_accepts_overrides_the_class(two_cups):
    events: list[Change] = []
    two_cups.subscribe(events.append)
    with two_cups.transaction() as g:
        g.add((WORLD.cup_empty, CARE.accepts, CARE.Cereal))
    added, removed = facts_of_change(two_cups, events[0])
    assert added == facts("(accepts cup_empty cereal)")
    assert removed == {Fact("accepts", ("cup_empty", content)) for content in ACCEPTS_CUP}


def test_an_added_content_is_accepted_by_the_containers_of_its_class(two_cups):
    events: list[Change] = []
    two_cups.subscribe(events.append)
    with two_cups.transaction() as g:
        g.add((WORLD.tea, RDF.type, CARE.Water))  # another water-like individual
    added, removed = facts_of_change(two_cups, events[0])
    assert removed == set()
    assert added == facts("(accepts bottle tea)", "(accepts cup_empty tea)", "(accepts cup_full tea)")


def test_a_new_pose_node_is_not_a_schema_change(two_cups, monkeypatch):
    # A pose replaced whole brings a blank node typed care:Pose: no accepts fact can follow
    # from it, so the accepts facts are not recomputed (that costs ~100 ms at 1,000 objects).
    import care_kb.symbolic.facts as facts_module

    def fail(*_: object) -> None:
        raise AssertionError("accepts recomputed for a pose change")

    monkeypatch.setattr(facts_module, "_accepts_delta", fail)
    events: list[Change] = []
    two_cups.subscribe(events.append)
    with two_cups.transaction() as g:
        old = g.value(WORLD.bottle, CARE.pose)
        for t in list(g.triples((old, None, None))):
            g.remove(t)
        g.remove((WORLD.bottle, CARE.pose, old))
        node = BNode()
        g.add((WORLD.bottle, CARE.pose, node))
        g.add((node, RDF.type, CARE.Pose))
        for prop, v in ((CARE.x, 0.7), (CARE.y, 0.1), (CARE.z, 0.8)):
            g.add((node, prop, Literal(v)))
    assert facts_of_change(two_cups, events[0]) == (set(), set())


# ------------------------------------------------------------------------ property test
_STEP = st.one_of(
    st.tuples(st.just("act"), st.integers(min_value=0, max_value=10_000)),
    st.tuples(st.just("add"), st.sampled_from([CARE.Cup, CARE.Bowl, CARE.CerealBowl, CARE.Bottle])),
    st.tuples(st.just("remove"), st.integers(min_value=0, max_value=10_000)),
)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_STEP, min_size=1, max_size=6))
def test_state_follows_the_facts_of_every_change(steps):
    """state(after) == (state(before) - removed) | added, whatever the change."""
    kb = KnowledgeBase.from_scene("two_cups")
    current = state(kb)
    added_names = 0
    for kind, arg in steps:
        events: list[Change] = []
        kb.subscribe(events.append)
        if kind == "act":
            applicable = [a for a in ground(kb) if not failing_preconditions(a, current)]
            if applicable:
                apply_effects(kb, applicable[int(arg) % len(applicable)])
        elif kind == "add":
            added_names += 1
            name = f"new{added_names}"
            with kb.transaction(validate=False) as g:
                _object_triples(g, name, arg)
                if arg == CARE.Bottle:
                    g.add((WORLD[name], CARE.opened, Literal(True)))
        else:
            on_desk = sorted(f.args[0] for f in current if f.predicate == "on")
            if on_desk:
                victim = on_desk[int(arg) % len(on_desk)]
                with kb.transaction(validate=False) as g:
                    for pose in list(g.objects(WORLD[victim], CARE.pose)):
                        g.remove((pose, None, None))
                    g.remove((WORLD[victim], None, None))
        kb.unsubscribe(events.append)
        for change in events:
            added, removed = facts_of_change(kb, change)
            assert not added & removed
            current = (current - removed) | added
        assert current == state(kb)
