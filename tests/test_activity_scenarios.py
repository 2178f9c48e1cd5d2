"""Scripted kinematic runs (no simulator): the hand goes where the runner says."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from rdflib import Graph, Literal
from test_activity_support import (
    SIDE_GRASP,
    along,
    clearance,
    drawer_kb,
    drive,
    holding,
    pouring_kb,
    pouring_view,
    runner_for,
    toward,
    wiping_kb,
    zero,
)

from care_kb.activity import Skill, kinematic_view
from care_kb.activity.functions import pour, wipe
from care_kb.geometry import invert, is_rigid, make_pose, rot_y, rot_z, tilt_angle, translation
from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.namespaces import PREFIXES


def test_pick_the_bottle_from_the_side_binds_then_lifts_clear():
    kb, view = pouring_view()  # hand 0.40 m from the bottle on -x, at the grasp height
    runner, _ = runner_for(kb, "pick", ("bottle", "desk", "robot_arm"), view)
    bottle = kb.pose("bottle")
    results = drive(runner, view, toward(lambda: (bottle @ SIDE_GRASP)[:3, 3]), 400)
    phases = [r.phase for r in results]
    assert phases[0] == 0 and max(phases) == 3
    assert phases == sorted(phases)  # entered in order, never back
    bind = [i for i, r in enumerate(results) if r.skills]
    assert len(bind) == 1 and results[bind[0]].skills == (Skill("bind", "bottle"),)
    assert np.allclose(results[bind[0]].frame, results[bind[0] - 1].frame)  # motion held
    assert results[-1].done and not results[-1].cancelled
    # The lift raised the bottle to its place clearance above the desk top.
    assert view.held() == "bottle"
    assert abs(view.pose("bottle")[2, 3] - (0.72 + clearance(kb, "bottle"))) < 1e-9
    # The hand is oriented like the side grasp (z along +x) and took the bottle within 1 cm.
    ee = view.frame("ee")
    assert np.allclose(ee[:3, 2], [1, 0, 0], atol=1e-9)
    grip = invert(ee) @ view.pose("bottle")
    assert np.linalg.norm(grip[:3, 3] - invert(SIDE_GRASP)[:3, 3]) <= 0.0101


def test_moving_away_during_the_pick_cancels_it():
    kb, view = pouring_view()
    runner, _ = runner_for(kb, "pick", ("bottle", "desk", "robot_arm"), view)
    target = (kb.pose("bottle") @ SIDE_GRASP)[:3, 3]
    drive(runner, view, toward(lambda: target), 200, until=lambda r: r.phase == 2)
    assert runner.phase == 2
    results = drive(runner, view, along([-1, 0, 0], 0.01), 100)
    assert [r.phase for r in results][:1] in ([2], [1])
    assert results[-1].cancelled and not results[-1].done
    assert view.held() is None


def test_pour_into_the_bowl_goes_through_three_phases_and_ends_upright():
    kb = pouring_kb()
    view = holding(kb, "bottle", translation([0.55, -0.15, 0.78]))
    runner, _ = runner_for(kb, "pour", ("bottle", "bowl", "water", "robot_arm"), view)
    bowl = kb.pose("bowl")[:3, 3]

    def goal() -> np.ndarray:
        p = view.frame("ee")[:3, 3].copy()
        d = bowl - view.pose("bottle")[:3, 3]
        d[2] = 0.0
        return p + d

    results = drive(runner, view, toward(goal), 600)
    phases = [r.phase for r in results]
    assert phases == sorted(phases) and {1, 2, 3} <= set(phases)
    assert results[-1].done and not results[-1].cancelled
    assert all(is_rigid(r.frame, 1e-9) for r in results)
    # Phase 2 kept the rim above the bowl; the bottle tipped past horizontal; ended upright.
    assert tilt_angle(view.pose("bottle")) <= pour.UPRIGHT_TOLERANCE
    rims = [r for r in results if r.phase == 2]
    assert rims
    # The rim never went below the bowl's rim height.
    assert view.pose("bottle")[2, 3] > 0.79


def test_zero_command_during_return_upright_still_finishes():
    kb = pouring_kb()
    # A bottle tipped past horizontal over the bowl: phase 3 engages at once.
    R = rot_y(2.0)
    F = make_pose(R, np.array([0.62, 0.15, 0.90]) - 0.24 * R[:, 2])  # the rim over the bowl
    view = holding(kb, "bottle", F)
    hand = view.frame("ee")[:3, 3].copy()
    runner, _ = runner_for(kb, "pour", ("bottle", "bowl", "water", "robot_arm"), view)
    results = drive(runner, view, zero, 200)
    assert results[0].phase == 3  # entered 1 -> 2 -> 3 in the first step
    assert results[-1].done
    assert tilt_angle(view.pose("bottle")) <= pour.UPRIGHT_TOLERANCE
    assert np.allclose(view.frame("ee")[:3, 3], hand, atol=1e-9)  # turned about the hand


def test_place_back_on_the_desk_releases_when_the_bottle_rests_on_it():
    kb = pouring_kb()
    view = holding(kb, "bottle", translation([0.55, -0.15, 0.90]))
    runner, _ = runner_for(kb, "place", ("bottle", "desk", "robot_arm"), view)
    results = drive(runner, view, along([0, 0, -1], 0.004), 200)
    assert [r.skills for r in results if r.skills] == [(Skill("release", "bottle"),)]
    assert results[-1].done
    assert view.held() is None
    # a kinematic view knows frames only: resting = the bottle's base (its frame) within the
    # 2 mm contact margin of the desk top at 0.72 m; 4 mm steps from 0.90 m reach 0.720 exactly
    assert view.pose("bottle")[2, 3] == pytest.approx(0.72, abs=0.002)


def test_a_put_down_lets_go_only_of_an_upright_object():
    """The release phase's tilt test: a bottle resting on the desk (1 mm above its top), tilted 30°,
    is not let go (it would fall over and spill); upright, it is."""
    from care_kb.activity.args import resolve_args
    from care_kb.activity.model import ConstraintType
    from care_kb.activity.registry import REGISTRY

    kb = pouring_kb()
    for angle, releases in ((math.radians(30.0), False), (0.0, True)):
        pose = make_pose(rot_y(angle)[:3, :3], [0.55, -0.15, 0.721])
        view = holding(kb, "bottle", pose)
        runner, ctx = runner_for(kb, "place", ("bottle", "desk", "robot_arm"), view)
        phases = resolve_args(ctx, runner.activity, runner.bindings)
        release_tests = [bc for bc in phases[1] if bc.constraint.type is ConstraintType.PHASE_SHIFT]
        tilt = next(bc for bc in release_tests if bc.constraint.function == "tilt")
        measure = REGISTRY.get(ConstraintType.PHASE_SHIFT, "tilt")
        assert measure(ctx, tilt.args) == pytest.approx(angle, abs=1e-9)
        passes = [bc.constraint.passes(float(REGISTRY.get(bc.constraint.type, bc.constraint.function)(
            ctx, bc.args))) for bc in release_tests]
        assert all(passes) is releases


MUG_CLASS = """
@prefix care: <https://care-kb.org/ontology#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
care:Mug rdfs:subClassOf care:Cup ; rdfs:label "mug" ;
    care:radius 0.045 ; care:height 0.11 ;
    care:toolframe [ a care:Pose ; care:x 0.0 ; care:y 0.0 ; care:z 0.11 ] ;
    care:grasp [ a care:Grasp ; rdfs:label "side" ;
        care:frame [ a care:Pose ; care:x -0.12 ; care:y 0.0 ; care:z 0.06 ;
                     care:qx 0.0 ; care:qy 0.7071067811865476 ; care:qz 0.0 ; care:qw 0.7071067811865476 ] ;
        care:thumbDistance 0.05 ; care:forefingerDistance 0.05 ] .
