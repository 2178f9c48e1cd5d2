"""The keyboard: PyBullet GUI key events (``--gui``) or raw terminal keys.

Key map (directions as the operator sees the scene, see ``view_rotation``: with the default
``view_yaw = 0`` "away" is world +x, "left" world +y, "up" world +z):

=====================  ==========================  =====================================
key                    GUI window (``--gui``)       terminal
=====================  ==========================  =====================================
↑ / ↓                  away / towards you           same (also ``w`` / ``s``)
← / →                  left / right                 same (also ``a`` / ``d``)
``r`` / ``f``          up / down                    same (also PageUp / PageDown)
PageUp / PageDown      up / down                    up / down
``1`` / ``2``          roll + / −                   same
``3`` / ``4``          pitch + / −                  same
``5`` / ``6``          yaw + / − (counter-clockwise seen from above is +)
space                  —                            stop now
``+`` / ``-``          —                            speed × 1.5 / ÷ 1.5
``q``                  quit (``finished``)          quit (``finished``)
=====================  ==========================  =====================================

Rotations act only when the DoF mask enables them (``--dof xyzrpy``); by default they are off.
In the GUI a key moves the hand while it is held (PyBullet reports held keys). ``w a s d`` are
left to PyBullet's own GUI shortcuts there (wireframe, …). A terminal reports no key releases,
so a key press moves along its axis for ``hold`` seconds (0.5 s, longer than the usual
auto-repeat delay), renewed by the key's auto-repeat while it is held; the opposite key takes
over at once and space stops everything. Full speed: ``scale_linear`` m/s (0.1) and
``scale_angular`` rad/s (0.4).
"""

from __future__ import annotations

import atexit
import contextlib
import os
import select
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from care_kb.errors import UserError

from .base import DofMask, InputDevice, Twist, view_rotation

# axis index in the device frame (0 right, 1 away, 2 up, 3 roll, 4 pitch, 5 yaw) and sign
_LETTERS: dict[str, tuple[int, float]] = {
    "r": (2, 1.0), "f": (2, -1.0),
    "1": (3, 1.0), "2": (3, -1.0), "3": (4, 1.0), "4": (4, -1.0), "5": (5, 1.0), "6": (5, -1.0),
}  # fmt: skip
_TERMINAL_EXTRA: dict[str, tuple[int, float]] = {
    "w": (1, 1.0), "s": (1, -1.0), "a": (0, -1.0), "d": (0, 1.0),
}  # fmt: skip
_ESCAPES: dict[str, tuple[int, float]] = {
    "\x1b[A": (1, 1.0), "\x1b[B": (1, -1.0), "\x1b[C": (0, 1.0), "\x1b[D": (0, -1.0),
    "\x1bOA": (1, 1.0), "\x1bOB": (1, -1.0), "\x1bOC": (0, 1.0), "\x1bOD": (0, -1.0),
    "\x1b[5~": (2, 1.0), "\x1b[6~": (2, -1.0),
}  # fmt: skip


