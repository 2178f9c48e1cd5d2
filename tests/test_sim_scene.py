"""The executor builds one body per KB object at its KB pose, with each class's frame convention.

Headless (PyBullet DIRECT). The pose checks go both ways: the object frame recovered from the
body equals the KB pose, and — independently of that conversion — the bodies' bounding boxes
are where the KB's frame conventions put the shapes (corner frames, bottom centres, the
window's pane, the drawer inside its night stand with the handle in front).
"""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from care_kb.geometry import rot_z, rotation_angle
from care_kb.kb import CARE, KnowledgeBase
from care_kb.sim import Executor, simulated_objects
from care_kb.sim.objects import DOOR_OVERTRAVEL

SCENES = ["breakfast", "drawer", "pouring", "two_cups", "wiping"]

DOOR_WORLD = """
@prefix care: <https://care-kb.org/ontology#> .
@prefix : <https://care-kb.org/world#> .
:robot_arm a care:Manipulator ; care:pose [ a care:Pose ; care:x 0.0 ; care:y 0.0 ; care:z 0.60 ] ;
    care:free true .
:door a care:Door ; care:pose [ a care:Pose ; care:x 0.9 ; care:y -0.3 ; care:z 0.0 ] ;
    care:open false .
"""


def aabb(sim: Executor, name: str) -> tuple[np.ndarray, np.ndarray]:
    obj = sim.objects[name]
    lo, hi = p.getAABB(obj.body, obj.link, physicsClientId=sim.client)
    return np.array(lo), np.array(hi)


def door_kb(tmp_path) -> KnowledgeBase:
    path = tmp_path / "door.ttl"
    path.write_text(DOOR_WORLD, encoding="utf-8")
    return KnowledgeBase.from_file(path)


@pytest.mark.parametrize("scene", SCENES)
def test_one_body_per_object_at_its_kb_pose(scene: str) -> None:
    kb = KnowledgeBase.from_scene(scene)
    with Executor(kb) as sim:
        expected = {n for n in kb.instances(CARE.Object) if not kb.is_a(n, CARE.Manipulator)}
        assert set(sim.objects) == expected
        assert not any(kb.is_a(n, CARE.Content) for n in sim.objects)
        for name in sim.objects:
            T = sim.object_pose(name)
            K = kb.pose(name)
            assert np.allclose(T[:3, 3], K[:3, 3], atol=1e-6), name
            assert rotation_angle(T, K) < 1e-6, name
        # one body each, except a drawer, which is a link of its night stand's body
        bodies = {o.body for o in sim.objects.values() if o.link < 0}
        assert len(bodies) == len([o for o in sim.objects.values() if o.link < 0])
        # + the floor, the pedestal and the robot; nothing else
        assert p.getNumBodies(physicsClientId=sim.client) == len(bodies) + 3


def test_base_frame_is_the_kb_frame_or_its_centre_of_mass() -> None:
    """PyBullet's base pose is the centre of mass: a bottle's is half its height up."""
    kb = KnowledgeBase.from_scene("pouring")
    with Executor(kb) as sim:
        pos, quat = p.getBasePositionAndOrientation(sim.body_id("bottle"), physicsClientId=sim.client)
        h = kb.number("bottle", CARE.height)
        assert np.allclose(pos, kb.pose("bottle")[:3, 3] + [0, 0, h / 2], atol=1e-9)
        assert np.allclose(np.abs(quat), [0, 0, 0, 1], atol=1e-9)
        # a static desk's base is its corner frame itself
        pos, _ = p.getBasePositionAndOrientation(sim.body_id("desk"), physicsClientId=sim.client)
        assert np.allclose(pos, kb.pose("desk")[:3, 3], atol=1e-9)


