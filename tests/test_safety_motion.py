"""Motion safety of issue 16: joint limits, the hand's speed along a constraint's screw, a zero
command, contacts and bad dt — hand-checked cases, then hypothesis properties over random
command streams audited by :class:`care_kb.control.audit.MotionAudit`."""

from __future__ import annotations

import itertools
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.control.audit import MotionAudit
from care_kb.control.frame_motion import limit_frame_speed, screw_fraction, step_speeds
from care_kb.control.safety import SafetyLimits
from care_kb.control.session import Session
from care_kb.errors import UserError
from care_kb.geometry import rotate_about_line
from care_kb.robot import load_robot, urdf_path
from care_kb.robot.limits import IIWA_ACCELERATION, JointLimits, brake_step, limit_joint_step
from care_kb.sim import Executor
from care_kb.sim._bullet import p
from care_kb.sim.contacts import ARM_TOUCH, PRESS_LIMIT

ROBOT = load_robot()
LIMITS = JointLimits.of(ROBOT.lower, ROBOT.upper, ROBOT.velocity)


def urdf_limits() -> dict[str, dict[str, float]]:
    """The arm joints' <limit> attributes, read from the URDF's XML (not through Pinocchio)."""
    root = ET.parse(urdf_path()).getroot()
    return {j.get("name", ""): {k: float(v) for k, v in j.find("limit").attrib.items()}  # type: ignore[union-attr]
            for j in root.iter("joint") if j.find("limit") is not None}


# -- the limits come from the URDF ------------------------------------------------------------


def test_joint_limits_are_the_urdfs() -> None:
    xml = urdf_limits()
    for i, name in enumerate(ROBOT.joint_names):
        assert LIMITS.velocity[i] == pytest.approx(xml[name]["velocity"])
        assert LIMITS.lower[i] == pytest.approx(xml[name]["lower"])
        assert LIMITS.upper[i] == pytest.approx(xml[name]["upper"])
    assert LIMITS.acceleration == IIWA_ACCELERATION
    assert LIMITS.velocity[3] == pytest.approx(1.309)  # joint 4, the 5 rad/s joint


def test_dynamic_mode_motors_use_the_urdfs_effort_limits() -> None:
    from care_kb.kb import KnowledgeBase

    xml = urdf_limits()
    with Executor(KnowledgeBase.from_scene("pouring"), mode="dynamic") as sim:
        arm = sim.scene.arm
        names = [*ROBOT.joint_names, "finger_thumb_joint", "finger_forefinger_joint"]
        assert arm._motor_args["forces"] == [xml[n]["effort"] for n in names]


# -- one joint step: hand-checked --------------------------------------------------------------


def test_a_fast_step_is_scaled_as_a_whole() -> None:
    q = np.zeros(7)
    want = np.array([0.1, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0])  # 10 and 5 rad/s at dt = 0.01
    step = limit_joint_step(q, [0.0] * 7, want, 0.01, LIMITS)
    # from rest the acceleration binds first: joint 1 changes by 8.57 · 0.01 rad/s
    assert step.velocity[0] == pytest.approx(0.0857)
    assert step.velocity[1] == pytest.approx(0.0857 / 2)  # the same direction
    assert "joint_acceleration" in step.bound
    # at speed already, the velocity limit binds: joint 1 at 1.4835 rad/s, joint 2 at half
    step = limit_joint_step(q, [1.4835, 0.74175, 0, 0, 0, 0, 0], want, 0.01, LIMITS)
    assert step.velocity[:2] == pytest.approx([1.4835, 0.74175])
    assert "joint_velocity" in step.bound


def test_a_stop_brakes_every_joint_at_once() -> None:
    q = np.zeros(7)
    v = [1.0, -0.5, 0.2, 0.0, 0.0, 0.0, 0.0]
    step = brake_step(q, v, 0.01, LIMITS)
    k = 8.57 * 0.01 / 1.0  # joint 1 limits the deceleration
    assert step.velocity == pytest.approx([x * (1 - k) for x in v])
    same = limit_joint_step(q, v, q, 0.01, LIMITS)  # a stop asked of the general rule
    assert same.velocity == pytest.approx(step.velocity)


