"""A person's device read in its own thread, so that the control loop never waits for it.

:class:`ThreadedDevice` wraps a device (keyboard on a terminal, SpaceMouse, LSL) and polls it
every ``poll`` seconds of wall time in a daemon thread, with the wall-clock time since it
started as ``now`` (a key held for 0.5 s is held for 0.5 s of the person's time). The loop's
``read`` returns the newest command the thread saw since the previous ``read``, or None when
there is none (the safety filter's deadman then holds the last one); ``grip`` the newest grip.
A lock guards one slot; nothing the loop calls blocks on the device. An exception in the
device's read ends the thread and is raised again by the loop's next ``read``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from .base import InputDevice, Twist

POLL_SECONDS = 0.002
"""How often the thread reads the device (500 Hz: faster than any control rate it serves)."""


class ThreadedDevice(InputDevice):
    """``device`` read in a background thread (see the module docstring)."""

    observes = False  # a person's device sees the scene with the person's eyes

    def __init__(self, device: InputDevice, *, poll: float = POLL_SECONDS,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        super().__init__(dof=device.dof)
        self.device = device
        self.name = device.name
        self._poll = float(poll)
        self._clock = clock
        self._lock = threading.Lock()
        self._twist: Twist | None = None
        self._grip: bool | None = None
        self._error: BaseException | None = None
        self._stop = threading.Event()
        self._start = clock()
        self._thread = threading.Thread(target=self._run, name=f"device:{device.name}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        device = self.device
        while not self._stop.is_set():
            now = self._clock() - self._start
            try:
                twist = device.read(now)
                grip = device.grip(now)
            except BaseException as exc:  # handed to the loop, which raises it
                with self._lock:
                    self._error = exc
                return
            with self._lock:
                if twist is not None:
                    self._twist = twist
                self._grip = grip
            if device.finished:
                return
            self._stop.wait(self._poll)

    def _read_raw(self, now: float) -> Twist | None:  # read() is overridden: unused
        raise NotImplementedError

    def read(self, now: float) -> Twist | None:
        with self._lock:
            if self._error is not None:
                raise self._error
            twist, self._twist = self._twist, None
        return twist

    def grip(self, now: float) -> bool | None:
        with self._lock:
            return self._grip

    @property
    def finished(self) -> bool:
        return self.device.finished

    @property
    def stopped_by_user(self) -> bool:
        return self.device.stopped_by_user

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=1.0)
        self.device.close()
        super().close()