def test_shapes_follow_the_frame_conventions() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    with Executor(kb) as sim:
        # desk: corner frame, the box in +x +y +z
        lo, hi = aabb(sim, "desk")
        corner = kb.pose("desk")[:3, 3]
        size = [kb.number("desk", c) for c in (CARE.sizeX, CARE.sizeY, CARE.sizeZ)]
        assert np.allclose(lo, corner, atol=1e-3) and np.allclose(hi, corner + size, atol=1e-3)
        # bottle: bottom centre, z up, standing on the desk top
        lo, hi = aabb(sim, "bottle")
        base = kb.pose("bottle")[:3, 3]
        r, h = kb.number("bottle", CARE.radius), kb.number("bottle", CARE.height)
        assert np.allclose(lo, base - [r, r, 0], atol=1e-3)
        assert np.allclose(hi, base + np.array([r, r, h]), atol=1e-3)
        assert lo[2] == pytest.approx(size[2], abs=1e-3)  # on the desk's top
        # bowl: an open ring of radius r on its bottom
        lo, hi = aabb(sim, "bowl")
        base = kb.pose("bowl")[:3, 3]
        r = kb.number("bowl", CARE.radius)
        assert np.allclose(lo[:2], base[:2] - r, atol=5e-3) and np.allclose(hi[:2], base[:2] + r, atol=5e-3)
        assert lo[2] == pytest.approx(base[2], abs=1e-3)
        assert hi[2] == pytest.approx(base[2] + kb.number("bowl", CARE.height), abs=1e-3)


def test_window_stands_upright_with_its_pane_in_the_yz_plane() -> None:
    kb = KnowledgeBase.from_scene("wiping")
    with Executor(kb) as sim:
        lo, hi = aabb(sim, "window")
        o = kb.pose("window")[:3, 3]
        sy, sz = kb.number("window", CARE.sizeY), kb.number("window", CARE.sizeZ)
        assert lo[1] == pytest.approx(o[1] - sy / 2, abs=1e-3)
        assert hi[1] == pytest.approx(o[1] + sy / 2, abs=1e-3)
        assert lo[2] == pytest.approx(o[2], abs=1e-3)
        assert hi[2] == pytest.approx(o[2] + sz, abs=1e-3)
        # the ROI (the glass's -x face) is solid: a ray along +x stops on the ROI plane
        roi = kb.roi("window")
        centre = kb.pose("window") @ np.append(roi.mean(axis=0), 1.0)
        dx = np.array([0.3, 0.0, 0.0])
        start, end = centre[:3] - dx, centre[:3] + dx
        hit = p.rayTest(start.tolist(), end.tolist(), physicsClientId=sim.client)[0]
        assert hit[0] == sim.body_id("window")
        assert hit[3][0] == pytest.approx(centre[0], abs=1e-3)


def test_drawer_is_a_prismatic_link_of_its_night_stand_facing_the_robot() -> None:
    kb = KnowledgeBase.from_scene("drawer")
    with Executor(kb) as sim:
        stand, drawer = sim.objects["nightstand"], sim.objects["drawer"]
        assert drawer.body == stand.body and drawer.link >= 0
        joint = sim.joint_index("drawer")
        assert joint is not None
        info = p.getJointInfo(drawer.body, joint, physicsClientId=sim.client)
        assert info[2] == p.JOINT_PRISMATIC
        assert drawer.articulation is not None
        assert drawer.articulation.upper == pytest.approx(0.30)  # handleOpen - handleClosed
        assert sim.joint_value("drawer") == pytest.approx(0.0)
        assert sim.set_joint_value("drawer", 1.0) == pytest.approx(0.30)
        # PyBullet enforces the travel too: a motor pushing out stops at the limit
        p.setJointMotorControl2(drawer.body, joint, p.VELOCITY_CONTROL, targetVelocity=1.0,
                                force=50.0, physicsClientId=sim.client)
        sim.step(240)
        assert sim.joint_value("drawer") == pytest.approx(0.30, abs=5e-3)
        sim.set_joint_value("drawer", 0.0)
        # the drawer's box is inside the stand; the handle sticks out of the -x front
        lo, hi = aabb(sim, "drawer")
        s_lo, s_hi = aabb(sim, "nightstand")
        assert hi[0] <= s_hi[0] + 1e-6 and lo[1] >= s_lo[1] and hi[1] <= s_hi[1]
        front = kb.pose("drawer")[0, 3]
        assert lo[0] == pytest.approx(front - 0.04, abs=2e-3)  # the bar: 3 cm out, r 1 cm
        # the handle (toolframe) is solid, in front of the stand, towards the robot
        tool = kb.pose("drawer") @ kb.relative_pose("drawer", CARE.toolframe)
        ray = p.rayTest((tool[:3, 3] + [0, 0, 0.1]).tolist(), tool[:3, 3].tolist(),
                        physicsClientId=sim.client)[0]
        assert ray[0] == drawer.body and ray[1] == drawer.link


