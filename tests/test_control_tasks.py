"""Headless end-to-end runs in shared mode with the scripted operator (issue 6).

Each task is checked on the simulator's geometry and on the KB's facts afterwards, not on
what the controller reports about itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from care_kb.control.report import StepReport
from care_kb.control.run import run
from care_kb.control.session import Session
from care_kb.control.tasks import GLASS, task
from care_kb.devices.scripted import ScriptedOperator
from care_kb.kb import CARE


def _run(name: str, seconds: float = 90.0, seed: int = 1,
         probe: str | None = None) -> tuple[Session, list[StepReport], bool, list[np.ndarray]]:
    """Run a task; ``probe`` names an object whose simulated pose is recorded every step."""
    the_task = task(name)
    session = Session.from_scene(the_task.scene, mode="shared", seed=seed)
    operator = ScriptedOperator(the_task.subgoals(session.world), seed=seed)
    reports: list[StepReport] = []
    poses: list[np.ndarray] = []

    def record(report: StepReport) -> None:
        reports.append(report)
        if probe is not None:
            poses.append(session.sim.object_pose(probe))

    summary = run(session, the_task, operator, seconds=seconds, on_step=record)
    return session, reports, summary.success, poses


def test_pouring_pick_pour_place() -> None:
    session, reports, success, _ = _run("pour")
    try:
        kb, sim = session.world, session.sim
        assert success
        assert (kb.iri("bowl"), CARE.filled, kb.iri("water")) in kb.graph
        # the liquid: a glass's worth in the bowl, the rest still in the bottle (the KB follows
        # the simulated volumes: nothing is lost, and the bottle is not "emptied" by the effect)
        liquids = sim.liquids
        assert liquids.volume("bowl") >= 0.8 * GLASS
        assert float(kb.value("bowl", CARE.volume)) == pytest.approx(liquids.volume("bowl"), abs=1e-8)
        assert liquids.volume("bottle") + liquids.volume("bowl") + liquids.spilled == pytest.approx(3.5e-4)
        assert kb.value("bottle", CARE.filled) == kb.iri("water") and kb.value("bottle", CARE.empty) is False
        assert (kb.iri("bottle"), CARE.on, kb.iri("desk")) in kb.graph
        assert kb.value("robot_arm", CARE.free) is True
        # geometry: the bottle stands upright on the desk again, and it was tilted over the bowl
        bottle = sim.object_pose("bottle")
        assert bottle[2, 2] > 0.99 and abs(bottle[2, 3] - 0.72) < 0.01
        tilted = [r for r in reports if r.activity and r.activity.startswith("(pour") and r.phase == 2]
        assert tilted, "the pour never reached its second phase"
        done = [e["action"] for r in reports for e in r.events if e["kind"] == "activity_done"]
        assert done == ["(pick bottle desk robot_arm)", "(pour bottle bowl water robot_arm)",
                        "(place bottle desk robot_arm)"]
    finally:
        session.close()


def test_wiping_strokes_down_and_up_over_the_glass() -> None:
    session, reports, success, wiper = _run("wipe", probe="wiper")
    try:
        kb, sim = session.world, session.sim
        assert success
        assert kb.value("window", CARE.clean) is True
        assert (kb.iri("wiper"), CARE.on, kb.iri("table")) in kb.graph
        window = kb.pose("window")
        local = kb.roi("window")
        assert local is not None
        p1, p2, p3 = ((window @ np.append(p, 1.0))[:3] for p in local)
        normal = np.cross(p2 - p1, p3 - p1)
        normal /= np.linalg.norm(normal)
        wiping = [i for i, r in enumerate(reports)
                  if r.activity and r.activity.startswith("(wipe") and r.phase == 1]
        assert len(wiping) > 100
        # the wiper's toolframe (simulated) stayed on the glass plane and swept it both ways
        tool_rel = kb.relative_pose("wiper", CARE.toolframe)
        assert tool_rel is not None
        edges = [(wiper[i] @ tool_rel)[:3, 3] for i in wiping]
        offsets = np.array([abs(float((e - p1) @ normal)) for e in edges])
        # contact starts within 1 cm (the phase shift) and closes in a few steps; from then on
        # the blade stays on the glass (the noisy operator may lift off for a moment: the
        # thesis lets a command away from the surface break contact)
        touching = int(np.argmax(offsets < 1e-3))
        assert offsets[0] < 0.011 and touching < 50
        on_glass = offsets[touching:] < 2e-3
        assert on_glass.mean() > 0.9, f"on the glass {on_glass.mean():.0%} of the wiping steps"
        across = np.array([float((e - p1) @ (p2 - p1)) / float(np.linalg.norm(p2 - p1)) for e in edges])
        up = np.array([float((e - p1) @ (p3 - p1)) / float(np.linalg.norm(p3 - p1)) for e in edges])
        sweep = np.diff(up)
        width = float(np.linalg.norm(p2 - p1))
        assert across.max() - across.min() > 0.6 * width, "the strokes do not spread over the pane"
        assert up.max() - up.min() > 0.15
        assert (sweep > 1e-4).sum() > 20 and (sweep < -1e-4).sum() > 20, "not down and up"
        # thesis 5.3: the edge lies flat on the glass — the contact normal (the toolframe's z)
        # into the pane, whatever heading the wiper was picked up with
        into = normal if float((sim.object_pose("window")[:3, 3] - p1) @ normal) >= 0 else -normal
        skew = [math.degrees(math.acos(min(1.0, float((wiper[i] @ tool_rel)[:3, 2] @ into))))
                for i in wiping[touching:]]
        assert max(skew) < 2.0, f"the edge {max(skew):.1f}° off the glass"
        assert sim.bound is None
    finally:
        session.close()


def test_drawer_grasp_open_release() -> None:
    session, _reports, success, _ = _run("drawer")
    try:
        kb, sim = session.world, session.sim
        assert success
        assert kb.value("drawer", CARE.open) is True
        assert kb.value("robot_arm", CARE.free) is True
        opened = kb.relative_pose("drawer", CARE.handleOpen)
        closed = kb.relative_pose("drawer", CARE.handleClosed)
        assert opened is not None and closed is not None
        travel = float(np.linalg.norm(opened[:3, 3] - closed[:3, 3]))
        assert sim.joint_value("drawer") > 0.95 * travel
        assert sim.bound is None
    finally:
        session.close()


@pytest.mark.parametrize("seed", [2])
def test_pick_place_with_another_operator_seed(seed: int) -> None:
    session, _, success, _ = _run("pick-place", seed=seed)
    try:
        assert success
        assert session.sim.object_pose("bottle")[2, 2] > 0.99
    finally:
        session.close()
