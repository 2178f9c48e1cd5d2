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
(``care_kb.robot``); ``clamp_joint_step`` bounds per-step joint motion, and ``hold(now,
reason)`` records a stop the caller made (e.g. the IK failed and the joints were kept).

Where the command is a *frame* (after the activity constraints, docs/architecture.md's hot path),
``limit_frame_speed(e, e'', dt, limits)`` scales the whole motion ``e → e''`` by one factor
*along its screw* (:func:`screw_fraction`), so a turn about the bottle's frame or the wiper's
edge stays a turn about that point, slower, when a speed limit binds — limiting translation
and rotation each on its own would turn it into a turn about the hand. ``frame_twist(e, e'',
dt)`` is the twist of that motion as ``care_kb.geometry.apply_twist`` reads it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from care_kb.geometry import rotation_angle, rotation_vector

Array = npt.NDArray[np.float64]


# ---------------------------------------------------------------------------------------------
# Events
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SafetyEvent:
    """Something the safety layer did; ``to_dict()`` is JSON-serialisable (str, float, lists)."""

    kind: str
    t: float

    def to_dict(self) -> dict[str, Any]:
        """The event as a plain dict (tuples become lists)."""
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


@dataclass(frozen=True)
class RejectedCommand(SafetyEvent):
    """A command that was not 6 finite numbers, or was oversized; the filter holds."""

    kind: str = field(default="rejected_command", init=False)
    reason: str = ""


@dataclass(frozen=True)
class DeadmanHold(SafetyEvent):
    """No command for longer than the deadman timeout; the filter holds."""

    kind: str = field(default="deadman_hold", init=False)
    silent_for: float = 0.0
    timeout: float = 0.0


@dataclass(frozen=True)
class DeadmanReleased(SafetyEvent):
    """A valid command arrived after a deadman hold."""

    kind: str = field(default="deadman_released", init=False)


@dataclass(frozen=True)
class Held(SafetyEvent):
    """The caller stopped the arm (e.g. the IK failed: the joints were not moved)."""

    kind: str = field(default="hold", init=False)
    reason: str = ""


@dataclass(frozen=True)
class VelocityLimited(SafetyEvent):
    """A command's linear or angular speed was scaled down to the limit."""

    kind: str = field(default="velocity_limited", init=False)
    part: str = "linear"
    requested: float = 0.0
    limit: float = 0.0


@dataclass(frozen=True)
class AccelerationLimited(SafetyEvent):
    """A change of command was scaled down to the acceleration limit (changes in m/s or rad/s
    within one step: ``allowed_change = max_acceleration · dt``)."""

    kind: str = field(default="acceleration_limited", init=False)
    part: str = "linear"
    requested_change: float = 0.0
    allowed_change: float = 0.0


@dataclass(frozen=True)
class MotionLimited(SafetyEvent):
    """An executed step was slowed by a limit: ``limit`` is ``frame_speed`` (the constraint
    frame's screw scaled to the hand's speed limits), ``joint_velocity``,
    ``joint_acceleration``, ``joint_braking`` (the step braked to keep a joint's stopping
    distance short of its limit), ``hand_speed`` (the joint step shrunk until the executed hand
    motion is within its speed limits) or ``joint_position`` (a clamp onto a position limit)."""

    kind: str = field(default="motion_limited", init=False)
    limit: str = ""


@dataclass(frozen=True)
class WorkspaceClamped(SafetyEvent):
    """A commanded frame outside the workspace box was moved back onto its boundary."""

    kind: str = field(default="workspace_clamped", init=False)
    requested: tuple[float, float, float] = (0.0, 0.0, 0.0)
    clamped: tuple[float, float, float] = (0.0, 0.0, 0.0)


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
        for kind in kinds:
            self._edge(kind, kind in bound, lambda kind=kind: MotionLimited(t=now, limit=kind),  # type: ignore[misc]
                       events)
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


def frame_twist(T_from: npt.ArrayLike, T_to: npt.ArrayLike, dt: float) -> Array:
    """The world-frame twist that takes pose ``T_from`` to ``T_to`` in ``dt`` seconds.

    The inverse of ``care_kb.geometry.apply_twist``: ``v = Δp / dt`` and ``ω = θ·k / dt`` for
    the rotation ``R_to · R_fromᵀ = Rot(k, θ)``, θ in [0, π]. ``ValueError`` for ``dt <= 0``;
    non-finite poses give a non-finite twist (which the filter rejects).
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt: expected a finite number > 0, got {dt!r}")
    A = np.asarray(T_from, dtype=float)
    B = np.asarray(T_to, dtype=float)
    if A.shape != (4, 4) or B.shape != (4, 4):
        raise ValueError(f"frame_twist: expected two 4x4 poses, got shapes {A.shape} and {B.shape}")
    (ax, ay, az), (bx, by, bz) = A[:3, 3].tolist(), B[:3, 3].tolist()  # floats: numpy's arithmetic
    v = [(bx - ax) / dt, (by - ay) / dt, (bz - az) / dt]
    if not (np.isfinite(A).all() and np.isfinite(B).all()):
        return np.array([*v, math.nan, math.nan, math.nan])
    wx, wy, wz = rotation_vector(B[:3, :3] @ A[:3, :3].T).tolist()
    return np.array([*v, wx / dt, wy / dt, wz / dt])


def clamp_joint_step(q_now: npt.ArrayLike, q_target: npt.ArrayLike, max_step: float | npt.ArrayLike) -> Array:
    """``q_target`` moved towards ``q_now`` so no joint moves more than ``max_step`` (rad).

    The whole step is scaled by one factor, so the joint-space direction is kept.
    ``max_step`` is a scalar or one value per joint (each ``> 0``). A non-finite target
    returns ``q_now`` (hold). ``ValueError`` on mismatched shapes or a bad ``max_step``.
    (Plain floats for the seven joints: the same operations, a tenth of numpy's call cost.)
    """
    q0 = np.asarray(q_now, dtype=float).reshape(-1)
    q1 = np.asarray(q_target, dtype=float).reshape(-1)
    if q0.shape != q1.shape:
        raise ValueError(f"q_target: expected shape {q0.shape} like q_now, got {q1.shape}")
    if np.ndim(max_step) == 0:
        m = [float(max_step)] * q0.size  # type: ignore[arg-type]
    else:
        m = np.broadcast_to(np.asarray(max_step, dtype=float), q0.shape).tolist()
    if not all(math.isfinite(x) and x > 0.0 for x in m):
        raise ValueError(f"max_step: expected finite values > 0, got {max_step!r}")
    a, b = q0.tolist(), q1.tolist()
    if not all(map(math.isfinite, a)):
        raise ValueError("q_now: expected finite joint values")
    if not all(map(math.isfinite, b)):
        return q0.copy()
    step = [y - x for x, y in zip(a, b, strict=True)]
    ratio = max((abs(d) / k for d, k in zip(step, m, strict=True)), default=0.0)
    if ratio <= 1.0:
        return q1.copy()
    return np.array([x + d / ratio for x, d in zip(a, step, strict=True)])


def screw_fraction(T_from: Array, T_to: Array, s: float) -> Array:
    """The pose a fraction ``s`` of the way from ``T_from`` to ``T_to`` along the screw motion
    between them: the rotation ``Rot(k, s·θ)`` about the same axis line, through the same point,
    and ``s`` of the translation along it. ``s = 1`` gives ``T_to`` (up to rounding).

    With ``Δ = T_to ⊖ T_from`` written about the hand's point (``R = R_to·R_fromᵀ``, ``t = p_to −
    p_from``), the axis passes through ``c`` (relative to the hand) with ``(I − R)·c = t⊥``:
    ``c = ½·t⊥ + ½·cot(θ/2)·(k × t⊥)``; then ``t_s = (I − R_s)·c + s·t∥``.
    """
    R = T_to[:3, :3] @ T_from[:3, :3].T
    t = T_to[:3, 3] - T_from[:3, 3]
    w = rotation_vector(R)
    theta = float(np.linalg.norm(w))
    out = np.array(T_from, dtype=float)
    if theta < 1e-9:
        out[:3, 3] = T_from[:3, 3] + s * t
        out[:3, :3] = T_to[:3, :3] if s == 1.0 else T_from[:3, :3]
        return out
    k = w / theta
    t_par = float(t @ k) * k
    t_perp = t - t_par
    c = 0.5 * t_perp + 0.5 / math.tan(0.5 * theta) * np.cross(k, t_perp)
    Rs = _rotation(k, s * theta)
    out[:3, :3] = Rs @ T_from[:3, :3]
    out[:3, 3] = T_from[:3, 3] + (c - Rs @ c) + s * t_par
    return out


def _rotation(k: Array, angle: float) -> Array:
    x, y, z = k.tolist()
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def step_speeds(T_from: Array, T_to: Array, dt: float) -> tuple[float, float]:
    """The hand's linear (m/s, its origin's chord) and angular (rad/s) speed over one step.
    (Plain floats: this runs several times a step, and numpy's per-call cost was most of it.)"""
    (ax, ay, az), (bx, by, bz) = T_from[:3, 3].tolist(), T_to[:3, 3].tolist()
    dx, dy, dz = bx - ax, by - ay, bz - az
    return math.sqrt(dx * dx + dy * dy + dz * dz) / dt, rotation_angle(T_from, T_to) / dt


def limit_frame_speed(T_from: Array, T_to: Array, dt: float,
                      limits: SafetyLimits) -> tuple[Array, float]:
    """``T_to`` moved back along the screw from ``T_from`` (:func:`screw_fraction`) until the
    hand's linear and angular speeds are within ``limits``; the frame and the fraction kept.

    The chord of a fraction of an arc is more than that fraction of the chord, so the first
    estimate is refined (a few iterations, then a last shrink that makes it exact)."""
    v, w = step_speeds(T_from, T_to, dt)
    vmax, wmax = limits.max_linear_velocity, limits.max_angular_velocity
    if v <= vmax and w <= wmax:
        return T_to, 1.0
    s = min(1.0, vmax / v if v > 0 else 1.0, wmax / w if w > 0 else 1.0)
    frame = screw_fraction(T_from, T_to, s)
    for _ in range(8):
        v, w = step_speeds(T_from, frame, dt)
        ratio = max(v / vmax, w / wmax)
        if ratio <= 1.0:
            break
        s /= ratio * (1.0 + 1e-9)
        frame = screw_fraction(T_from, T_to, s)
    else:  # pragma: no cover - the iteration converges in two or three rounds
        s, frame = 0.0, np.array(T_from, dtype=float)
    return frame, s
