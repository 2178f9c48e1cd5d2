"""The live view: the loop hands a frame over, a thread beside it draws the newest one.

:meth:`LiveView.publish` is the run's ``on_step``: at most :data:`VIEW_RATE` times a second
of wall time it reads the simulator's object poses (and the KB's fill levels) into a
:class:`ViewFrame` — on the loop's thread, because neither PyBullet nor the KB is read from
two threads — and leaves it in a one-frame slot. The drawing thread sends the newest frame to
the browser; a frame it had no time for is replaced, never queued, so a slow browser never
slows the loop.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from care_kb.control.report import StepReport
from care_kb.control.session import Session

from .frame import ViewFrame
from .scene import SceneView

VIEW_RATE = 30.0
"""Frames a second the view draws (the issue asks for at least 20)."""


class LiveView:
    """A browser view of a running session (see the module docstring)."""

    def __init__(self, session: Session, *, host: str = "127.0.0.1", port: int = 8080, note: str = "",
                 rate: float = VIEW_RATE, clock: Callable[[], float] = time.perf_counter) -> None:
        self.session = session
        self.scene = SceneView(session.world, host=host, port=port, note=note)
        self._period = 1.0 / rate
        self._clock = clock
        self._next = 0.0
        self._slot: ViewFrame | None = None
        self._ready = threading.Condition()
        self._stop = False
        self.drawn = 0
        self._thread = threading.Thread(target=self._draw, name="view", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return self.scene.url

    def publish(self, report: StepReport) -> None:
        """The loop's hand-over: a frame every ``1 / rate`` seconds of wall time."""
        now = self._clock()
        if now < self._next:
            return
        self._next = now + self._period
        frame = ViewFrame.from_step(report, self.session)
        with self._ready:
            self._slot = frame
            self._ready.notify()

    def _draw(self) -> None:
        while True:
            with self._ready:
                while self._slot is None and not self._stop:
                    self._ready.wait()
                if self._stop:
                    return
                frame, self._slot = self._slot, None
            assert frame is not None
            self.scene.show(frame)
            self.drawn += 1

    def close(self) -> None:
        with self._ready:
            self._stop = True
            self._ready.notify()
        self._thread.join(timeout=2.0)
        self.scene.close()
