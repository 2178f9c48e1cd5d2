"""The live view: the loop hands frames over, a process beside it draws the newest one.

:meth:`LiveView.publish` is the run's ``on_step``: at most :data:`VIEW_RATE` times a second
of wall time it reads the simulator's object poses (and the KB's fill levels) into a
:class:`ViewFrame` — on the loop's thread, because neither PyBullet nor the KB is read from
two threads — and puts it on a queue, which never blocks. The viser server runs in its own
process (``spawn``: nothing of PyBullet's state is copied): drawing a frame costs 2–8 ms of
Python, which in the loop's process would hold the interpreter lock against the loop. That
process takes every frame waiting and draws only the newest, so a slow browser never slows
the loop and a frame it had no time for is dropped, never queued up.
"""

from __future__ import annotations

import multiprocessing
import queue
import time
from collections.abc import Callable
from typing import Any

from care_kb.control.report import StepReport
from care_kb.control.session import Session
from care_kb.errors import UserError

from .frame import ViewFrame
from .scene import SceneSpec, SceneView, scene_spec

VIEW_RATE = 30.0
"""Frames a second the view draws (the issue asks for at least 20)."""
START_SECONDS = 120.0
"""How long the view's process may take to start its server (imports, meshes) before teleop gives up."""


def serve(spec: SceneSpec, host: str, port: int, note: str, frames: Any, status: Any) -> None:
    """The view's process: a :class:`SceneView`, then the newest frame of ``frames`` drawn
    until a ``None`` arrives. Its URL, or why it could not start, goes to ``status``."""
    try:
        view = SceneView(spec, host=host, port=port, note=note)
    except Exception as exc:  # reported to the parent as one line
        status.put(("error", f"{type(exc).__name__}: {exc}"))
        return
    status.put(("url", view.url))
    drawn = 0
    try:
        while True:
            frame = frames.get()
            while frame is not None:  # the newest waiting frame only; None ends it
                try:
                    frame = frames.get_nowait()
                except queue.Empty:
                    break
            if frame is None:
                return
            view.show(frame)
            drawn += 1
            if drawn == 1:
                status.put(("first", frame.t))
    finally:
        status.put(("drawn", drawn))
        view.close()


class LiveView:
    """A browser view of a running session (see the module docstring)."""

    def __init__(self, session: Session, *, host: str = "127.0.0.1", port: int = 8080, note: str = "",
                 rate: float = VIEW_RATE, clock: Callable[[], float] = time.perf_counter) -> None:
        self.session = session
        context = multiprocessing.get_context("spawn")
        self._frames: Any = context.Queue()
        self._status: Any = context.Queue()
        self._process = context.Process(
            target=serve, args=(scene_spec(session.world), host, port, note, self._frames, self._status),
            name="care-kb-view", daemon=True)
        self._process.start()
        kind, value = self._started()
        if kind == "error":
            self._process.join(timeout=5.0)
            raise UserError(f"the live view could not start on {host}:{port}: {value}")
        self.url = str(value)
        self._period = 1.0 / rate
        self._clock = clock
        self._next = 0.0
        self.sent = 0
        self.frames_drawn: int | None = None

    def _started(self) -> tuple[str, str]:
        """The view process's first word: its URL, or why it could not start."""
        deadline = time.monotonic() + START_SECONDS
        while time.monotonic() < deadline:
            try:
                kind, value = self._status.get(timeout=0.5)
                return str(kind), str(value)
            except queue.Empty:
                if not self._process.is_alive():
                    return "error", f"its process ended (exit code {self._process.exitcode})"
        self._process.terminate()
        return "error", f"it did not start within {START_SECONDS:g} s"

    def publish(self, report: StepReport) -> None:
        """The loop's hand-over: a frame every ``1 / rate`` seconds of wall time."""
        now = self._clock()
        if now < self._next:
            return
        self._next += self._period  # on schedule: 30 Hz on average whatever the step period
        if self._next < now:
            self._next = now + self._period
        self._frames.put(ViewFrame.from_step(report, self.session))
        self.sent += 1

    def first_drawn(self, timeout: float) -> float | None:
        """The time (simulated s) of the first frame the view's process drew, once it has."""
        try:
            kind, value = self._status.get(timeout=timeout)
        except queue.Empty:
            return None
        return float(value) if kind == "first" else None

    def close(self) -> None:
        """Stop the view's process; ``frames_drawn`` is then how many frames it drew."""
        self._frames.put(None)
        deadline = time.monotonic() + 10.0
        while self.frames_drawn is None and time.monotonic() < deadline:
            try:
                kind, value = self._status.get(timeout=max(deadline - time.monotonic(), 0.01))
            except queue.Empty:
                break
            if kind == "drawn":
                self.frames_drawn = int(value)
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=5.0)
        for q in (self._frames, self._status):
            q.close()
            q.cancel_join_thread()
