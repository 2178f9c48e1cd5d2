"""Choice among candidates: distance points (thesis Fig. 14) and the ranking by focus distance."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from rdflib import Literal

from care_kb.errors import UserError
from care_kb.inference import DEFAULT_EE_OFFSET, Candidate, DistancePoints, IntentionEngine
from care_kb.kb import KnowledgeBase
from care_kb.symbolic.facts import apply_effects
from care_kb.symbolic.types import GroundAction


def named(engine: IntentionEngine, text: str) -> GroundAction:
    return next(a for a in engine.graph.paths if str(a) == text)


def set_position(kb: KnowledgeBase, name: str, xyz: list[float]) -> None:
    T = kb.pose(name)
    T[:3, 3] = xyz
    kb.set_pose(name, T)


# ------------------------------------------------------------------------ distance points
def test_distance_point_rules_of_the_odb():
    kb = KnowledgeBase.from_scene("breakfast")
    points = DistancePoints(kb)
    q = np.array([0.4, 0.0, 0.9])
    # centre: a cylinder's middle, half its height above the bottom-centre frame
    assert np.allclose(points.point("cup", q), kb.pose("cup")[:3, 3] + [0.0, 0.0, 0.05])
    assert np.allclose(points.point("bottle", q), kb.pose("bottle")[:3, 3] + [0.0, 0.0, 0.12])
    # frame: the manipulator's base
    assert np.allclose(points.point("robot_arm", q), kb.pose("robot_arm")[:3, 3])
    # roi: the query projected on the desk top and clamped into it
    corner = kb.pose("desk")[:3, 3]  # the desk is 0.7 x 1.2, 0.72 high, its frame at a corner
    inside = corner + np.array([0.2, 0.5, 1.0])
    assert np.allclose(points.point("desk", inside), corner + np.array([0.2, 0.5, 0.72]))
    outside = corner + np.array([-1.0, 3.0, 0.0])
    assert np.allclose(points.point("desk", outside), corner + np.array([0.0, 1.2, 0.72]))
    assert points.point("water", q) is None and points.distance("water", q) == float("inf")


def test_toolframe_rule_follows_the_object_rotation():
    kb = KnowledgeBase.from_scene("drawer")
    points = DistancePoints(kb)
    # the drawer is turned half about z: its handle (toolframe x 0.03) is 3 cm towards -x
    assert np.allclose(points.point("drawer", [0, 0, 0]), kb.pose("drawer")[:3, 3] + [-0.03, 0.0, 0.0])


def test_an_object_above_the_middle_of_a_table_is_near_it_fig14():
    kb = KnowledgeBase.from_scene("wiping")  # table 0.8 x 0.8 x 0.72, frame at a lower corner
    points = DistancePoints(kb)
    above_middle = kb.pose("table")[:3, 3] + [0.4, 0.4, 0.82]
    assert points.distance("table", above_middle) == pytest.approx(0.10)
    frame_distance = float(np.linalg.norm(above_middle - kb.pose("table")[:3, 3]))
    assert frame_distance > 0.99


def test_ranking_uses_the_tables_roi_not_its_corner_frame():
    kb = KnowledgeBase.from_scene("wiping")
    middle = kb.pose("table")[:3, 3] + [0.4, 0.4, 0.0]
    tray = middle + np.array([0.0, 0.5, 0.72])  # a tray beside the table, its frame at its centre
    kb.update(
        "INSERT { world:tray a care:Tray ; care:pose [ a care:Pose ; care:x ?x ; care:y ?y ; care:z ?z ] }"
        " WHERE {}",
        {"x": Literal(float(tray[0])), "y": Literal(float(tray[1])), "z": Literal(float(tray[2]))},
    )
    with IntentionEngine(kb) as engine:
        apply_effects(kb, named(engine, "(pick wiper table robot_arm)"))
        set_position(kb, "wiper", list(middle + np.array([0.0, 0.0, 0.82])))  # held above the table's middle
        ranked = engine.candidates()
        order = [str(c.action) for c in ranked]
        i_table = order.index("(place wiper table robot_arm)")
        i_tray = order.index("(place wiper tray robot_arm)")
        assert i_table < i_tray  # by frames the tray (0.51 m) would beat the table's corner (1.0 m)
        wiper = kb.pose("wiper")[:3, 3]
        assert np.linalg.norm(wiper - tray) < np.linalg.norm(wiper - kb.pose("table")[:3, 3])
        by_action = {str(c.action): c for c in ranked}
        assert by_action["(place wiper table robot_arm)"].distance == pytest.approx(0.10)
        assert by_action["(place wiper tray robot_arm)"].distance == pytest.approx(np.hypot(0.3, 0.08))
        assert by_action["(place wiper table robot_arm)"].focus == "table"
        assert [c.distance for c in ranked] == sorted(c.distance for c in ranked)


# ------------------------------------------------------------------------- the reference
def test_reference_is_the_held_object_else_the_ee_else_the_default():
    kb = KnowledgeBase.from_scene("two_cups")
    with IntentionEngine(kb) as engine:
        base = kb.pose("robot_arm")[:3, 3]
        assert np.allclose(engine.reference_point(), base + DEFAULT_EE_OFFSET)
        assert np.allclose(engine.reference_point([0.1, 0.2, 0.3]), [0.1, 0.2, 0.3])
        with pytest.raises(UserError, match="end-effector"):
            engine.reference_point([1.0, np.nan, 0.0])
        apply_effects(kb, named(engine, "(pick bottle desk robot_arm)"))
        set_position(kb, "bottle", [0.6, -0.2, 0.95])
        assert np.allclose(engine.reference_point([0.1, 0.2, 0.3]), [0.6, -0.2, 0.95])


def test_candidates_nearest_focus_first_with_distances():
    kb = KnowledgeBase.from_scene("two_cups")
    with IntentionEngine(kb) as engine:
        near_full = kb.pose("cup_full")[:3, 3] + [0.0, 0.0, 0.13]
        ranked = engine.candidates(ee=near_full)
        assert str(ranked[0].action) == "(pick cup_full desk robot_arm)"
        assert ranked[0].distance == pytest.approx(0.13 - 0.05)  # to the cup's centre
        assert {f.name for f in dataclasses.fields(Candidate)} >= {"action", "distance"}
        d = ranked[0].as_dict()
        assert d["action"] == "(pick cup_full desk robot_arm)" and d["focus"] == "cup_full"
        near_bowl = engine.candidates(ee=kb.pose("cereal_bowl")[:3, 3] + [0.0, 0.0, 0.08])
        assert near_bowl[0].action.args[0] == "cereal_bowl"


def test_pour_candidates_rank_by_the_goal_container():
    kb = KnowledgeBase.from_scene("two_cups")
    glass = kb.pose("cup_empty")[:3, 3] + [-0.2, 0.1, 0.0]
    kb.update(
        "INSERT { world:glass a care:Cup ; care:on world:desk ; care:empty true ; "
        "care:pose [ a care:Pose ; care:x ?x ; care:y ?y ; care:z ?z ] } WHERE {}",
        {"x": Literal(float(glass[0])), "y": Literal(float(glass[1])), "z": Literal(float(glass[2]))},
    )
    with IntentionEngine(kb) as engine:
        apply_effects(kb, named(engine, "(pick bottle desk robot_arm)"))
        set_position(kb, "bottle", list(kb.pose("cup_empty")[:3, 3] + [0.0, 0.0, 0.23]))
        pours = [c for c in engine.candidates() if c.action.name == "pour"]
        assert [c.action.args[1] for c in pours] == ["cup_empty", "glass"]
        set_position(kb, "bottle", list(glass + np.array([0.0, 0.0, 0.23])))
        pours = [c for c in engine.candidates() if c.action.name == "pour"]
        assert [c.action.args[1] for c in pours] == ["glass", "cup_empty"]
