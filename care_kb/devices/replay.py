"""Replay of a recorded JSON-Lines log: the commands come back at their recorded times.

The log has one JSON object per line (blank lines are skipped) with at least ``t`` (seconds,
non-decreasing) and ``command`` (6 numbers ``[vx, vy, vz, wx, wy, wz]``, or ``null`` for a step
without a new command); other fields (frames, joints, activity, …, as ``--log`` writes them) are
ignored. The whole file is checked when the device opens: a malformed line is a ``UserError``
naming the file, the line number and what was expected.

Timing: the first ``read(now)`` is aligned with the first record, so record ``t`` is due at
``now0 + (t - t0)``. Each ``read`` returns the newest record that has fallen due since the last
read (records skipped by a slower loop are dropped — the latest command wins) or None when none
has; a loop stepping at the recorded times therefore gets exactly the recorded commands.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from care_kb.errors import UserError
from care_kb.jsonlines import read_json_lines

from .base import DofMask, InputDevice, Twist

_TIME_EPS = 1e-9


def load_log(path: str | Path) -> list[tuple[float, Twist | None]]:
    """The ``(t, command)`` records of a JSON-Lines log; ``UserError`` on a malformed line."""
    p = Path(path)
    records: list[tuple[float, Twist | None]] = []
    expected = 'expected a JSON object with "t" (seconds) and "command" (6 numbers or null)'
    last_t = -math.inf
    for number, obj in read_json_lines(p, f"replay log {p}", expected):
        where = f"replay log {p}, line {number}"
        if "t" not in obj or "command" not in obj:
            missing = [k for k in ("t", "command") if k not in obj]
            raise UserError(f"{where}: missing {', '.join(repr(k) for k in missing)}; {expected}")
        t = obj["t"]
        if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t):
            raise UserError(f'{where}: "t" is {t!r}; expected a finite number of seconds')
        if t < last_t:
            raise UserError(
                f'{where}: "t" = {t} goes back in time (previous {last_t}); expected non-decreasing'
            )
        last_t = float(t)
        cmd = obj["command"]
        if cmd is None:
            records.append((float(t), None))
            continue
        if (
            not isinstance(cmd, list)
            or len(cmd) != 6
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in cmd)
        ):
            raise UserError(
                f'{where}: "command" is {cmd!r}; expected 6 numbers [vx, vy, vz, wx, wy, wz] or null'
            )
        records.append((float(t), np.array(cmd, dtype=float)))
    return records


class ReplayDevice(InputDevice):
    """Plays back the commands of a recorded log (see the module docstring)."""

    name = "replay"

    def __init__(
        self,
        path: str | Path,
        *,
        dof: str | DofMask = "xyzrpy",
        scale_linear: float = 1.0,
        scale_angular: float = 1.0,
        deadband: float = 0.0,
    ) -> None:
        super().__init__(dof=dof, scale_linear=scale_linear, scale_angular=scale_angular, deadband=deadband)
        self.path = Path(path)
        self.name = f"replay:{self.path}"
        self.records = load_log(self.path)
        self._next = 0
        self._offset: float | None = None

    def _read_raw(self, now: float) -> Twist | None:
        if not self.records:
            return None
        if self._offset is None:
            self._offset = now - self.records[0][0]
        log_time = now - self._offset
        newest: int | None = None
        while self._next < len(self.records) and self.records[self._next][0] <= log_time + _TIME_EPS:
            newest = self._next
            self._next += 1
        if newest is None:
            return None
        command = self.records[newest][1]
        return None if command is None else command.copy()

    @property
    def finished(self) -> bool:
        return self._next >= len(self.records)