class KeyboardDevice(InputDevice):
    """Keyboard teleoperation (see the module docstring for the key map).

    ``physics_client`` (a PyBullet client id) with ``gui=True`` reads the GUI window's key
    events; otherwise the terminal on ``fd`` (default: stdin) is put in cbreak mode (no echo,
    no line buffering, Ctrl-C still works) until ``close()``. ``UserError`` when that is not a
    terminal. ``get_events`` replaces ``pybullet.getKeyboardEvents`` (tests).
    """

    name = "keyboard"

    def __init__(
        self,
        *,
        gui: bool = False,
        physics_client: int | None = None,
        fd: int | None = None,
        hold: float = 0.5,
        view_yaw: float = 0.0,
        get_events: Callable[[], dict[int, int]] | None = None,
        dof: str | DofMask = "xyz",
        scale_linear: float = 0.1,
        scale_angular: float = 0.4,
        deadband: float = 0.0,
    ) -> None:
        super().__init__(dof=dof, scale_linear=scale_linear, scale_angular=scale_angular, deadband=deadband)
        self._rotation = view_rotation(view_yaw)
        self.hold = float(hold)
        self.speed = 1.0
        self._quit = False
        self._fd: int | None = None
        self._saved: Any = None
        self._pending = ""
        self._until = np.full(6, -np.inf)
        self._sign = np.zeros(6)
        self._gui_events: Callable[[], dict[int, int]] | None = None
        if gui or get_events is not None:
            self._setup_gui(physics_client, get_events)
        else:
            self._setup_terminal(sys.stdin.fileno() if fd is None else fd)

    # -- GUI -------------------------------------------------------------------------------------

    def _setup_gui(self, client: int | None, get_events: Callable[[], dict[int, int]] | None) -> None:
        import pybullet as p

        self.name = "keyboard:gui"
        if get_events is None:
            if client is None:
                raise UserError("keyboard --gui: no PyBullet GUI client to read keys from")
            cid = int(client)
            self._gui_events = lambda: p.getKeyboardEvents(physicsClientId=cid)
        else:
            self._gui_events = get_events
        self._is_down = int(p.KEY_IS_DOWN)
        self._triggered = int(p.KEY_WAS_TRIGGERED)
        self._gui_map: dict[int, tuple[int, float]] = {ord(k): v for k, v in _LETTERS.items()}
        self._gui_map.update(
            {
                p.B3G_UP_ARROW: (1, 1.0), p.B3G_DOWN_ARROW: (1, -1.0),
                p.B3G_RIGHT_ARROW: (0, 1.0), p.B3G_LEFT_ARROW: (0, -1.0),
                p.B3G_PAGE_UP: (2, 1.0), p.B3G_PAGE_DOWN: (2, -1.0),
            }
        )  # fmt: skip

    def _read_gui(self) -> np.ndarray:
        assert self._gui_events is not None
        events = self._gui_events()
        u = np.zeros(6)
        for key, state in events.items():
            if key == ord("q") and state & (self._is_down | self._triggered):
                self._quit = True
            hit = self._gui_map.get(key)
            if hit is not None and state & self._is_down:
                u[hit[0]] += hit[1]
        return np.clip(u, -1.0, 1.0)

    # -- terminal --------------------------------------------------------------------------------

    def _setup_terminal(self, fd: int) -> None:
        if not os.isatty(fd):
            raise UserError(
                "keyboard input needs a terminal, but stdin is not one; "
                "use --gui for PyBullet key events, or --input scripted|replay:FILE"
            )
        import termios
        import tty

        self._fd = fd
        self._saved = termios.tcgetattr(fd)
        tty.setcbreak(fd)
        atexit.register(self._restore)
        self.name = "keyboard:terminal"

    def _restore(self) -> None:
        if self._fd is not None and self._saved is not None:
            import termios

            with contextlib.suppress(termios.error, OSError):
                termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved)
            self._saved = None

    def _press(self, axis: int, sign: float, now: float) -> None:
        self._sign[axis] = sign
        self._until[axis] = now + self.hold

    def _consume(self, text: str, now: float) -> None:
        i = 0
        while i < len(text):
            if text[i] == "\x1b":
                for seq, (axis, sign) in _ESCAPES.items():
                    if text.startswith(seq, i):
                        self._press(axis, sign, now)
                        i += len(seq)
                        break
                else:
                    rest = text[i:]
                    if any(seq.startswith(rest) for seq in _ESCAPES):  # incomplete: wait for more
                        self._pending = rest
                        return
                    i += 1  # a lone or unknown escape: ignore it
                continue
            ch = text[i].lower()
            i += 1
            hit = _LETTERS.get(ch) or _TERMINAL_EXTRA.get(ch)
            if hit is not None:
                self._press(hit[0], hit[1], now)
            elif ch == " ":
                self._until[:] = -np.inf
            elif ch in "+=":
                self.speed = min(self.speed * 1.5, 4.0)
            elif ch == "-":
                self.speed = max(self.speed / 1.5, 0.1)
            elif ch == "q":
                self._quit = True
                self._until[:] = -np.inf

    def _read_terminal(self, now: float) -> np.ndarray:
        assert self._fd is not None
        chunks: list[bytes] = []
        while select.select([self._fd], [], [], 0.0)[0]:
            data = os.read(self._fd, 1024)
            if not data:
                break
            chunks.append(data)
        text = self._pending + b"".join(chunks).decode("utf-8", errors="ignore")
        self._pending = ""
        self._consume(text, now)
        active = self._until > now
        return np.where(active, self._sign, 0.0) * self.speed

    # -- InputDevice ---------------------------------------------------------------------------

    def _read_raw(self, now: float) -> Twist | None:
        if self.closed:
            return None
        u = self._read_gui() if self._gui_events is not None else self._read_terminal(now)
        out: Twist = self._rotation @ u
        return out

    @property
    def finished(self) -> bool:
        return self._quit

    @property
    def stopped_by_user(self) -> bool:
        return self._quit

    def close(self) -> None:
        self._restore()
        atexit.unregister(self._restore)
        super().close()
