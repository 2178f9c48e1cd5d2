"""The intention graph: thesis Figs. 16/17 and Snippets 4/5 on `breakfast`, path shapes, tables."""

from __future__ import annotations

import pytest

from care_kb.inference import IntentionEngine, IntentionGraph
from care_kb.inference.export import graph_dot, graph_json
from care_kb.inference.graph import STEP_PREFIX
from care_kb.inference.query import feasible
from care_kb.inference.roles import ActionRoles
from care_kb.kb import KnowledgeBase
from care_kb.symbolic.facts import apply_effects
from care_kb.symbolic.types import Condition, Fact, GroundAction


def F(text: str) -> Fact:
    pred, *args = text.strip("()").split()
    return Fact(pred, tuple(args))


def C(text: str) -> Condition:
    text = text.strip()
    if text.startswith("(not "):
        return Condition(F(text[5:-1]), positive=False)
    return Condition(F(text))


def names(actions: list[GroundAction]) -> list[str]:
    return [str(a) for a in actions]


def action_named(engine: IntentionEngine, text: str) -> GroundAction:
    for action in engine.graph.paths:
        if str(action) == text:
            return action
    raise AssertionError(f"{text} is not a path of the graph")


@pytest.fixture
def breakfast():
    kb = KnowledgeBase.from_scene("breakfast")
    with IntentionEngine(kb) as engine:
        yield kb, engine


def edges_of(table: dict, cond: str) -> list[tuple[str, str, str]]:
    return [(e["from"], e["to"], e["for"]) for e in table.get(cond, [])]


# ------------------------------------------------------------------ thesis Fig. 16 / Snippet 4
def test_breakfast_hand_free_feasible_are_the_two_picks(breakfast):
    _, engine = breakfast
    assert names(engine.feasible()) == ["(pick bottle desk robot_arm)", "(pick cup desk robot_arm)"]


def test_breakfast_snippet4_tables(breakfast):
    _, engine = breakfast
    tables = engine.graph.tables()
    enabled, disabled = tables["enabled"], tables["disabled"]
    free = edges_of(enabled, "(free robot_arm)")
    assert {(u, f) for u, _, f in free} == {
        ("bottle", "(pick bottle desk robot_arm)"),
        ("cup", "(pick cup desk robot_arm)"),
    }
    assert all(v.startswith(STEP_PREFIX) for _, v, _ in free)
    # the pick path: bottle -> temp -> desk, its second edge `on bottle desk`
    (on_edge,) = edges_of(enabled, "(on bottle desk)")
    step = next(v for u, v, f in free if u == "bottle")
    assert on_edge == (step, "desk", "(pick bottle desk robot_arm)")
    # disabled: `bound bottle robot_arm` for place (length 1: bottle -> desk) and pour
    bound = edges_of(disabled, "(bound bottle robot_arm)")
    assert ("bottle", "desk", "(place bottle desk robot_arm)") in bound
    pour = [e for e in bound if e[2] == "(pour bottle cup water robot_arm)"]
    assert len(pour) == 1 and pour[0][0] == "bottle" and pour[0][1].startswith(STEP_PREFIX)
    assert "(free robot_arm)" not in disabled
    engine.graph.check_invariants()


def test_breakfast_after_picking_the_cup_snippet5(breakfast):
    kb, engine = breakfast
    before = engine.graph.tables()["enabled"]["(free robot_arm)"]
    apply_effects(kb, action_named(engine, "(pick cup desk robot_arm)"))
    # Fig. 17: the only feasible actions place the cup (on the surfaces present: the desk)
    assert names(engine.feasible()) == ["(place cup desk robot_arm)"]
    tables = engine.graph.tables()
    assert "(free robot_arm)" not in tables["enabled"]
    assert tables["disabled"]["(free robot_arm)"] == before  # the same edges, moved whole
    assert edges_of(tables["enabled"], "(bound cup robot_arm)") == [
        ("cup", "desk", "(place cup desk robot_arm)")
    ]
    # Snippet 5: `on bottle desk` still enabled, `bound bottle robot_arm` still disabled
    assert "(on bottle desk)" in tables["enabled"]
    assert "(bound bottle robot_arm)" in tables["disabled"]
    assert "(on cup desk)" in tables["disabled"]
    engine.graph.check_invariants()


