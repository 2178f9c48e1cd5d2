"""Feasible-action queries: contents reasoning (`two_cups`), lazy geometric preconditions."""

from __future__ import annotations

import numpy as np
import pytest
from rdflib import Literal

from care_kb.geometry import invert
from care_kb.inference import (
    HANDLE_REACHABLE,
    POUR_FRAME_REACHABLE,
    GeometricRegistry,
    IntentionEngine,
)
from care_kb.inference.geometric import handle_targets, pour_targets
from care_kb.kb import CARE, KnowledgeBase
from care_kb.symbolic.facts import apply_effects
from care_kb.symbolic.types import Condition, Fact, GroundAction


def names(actions: list[GroundAction]) -> list[str]:
    return [str(a) for a in actions]


def action_named(engine: IntentionEngine, text: str) -> GroundAction:
    for action in engine.graph.paths:
        if str(action) == text:
            return action
    raise AssertionError(f"{text} is not a path of the graph")


def set_opened(kb: KnowledgeBase, value: bool) -> None:
    kb.update(
        "DELETE { world:bottle care:opened ?old } INSERT { world:bottle care:opened ?new } "
        "WHERE { OPTIONAL { world:bottle care:opened ?old } }",
        {"new": Literal(value)},
    )


class Counting:
    """A geometric function that answers ``answer`` and records what it was asked."""

    def __init__(self, answer: bool = True) -> None:
        self.answer = answer
        self.asked: list[Fact] = []

    def __call__(self, kb: KnowledgeBase, fact: Fact) -> bool:
        self.asked.append(fact)
        return self.answer


@pytest.fixture
def two_cups():
    kb = KnowledgeBase.from_scene("two_cups")
    counting = Counting()
    registry = GeometricRegistry.default()
    registry.register(POUR_FRAME_REACHABLE, counting)
    with IntentionEngine(kb, registry=registry) as engine:
        yield kb, engine, counting


# --------------------------------------------------------------------- contents reasoning
def test_holding_the_water_bottle_pours_only_into_the_empty_cup(two_cups):
    kb, engine, _ = two_cups
    apply_effects(kb, action_named(engine, "(pick bottle desk robot_arm)"))
    feasible = names(engine.feasible())
    assert "(pour bottle cup_empty water robot_arm)" in feasible
    assert not any("cup_full" in a or "cereal_bowl" in a for a in feasible if a.startswith("(pour"))
    assert feasible == ["(place bottle desk robot_arm)", "(pour bottle cup_empty water robot_arm)"]


def test_the_full_cup_is_blocked_by_its_empty_edge_and_the_bowl_by_grounding(two_cups):
    kb, engine, _ = two_cups
    apply_effects(kb, action_named(engine, "(pick bottle desk robot_arm)"))
    full = engine.graph.paths[action_named(engine, "(pour bottle cup_full water robot_arm)")]
    assert [str(e.cond) for e in full if not e.enabled] == ["(empty cup_full)"]
    # a cereal bowl does not accept water: no such action exists at all
    assert not any(a.name == "pour" and a.args[1] == "cereal_bowl" and a.args[2] == "water"
                   for a in engine.graph.paths)


def test_a_closed_bottle_cannot_be_poured_from(two_cups):
    kb, engine, _ = two_cups
    apply_effects(kb, action_named(engine, "(pick bottle desk robot_arm)"))
    set_opened(kb, False)
    assert names(engine.feasible()) == ["(place bottle desk robot_arm)"]
    assert Condition(Fact("opened", ("bottle",))) in engine.graph.disabled
    set_opened(kb, True)
    assert "(pour bottle cup_empty water robot_arm)" in names(engine.feasible())


def test_emptying_the_cup_by_pouring_turns_the_full_cup_feasible_no_more(two_cups):
    kb, engine, _ = two_cups
    apply_effects(kb, action_named(engine, "(pick bottle desk robot_arm)"))
    apply_effects(kb, action_named(engine, "(pour bottle cup_empty water robot_arm)"))
    # the bottle is empty now: no pour at all, only placing it back
    assert names(engine.feasible()) == ["(place bottle desk robot_arm)"]


# ------------------------------------------------------------------ lazy geometric checks
def test_geometric_precondition_is_evaluated_only_when_the_search_reaches_it(two_cups):
    kb, engine, counting = two_cups
    engine.feasible()
    engine.feasible()
    assert counting.asked == []  # hand free: every pour path stops at `bound bottle robot_arm`
    apply_effects(kb, action_named(engine, "(pick bottle desk robot_arm)"))
    assert counting.asked == []  # applying effects evaluates nothing
    engine.feasible()
    # only the empty cup's pour path gets past its symbolic edges
    assert counting.asked == [Fact(POUR_FRAME_REACHABLE, ("bottle", "cup_empty"))]
    engine.feasible()
    assert len(counting.asked) == 2  # once per query: poses may have changed in between
    assert engine.registry.calls[POUR_FRAME_REACHABLE] == 2


def test_an_unreachable_pouring_frame_blocks_the_pour(two_cups):
    kb, engine, counting = two_cups
    apply_effects(kb, action_named(engine, "(pick bottle desk robot_arm)"))
    counting.answer = False
    assert names(engine.feasible()) == ["(place bottle desk robot_arm)"]


