"""Problems generated from the KB; goals and actions read from PDDL text."""

from __future__ import annotations

import pytest

from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.kb.loading import scene_names
from care_kb.symbolic.domain import domain
from care_kb.symbolic.facts import object_types, state
from care_kb.symbolic.grounding import ground
from care_kb.symbolic.problem import geometric_facts, make_problem, parse_action, parse_goal
from care_kb.symbolic.types import Condition, Fact


@pytest.fixture(scope="module")
def two_cups():
    return KnowledgeBase.from_scene("two_cups")


@pytest.fixture(scope="module")
def objects(two_cups):
    return object_types(two_cups)


def _true_atoms(problem) -> set[Fact]:
    out = set()
    for fluent, value in problem.initial_values.items():
        if value.bool_constant_value():
            out.add(Fact(fluent.fluent().name, tuple(a.object().name for a in fluent.args)))
    return out


@pytest.mark.parametrize("scene", scene_names())
def test_every_scene_problem_parses_and_grounds(scene, tmp_path):
    from unified_planning.io import PDDLReader, PDDLWriter

    kb = KnowledgeBase.from_scene(scene)
    problem = make_problem(kb, "(free robot_arm)")
    types = object_types(kb)
    assert {o.name: o.type.name for o in problem.all_objects} == types
    # the initial state: the KB's facts plus the geometric atoms (optimistic)
    assert _true_atoms(problem) == set(state(kb)) | set(geometric_facts(types))
    # written as PDDL and read back, it parses to the same problem (the writer renames names
    # an object shares with a type, `bottle_0`, so the domain is written too and we compare sizes)
    writer = PDDLWriter(problem)
    writer.write_domain(str(tmp_path / "domain.pddl"))
    writer.write_problem(str(tmp_path / "problem.pddl"))
    back = PDDLReader().parse_problem(str(tmp_path / "domain.pddl"), str(tmp_path / "problem.pddl"))
    assert len(back.all_objects) == len(types)
    assert len(_true_atoms(back)) == len(_true_atoms(problem))
    assert {f.predicate for f in _true_atoms(back)} == {f.predicate for f in _true_atoms(problem)}
    assert ground(kb)


def test_geometric_atoms_are_true_for_every_type_correct_tuple(objects):
    geo = set(geometric_facts(objects))
    containers = {"bottle", "cup_empty", "cup_full", "cereal_bowl"}
    assert {f.args for f in geo if f.predicate == "pour-frame-reachable"} == {
        ("bottle", c) for c in containers
    }


def test_goal_forms(objects):
    assert parse_goal("(filled cup_empty water)", objects) == (
        Condition(Fact("filled", ("cup_empty", "water"))),
    )
    assert parse_goal("(not (free robot_arm))", objects) == (
        Condition(Fact("free", ("robot_arm",)), positive=False),
    )
    assert parse_goal("(and (on bottle desk) (and (not (opened bottle))))", objects) == (
        Condition(Fact("on", ("bottle", "desk"))),
        Condition(Fact("opened", ("bottle",)), positive=False),
    )
    assert parse_goal("  (AND (Filled cup_empty water) )", objects) == (
        Condition(Fact("filled", ("cup_empty", "water"))),
    )


@pytest.mark.parametrize(
    ("goal", "message"),
    [
        ("(fillled cup_empty water)", r"unknown predicate 'fillled'.*expected one of: accepts, bound"),
        (
            "(filled cup_empty)",
            r"predicate 'filled' takes 2 argument\(s\) \(\?c - container \?l - content\), got 1",
        ),
        ("(filled cup_empty water milk)", r"takes 2 argument\(s\).*got 3"),
        ("(filled mug water)", r"unknown object 'mug'.*expected one of: bottle, cereal, cereal_bowl"),
        (
            "(filled desk water)",
            r"object 'desk' is a desk, but argument 1 \(\?c\) of predicate 'filled' must be a container",
        ),
        ("(filled cup_empty ?l)", r"must be ground: '\?l' is a variable"),
        ("(filled cup_empty water", r"malformed goal.*missing '\)'"),
        ("filled cup_empty water)", r"malformed goal.*unbalanced '\)'"),
        ("filled cup_empty water", r"malformed goal.*a single parenthesised goal"),
        ("", r"empty goal"),
        ("(not (and (free robot_arm) (opened bottle)))", r"negated conjunction is a disjunction"),
        ("(or (free robot_arm) (opened bottle))", r"unsupported goal connective 'or'"),
        ("((free robot_arm))", r"malformed goal"),
    ],
)
def test_bad_goals_have_one_clear_message(objects, goal, message):
    with pytest.raises(UserError, match=message) as info:
        parse_goal(goal, objects)
    assert "\n" not in str(info.value)


def test_make_problem_checks_its_goal(two_cups):
    with pytest.raises(UserError, match="unknown object 'cup'"):
        make_problem(two_cups, "(filled cup water)")


def test_parse_action(objects):
    pick = parse_action("(pick cup_empty desk robot_arm)", objects)
    assert pick == domain().action("pick").ground(("cup_empty", "desk", "robot_arm"))
    assert str(pick) == "(pick cup_empty desk robot_arm)"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("(pik cup_empty desk robot_arm)", r"unknown action 'pik'.*expected one of: \(pick \?o - portable"),
        ("(pick cup_empty desk)", r"action 'pick' takes 3 argument\(s\).*got 2"),
        (
            "(pick desk cup_empty robot_arm)",
            r"object 'desk' is a desk, but argument 1 \(\?o\) of action 'pick' must be a portable",
        ),
        ("(pick cup desk robot_arm)", r"unknown object 'cup'"),
        ("pick cup_empty desk robot_arm", r"malformed action"),
        ("(pick (cup_empty) desk robot_arm)", r"malformed action"),
    ],
)
def test_bad_actions_have_one_clear_message(objects, text, message):
    with pytest.raises(UserError, match=message):
        parse_action(text, objects)