def test_placing_back_restores_fig16(breakfast):
    kb, engine = breakfast
    tables0 = engine.graph.tables()
    apply_effects(kb, action_named(engine, "(pick cup desk robot_arm)"))
    apply_effects(kb, action_named(engine, "(place cup desk robot_arm)"))
    assert engine.graph.tables() == tables0
    assert names(engine.feasible()) == ["(pick bottle desk robot_arm)", "(pick cup desk robot_arm)"]


def test_edges_carry_for_and_cond_in_networkx(breakfast):
    _, engine = breakfast
    g = engine.graph.g
    place = action_named(engine, "(place bottle desk robot_arm)")
    data = g.get_edge_data("bottle", "desk")
    fors = {d["for"] for d in data.values()}
    assert place in fors
    (cond,) = [d["cond"] for d in data.values() if d["for"] == place]
    assert cond == C("(bound bottle robot_arm)")
    assert g.nodes["bottle"]["kind"] == "object"
    assert all(g.nodes[n]["kind"] == "step" for n in g if str(n).startswith(STEP_PREFIX))


def test_pour_path_runs_bottle_to_cup_geometric_last(breakfast):
    _, engine = breakfast
    pour = action_named(engine, "(pour bottle cup water robot_arm)")
    path = engine.graph.paths[pour]
    assert path[0].u == "bottle" and path[-1].v == "cup"
    assert [e.v for e in path[:-1]] == [e.u for e in path[1:]]  # a connected path
    assert len(path) == len(set(pour.preconditions))
    assert path[-1].geometric and path[-1].cond == C("(pour-frame-reachable bottle cup)")
    assert not any(e.geometric for e in path[:-1])
    # the geometric edge is always enabled
    assert path[-1].enabled and engine.graph.table_of(path[-1]) == "enabled"


def test_grasp_path_starts_at_the_manipulator():
    kb = KnowledgeBase.from_scene("drawer")
    with IntentionEngine(kb) as engine:
        grasp = action_named(engine, "(grasp drawer robot_arm)")
        (edge,) = engine.graph.paths[grasp]
        assert (edge.u, edge.v) == ("robot_arm", "drawer")
        opening = engine.graph.paths[action_named(engine, "(open-drawer drawer robot_arm)")]
        assert opening[0].u == "robot_arm" and opening[-1].v == "drawer"
        # negative precondition (not (open drawer)): enabled while the drawer is closed
        (neg,) = [e for e in opening if e.cond == C("(not (open drawer))")]
        assert neg.enabled
        close = engine.graph.paths[action_named(engine, "(close-drawer drawer robot_arm)")]
        (pos,) = [e for e in close if e.cond == C("(open drawer)")]
        assert not pos.enabled
        assert names(engine.feasible()) == ["(grasp drawer robot_arm)"]


def test_stats_within_the_thesis_bound(breakfast):
    _, engine = breakfast
    stats = engine.graph.stats()
    assert stats.edges == sum(len(p) for p in engine.graph.paths.values())
    assert stats.edges <= stats.bound
    assert stats.enabled + stats.disabled == stats.edges
    assert stats.objects == len(engine.graph.objects)


def test_json_and_dot_exports(breakfast):
    _, engine = breakfast
    data = graph_json(engine.graph)
    assert {n["id"] for n in data["nodes"] if n["kind"] == "object"} == engine.graph.objects
    assert "(free robot_arm)" in data["tables"]["enabled"]
    assert data["stats"]["edges"] == engine.graph.stats().edges
    dot = graph_dot(engine.graph)
    assert dot.startswith("digraph intention {") and dot.rstrip().endswith("}")
    assert '"bottle" -> "desk"' in dot
    assert "style=dashed" in dot


# -------------------------------------------------------------- hand-built shapes and updates
ROLES = {
    "pick": ActionRoles("pick", ("o", "s", "m"), 0, 1, 0),
    "tidy": ActionRoles("tidy", ("o",), 0, 0, 0),
    "poke": ActionRoles("poke", ("o", "s"), 0, 1, 1),
}