def test_distance_default_follows_the_cup(two_cups):
    kb, engine, _ = two_cups
    engine.registry.register(POUR_FRAME_REACHABLE, GeometricRegistry.default().function(POUR_FRAME_REACHABLE))
    apply_effects(kb, action_named(engine, "(pick bottle desk robot_arm)"))
    assert "(pour bottle cup_empty water robot_arm)" in names(engine.feasible())
    far = kb.pose("cup_empty")
    far[:3, 3] = [3.0, 0.0, 0.72]
    kb.set_pose("cup_empty", far)
    assert names(engine.feasible()) == ["(place bottle desk robot_arm)"]


def test_ik_is_one_line_and_receives_end_effector_frames(two_cups):
    kb, engine, _ = two_cups
    frames: list[np.ndarray] = []

    def reachable(T: np.ndarray) -> bool:
        frames.append(T)
        return False

    engine.registry.use_frame_reachability(reachable)
    apply_effects(kb, action_named(engine, "(pick bottle desk robot_arm)"))
    assert names(engine.feasible()) == ["(place bottle desk robot_arm)"]
    assert frames and all(T.shape == (4, 4) for T in frames)
    # the frame holds the bottle (by its grasp) with its toolframe at the cup's pouring frame
    grasp = kb.grasps("bottle")[0].frame
    tool = kb.relative_pose("bottle", CARE.toolframe)
    pour_point = (kb.pose("cup_empty") @ kb.relative_pose("cup_empty", CARE.pouringFrame))[:3, 3]
    rim = frames[0] @ invert(grasp) @ tool
    assert np.allclose(rim[:3, 3], pour_point)
    # tilted: the bottle's axis is no longer vertical
    bottle = frames[0] @ invert(grasp)
    assert abs(bottle[2, 2]) < 1e-9


def test_no_function_for_a_geometric_predicate_is_a_clear_error():
    kb = KnowledgeBase.from_scene("breakfast")
    from care_kb.errors import UserError

    with pytest.raises(UserError, match="pour-frame-reachable"):
        IntentionEngine(kb, registry=GeometricRegistry(), subscribe=False)


def test_pour_targets_nearest_first_and_handle_targets():
    kb = KnowledgeBase.from_scene("two_cups")
    targets = pour_targets(kb, Fact(POUR_FRAME_REACHABLE, ("bottle", "cup_empty")))
    cup = kb.pose("cup_empty")[:3, 3]
    assert np.allclose(targets[0].point, cup + np.array([0.0, 0.0, 0.16]))  # the cup's care:pouringFrame
    assert pour_targets(kb, Fact(POUR_FRAME_REACHABLE, ("bottle", "bottle"))) == []  # no pouring frame
    drawer = KnowledgeBase.from_scene("drawer")
    (t,) = handle_targets(drawer, Fact(HANDLE_REACHABLE, ("drawer",)))
    # the drawer faces -x (turned half about z): open handle 0.33 m out of its front face
    front = drawer.pose("drawer")
    assert np.allclose(front[:3, 0], [-1.0, 0.0, 0.0])
    assert np.allclose(t.point, front[:3, 3] + [-0.33, 0.0, 0.0])
    grasp = drawer.grasps("drawer")[0].frame
    closed_ee = front @ grasp
    assert np.allclose(t.ee[:3, 3] - closed_ee[:3, 3], [-0.30, 0.0, 0.0])
    assert np.allclose(t.ee[:3, :3], closed_ee[:3, :3])


def test_handle_reachable_on_a_door_turns_the_knob_about_the_hinge():
    kb = KnowledgeBase.from_scene("drawer")
    kb.update(
        "INSERT DATA { world:door a care:Door ; care:open false ; "
        "care:pose [ a care:Pose ; care:x 1.0 ; care:y 0.0 ; care:z 0.0 ] }"
    )
    (t,) = handle_targets(kb, Fact(HANDLE_REACHABLE, ("door",)))
    knob = np.array([1.0 - 0.07, 0.72, 1.0])
    hinge = np.array([1.0, 0.0, 1.0])
    assert np.isclose(np.linalg.norm(t.point - hinge), np.linalg.norm(knob - hinge))
    a, b = knob - hinge, t.point - hinge
    assert np.isclose(np.arctan2(np.cross(a, b)[2], a @ b), 1.2)  # care:openAngle, about +z
    with IntentionEngine(kb, subscribe=False) as engine:
        path = engine.graph.paths[action_named(engine, "(open-door door robot_arm)")]
        assert path[0].u == "robot_arm" and path[-1].v == "door" and path[-1].geometric


def test_without_a_check_geometric_edges_block():
    from care_kb.inference.query import feasible

    kb = KnowledgeBase.from_scene("two_cups")
    with IntentionEngine(kb) as engine:
        apply_effects(kb, action_named(engine, "(pick bottle desk robot_arm)"))
        assert names(feasible(engine.graph)) == ["(place bottle desk robot_arm)"]
        assert len(engine.feasible()) == 2


def test_within_restricts_the_start_objects():
    kb = KnowledgeBase.from_scene("two_cups")
    with IntentionEngine(kb) as engine:
        base = kb.pose("robot_arm")[:3, 3]
        points = engine.live.points
        d = {n: points.distance(n, base) for n in ("bottle", "cup_empty", "cup_full", "cereal_bowl")}
        assert d["bottle"] < min(d["cup_empty"], d["cup_full"]) < d["cereal_bowl"]
        cut = (d["bottle"] + min(d["cup_empty"], d["cup_full"])) / 2
        assert names(engine.feasible(within=cut)) == ["(pick bottle desk robot_arm)"]
        cut = (max(d["cup_empty"], d["cup_full"]) + d["cereal_bowl"]) / 2
        assert len(engine.feasible(within=cut)) == 3
        assert len(engine.feasible()) == 4
