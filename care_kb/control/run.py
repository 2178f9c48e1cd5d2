"""Running a task to its end: the loop that teleop and the evaluation share.

The loop steps the session at a fixed control rate (``dt = 1 / rate``). ``paced`` runs follow
the wall clock (a person's device, or ``--realtime``; see :mod:`care_kb.control.pacing`);
unpaced runs — the study's trials, scripted and replayed inputs — run as fast as the machine
can. Physics keeps its own rate in both: each control step the executor advances the world by
``dt`` in its fixed 1/240 s steps (:meth:`care_kb.sim.executor.Executor.advance`, 2.4 of them
a step at 100 Hz). Log lines are written by a thread beside the loop.
"""

from __future__ import annotations

import gc
import json
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import IO, Any

import numpy as np

from care_kb.control.pacing import LoopTiming, Pacer
from care_kb.control.report import StepReport, pose_dict
from care_kb.control.session import Session, observe
from care_kb.control.tasks import Task
from care_kb.devices.base import InputDevice
from care_kb.kb import CARE

DEFAULT_RATE = 100.0
"""The control rate (Hz) when none is given: the study's ``dt`` of 0.01 s."""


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
    stopped: bool = False
    """True when the person ended the run (``q``), not the task or the time limit."""
    timing: LoopTiming | None = None

    def to_dict(self) -> dict[str, Any]:
        out = {
            "success": self.success, "task": self.task, "scene": self.scene, "mode": self.mode,
            "seconds": round(self.seconds, 3), "path_length": round(self.path_length, 4),
            "effort": round(self.effort, 4), "corrections": self.corrections,
            "ik_failures": self.ik_failures, "safety_holds": self.safety_holds,
            "completed": self.completed, "events": self.events, "stopped": self.stopped,
        }
        if self.timing is not None:
            out["timing"] = self.timing.to_dict()
        return out


def world_state(session: Session) -> dict[str, Any]:
    """What a log line carries for a viewer beside the step: every object's pose, the hand's
    opening, and each
    container's fill (its ``care:volume`` of its class's ``care:capacity``) where the KB has it."""
    sim = session.sim
    state: dict[str, Any] = {"objects": {name: pose_dict(sim.object_pose(name)) for name in sim.objects},
                             "opening": round(float(sim.finger_opening()), 5)}
    fill = fill_levels(session)
    if fill:
        state["fill"] = fill
    return state


def fill_levels(session: Session) -> dict[str, float]:
    """Each container's fill as a fraction (0–1) where the KB states a volume and a capacity."""
    kb = session.world
    out: dict[str, float] = {}
    for name in kb.instances(CARE.Container):
        volume, capacity = kb.value(name, CARE.volume), kb.value(name, CARE.capacity)
        if volume is None or capacity is None:
            continue
        try:
            v, c = float(volume), float(capacity)
        except (TypeError, ValueError):
            continue
        if c > 0:
            out[name] = round(min(max(v / c, 0.0), 1.0), 4)
    return out


class LogWriter:
    """Writes log lines in a thread beside the loop: the loop only queues a dict."""

    def __init__(self, stream: IO[str]) -> None:
        self._stream = stream
        self._queue: queue.SimpleQueue[dict[str, Any] | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="log-writer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while (line := self._queue.get()) is not None:
            self._stream.write(json.dumps(line) + "\n")

    def put(self, line: dict[str, Any]) -> None:
        self._queue.put(line)

    def close(self) -> None:
        """Write what is queued and stop."""
        self._queue.put(None)
        self._thread.join()
        self._stream.flush()


def run(session: Session, task: Task, device: InputDevice, *, seconds: float = 120.0, dt: float = 0.01,
        log: IO[str] | None = None, on_step: Callable[[StepReport], None] | None = None,
        paced: bool = False, pacer: Pacer | None = None) -> RunSummary:
    """Step the session with the device's commands until the task succeeds, time runs out or
    the device ends (a person's ``q``: ``stopped``). ``paced`` follows the wall clock."""
    path = effort = 0.0
    corrections = ik_failures = holds = 0
    counts: dict[str, int] = {}
    last_pos = session.controller.ee[:3, 3].copy()
    last_dir: np.ndarray | None = None
    success = stopped = False
    pacer = pacer or Pacer(1.0 / dt, paced)
    writer = LogWriter(log) if log is not None else None
    observes = getattr(device, "observes", True)
    first = True
    # What the set-up built (the KB's graphs, the shadow, the intention graph: ~170,000
    # objects) goes out of the collector's way: a full collection mid-run costs a paced step
    # tens of milliseconds; the loop's own garbage is still collected (freezing is cheap, a
    # collection first would not be: none is made).
    gc.freeze()
    try:
        while session.t < seconds:
            pacer.begin()
            now = session.t
            if observes:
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
            if writer is not None:
                line = report.to_dict()
                line.update(world_state(session))
                if first:
                    line["scene"] = session.name
                writer.put(line)
            first = False
            if on_step is not None:
                on_step(report)
            success = bool(task.success(session.world, session.sim))
            finished = device.finished  # once: a device thread may finish meanwhile
            if finished and not success:
                stopped = bool(getattr(device, "stopped_by_user", False))  # duck-typed devices too
            pacer.end(session.t)
            if success or finished:
                break
    finally:
        gc.unfreeze()
        session.flush()  # what the run did is in the KB for whoever reads it next
        if writer is not None:
            writer.close()
    return RunSummary(task.name, session.name, session.mode, success, session.t, path, effort,
                      corrections, ik_failures, holds, list(session.controller.completed), counts,
                      stopped, pacer.timing)
