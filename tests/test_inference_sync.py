"""The graph follows the KB: fact changes flip edges, objects come and go, the reach follows the base.

The property test applies random sequences of feasible actions, object additions and removals,
fact edits and moves through the KB and checks, after each, that the live graph equals a graph
built afresh on the same KB: the same feasible set, the same paths, the same tables.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
import pytest
import rdflib
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rdflib import RDF, Literal

from care_kb.geometry import translation
from care_kb.inference import IntentionEngine
from care_kb.inference import sync as sync_module
from care_kb.kb import CARE, WORLD, KnowledgeBase
from care_kb.kb.objects import add_pose
from care_kb.symbolic.facts import apply_effects
from care_kb.symbolic.types import Condition, Fact, GroundAction

ARM = "robot_arm"


# ----------------------------------------------------------------------------- helpers
def add_object(
    kb: KnowledgeBase,
    name: str,
    cls: str,
    xyz: tuple[float, float, float],
    *,
    on: str | None = None,
    held: bool = False,
    filled: str | None = None,
    opened: bool | None = None,
) -> None:
    """Add an instance with its pose and facts in one KB transaction (as `objects add` does)."""
    iri = WORLD[name]
    with kb.transaction() as g:
        g.add((iri, RDF.type, CARE[cls]))
        add_pose(g, iri, translation(xyz))
        if on is not None:
            g.add((iri, CARE.on, WORLD[on]))
        if held:
            g.add((iri, CARE.bound, WORLD[ARM]))
            g.remove((WORLD[ARM], CARE.free, Literal(True)))
            g.add((WORLD[ARM], CARE.free, Literal(False)))
        if kb.is_a(name, CARE.Container):
            if filled is None:
                g.add((iri, CARE.empty, Literal(True)))
            else:
                g.add((iri, CARE.filled, WORLD[filled]))
                g.add((iri, CARE.empty, Literal(False)))
        if kb.is_a(name, CARE.Bottle):
            g.add((iri, CARE.opened, Literal(bool(opened))))


def remove_object(kb: KnowledgeBase, name: str) -> None:
    """Remove an instance, its pose and every triple naming it; free the hand it was in."""
    iri = WORLD[name]
    with kb.transaction() as g:
        if (iri, CARE.bound, WORLD[ARM]) in g:
            g.remove((WORLD[ARM], CARE.free, Literal(False)))
            g.add((WORLD[ARM], CARE.free, Literal(True)))
        for node in list(g.objects(iri, CARE.pose)):
            g.remove((node, None, None))
        g.remove((iri, None, None))
        g.remove((None, None, iri))


def move(kb: KnowledgeBase, name: str, xyz: tuple[float, float, float]) -> None:
    T = kb.pose(name)
    T[:3, 3] = xyz
    kb.set_pose(name, T)


def table_signature(engine: IntentionEngine) -> Counter[tuple[str, str, str]]:
    """The tables without step-node names: (table, condition, action) with multiplicity."""
    graph = engine.graph
    return Counter((graph.table_of(e), str(e.cond), str(e.action)) for e in graph.edges())


def assert_same_as_fresh(kb: KnowledgeBase, engine: IntentionEngine, **options: Any) -> None:
    engine.graph.check_invariants()
    with IntentionEngine(kb, subscribe=False, **options) as fresh:
        assert engine.feasible() == fresh.feasible()
        assert set(engine.graph.paths) == set(fresh.graph.paths)
        assert engine.graph.objects == fresh.graph.objects
        assert table_signature(engine) == table_signature(fresh)
        assert engine.graph.facts == fresh.graph.facts
        if engine.graph.paths:
            c1 = [(c.action, round(c.distance, 9)) for c in engine.candidates()]
            c2 = [(c.action, round(c.distance, 9)) for c in fresh.candidates()]
            assert c1 == c2


def named(engine: IntentionEngine, text: str) -> GroundAction:
    return next(a for a in engine.graph.paths if str(a) == text)


# ------------------------------------------------------------------ holding a new object
def test_object_added_held_disables_every_free_edge_and_removing_it_restores_them():
    kb = KnowledgeBase.from_scene("two_cups")
    with IntentionEngine(kb) as engine:
        tables0 = engine.graph.tables()
        free = Condition(Fact("free", (ARM,)))
        n_free = len(engine.graph.enabled[free])
        assert n_free == 4  # the four picks
        add_object(kb, "mug", "Cup", (0.5, 0.1, 0.9), held=True)
        assert free not in engine.graph.enabled
        assert len(engine.graph.disabled[free]) == n_free + 1  # and the mug's own pick
        assert [str(a) for a in engine.feasible()] == ["(place mug desk robot_arm)"]
        assert_same_as_fresh(kb, engine)
        remove_object(kb, "mug")
        assert "mug" not in engine.graph.objects
        assert engine.graph.tables() == tables0
        assert len(engine.feasible()) == 4


def test_fact_changes_never_reground_and_additions_ground_only_the_new_object(monkeypatch):
    kb = KnowledgeBase.from_scene("breakfast")
    calls: list[Any] = []
    real = sync_module.ground_facts

    def counting(*args: Any, **kwargs: Any) -> list[GroundAction]:
        calls.append(kwargs.get("objects"))
        return real(*args, **kwargs)

    monkeypatch.setattr(sync_module, "ground_facts", counting)
    with IntentionEngine(kb) as engine:
        assert calls == [None]  # creation grounds the world once
        apply_effects(kb, named(engine, "(pick cup desk robot_arm)"))
        apply_effects(kb, named(engine, "(place cup desk robot_arm)"))
        move(kb, "cup", (0.6, 0.2, 0.72))
        assert calls == [None]
        add_object(kb, "glass", "Cup", (0.7, 0.0, 0.72), on="desk", filled="juice")
        assert calls == [None, {"glass"}]
        glass_actions = {a for a in engine.graph.paths if "glass" in a.args}
        assert glass_actions and all("glass" in a.args for a in engine.graph.actions_of("glass"))
        assert_same_as_fresh(kb, engine)


def test_hot_path_runs_no_sparql(monkeypatch):
    kb = KnowledgeBase.from_scene("two_cups")
    engine = IntentionEngine(kb, subscribe=False)
    hot = {"on": False, "queries": 0}
    real_query = rdflib.Graph.query

    def guarded(self: rdflib.Graph, *args: Any, **kwargs: Any) -> Any:
        if hot["on"]:
            hot["queries"] += 1
        return real_query(self, *args, **kwargs)

    def handler(change: Any) -> None:
        hot["on"] = True
        try:
            engine.live.on_change(change)
        finally:
            hot["on"] = False

    monkeypatch.setattr(rdflib.Graph, "query", guarded)
    kb.subscribe(handler)
    apply_effects(kb, named(engine, "(pick bottle desk robot_arm)"))
    move(kb, "bottle", (0.5, 0.0, 0.95))
    hot["on"] = True
    engine.feasible()
    engine.candidates()
    engine.candidates(ee=[0.4, 0.0, 0.9])
    hot["on"] = False
    assert hot["queries"] == 0
    kb.unsubscribe(handler)


def test_a_fact_change_moves_only_that_facts_edges():
    kb = KnowledgeBase.from_scene("two_cups")
    with IntentionEngine(kb) as engine:
        before = {e.key: e.enabled for e in engine.graph.edges()}
        kb.update(
            "DELETE DATA { world:bottle care:opened true } ; "
            "INSERT DATA { world:bottle care:opened false }"
        )
        after = {e.key: e.enabled for e in engine.graph.edges()}
        flipped = {k for k in before if before[k] != after[k]}
        opened = Condition(Fact("opened", ("bottle",)))
        assert flipped == set(engine.graph.disabled[opened])
        assert len(flipped) == sum(1 for a in engine.graph.paths if a.name == "pour")


# ------------------------------------------------------------------------- reach following
def test_the_reach_graph_follows_the_base(monkeypatch):
    kb = KnowledgeBase.from_scene("two_cups")
    calls: list[Any] = []
    real = sync_module.ground_facts

    def counting(*args: Any, **kwargs: Any) -> list[GroundAction]:
        calls.append(kwargs.get("objects"))
        return real(*args, **kwargs)

    monkeypatch.setattr(sync_module, "ground_facts", counting)
    with IntentionEngine(kb, subscribe=False) as probe:
        base = kb.pose(ARM)[:3, 3]
        d = {n: probe.live.points.distance(n, base) for n in ("bottle", "cup_empty", "cup_full", "desk")}
        bowl = probe.live.points.distance("cereal_bowl", base)
    assert max(d.values()) < bowl
    reach = (max(d.values()) + bowl) / 2  # everything on the desk but the bowl
    calls.clear()
    with IntentionEngine(kb, reach=reach) as engine:
        graph = engine.graph
        assert "cereal_bowl" not in graph.objects
        assert {"bottle", "cup_empty", "cup_full", "desk", ARM, "water"} <= graph.objects
        move(kb, ARM, tuple(base + np.array([0.3, 0.0, 0.0])))  # closer to the desk: the bowl enters reach
        assert engine.graph is graph  # followed, not rebuilt
        assert "cereal_bowl" in graph.objects
        assert calls == [None, {"cereal_bowl"}]
        assert_same_as_fresh(kb, engine, reach=reach)
        move(kb, ARM, tuple(base + np.array([-2.0, 0.0, 0.0])))  # away: everything on the desk leaves reach
        assert graph.objects == {ARM, "water", "juice", "coffee", "milk", "cereal"}
        assert graph.paths == {} and engine.feasible() == []
        assert_same_as_fresh(kb, engine, reach=reach)
        move(kb, ARM, tuple(base))
        assert_same_as_fresh(kb, engine, reach=reach)
        move(kb, "cup_empty", (3.0, 0.0, 0.72))  # an object carried out of reach
        assert "cup_empty" not in graph.objects
        assert_same_as_fresh(kb, engine, reach=reach)


def test_a_reach_needs_one_manipulator():
    from care_kb.errors import UserError

    kb = KnowledgeBase.from_scene("breakfast")
    with pytest.raises(UserError, match="manipulator"):
        IntentionEngine(kb, manipulator="desk", subscribe=False)


# --------------------------------------------------------------------- the property test
CLASSES = ("Cup", "Bottle", "Bowl", "CerealBowl", "Tray")
CONTENTS = (None, "water", "juice", "milk", "cereal")

ops = st.one_of(
    st.tuples(st.just("apply"), st.integers(0, 50)),
    st.tuples(
        st.just("add"),
        st.sampled_from(CLASSES),
        st.floats(0.35, 0.95),  # on the desk (x 0.3..1.0, y -0.6..0.6) or the night stand
        st.floats(-0.5, 0.5),
        st.booleans(),  # held (when the hand is free)
        st.sampled_from(CONTENTS),
        st.booleans(),  # opened
    ),
    st.tuples(st.just("remove"), st.integers(0, 50)),
    st.tuples(st.just("opened"), st.booleans()),
    st.tuples(st.just("move"), st.integers(0, 50), st.floats(-0.4, 1.6), st.floats(-0.8, 0.8)),
    st.tuples(st.just("base"), st.floats(-0.4, 0.7), st.floats(-0.6, 0.6)),
)


def run_op(kb: KnowledgeBase, engine: IntentionEngine, op: tuple[Any, ...], counter: list[int]) -> None:
    kind = op[0]
    portables = sorted(n for n in kb.instances(CARE.Portable))
    if kind == "apply":
        feasible = engine.feasible()
        if feasible:
            apply_effects(kb, feasible[op[1] % len(feasible)])
    elif kind == "add":
        _, cls, x, y, held, content, opened = op
        counter[0] += 1
        name = f"new{counter[0]}"
        free = bool(kb.value(ARM, CARE.free))
        support = "desk" if kb.has_instance("desk") else "nightstand"
        is_support = cls == "Tray"
        held = held and free and not is_support
        add_object(
            kb,
            name,
            cls,
            (x, y, 0.72 if is_support else 0.74),
            on=None if held or is_support else support,
            held=held,
            filled=None if cls == "Tray" else content,
            opened=opened,
        )
    elif kind == "remove":
        trays = sorted(n for n in kb.instances(CARE.Tray) if not list(kb.graph.subjects(CARE.on, WORLD[n])))
        choices = portables + trays
        if choices:
            remove_object(kb, choices[op[1] % len(choices)])
    elif kind == "opened":
        bottles = kb.instances(CARE.Bottle)
        if bottles:
            b = WORLD[bottles[0]]
            with kb.transaction() as g:
                g.remove((b, CARE.opened, None))
                g.add((b, CARE.opened, Literal(op[1])))
    elif kind == "move":
        if portables:
            move(kb, portables[op[1] % len(portables)], (op[2], op[3], 0.74))
    elif kind == "base":
        move(kb, ARM, (op[1], op[2], 0.6))


@settings(
    max_examples=16,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    st.sampled_from(["two_cups", "drawer"]),
    st.lists(ops, min_size=1, max_size=6),
    st.sampled_from([None, 0.75]),
)
def test_live_graph_equals_a_fresh_graph_after_any_sequence(scene, sequence, reach):
    kb = KnowledgeBase.from_scene(scene)
    counter = [0]
    with IntentionEngine(kb, reach=reach) as engine:
        for op in sequence:
            run_op(kb, engine, op, counter)
            assert_same_as_fresh(kb, engine, reach=reach)


def test_property_helpers_make_valid_changes():
    """The helpers themselves: a held bottle added, a tray added, both removed."""
    kb = KnowledgeBase.from_scene("two_cups")
    with IntentionEngine(kb) as engine:
        apply_effects(kb, named(engine, "(pick bottle desk robot_arm)"))
        add_object(kb, "tray1", "Tray", (0.6, 0.3, 0.72))
        assert "(place bottle tray1 robot_arm)" in [str(a) for a in engine.feasible()]
        remove_object(kb, "bottle")
        assert kb.value(ARM, CARE.free) is True
        assert len([a for a in engine.feasible() if a.name == "pick"]) == 3
        remove_object(kb, "tray1")
        assert_same_as_fresh(kb, engine)
        assert np.isfinite([c.distance for c in engine.candidates()]).all()