def test_single_object_action_is_a_cycle_and_one_precondition_a_self_loop():
    one = GroundAction("tidy", ("box",), (C("(dirty box)"),), add=(F("(clean box)"),))
    two = GroundAction("tidy", ("cup",), (C("(dirty cup)"), C("(near cup)")), add=(F("(clean cup)"),))
    graph = IntentionGraph.build(["box", "cup"], [one, two], [F("(dirty box)")], ROLES)
    (loop,) = graph.paths[one]
    assert (loop.u, loop.v) == ("box", "box")
    a, b = graph.paths[two]
    assert a.u == "cup" and b.v == "cup" and a.v == b.u and a.v.startswith(STEP_PREFIX)
    assert feasible(graph) == [one]
    graph.apply(added=[F("(dirty cup)"), F("(near cup)")])
    assert feasible(graph) == [one, two]
    graph.check_invariants()


def test_zero_precondition_action_is_one_always_enabled_edge():
    free = GroundAction("poke", ("cup", "desk"), (), add=(F("(poked cup)"),))
    graph = IntentionGraph.build(["cup", "desk"], [free], [], ROLES)
    (edge,) = graph.paths[free]
    assert (edge.u, edge.v, edge.cond) == ("cup", "desk", None)
    assert graph.table_of(edge) == "always"
    assert graph.tables()["always"] == [edge.as_dict()]
    assert feasible(graph) == [free]
    graph.apply(removed=[F("(anything cup)")])
    assert feasible(graph) == [free]
    graph.check_invariants()


def test_negative_precondition_enabled_while_the_fact_is_false():
    act = GroundAction("pick", ("cup", "desk", "arm"), (C("(free arm)"), C("(not (filled cup water))")))
    graph = IntentionGraph.build(["cup", "desk", "arm"], [act], [F("(free arm)")], ROLES)
    assert feasible(graph) == [act]
    assert graph.apply(added=[F("(filled cup water)")]) == 1
    assert feasible(graph) == []
    assert C("(not (filled cup water))") in graph.disabled
    assert graph.apply(removed=[F("(filled cup water)")]) == 1
    assert feasible(graph) == [act]
    graph.check_invariants()


def test_a_fact_change_moves_exactly_its_conditions_edges():
    acts = [
        GroundAction("pick", (o, s, "arm"), (C("(free arm)"), C(f"(on {o} {s})")))
        for o in ("a", "b", "c")
        for s in ("t1", "t2")
    ]
    graph = IntentionGraph.build(["a", "b", "c", "t1", "t2", "arm"], acts, [F("(on a t1)")], ROLES)
    assert feasible(graph) == []
    assert graph.apply(added=[F("(free arm)")]) == 6  # the six `free arm` edges, nothing else
    assert [str(a) for a in feasible(graph)] == ["(pick a t1 arm)"]
    assert graph.apply(added=[F("(on a t1)")]) == 0  # already true: nothing moves
    assert graph.apply(removed=[F("(on a t1)")], added=[F("(on b t2)")]) == 2
    assert [str(a) for a in feasible(graph)] == ["(pick b t2 arm)"]
    graph.check_invariants()


def test_removing_an_object_takes_every_path_naming_it():
    acts = [
        GroundAction("pick", ("a", s, "arm"), (C("(free arm)"), C(f"(on a {s})"))) for s in ("t1", "t2")
    ]
    graph = IntentionGraph.build(["a", "t1", "t2", "arm"], acts, [F("(free arm)"), F("(on a t1)")], ROLES)
    graph.remove_object("t1")
    assert set(graph.paths) == {acts[1]}
    assert "t1" not in graph.g and "t1" not in graph.objects
    assert graph.g.number_of_nodes() == 3 + 1  # a, t2, arm and the one step node left
    graph.remove_object("arm")
    assert graph.paths == {} and graph.g.number_of_edges() == 0
    assert set(graph.g) == {"a", "t2"}
    graph.check_invariants()


def test_search_starts_only_where_asked():
    acts = [
        GroundAction("pick", (o, "t", "arm"), (C("(free arm)"), C(f"(on {o} t)"))) for o in ("a", "b")
    ]
    graph = IntentionGraph.build(
        ["a", "b", "t", "arm"], acts, [F("(free arm)"), F("(on a t)"), F("(on b t)")], ROLES
    )
    assert feasible(graph, starts=["b"]) == [acts[1]]
    assert feasible(graph, starts=[]) == []
