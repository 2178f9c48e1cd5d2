"""Reachability: the workspace test, the IK check, and the grasp grid of the built-in scenes.

The grid is the one the scenes need (desk x∈[0.40,0.80], y∈[−0.35,0.35], z∈[0.72,1.0]; window
pane at x≈0.85, z up to 1.30; drawer handle at z 0.45–0.55) from the default base. Top grasps
at the desk's far edge (x=0.80) and right in front of the pedestal are out of the iiwa's
reach from any single pedestal pose (docs/bench_ik.md), so they are checked where they hold.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from care_kb.robot import (
    Kinematics,
    Reachability,
    Workspace,
    approach_frame,
    ik_reachability,
    load_robot,
)

OBJECTS = list(itertools.product([0.40, 0.50, 0.60, 0.70, 0.80], [-0.35, -0.175, 0.0, 0.175, 0.35],
                                 [0.75, 0.85, 0.95, 1.0]))


def side_grasps(p: tuple[float, float, float]) -> list[np.ndarray]:
    """Horizontal hand, approaching along +x, ±45°, ±y; closing horizontal or vertical."""
    frames = []
    for deg in (0, 45, -45, 90, -90):
        a = np.radians(deg)
        approach = (np.cos(a), np.sin(a), 0.0)
        for closing in ((-np.sin(a), np.cos(a), 0.0), (0, 0, 1), (0, 0, -1)):
            frames.append(approach_frame(p, approach, closing))
    return frames


def top_grasps(p: tuple[float, float, float]) -> list[np.ndarray]:
    return [approach_frame(p, (0, 0, -1), (np.cos(a), np.sin(a), 0)) for a in
            np.radians([0, 45, 90, 135])]


@pytest.fixture(scope="module")
def reach() -> Reachability:
    return Reachability(load_robot(), time_budget=0.02)


def test_every_desk_position_has_a_reachable_side_grasp(reach: Reachability) -> None:
    missing = [p for p in OBJECTS if not any(reach(f) for f in side_grasps(p))]
    assert missing == []


def test_top_grasps_over_the_middle_of_the_desk(reach: Reachability) -> None:
    middle = [p for p in OBJECTS if 0.5 <= p[0] <= 0.7 or (p[0] == 0.4 and p[1] != 0.0)]
    missing = [p for p in middle if not any(reach(f) for f in top_grasps(p))]
    assert missing == []


def test_top_grasp_beyond_the_far_edge_is_out_of_reach(reach: Reachability) -> None:
    assert not any(reach(f) for f in top_grasps((0.8, 0.35, 0.75)))


def test_window_and_drawer(reach: Reachability) -> None:
    window = [approach_frame(p, (1, 0, 0), c)
              for p in itertools.product([0.75, 0.80], [-0.3, 0.0, 0.3], [0.85, 1.0, 1.15, 1.30])
              for c in ((0, 1, 0), (0, 0, 1))]
    drawer = [approach_frame(p, (1, 0, 0), c)
              for p in itertools.product([0.35, 0.45, 0.55, 0.60], [-0.2, 0.0, 0.2],
                                         [0.45, 0.50, 0.55])
              for c in ((0, 1, 0), (0, 0, 1))]
    assert all(reach(f) for f in window)
    assert all(reach(f) for f in drawer)


def test_workspace_is_a_necessary_condition() -> None:
    """Every pose FK produces lies within the closed-form workspace."""
    kin = Kinematics()
    ws = Workspace(kin.robot)
    rng = np.random.default_rng(2)
    for _ in range(300):
        q = rng.uniform(kin.robot.lower, kin.robot.upper)
        assert ws.contains(kin.fk(q))
    base = kin.robot.base_pose
    far = base.copy()
    far[:3, 3] += [2.0, 0.0, 0.0]
    assert not ws.contains(far)
    assert ws.max_reach == pytest.approx(0.42 + 0.40, abs=3e-3)


def test_wrist_centre_is_joint_six() -> None:
    kin = Kinematics()
    ws = Workspace(kin.robot)
    q = np.array([0.3, 0.7, -0.5, -1.1, 0.9, 1.2, 0.4])
    j6 = kin.fk(q, "lbr_iiwa_link_6", in_base=True)[:3, 3]
    np.testing.assert_allclose(ws.wrist_centre(kin.fk(q, in_base=True)), j6, atol=1e-9)


def test_ik_reachability_factory() -> None:
    kin = Kinematics()
    reachable = ik_reachability(kin)
    q = np.array([0.1, 0.5, 0.0, -1.2, 0.0, 0.9, 0.0])
    frame = kin.fk(q)
    assert reachable(frame) is True
    assert reachable(frame) is True  # cached
    far = frame.copy()
    far[:3, 3] += [2.0, 0.0, 0.0]
    assert reachable(far) is False
    assert kin.is_reachable(frame)


def test_reachability_refuses_bad_frames(reach: Reachability) -> None:
    with pytest.raises(ValueError):
        reach(np.eye(3))


def test_approach_frame_axes() -> None:
    f = approach_frame((0.5, 0.1, 0.9), (2, 0, 0), (0.3, 1, 0))
    np.testing.assert_allclose(f[:3, 2], [1, 0, 0])
    np.testing.assert_allclose(f[:3, 1], [0, 1, 0])
    np.testing.assert_allclose(f[:3, :3] @ f[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(f[:3, :3]) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="parallel"):
        approach_frame((0, 0, 0), (1, 0, 0), (2, 0, 0))