def test_a_joint_near_its_limit_brakes_in_time() -> None:
    # 0.2 rad short of the limit at 1.4 rad/s: it can stop (1.4² / (2 · 8.57) = 0.114 rad) if
    # it brakes in time; asked to go to the limit, it gets there without passing it
    q = np.array(ROBOT.upper) - 0.2
    v = [1.4] + [0.0] * 6
    positions = [q[0]]
    for _ in range(200):
        step = limit_joint_step(q, v, np.array(ROBOT.upper), 0.01, LIMITS)
        assert abs(step.velocity[0] - v[0]) <= 8.57 * 0.01 + 1e-12
        q, v = step.q, step.velocity
        positions.append(q[0])
        assert "joint_position" not in step.bound  # never clamped
    assert max(positions) <= ROBOT.upper[0]
    assert positions[-1] == pytest.approx(ROBOT.upper[0], abs=1e-3)


# -- the hand's speed along a constraint's screw -----------------------------------------------


def test_screw_fraction_turns_about_the_constraints_point() -> None:
    T = np.eye(4)
    T[:3, 3] = [0.6, 0.1, 0.9]
    point, axis = np.array([0.6, 0.1, 0.6]), np.array([0.0, 1.0, 0.0])  # 30 cm below the hand
    target = rotate_about_line(T, point, axis, 0.5)
    for s in (0.1, 0.5, 1.0):
        expected = rotate_about_line(T, point, axis, 0.5 * s)
        assert np.allclose(screw_fraction(T, target, s), expected, atol=1e-12)


def test_a_limited_turn_about_another_point_stays_one() -> None:
    lim = SafetyLimits()
    T = np.eye(4)
    T[:3, 3] = [0.6, 0.1, 0.9]
    point, axis = np.array([0.6, 0.1, 0.6]), np.array([0.0, 1.0, 0.0])
    target = rotate_about_line(T, point, axis, 0.05)  # 5 rad/s, 1.5 m/s of the hand at dt 0.01
    frame, fraction = limit_frame_speed(T, target, 0.01, lim)
    v, w = step_speeds(T, frame, 0.01)
    assert v <= lim.max_linear_velocity * (1 + 1e-9) and w <= lim.max_angular_velocity * (1 + 1e-9)
    assert fraction < 1.0
    # the point keeps its place: the frame is the same turn, smaller
    angle = math.atan2(frame[0, 2], frame[0, 0])
    assert np.allclose(frame, rotate_about_line(T, point, axis, angle), atol=1e-12)


# -- the session -------------------------------------------------------------------------------


@pytest.mark.parametrize("dt", [None, "0.01", [0.01], True, math.nan, 0.0, -0.01])
def test_a_bad_dt_is_a_user_error(dt: object) -> None:
    with Session.from_scene("pouring", mode="direct") as s, pytest.raises(UserError, match="dt must be"):
        s.step(None, dt)  # type: ignore[arg-type]


@pytest.mark.parametrize("twist", ["fast", [[0.1, 0, 0], [0, 0, 0]], [True] * 6, {"vx": 1}, 5])
def test_a_twist_that_is_not_six_numbers_is_rejected(twist: object) -> None:
    with Session.from_scene("pouring", mode="direct") as s:
        report = s.step(twist, 0.01)
        assert [e["kind"] for e in report.events] == ["rejected_command"]
        assert np.array_equal(report.q, s.controller.q)


def drive(s: Session, twist: list[float] | None, steps: int, dt: float = 0.01) -> list:
    return [s.step(twist, dt) for _ in range(steps)]


