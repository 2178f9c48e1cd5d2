"""The wipe judge's flatness figure (thesis 5.3), on the real simulator: the edge's angle to the
glass over the steps in contact, 0° flat."""

from __future__ import annotations

import math

import numpy as np
import pytest

from care_kb.evaluation.outcomes import WipeJudge
from care_kb.geometry import make_pose, rot_z
from care_kb.kb import CARE, KnowledgeBase
from care_kb.sim.executor import Executor


def test_the_wipe_judge_reports_how_flat_the_edge_lay_on_the_glass() -> None:
    kb = KnowledgeBase.from_scene("wiping")
    window = kb.pose("window")
    tool = kb.relative_pose("wiper", CARE.toolframe)
    roi = kb.roi("window")
    assert tool is not None and roi is not None
    on_glass = (window @ np.append(roi[0] + 0.5 * (roi[1] - roi[0]) + 0.5 * (roi[2] - roi[0]), 1.0))[:3]
    with Executor(kb, mode="kinematic") as sim:
        judge = WipeJudge(kb)
        sim.bind("wiper")
        for yaw_deg in (30.0, 20.0, 10.0, 0.0, 0.0):  # turning flat, the edge on the glass
            wiper = make_pose(window[:3, :3] @ rot_z(math.radians(yaw_deg)), np.zeros(3))
            wiper[:3, 3] = on_glass - wiper[:3, :3] @ tool[:3, 3]
            sim.set_object_pose("wiper", wiper)
            judge.update(sim)
        details = judge.details()
    assert details["contact_steps"] == 5
    assert details["edge_skew_median_deg"] == pytest.approx(10.0, abs=0.01)
    assert details["edge_skew_last_deg"] == pytest.approx(0.0, abs=0.01)
