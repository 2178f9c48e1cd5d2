"""Per-trial placements (issue 7): seeded, identical across modes and pour/pick-place,
reachable by the robot's IK, clear of each other, applied to the KB in one transaction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from care_kb.errors import UserError
from care_kb.evaluation.placements import apply, placement_for, variants
from care_kb.geometry import symmetric_grasp
from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.placement import collisions, footprint, rest_error
from care_kb.robot import Kinematics, load_robot
from care_kb.sim.camera import user_seat

SEEDS = range(8)


def _kinematics(kb: KnowledgeBase) -> Kinematics:
    return Kinematics(load_robot(base_pose=kb.pose("robot_arm")), seed=0)


def test_same_seed_same_placement_and_pour_shares_with_pick_place() -> None:
    for seed in (0, 5):
        a, b = placement_for("pour", seed), placement_for("pick-place", seed)
        assert a.poses == b.poses and a.variant == b.variant
    assert placement_for("drawer", 3).to_dict() == placement_for("drawer", 3).to_dict()
    assert placement_for("wipe", 1).poses != placement_for("wipe", 2).poses


def test_consecutive_seeds_cycle_through_the_conditions() -> None:
    for task in ("pour", "wipe", "drawer"):
        names = variants(task)
        assert [placement_for(task, s).variant for s in range(len(names))] == list(names)
    assert placement_for("drawer", 0, variant="away").variant == "away"


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(UserError, match="variant"):
        placement_for("drawer", 0, variant="upside-down")
    with pytest.raises(UserError, match="task"):
        placement_for("juggle", 0)
    with pytest.raises(UserError, match="seed"):
        placement_for("pour", -1)
    kb = KnowledgeBase.from_scene("wiping")
    with pytest.raises(UserError, match="pouring"):
        apply(kb, placement_for("pour", 0))


@pytest.mark.parametrize("task", ["pour", "wipe", "drawer"])
def test_applied_in_one_transaction_resting_and_clear(task: str) -> None:
    for seed in SEEDS:
        placement = placement_for(task, seed)
        kb = KnowledgeBase.from_scene(placement.scene)
        changes: list[object] = []
        kb.subscribe(changes.append)
        apply(kb, placement)
        assert len(changes) == 1
        for name in placement.poses:
            np.testing.assert_allclose(kb.pose(name), placement.pose(name), atol=1e-12)
            support = kb.value(name, CARE.on)
            if support is not None:
                support_name = str(support).rsplit("#", 1)[-1]
                assert rest_error(kb, support_name, kb.pose(name)) is None
                fp = footprint(kb, name)
                assert fp is not None
                assert collisions(kb, fp, exclude=[name, support_name]) == []


def test_pouring_grasps_are_reachable_and_objects_vary() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    kin = _kinematics(kb)
    base = kb.pose("robot_arm")[:3, 3]
    grasp = kb.grasps("bottle")[0].frame
    spacings = []
    for seed in SEEDS:
        p = placement_for("pour", seed)
        bottle, bowl = p.pose("bottle"), p.pose("bowl")
        G = symmetric_grasp(bottle, grasp, base)  # the hand comes from the arm's side
        assert kin.is_reachable(G), (seed, p.variant)
        spacings.append(float(np.linalg.norm(bottle[:2, 3] - bowl[:2, 3])))
        eye = np.asarray(user_seat(kb.pose("robot_arm")).eye)[:2]
        bottle_nearer = np.linalg.norm(bottle[:2, 3] - eye) < np.linalg.norm(bowl[:2, 3] - eye)
        assert bottle_nearer == p.variant.endswith("bottle-front"), (seed, p.variant)
    kinds = [placement_for("pour", seed).variant for seed in SEEDS]
    near = [s for s, kind in zip(spacings, kinds, strict=True) if kind.startswith("near")]
    far = [s for s, kind in zip(spacings, kinds, strict=True) if kind.startswith("far")]
    assert max(near) < min(far)


def test_drawer_handles_reachable_and_away_is_hidden_from_the_seat() -> None:
    kb = KnowledgeBase.from_scene("drawer")
    kin = _kinematics(kb)
    eye = np.asarray(user_seat(kb.pose("robot_arm")).eye)
    opened = kb.relative_pose("drawer", CARE.handleOpen)
    closed = kb.relative_pose("drawer", CARE.handleClosed)
    assert opened is not None and closed is not None
    grasp = kb.grasps("drawer")[0].frame
    turns = {}
    for seed in SEEDS:
        p = placement_for("drawer", seed)
        drawer = p.pose("drawer")
        shift = np.eye(4)
        shift[:3, 3] = opened[:3, 3] - closed[:3, 3]
        assert kin.is_reachable(drawer @ grasp), seed
        assert kin.is_reachable(drawer @ shift @ grasp), seed
        # the drawer sits in its night stand's front plane
        in_stand = np.linalg.inv(p.pose("nightstand")) @ drawer
        assert abs(in_stand[0, 3]) < 1e-3
        front_seen = float(drawer[:2, 0] @ (eye[:2] - drawer[:2, 3])) > 0
        assert front_seen == (p.variant != "away"), (seed, p.variant)
        to_base = -drawer[:2, 3] / np.linalg.norm(drawer[:2, 3])
        n = drawer[:2, 0]
        cross = float(to_base[0] * n[1] - to_base[1] * n[0])
        turns[p.variant] = math.degrees(math.atan2(cross, float(to_base @ n)))  # + = towards -y
    assert abs(turns["facing"]) < 10 and turns["sideways-right"] > 20 and turns["sideways-left"] < -20


def test_wiping_window_and_wiper_turned() -> None:
    yaws = [placement_for("wipe", s).poses["window"][3] for s in SEEDS]
    assert min(yaws) < -0.1 and max(yaws) > 0.1
