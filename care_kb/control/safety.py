"""The safety layer between the command (after the shared-autonomy constraints) and the IK.

Pure numpy. ``SafetyFilter.filter(twist, dt, now)`` turns whatever arrives — a twist, ``None``
("no new command"), NaN, inf, a huge or jittery value — into a twist that respects the
velocity and acceleration limits of ``SafetyLimits``:

1. **Reject**: a command that is not 6 finite numbers, or whose linear (m/s) or angular
   (rad/s) part has a norm above ``max_command_norm``, is rejected (event
   ``rejected_command``) and the target becomes the zero twist (hold) until a valid command
   arrives. A rejected command does not count as a command for the deadman.
2. **Deadman**: ``None`` means no new command; the last accepted command is held (zero-order
   hold, so a 20 Hz decoder can drive a 1 kHz loop) until ``deadman_timeout`` seconds have
   passed since it arrived, then the target becomes zero (event ``deadman_hold``) until the
   next valid command (event ``deadman_released``). Before the first command the filter
   holds, without an event.
3. **Velocity limit**: the target's linear and angular parts are scaled down (direction kept)
   to ``max_linear_velocity`` / ``max_angular_velocity`` (event ``velocity_limited``).
4. **Acceleration limit**: the change from the previous output is scaled down (direction of
   the change kept) to ``max_*_acceleration · dt`` (event ``acceleration_limited``).

A hold is therefore a *controlled* stop: the output ramps to zero at the acceleration limit
(from full speed it takes ``max_linear_velocity / max_linear_acceleration`` seconds — 0.1 s
and 1 cm with the defaults), so the guarantees "never over the velocity limit, never over the
acceleration limit" hold for every input stream; from rest a rejected command produces no
motion at all. Both limited parts are inside their balls, so step 4 never breaks step 3.

Limiting events (``velocity_limited``, ``acceleration_limited``, ``workspace_clamped``) are
reported on the step their condition begins, not on every step it persists; ``rejected_command``
is reported for every rejected command. ``clamp_to_workspace(frame)`` keeps a commanded
end-effector frame inside the workspace box; joint limits and singularity damping are the IK's
(``care_kb.robot``), and ``hold(now,
reason)`` records a stop the caller made (e.g. the IK failed and the joints were kept).

Where the command is a *frame* (after the activity constraints), its speed is limited along
its screw: :mod:`care_kb.control.frame_motion`. The events are :mod:`care_kb.control.safety_events`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from care_kb.control.safety_events import (
    AccelerationLimited,
    DeadmanHold,
    DeadmanReleased,
    Held,
    MotionLimited,
    RejectedCommand,
    SafetyEvent,
    VelocityLimited,
    WorkspaceClamped,
)

Array = npt.NDArray[np.float64]


# ---------------------------------------------------------------------------------------------
# Limits
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SafetyLimits:
    """The limits of the safety layer (SI units, world frame).

    ``workspace`` is an axis-aligned box ``((xmin, ymin, zmin), (xmax, ymax, zmax))`` in the
    world frame, or None for no box (the Session sets it for its scene and robot).
    ``max_command_norm`` bounds what is *accepted*: a linear part above it (m/s) or an angular
    part above it (rad/s) is treated as a device fault and rejected, while a command between
    the velocity limit and this bound is scaled down to the limit.
    """

    max_linear_velocity: float = 0.20
    max_angular_velocity: float = 1.0
    max_linear_acceleration: float = 2.0
    max_angular_acceleration: float = 5.0
    workspace: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    deadman_timeout: float = 0.5
    max_command_norm: float = 10.0

    def __post_init__(self) -> None:
        for name in (
            "max_linear_velocity",
            "max_angular_velocity",
            "max_linear_acceleration",
            "max_angular_acceleration",
            "deadman_timeout",
            "max_command_norm",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"SafetyLimits.{name}: expected a finite number > 0, got {value!r}")
        if self.workspace is not None:
            lo, hi = (np.asarray(b, dtype=float) for b in self.workspace)
            if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(lo) & np.isfinite(hi)):
                raise ValueError(
                    f"SafetyLimits.workspace: expected ((xmin, ymin, zmin), (xmax, ymax, zmax)), "
                    f"got {self.workspace!r}"
                )
            if np.any(lo > hi):
                raise ValueError(f"SafetyLimits.workspace: min above max in {self.workspace!r}")


def _scaled(v: list[float], limit: float) -> tuple[list[float], float]:
    """``v`` (three floats) scaled down to norm ``limit`` if longer (direction kept), and its
    original norm. Plain floats: on 3-vectors numpy's per-call cost is most of the work, and
    these are the same IEEE operations (``sqrt(x² + y² + z²)`` is what ``norm`` computes)."""
    x, y, z = v
    n = math.sqrt(x * x + y * y + z * z)
    if n > limit:
        k = limit / n
        return [x * k, y * k, z * k], n
    return v, n


class SafetyFilter:
    """The stateful per-step filter (one per control loop). See the module docstring."""

    def __init__(self, limits: SafetyLimits | None = None) -> None:
        self.limits = limits or SafetyLimits()
        self.reset()

    def reset(self) -> None:
        """Back to rest: zero output, no command yet (holding)."""
        self._out = [0.0] * 6
        self._target = [0.0] * 6
        self._last_command_time: float | None = None
        self._holding = True
        self._deadman = False
        self._active: set[str] = set()

    @property
    def output(self) -> Array:
        """The last output twist (a copy)."""
        return np.array(self._out)

    @property
    def idle(self) -> bool:
        """True while the command being followed is the zero twist: a zero command, a
        rejection, the deadman, or no command yet (the output may still be ramping down)."""
        return self._holding or not any(self._target)

    @property
    def holding(self) -> bool:
        """True while the target is the zero twist because of a rejection, the deadman, or no
        command yet."""
        return self._holding

    def report_limits(self, now: float, bound: tuple[str, ...],
                      kinds: tuple[str, ...]) -> list[SafetyEvent]:
        """A :class:`MotionLimited` event for each of ``kinds`` that binds now (in ``bound``)
        and did not on the step before: the controller's joint and frame limits."""
        events: list[SafetyEvent] = []
        active = self._active
        for kind in kinds:  # :meth:`_edge`, written out: this runs twice every control step
            if kind in bound:
                if kind not in active:
                    active.add(kind)
                    events.append(MotionLimited(t=now, limit=kind))
            else:
                active.discard(kind)
        return events

    def _edge(self, key: str, active: bool, event: Callable[[], SafetyEvent],
              events: list[SafetyEvent]) -> None:
        """Report ``event()`` when condition ``key`` becomes active; forget it when it ends
        (the event is built only when reported)."""
        if active:
            if key not in self._active:
                self._active.add(key)
                events.append(event())
        else:
            self._active.discard(key)

    def _check(self, twist: npt.ArrayLike) -> tuple[list[float] | None, str]:
        if isinstance(twist, str | bytes | dict):
            return None, f"not numeric (a {type(twist).__name__})"
        try:
            raw = np.asarray(twist)
            if raw.dtype == np.bool_:
                return None, "not numeric (booleans)"
            u = raw.astype(float)
        except (TypeError, ValueError) as exc:
            return None, f"not numeric ({exc})"
        if u.shape != (6,):
            return None, f"expected 6 numbers [vx, vy, vz, wx, wy, wz], got shape {u.shape}"
        values: list[float] = u.tolist()
        if not all(map(math.isfinite, values)):
            bad = [i for i in range(6) if not math.isfinite(values[i])]
            return None, f"non-finite value on axes {bad}"
        lim = self.limits.max_command_norm
        vx, vy, vz, wx, wy, wz = values  # 1e300 squared is inf: oversized, rejected below
        nv, nw = math.sqrt(vx * vx + vy * vy + vz * vz), math.sqrt(wx * wx + wy * wy + wz * wz)
        if nv > lim:
            return None, f"linear norm {nv:.6g} m/s above the accepted maximum {lim:g}"
        if nw > lim:
            return None, f"angular norm {nw:.6g} rad/s above the accepted maximum {lim:g}"
        return values, ""

    def filter(self, twist: npt.ArrayLike | None, dt: float, now: float) -> tuple[Array, list[SafetyEvent]]:
        """The safe twist for a step of ``dt`` seconds at time ``now``, and what happened.

        ``twist`` is the new command, or None when there is none. ``dt`` must be finite and
        ``>= 0`` (``ValueError`` otherwise); with ``dt == 0`` the output cannot change.
        """
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt: expected a finite number >= 0, got {dt!r}")
        lim = self.limits
        events: list[SafetyEvent] = []

        if twist is not None:
            u, reason = self._check(twist)
            if u is None:
                events.append(RejectedCommand(t=now, reason=reason))
                self._target = [0.0] * 6
                self._holding = True
            else:
                if self._deadman:
                    events.append(DeadmanReleased(t=now))
                    self._deadman = False
                self._last_command_time = now
                self._holding = False
                v, nv = _scaled(u[:3], lim.max_linear_velocity)
                w, nw = _scaled(u[3:], lim.max_angular_velocity)
                self._edge(
                    "vel_lin", nv > lim.max_linear_velocity,
                    lambda: VelocityLimited(t=now, part="linear", requested=nv,
                                            limit=lim.max_linear_velocity),
                    events,
                )  # fmt: skip
                self._edge(
                    "vel_ang", nw > lim.max_angular_velocity,
                    lambda: VelocityLimited(t=now, part="angular", requested=nw,
                                            limit=lim.max_angular_velocity),
                    events,
                )  # fmt: skip
                self._target = v + w
        elif self._last_command_time is not None and not self._holding:
            silent = now - self._last_command_time
            if silent > lim.deadman_timeout:
                self._target = [0.0] * 6
                self._holding = True
                self._deadman = True
                events.append(DeadmanHold(t=now, silent_for=silent, timeout=lim.deadman_timeout))

        o = self._out
        delta = [a - b for a, b in zip(self._target, o, strict=True)]
        dv, ndv = _scaled(delta[:3], lim.max_linear_acceleration * dt)
        dw, ndw = _scaled(delta[3:], lim.max_angular_acceleration * dt)
        for key, part, n, allowed in (
            ("acc_lin", "linear", ndv, lim.max_linear_acceleration * dt),
            ("acc_ang", "angular", ndw, lim.max_angular_acceleration * dt),
        ):
            self._edge(
                key, n > allowed,
                lambda part=part, n=n, allowed=allowed: AccelerationLimited(  # type: ignore[misc]
                    t=now, part=part, requested_change=n, allowed_change=allowed),
                events,
            )  # fmt: skip
        # Rounding can leave a norm a few ulps over a limit; scale back so the guarantee is exact.
        v, _ = _scaled([o[0] + dv[0], o[1] + dv[1], o[2] + dv[2]], lim.max_linear_velocity)
        w, _ = _scaled([o[3] + dw[0], o[4] + dw[1], o[5] + dw[2]], lim.max_angular_velocity)
        self._out = v + w
        return np.array(self._out), events

    def hold(self, now: float, reason: str) -> SafetyEvent:
        """Record that the arm was stopped by the caller (``reason``, e.g. ``"ik_failure"``):
        the output becomes zero at once (the arm did not move, so the next command ramps up
        from rest) and the filter holds until the next valid command. Returns the event."""
        self._out = [0.0] * 6
        self._target = [0.0] * 6
        self._holding = True
        return Held(t=now, reason=reason)

    def clamp_to_workspace(self, frame: npt.ArrayLike, now: float = 0.0) -> tuple[Array, list[SafetyEvent]]:
        """``frame`` (4×4, world) with its position clamped into the workspace box.

        The rotation is kept. Without a box the frame is returned unchanged (a copy).
        ``ValueError`` for a frame that is not a finite 4×4 matrix.
        """
        T = np.array(frame, dtype=float)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise ValueError(f"frame: expected a finite 4x4 homogeneous matrix, got shape {T.shape}")
        events: list[SafetyEvent] = []
        if self.limits.workspace is None:
            return T, events
        p = T[:3, 3].tolist()
        q = [_clip(x, float(a), float(b)) for x, a, b in zip(p, *self.limits.workspace, strict=True)]
        outside = q != p
        self._edge(
            "workspace", outside,
            lambda: WorkspaceClamped(t=now, requested=(p[0], p[1], p[2]), clamped=(q[0], q[1], q[2])),
            events,
        )  # fmt: skip
        T[:3, 3] = q
        return T, events


def _clip(x: float, lo: float, hi: float) -> float:
    """``np.clip`` of one float between array bounds (ties and signed zeros as numpy has them)."""
    t = x if x > lo else lo
    return t if t < hi else hi