def test_an_open_drawer_in_the_kb_is_built_open() -> None:
    kb = KnowledgeBase.from_scene("drawer")
    T = kb.pose("drawer")
    T[0, 3] -= 0.12  # pulled 12 cm out (the stand faces -x)
    kb.set_pose("drawer", T)
    with Executor(kb) as sim:
        assert sim.joint_value("drawer") == pytest.approx(0.12, abs=1e-9)
        assert np.allclose(sim.object_pose("drawer"), T, atol=1e-9)


def test_door_has_a_revolute_hinge(tmp_path) -> None:
    kb = door_kb(tmp_path)
    with Executor(kb) as sim:
        assert simulated_objects(kb) == ["door"]
        obj = sim.objects["door"]
        info = p.getJointInfo(obj.body, obj.joint, physicsClientId=sim.client)
        assert info[2] == p.JOINT_REVOLUTE
        assert obj.articulation is not None
        assert obj.articulation.upper == pytest.approx(kb.number("door", CARE.openAngle) + DOOR_OVERTRAVEL)
        lo, hi = aabb(sim, "door")
        o = kb.pose("door")[:3, 3]
        assert lo[1] == pytest.approx(o[1], abs=0.01) and hi[1] == pytest.approx(o[1] + 0.8, abs=0.01)
        assert hi[2] == pytest.approx(2.0, abs=0.01)
        # turning the hinge turns the door frame about z at the hinge, the knob toward -x
        sim.set_joint_value("door", 0.5)
        T = sim.object_pose("door")
        assert np.allclose(T[:3, 3], o, atol=1e-9)
        assert np.allclose(T[:3, :3], rot_z(0.5), atol=1e-9)
        lo2, _ = aabb(sim, "door")
        assert lo2[0] < lo[0] - 0.3


def test_robot_stands_at_the_manipulators_base_pose_on_a_pedestal() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    base = kb.pose("robot_arm")
    base[:3, 3] += [0.05, -0.1, 0.1]
    kb.set_pose("robot_arm", base)
    with Executor(kb) as sim:
        pos, _ = p.getBasePositionAndOrientation(sim.robot_id, physicsClientId=sim.client)
        info = p.getDynamicsInfo(sim.robot_id, -1, physicsClientId=sim.client)
        # the base link frame = COM frame ⊕ inverse of its local inertial offset
        link0 = np.array(pos) - np.array(info[3])
        assert np.allclose(link0, base[:3, 3], atol=1e-6)
        assert np.allclose(sim.robot.base_pose, base)
        assert p.getDynamicsInfo(sim.robot_id, -1, physicsClientId=sim.client)[0] >= 0
        # the pedestal reaches from the floor to the base
        ped = sim.scene.pedestal
        assert ped is not None
        lo, hi = p.getAABB(ped, -1, physicsClientId=sim.client)
        assert lo[2] == pytest.approx(0.0, abs=1e-6) and hi[2] == pytest.approx(base[2, 3], abs=1e-6)


def test_executors_have_their_own_clients() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    with Executor(kb) as a, Executor(kb) as b:
        assert a.client != b.client
        a.set_object_pose("bottle", kb.pose("bottle") @ np.diag([1, 1, 1, 1.0]) + np.array(
            [[0, 0, 0, 0.1], [0, 0, 0, 0], [0, 0, 0, 0.2], [0, 0, 0, 0]]))
        assert not np.allclose(a.object_pose("bottle"), b.object_pose("bottle"))
        assert np.allclose(b.object_pose("bottle"), kb.pose("bottle"))


