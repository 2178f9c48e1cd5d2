"""The static-first grounder: what types and static facts prune, and nothing else; equal to
unified-planning's grounder once its own static simplifications are applied."""

from __future__ import annotations

import pytest
from rdflib import Literal

from care_kb.kb import CARE, WORLD, KnowledgeBase
from care_kb.kb.loading import scene_names
from care_kb.symbolic.domain import domain
from care_kb.symbolic.facts import accepts_facts, object_types, state
from care_kb.symbolic.grounding import (
    as_up_grounds,
    fluent_free_parameters,
    ground,
    ground_facts,
    ground_with_up,
    is_meaningful,
    normalised,
)
from care_kb.symbolic.types import Condition, Fact


def names(actions) -> set[str]:
    return {str(a) for a in actions}


@pytest.fixture(scope="module")
def breakfast():
    return KnowledgeBase.from_scene("breakfast")


@pytest.fixture(scope="module")
def two_cups():
    return KnowledgeBase.from_scene("two_cups")


def test_breakfast_grounds_feasible_and_infeasible_actions(breakfast):
    actions = ground(breakfast)
    assert names(actions) >= {
        "(pick bottle desk robot_arm)",
        "(pick cup desk robot_arm)",
        # the hand is free: these are infeasible now, but exist (their `bound` edge disabled)
        "(place bottle desk robot_arm)",
        "(place cup desk robot_arm)",
        "(pour bottle cup water robot_arm)",
    }
    (place,) = [a for a in actions if str(a) == "(place bottle desk robot_arm)"]
    assert place.preconditions == (Condition(Fact("bound", ("bottle", "robot_arm"))),)
    assert place.add == (Fact("on", ("bottle", "desk")), Fact("free", ("robot_arm",)))
    assert place.delete == (Fact("bound", ("bottle", "robot_arm")),)


def test_types_prune(breakfast):
    actions = ground(breakfast)
    # no pick of the desk, no pick by a bottle, no pour from a cup
    assert not [a for a in actions if a.name == "pick" and a.args[0] == "desk"]
    assert not [a for a in actions if a.args[-1] != "robot_arm"]
    assert not [a for a in actions if a.name == "pour" and a.args[0] != "bottle"]
    # no wiping tool, no drawer in this world: nothing to wipe with or open
    assert not [a for a in actions if a.name in ("wipe", "grasp", "open-drawer")]


def test_static_facts_prune_pours_the_target_does_not_accept(two_cups):
    pours = [a for a in ground(two_cups) if a.name == "pour"]
    into_bowl = {a.args[2] for a in pours if a.args[1] == "cereal_bowl"}
    assert into_bowl == {"cereal", "milk"}  # no water, juice or coffee into a cereal bowl
    into_cup = {a.args[2] for a in pours if a.args[1] == "cup_empty"}
    assert into_cup == {"water", "juice", "coffee", "milk"}
    # fluents do not prune: the full cup still has its pours (its `empty` edge disabled)
    assert {a.args[2] for a in pours if a.args[1] == "cup_full"} == into_cup


def test_self_pours_are_dropped(two_cups):
    assert not [a for a in ground(two_cups) if a.name == "pour" and a.args[0] == a.args[1]]


def test_a_closed_bottle_still_grounds_its_pours():
    kb = KnowledgeBase.from_scene("two_cups")
    with kb.transaction() as g:
        g.remove((WORLD.bottle, CARE.opened, Literal(True)))
        g.add((WORLD.bottle, CARE.opened, Literal(False)))
    assert "(pour bottle cup_empty water robot_arm)" in names(ground(kb))


def test_negative_and_geometric_preconditions_are_kept():
    actions = ground(KnowledgeBase.from_scene("drawer"))
    (open_drawer,) = [a for a in actions if a.name == "open-drawer"]
    assert Condition(Fact("open", ("drawer",)), positive=False) in open_drawer.preconditions
    pour = next(a for a in ground(KnowledgeBase.from_scene("pouring")) if a.name == "pour")
    assert Condition(Fact("pour-frame-reachable", (pour.args[0], pour.args[1]))) in pour.preconditions


def test_output_is_sorted_and_unique(two_cups):
    actions = ground(two_cups)
    assert actions == sorted(set(actions))


def test_fluent_free_parameters():
    dom = domain()
    assert fluent_free_parameters(dom.action("pick")) == ("o", "s", "m")
    assert fluent_free_parameters(dom.action("pour")) == ("src", "m")
    assert fluent_free_parameters(dom.action("open-door")) == ("d", "m")


@pytest.mark.parametrize("scene", scene_names())
def test_objects_restricts_to_actions_involving_them(scene):
    kb = KnowledgeBase.from_scene(scene)
    full = ground(kb)
    for obj in object_types(kb):
        assert ground(kb, objects=[obj]) == [a for a in full if obj in a.args], obj
    assert ground(kb, objects=[]) == []


def test_ground_facts_on_a_world_of_types_and_static_facts():
    types = {"b": "bottle", "c": "cup", "w": "water", "j": "juice", "t": "table", "m": "manipulator"}
    static = {Fact("accepts", ("c", "w"))}
    pours = [a for a in ground_facts(types, static) if a.name == "pour"]
    assert names(pours) == {"(pour b c w m)"}


@pytest.mark.parametrize("scene", scene_names())
def test_same_as_unified_planning_grounder(scene):
    """Equal to unified-planning's grounder after its static simplification: it substitutes the
    initial value of every predicate no action changes (accepts, opened, the geometric ones —
    true in the problem), dropping what is false and the conditions that are true; it keeps
    the meaningless self-pours that we drop."""
    kb = KnowledgeBase.from_scene(scene)
    ours = ground(kb)
    theirs = {normalised(a) for a in ground_with_up(kb)}
    kept_by_up_only = {a for a in theirs if not is_meaningful(a)}
    assert all(a.name == "pour" and a.args[0] == a.args[1] for a in kept_by_up_only)
    assert set(as_up_grounds(ours, state(kb))) == theirs - kept_by_up_only


def test_up_prunes_a_closed_bottle_we_keep_it():
    kb = KnowledgeBase.from_scene("two_cups")
    with kb.transaction() as g:
        g.remove((WORLD.bottle, CARE.opened, Literal(True)))
        g.add((WORLD.bottle, CARE.opened, Literal(False)))
    ours = [a for a in ground(kb) if a.name == "pour"]
    theirs = [a for a in ground_with_up(kb) if a.name == "pour" and a.args[0] != a.args[1]]
    assert ours and not theirs
    assert as_up_grounds(ours, state(kb)) == []


def test_accepts_facts_nearest_class_wins(two_cups):
    acc = accepts_facts(two_cups)
    assert Fact("accepts", ("cereal_bowl", "water")) not in acc  # CerealBowl replaces Bowl's
    assert Fact("accepts", ("cereal_bowl", "milk")) in acc
    assert Fact("accepts", ("cup_empty", "cereal")) not in acc
