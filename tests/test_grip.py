"""The grasp an object is held by is a fact of the world (``care:grip``): written when the hand
takes it, gone when it lets go, and what the pour's reachability holds the bottle by."""

from __future__ import annotations

import math

import numpy as np
from rdflib import RDF

from care_kb.control.session import Session
from care_kb.geometry import invert
from care_kb.inference.geometric import POUR_FRAME_REACHABLE, POUR_TILT, pour_targets
from care_kb.kb import CARE
from care_kb.symbolic.types import Fact


def test_grip_written_on_bind_and_removed_on_release() -> None:
    with Session.from_scene("pouring") as s:
        kb = s.world
        assert kb.relative_pose("bottle", CARE.grip) is None
        s.sim.bind("bottle")  # wherever the hand is: the grip is what it is
        s.sim.read_back()
        ee = s.sim.scene.arm.link_pose("ee")
        expected = invert(s.sim.object_pose("bottle")) @ ee
        grip = kb.relative_pose("bottle", CARE.grip)
        assert grip is not None
        assert np.allclose(grip, expected, atol=1e-6)
        s.sim.read_back()  # unchanged while held: no second node
        assert len(list(kb.graph.objects(kb.iri("bottle"), CARE.grip))) == 1
        s.sim.release()
        s.sim.read_back()
        assert kb.relative_pose("bottle", CARE.grip) is None
        # the grip's pose node went with it: every pose node is still some subject's
        assert all(next(kb.graph.subjects(None, n), None) is not None
                   for n in kb.graph.subjects(RDF.type, CARE.Pose))


def test_pour_reachability_holds_the_bottle_by_its_grip() -> None:
    with Session.from_scene("pouring") as s:
        kb = s.world
        fact = Fact(POUR_FRAME_REACHABLE, ("bottle", "bowl"))
        class_grasp = kb.grasps("bottle")[0].frame
        before = pour_targets(kb, fact)
        s.sim.bind("bottle")
        s.sim.read_back()
        grip = kb.relative_pose("bottle", CARE.grip)
        held = pour_targets(kb, fact)
        assert len(held) == len(before) // len(kb.grasps("bottle"))
        tool = kb.relative_pose("bottle", CARE.toolframe)
        for t in held:
            bottle = t.ee @ invert(grip)
            # the bottle's rim at the pouring frame, tilted by POUR_TILT, held as the hand holds it
            assert np.allclose((bottle @ tool)[:3, 3], t.point, atol=1e-9)
            assert math.isclose(math.acos(np.clip(bottle[2, 2], -1, 1)), POUR_TILT, abs_tol=1e-9)
        # the hand took it elsewhere than the class's grasp: the targets follow the hand's grip
        assert not np.allclose(grip, class_grasp, atol=1e-3)
        assert not np.allclose(held[0].ee, before[0].ee, atol=1e-3)