def test_the_default_client_is_left_alone() -> None:
    """A client someone else opened first (PyBullet's implicit default) is never touched."""
    other = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=other)
        box = p.createMultiBody(1.0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.1] * 3,
                                                            physicsClientId=other),
                                basePosition=[0, 0, 5], physicsClientId=other)
        with Executor(KnowledgeBase.from_scene("drawer")) as sim:
            assert sim.client != other
            sim.step(10)
            sim.render(32, 24)
        assert p.getNumBodies(physicsClientId=other) == 1
        pos, _ = p.getBasePositionAndOrientation(box, physicsClientId=other)
        assert pos == pytest.approx((0, 0, 5))  # no step ran there
    finally:
        p.disconnect(physicsClientId=other)


def test_unknown_objects_are_named() -> None:
    with Executor(KnowledgeBase.from_scene("pouring")) as sim, pytest.raises(ValueError, match="cup"):
        sim.body_id("cup")


SMALL_WORLD = """
@prefix care: <https://care-kb.org/ontology#> .
@prefix : <https://care-kb.org/world#> .
:robot_arm a care:Manipulator ; care:pose [ a care:Pose ; care:x 0.0 ; care:y 0.0 ; care:z 0.60 ] ;
    care:free true .
:shelf a care:Shelf ; care:pose [ a care:Pose ; care:x 0.5 ; care:y 0.2 ; care:z 0.9 ] .
:tray a care:Tray ; care:pose [ a care:Pose ; care:x 0.6 ; care:y -0.3 ; care:z 0.0 ] .
:sponge a care:Sponge ; care:pose [ a care:Pose ; care:x 0.6 ; care:y -0.3 ; care:z 0.02 ;
    care:qx 0 ; care:qy 0 ; care:qz 0.3826834 ; care:qw 0.9238795 ] ; care:on :tray .
"""


def test_plain_boxes_corner_or_bottom_centre(tmp_path) -> None:
    path = tmp_path / "small.ttl"
    path.write_text(SMALL_WORLD, encoding="utf-8")
    kb = KnowledgeBase.from_file(path)
    with Executor(kb) as sim:
        lo, hi = aabb(sim, "shelf")  # corner frame: the box in +x +y +z
        assert np.allclose(lo, [0.5, 0.2, 0.9], atol=1e-3)
        assert np.allclose(hi, [0.8, 1.0, 0.92], atol=1e-3)
        lo, hi = aabb(sim, "tray")  # bottom centre
        assert np.allclose(lo, [0.45, -0.5, 0.0], atol=1e-3)
        assert np.allclose(hi, [0.75, -0.1, 0.02], atol=1e-3)
        # the sponge, turned 45° about z, lies on the tray
        lo, hi = aabb(sim, "sponge")
        half = (0.10 + 0.07) / 2 / np.sqrt(2)
        assert np.allclose(lo, [0.6 - half, -0.3 - half, 0.02], atol=1e-3)
        assert np.allclose(hi, [0.6 + half, -0.3 + half, 0.06], atol=1e-3)
        assert np.allclose(sim.object_pose("sponge"), kb.pose("sponge"), atol=1e-6)
        sim.step(240)
        assert sim.read_back() == []  # resting: asleep at its KB pose


def test_hand_link_frames_agree_with_pinocchio() -> None:
    """The executor mounts the robot at the KB base and reads link frames, not COM frames."""
    from care_kb.robot.kinematics import Kinematics

    kb = KnowledgeBase.from_scene("wiping")
    base = kb.pose("robot_arm") @ np.array([[0, -1, 0, 0.1], [1, 0, 0, 0.0], [0, 0, 1, 0.05],
                                             [0, 0, 0, 1.0]])
    kb.set_pose("robot_arm", base)
    rng = np.random.default_rng(3)
    with Executor(kb, mode="kinematic") as sim:
        kin = Kinematics(sim.robot)
        for _ in range(10):
            q = rng.uniform(sim.robot.lower, sim.robot.upper)
            opening = rng.uniform(0.0, 0.10)
            sim.reset_joints(q)
            sim.set_finger_opening(opening)
            assert sim.finger_opening() == pytest.approx(opening, abs=1e-9)
            frames = kin.frames(q, sim.finger_positions())
            for name in ("ee", "thumb", "forefinger"):
                T = sim.link_pose(name)
                assert np.allclose(T[:3, 3], frames[name][:3, 3], atol=1e-5), name
                assert rotation_angle(T, frames[name]) < 1e-5, name
            assert np.allclose(sim.joint_positions(), q, atol=1e-9)