<https://care-kb.org/world#mug> a care:Mug ; care:on <https://care-kb.org/world#desk> ;
    care:pose [ a care:Pose ; care:x 0.60 ; care:y 0.30 ; care:z 0.72 ] .
"""


def test_a_class_written_only_in_turtle_is_picked_and_placed():
    kb = pouring_kb()
    extra = Graph()
    for prefix, ns in PREFIXES.items():
        extra.bind(prefix, ns)
    extra.parse(data=MUG_CLASS, format="turtle")
    with kb.transaction(validate=False) as graph:
        for triple in extra:
            graph.add(triple)
    assert kb.is_a("mug", CARE.Portable)
    mug = kb.pose("mug")
    grasp = kb.grasps("mug")[0].frame
    # Approach from +y (the mug is symmetric: the grasp turns toward the hand, no detour).
    lifted = 0.72 + clearance(kb, "mug")
    start = translation([0.60, 0.60, 0.78])
    view = kinematic_view(kb, start)
    runner, _ = runner_for(kb, "pick", ("mug", "desk", "robot_arm"), view)
    results = drive(runner, view, toward(lambda: np.array([0.60, 0.30 + 0.12, 0.78])), 400)
    assert results[-1].done and view.held() == "mug"
    ee = view.frame("ee")
    assert np.allclose(ee[:3, 2], [0, -1, 0], atol=1e-9)  # pointing at the mug from +y
    assert abs(np.hypot(*(ee[:2, 3] - mug[:2, 3])) - abs(grasp[0, 3])) <= 0.0101
    assert abs(view.pose("mug")[2, 3] - lifted) < 1e-9
    # Carry it over and set it down.
    runner, _ = runner_for(kb, "place", ("mug", "desk", "robot_arm"), view)
    drive(runner, view, along([0, 1, 0]), 10)
    results = drive(runner, view, along([0, 0, -1], 0.004), 200)
    assert results[-1].done and view.held() is None
    assert view.pose("mug")[2, 3] == pytest.approx(0.72, abs=0.002)  # resting on the desk


def test_open_the_drawer_then_release():
    kb = drawer_kb()
    drawer = kb.pose("drawer")
    grasp = kb.grasps("drawer")[0].frame
    view = kinematic_view(kb, drawer @ grasp)
    view.bind("drawer")
    runner, _ = runner_for(kb, "open-drawer", ("drawer", "robot_arm"), view)
    # The drawer opens along its own x axis (world -x here); the user pulls, a bit sideways.
    pull = drawer[:3, 0] + np.array([0.0, 0.3, 0.1])
    results = drive(runner, view, along(pull, 0.01), 200)
    assert results[-1].done
    assert [r.skills for r in results if r.skills] == [(Skill("release", "drawer"),)]
    moved = invert(drawer) @ view.pose("drawer")
    assert np.allclose(moved[:3, 3], [0.30, 0.0, 0.0], atol=0.0101)
    assert np.allclose(moved[:3, :3], np.eye(3), atol=1e-9)
    assert moved[0, 3] <= 0.30 + 1e-12  # never past the open end


def test_close_the_open_drawer():
    kb = drawer_kb()
    closed = kb.pose("drawer")
    with kb.transaction(validate=False) as g:  # the drawer stands open 30 cm
        g.set((kb.iri("drawer"), CARE.open, Literal(True)))
    opened = closed @ translation([0.30, 0.0, 0.0])
    view = kinematic_view(kb, opened @ kb.grasps("drawer")[0].frame)
    view.set_pose("drawer", opened)
    view.bind("drawer")
    runner, _ = runner_for(kb, "close-drawer", ("drawer", "robot_arm"), view)
    results = drive(runner, view, along(-closed[:3, 0] + np.array([0.0, -0.2, 0.0]), 0.01), 200)
    assert results[-1].done and view.held() is None
    assert np.allclose(view.pose("drawer")[:3, 3], closed[:3, 3], atol=0.0101)
    assert float((invert(closed) @ view.pose("drawer"))[0, 3]) >= -1e-12  # not pushed past closed


def test_open_the_door_on_its_circle_then_release():
    g = Graph()
    for prefix, ns in PREFIXES.items():
        g.bind(prefix, ns)
    g.parse(
        format="turtle",
        data="""@prefix care: <https://care-kb.org/ontology#> . @prefix : <https://care-kb.org/world#> .
        :robot_arm a care:Manipulator ; care:pose [ a care:Pose ; care:x 0.0 ; care:y 0.0 ; care:z 0.6 ] .
        :door a care:Door ; care:open false ;
            care:pose [ a care:Pose ; care:x 1.0 ; care:y -0.7 ; care:z 0.0 ] .""",
    )
    kb = KnowledgeBase(g)
    door = kb.pose("door")
    view = kinematic_view(kb, door @ kb.grasps("door")[0].frame)
    view.bind("door")
    runner, _ = runner_for(kb, "open-door", ("door", "robot_arm"), view)
    hinge = door[:3, 3]
    knob0 = (door @ kb.relative_pose("door", CARE.toolframe))[:3, 3]
    radius = float(np.hypot(*(knob0 - hinge)[:2]))
    results = drive(runner, view, along([-1.0, 0.0, 0.0], 0.01), 400)  # keep pulling toward the robot
    assert results[-1].done
    assert [r.skills for r in results if r.skills] == [(Skill("release", "door"),)]
    turned = invert(door) @ view.pose("door")
    angle = float(np.arctan2(turned[1, 0], turned[0, 0]))
    assert angle == pytest.approx(1.2, abs=1e-9)  # care:openAngle, not beyond
    knob = (view.pose("door") @ kb.relative_pose("door", CARE.toolframe))[:3, 3]
    assert float(np.hypot(*(knob - hinge)[:2])) == pytest.approx(radius)
    assert knob[2] == pytest.approx(knob0[2])


def test_two_wiping_strokes_stay_on_the_window():
    kb = wiping_kb()
    tool_rel = kb.relative_pose("wiper", CARE.toolframe)
    assert tool_rel is not None
    F = translation(np.array([0.705, -0.02, 0.85]) - tool_rel[:3, 3])
    view = holding(kb, "wiper", F, kb.grasps("wiper")[0].frame)
    runner, _ = runner_for(kb, "wipe", ("wiper", "window", "robot_arm"), view)
    tool = []
    for direction in ([0.02, 1.0, 0.0], [0.0, 0.0, 1.0], [0.02, -1.0, 0.0]):  # pressing slightly in
        for r in drive(runner, view, along(direction, 0.01), 60):
            assert r.phase == 1 and not r.done
            tool.append((view.pose("wiper") @ tool_rel)[:3, 3])
    tool_arr = np.array(tool)
    assert np.allclose(tool_arr[:, 0], 0.71, atol=1e-9)  # on the pane
    assert tool_arr[:, 1].min() >= -0.06 - 1e-9 and tool_arr[:, 1].max() <= 0.46 + 1e-9
    assert tool_arr[:, 1].max() == pytest.approx(0.46)  # the stroke reached the edge and slid along it
    results = drive(runner, view, along([-1.0, 0.0, 0.0]), 20)
    assert results[-1].done  # contact broken: wiped


def test_a_wiper_picked_up_at_an_angle_lies_flat_on_the_glass_once_it_touches():
    # Thesis 5.3: the wiper 40° off the window, its edge 5 cm in front of the pane (x = 0.71).
    # On the way in it keeps its heading (a wiper lowered onto the table beside the window is
    # not turned to the glass); in contact, once on the glass, it turns flat about the edge,
    # ALIGN_STEP a step, while the user strokes along the pane, and stays flat.
    kb = wiping_kb()
    tool_rel = kb.relative_pose("wiper", CARE.toolframe)
    assert tool_rel is not None
    F = make_pose(rot_z(math.radians(40.0)), np.zeros(3))
    F[:3, 3] = np.array([0.66, 0.20, 1.00]) - F[:3, :3] @ tool_rel[:3, 3]
    view = holding(kb, "wiper", F, kb.grasps("wiper")[0].frame)
    runner, _ = runner_for(kb, "wipe", ("wiper", "window", "robot_arm"), view)

    def edge() -> np.ndarray:
        return view.pose("wiper") @ tool_rel

    def skew() -> float:
        return math.degrees(math.acos(min(1.0, float(edge()[0, 2]))))  # from the pane's inward normal, +x

    approach = drive(runner, view, along([1.0, 0.0, 0.0], 0.002), 40, until=lambda r: r.phase == 1)
    assert [r.phase for r in approach[:-1]] == [0] * (len(approach) - 1) and approach[-1].phase == 1
    assert skew() == pytest.approx(40.0)  # contact began 8 mm out: first onto the glass, then turn
    skews = []
    for _ in range(200):  # stroking along the pane, a step at a time
        (r,) = drive(runner, view, along([0.02, 1.0, 0.0], 0.001), 1)
        assert r.phase == 1 and not r.done
        assert edge()[0, 3] == pytest.approx(0.71, abs=1e-9)  # on the pane, turned about the edge
        skews.append(skew())
    assert skews[0] == pytest.approx(40.0 - math.degrees(wipe.ALIGN_STEP))  # on the glass: turning
    assert all(b < a or b < 1e-6 for a, b in itertools.pairwise(skews))
    assert skews[-1] < 1e-6  # flat within 40° / ALIGN_STEP steps


def test_a_held_release_waits_for_may_let_go_and_is_asked_only_at_the_release():
    kb = pouring_kb()
    view = holding(kb, "bottle", translation([0.55, -0.15, 0.90]))
    runner, _ = runner_for(kb, "place", ("bottle", "desk", "robot_arm"), view)
    asked: list[float] = []
    allowed = False

    def may_let_go() -> bool:
        asked.append(float(view.pose("bottle")[2, 3]))
        return allowed

    down = along([0, 0, -1], 0.004)
    results = []
    for _ in range(46):  # 18 cm above the desk, 4 mm a step: resting on it from the 45th
        current = view.frame("ee")
        res = runner.step(down(current), current, lambda index: may_let_go())
        results.append(res)
        view.set_frames(res.frame)
    assert not any(r.skills for r in results) and runner.phase == 1  # held in the carry phase
    assert asked and all(z < 0.722 for z in asked)  # asked only once it rests on the desk
    allowed = True
    current = view.frame("ee")
    res = runner.step(current, current, lambda index: may_let_go())
    assert res.skills == (Skill("release", "bottle"),) and runner.phase == 2
