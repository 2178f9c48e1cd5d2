"""Running a task to its end: the loop that teleop and the evaluation share."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import IO, Any

import numpy as np

from care_kb.control.report import StepReport
from care_kb.control.session import Session, observe
from care_kb.control.tasks import Task
from care_kb.devices.base import InputDevice


@dataclass
class RunSummary:
    """How a run went: the figures teleop prints and the evaluation aggregates."""

    task: str
    scene: str
    mode: str
    success: bool
    seconds: float
    path_length: float
    effort: float
    corrections: int
    ik_failures: int
    safety_holds: int
    completed: list[str] = field(default_factory=list)
    events: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "success": self.success, "task": self.task, "scene": self.scene, "mode": self.mode,
            "seconds": round(self.seconds, 3), "path_length": round(self.path_length, 4),
            "effort": round(self.effort, 4), "corrections": self.corrections,
            "ik_failures": self.ik_failures, "safety_holds": self.safety_holds,
            "completed": self.completed, "events": self.events,
        }


def run(session: Session, task: Task, device: InputDevice, *, seconds: float = 120.0, dt: float = 0.01,
        log: IO[str] | None = None, on_step: Callable[[StepReport], None] | None = None) -> RunSummary:
    """Step the session with the device's commands until the task succeeds or time runs out."""
    path = effort = 0.0
    corrections = ik_failures = holds = 0
    counts: dict[str, int] = {}
    last_pos = session.controller.ee[:3, 3].copy()
    last_dir: np.ndarray | None = None
    success = False
    while session.t < seconds:
        now = session.t
        device.observe(observe(session), now)
        twist = device.read(now)
        report = session.step(twist, dt, grip=device.grip(now))
        pos = report.ee_pose[:3, 3]
        path += float(np.linalg.norm(pos - last_pos))
        last_pos = pos.copy()
        u = np.asarray(report.command[:3])
        speed = float(np.linalg.norm(u))
        effort += speed * dt
        if speed > 1e-3:
            direction = u / speed
            if last_dir is not None and float(direction @ last_dir) < -0.5:
                corrections += 1
            last_dir = direction
        for event in report.events:
            kind = str(event["kind"])
            counts[kind] = counts.get(kind, 0) + 1
            ik_failures += kind == "ik_failure"
            holds += kind in ("rejected_command", "deadman_hold", "ik_failure")
        if log is not None:
            log.write(json.dumps(report.to_dict()) + "\n")
        if on_step is not None:
            on_step(report)
        if task.success(session.world, session.sim):
            success = True
            break
        if device.finished:
            break
    return RunSummary(task.name, session.name, session.mode, success, session.t, path, effort,
                      corrections, ik_failures, holds, list(session.controller.completed), counts)
