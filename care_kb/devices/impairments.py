"""What an interface and a body add to the command a simulated person means to give.

The scripted operator (:mod:`care_kb.devices.scripted`) works out, from what it sees, the
velocity it *means* to command. A person does not get that velocity out exactly: a
brain-computer interface decodes it a few dozen times a second and holds it in between, gets
its speed wrong as well as its direction, turns it by a constant angle and now and then
decodes nothing at all; a hand with a tremor adds an oscillation. :class:`Impairments` applies
those, each off at its default (``OperatorParams``), in this order:

1. **update rate** — the intended command is worked out only every ``1 / update_rate`` s and
   held in between (piecewise constant);
2. **speed noise** — the speed scaled by ``1 + speed_noise · s``, ``s`` a unit
   Ornstein–Uhlenbeck process (correlation time ``noise_tau``), never below zero;
3. **direction bias** — the translation turned about the vertical by ``direction_bias`` rad
   (counter-clockwise seen from above): a decoder's constant misalignment;
4. **pauses** — at ``pause_rate`` per second a pause starts, and for ``pause_duration`` s the
   command is exactly zero;
5. **tremor** — ``tremor_amplitude · sin(2π · tremor_frequency · t + φ)`` (m/s) along one
   direction drawn per trial, added to the translation while the person is at work.

Its random numbers come from a generator of its own (seeded from the operator's seed), so an
operator with every impairment off draws exactly what it drew before they existed.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import numpy.typing as npt

Twist = npt.NDArray[np.float64]


class ImpairmentParams(Protocol):
    """The fields of ``OperatorParams`` this module reads."""

    update_rate: float
    speed_noise: float
    noise_tau: float
    direction_bias: float
    pause_rate: float
    pause_duration: float
    tremor_frequency: float
    tremor_amplitude: float


class Impairments:
    """The interface's and the body's additions to one person's commands (module docstring)."""

    def __init__(self, params: ImpairmentParams, seed: int, translation_mask: npt.ArrayLike) -> None:
        self.p = params
        self._rng = np.random.default_rng([seed, 0x1A7E])  # its own stream: see the module docstring
        mask = np.asarray(translation_mask, dtype=float)
        axis = self._rng.standard_normal(3) * mask
        n = float(np.linalg.norm(axis))
        self.tremor_axis = axis / n if n > 1e-12 else mask / max(float(np.linalg.norm(mask)), 1e-12)
        self.tremor_phase = float(self._rng.uniform(0.0, 2.0 * math.pi))
        self._next_update = -math.inf
        self._last_update: float | None = None
        self._speed_error = 0.0
        self._pause_until = -math.inf
        self._last_now: float | None = None
        self.pauses = 0

    def update_due(self, now: float) -> bool:
        """Whether a new command is decoded at ``now`` (always, without an update rate)."""
        if self.p.update_rate <= 0.0:
            return True
        if now + 1e-9 < self._next_update:
            return False
        period = 1.0 / self.p.update_rate
        # On the rate's own grid, not "a period after the last step": a 100 Hz loop would
        # otherwise stretch a 30 Hz period to the next whole step.
        self._next_update = now + period if self._next_update == -math.inf else \
            self._next_update + period * max(1, math.ceil((now + 1e-9 - self._next_update) / period))
        return True

    def distort(self, intended: Twist, now: float) -> Twist:
        """The decoded command for ``intended`` at an update instant: speed noise, then bias."""
        p = self.p
        first = self._last_update is None
        dt = 0.0 if self._last_update is None else max(0.0, now - self._last_update)
        self._last_update = now
        out = np.array(intended, dtype=float)
        if p.speed_noise > 0.0:
            # An exact OU update; the first draw comes from its stationary law (unit variance).
            a = 0.0 if first else math.exp(-dt / p.noise_tau)
            kick = math.sqrt(1.0 - a * a) * float(self._rng.standard_normal())
            self._speed_error = a * self._speed_error + kick
            out *= max(0.0, 1.0 + p.speed_noise * self._speed_error)
        if p.direction_bias != 0.0:
            c, s = math.cos(p.direction_bias), math.sin(p.direction_bias)
            x, y = out[0], out[1]
            out[0], out[1] = c * x - s * y, s * x + c * y
        return out

    def paused(self, now: float) -> bool:
        """Whether the command is lost at ``now`` (a pause may start on this call)."""
        p = self.p
        dt = 0.0 if self._last_now is None else max(0.0, now - self._last_now)
        self._last_now = now
        if now < self._pause_until - 1e-9:  # the clock's float steps: exactly the duration
            return True
        if p.pause_rate > 0.0 and p.pause_duration > 0.0 and \
                self._rng.random() < 1.0 - math.exp(-p.pause_rate * dt):
            self._pause_until = now + p.pause_duration
            self.pauses += 1
            return True
        return False

    def tremor(self, now: float) -> Twist:
        """The tremor's velocity at ``now`` (a twist; zero without a tremor)."""
        out = np.zeros(6)
        if self.p.tremor_amplitude > 0.0 and self.p.tremor_frequency > 0.0:
            phase = 2.0 * math.pi * self.p.tremor_frequency * now + self.tremor_phase
            out[:3] = self.tremor_axis * (self.p.tremor_amplitude * math.sin(phase))
        return out