def test_the_arm_stops_at_the_desk_instead_of_going_into_it() -> None:
    with Session.from_scene("wiping", mode="direct") as s:
        reports = drive(s, [0.0, 0.0, -0.2, 0.0, 0.0, 0.0], 600)
        kinds = [e["kind"] for r in reports for e in r.events]
        assert "contact_hold" in kinds
        # pushing on does not move the arm into the table: the same configuration, step after step
        more = drive(s, [0.0, 0.0, -0.2, 0.0, 0.0, 0.0], 50)
        assert all(np.allclose(r.q, reports[-1].q, atol=1e-9) for r in more)
        # and nothing of the arm is more than a touch into it
        sim = s.sim
        points = p.getClosestPoints(sim.robot_id, sim.body_id("table"), 0.0, physicsClientId=sim.client)
        assert max((-q[8] for q in points), default=0.0) < ARM_TOUCH + PRESS_LIMIT


def test_a_zero_command_after_engaging_a_pick_moves_nothing() -> None:
    """The issue's case: pick's orient → approach went on 11 cm under a zero command."""
    with Session.from_scene("pouring", mode="shared") as s:
        bottle = s.sim.object_pose("bottle")[:3, 3]
        for _ in range(600):
            d = bottle + np.array([0.0, 0.0, 0.1]) - s.controller.ee[:3, 3]
            s.step([*(0.15 * d / max(np.linalg.norm(d), 1e-9)), 0.0, 0.0, 0.0], 0.01)
            if s.controller.active is not None and s.controller.active.runner.phase > 0:
                break
        assert s.controller.active is not None, "the pick never engaged"
        still = drive(s, [0.0] * 6, 300)
        q_end = still[-1].q
        assert np.array_equal(still[-2].q, q_end)  # at rest
        travelled = sum(float(np.linalg.norm(b.ee_pose[:3, 3] - a.ee_pose[:3, 3]))
                        for a, b in itertools.pairwise(still))
        assert travelled < 0.01  # the stop, not 11 cm
        assert not any(e["kind"] == "autonomous_segment" for r in still for e in r.events)


# -- properties over random command streams ----------------------------------------------------

SCENES = ("pouring", "wiping", "drawer", "breakfast", "sponge_table")
HELD = ("joint_position", "joint_velocity", "joint_acceleration", "hand_linear_speed",
        "hand_angular_speed", "zero_command", "autonomous_distance", "arm_penetration",
        "held_penetration", "launched")
"""The audit's invariants of items 1–4, all of which a property test asserts."""

component = st.floats(-0.4, 0.4)
command = st.one_of(
    st.lists(component, min_size=6, max_size=6),
    st.just([0.0] * 6), st.none(),
    st.sampled_from([[math.nan] * 6, [1e3, 0, 0, 0, 0, 0], "bad"]),
    st.tuples(st.just("toward"), st.integers(0, 20), st.floats(0.05, 0.25)))
"""Twists, zero, the deadman, bad input — and heading at a speed for an object's middle (by
index into the scene's objects), which is what brings the hand into contact."""
segment = st.tuples(command, st.integers(1, 60))


def twist_for(s: Session, command: object) -> object:
    if not (isinstance(command, tuple) and command[0] == "toward"):
        return command
    names = sorted(s.sim.objects)
    d = s.sim.object_pose(names[command[1] % len(names)])[:3, 3] - s.controller.ee[:3, 3]
    n = float(np.linalg.norm(d))
    return [*(command[2] * d / n if n > 1e-3 else np.zeros(3)), 0.0, 0.0, 0.0]


@settings(max_examples=8, deadline=None, derandomize=True)
@given(scene=st.sampled_from(SCENES), mode=st.sampled_from(["shared", "direct"]),
       dt=st.sampled_from([0.002, 0.01, 0.03, 0.1]), segments=st.lists(segment, min_size=3, max_size=10))
def test_no_command_stream_breaks_the_motion_limits(scene: str, mode: str, dt: float,
                                                    segments: list[tuple[object, int]]) -> None:
    with Session.from_scene(scene, mode=mode, seed=1) as s:
        audit = MotionAudit(s)
        steps = 0
        for twist, n in segments:
            for _ in range(n):
                audit.after(s.step(twist_for(s, twist), dt), dt)
                steps += 1
                if steps >= 300:
                    break
        summary = audit.summary()
        for name in HELD:
            assert summary[name]["violations"] == 0, (name, summary[name])
