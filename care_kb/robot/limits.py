"""The arm's joint limits and the one rule that makes every executed joint step respect them.

Position and velocity limits are the URDF's (``<limit lower upper velocity>``, read by
Pinocchio in :func:`care_kb.robot.model.load_robot`). The URDF has no acceleration limits; the
per-joint values here are :data:`IIWA_ACCELERATION`, the LBR iiwa 14's measured average joint
accelerations (C. Larsen, *Including a Collaborative Robot in Digital Twin Manufacturing
Systems*, Chalmers 2019, table 4; the values Drake's iiwa description adopts).

:func:`limit_joint_step` turns a wanted configuration (an IK answer, or the current one for a
stop) into the configuration actually commanded, given the joint velocity of the step before:

1. **velocity**: the whole step ``q_want − q`` is scaled by one factor (its joint-space direction
   kept) so that no joint exceeds its velocity limit, nor the speed from which it can still
   brake before its position limit (``v²/(2a) + v·dt ≤ d``, ``d`` the distance left);
2. **acceleration**: the change of joint velocity from the step before is scaled by one factor
   (the direction of the change kept), so no joint's velocity changes by more than ``a·dt`` —
   a stop (``q_want = q``) is therefore a braking ramp along the previous motion, every joint
   slowing, none speeding up; the same factor is kept to the speeds from which every joint can
   still brake before its position limit (when no factor is, the step brakes);
3. a caller's extra test (the hand's speed, :class:`~care_kb.control.controller.Controller`) may
   shrink the change factor further, by bisection.

Nothing is ever clipped joint by joint; the position limits are kept by 1 (and the IK's answers
lie within them), and a last clamp that would be needed only by rounding is reported.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

IIWA_ACCELERATION: tuple[float, ...] = (8.57, 8.57, 8.74, 11.36, 12.23, 15.72, 15.72)
"""Joint acceleration limits (rad/s²) of the LBR iiwa 14, joints 1–7 (see the module docstring)."""

BISECTIONS = 8
"""Halvings of the change factor when the caller's test fails (to 2⁻⁸ of the step)."""


@dataclass(frozen=True)
class JointLimits:
    """Per-joint position (rad), velocity (rad/s) and acceleration (rad/s²) limits."""

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...]
    acceleration: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.lower)
        for name in ("upper", "velocity", "acceleration"):
            values = getattr(self, name)
            if len(values) != n:
                raise ValueError(f"JointLimits.{name}: expected {n} values, got {len(values)}")
        if not all(math.isfinite(v) and v > 0.0 for v in (*self.velocity, *self.acceleration)):
            raise ValueError("JointLimits: velocity and acceleration limits must be finite and > 0")
        if not all(lo < hi for lo, hi in zip(self.lower, self.upper, strict=True)):
            raise ValueError("JointLimits: every lower limit must be below its upper limit")

    @classmethod
    def of(cls, lower: np.ndarray, upper: np.ndarray, velocity: np.ndarray,
           acceleration: tuple[float, ...] = IIWA_ACCELERATION) -> JointLimits:
        return cls(tuple(map(float, lower)), tuple(map(float, upper)), tuple(map(float, velocity)),
                   tuple(map(float, acceleration)))


@dataclass(frozen=True)
class JointStep:
    """The commanded configuration, its joint velocity, and which limits bound (names)."""

    q: np.ndarray
    velocity: list[float]
    bound: tuple[str, ...] = ()


def limit_joint_step(q: np.ndarray, v_prev: list[float], q_want: np.ndarray, dt: float,
                     limits: JointLimits,
                     accept: Callable[[np.ndarray], bool] | None = None) -> JointStep:
    """The step towards ``q_want`` that respects ``limits`` (see the module docstring).

    ``v_prev`` is the joint velocity of the step before (rad/s); a non-finite ``q_want`` is a
    stop. ``accept(q_new)`` (optional) is the caller's test of a candidate: the change factor
    is halved until it passes, down to a pure continuation of ``v_prev`` braked at the
    acceleration limit (which is taken whatever the test says: it is the gentlest stop).
    """
    a = q.tolist()
    want = q_want.tolist()
    if not all(map(math.isfinite, want)):
        want = a
    bound: list[str] = []
    v = [(w - x) / dt for x, w in zip(a, want, strict=True)]
    # 1. velocity: one factor for the whole step (the velocity limit, and braking room)
    caps = _caps(a, dt, limits)
    # (min and max written out as the builtins compute them: these loops run every step)
    r = 1.0
    for vi, vmax, (down, up) in zip(v, limits.velocity, caps, strict=True):
        cap = up if vi > 0.0 else down
        cap = cap if cap < vmax else vmax  # min(vmax, cap)
        if abs(vi) > cap:
            if cap > 0.0:
                x = abs(vi) / cap
                r = x if x > r else r  # max(r, x)
            else:
                r = math.inf
    if r > 1.0:
        bound.append("joint_velocity")
        v = [0.0] * len(v) if math.isinf(r) else [vi / r for vi in v]
    # 2. acceleration: one factor for the whole change of velocity
    delta = [vi - pi for vi, pi in zip(v, v_prev, strict=True)]
    k = 1.0
    for d, acc in zip(delta, limits.acceleration, strict=True):
        if abs(d) > acc * dt:
            x = acc * dt / abs(d)
            k = x if x < k else k  # min(k, x)
    if k < 1.0:
        bound.append("joint_acceleration")
    # the braking room on the change factor: -down ≤ p + k·d ≤ up for every joint, an interval
    k_lo, k_hi = 0.0, k
    for pi, d, (down, up) in zip(v_prev, delta, caps, strict=True):
        if d == 0.0:
            if not -down - 1e-12 <= pi <= up + 1e-12:
                k_lo = math.inf
            continue
        e1, e2 = (-down - pi) / d, (up - pi) / d
        lo_e, hi_e = (e2 if e2 < e1 else e1), (e2 if e2 > e1 else e1)  # min, max
        k_lo = lo_e if lo_e > k_lo else k_lo  # max(k_lo, lo_e)
        k_hi = hi_e if hi_e < k_hi else k_hi  # min(k_hi, hi_e)
    if k_lo > k_hi:  # no common factor keeps every joint within braking room: brake them all
        bound.append("joint_braking")
        q_new, vel = _brake(a, v_prev, dt, limits)
        return _clamped(a, q_new, vel, dt, limits, bound)
    k = k_hi

    def candidate(kk: float) -> tuple[np.ndarray, list[float]]:
        if kk == 1.0 and r == 1.0:  # nothing binds: the wanted configuration itself, bit for bit
            return np.array(want), v
        vel = [pi + kk * d for pi, d in zip(v_prev, delta, strict=True)]
        return np.array([x + vi * dt for x, vi in zip(a, vel, strict=True)]), vel

    q_new, vel = candidate(k)
    if accept is not None and not accept(q_new):
        bound.append("hand_speed")
        hi_k, lo_k = k, 0.0
        found = False
        for _ in range(BISECTIONS):
            mid = 0.5 * (hi_k + lo_k)
            q_mid, v_mid = candidate(mid)
            if accept(q_mid):
                lo_k, q_new, vel, found = mid, q_mid, v_mid, True
            else:
                hi_k = mid
        if not found:
            q_new, vel = _brake(a, v_prev, dt, limits)
    return _clamped(a, q_new, vel, dt, limits, bound)


def _clamped(a: list[float], q_new: np.ndarray, vel: list[float], dt: float, limits: JointLimits,
             bound: list[str]) -> JointStep:
    """``q_new`` within the position limits: a clamp that only rounding (or a stop that cannot
    brake in time) needs, reported as ``joint_position``."""
    values = q_new.tolist()
    clamped = []
    for x, lo, hi in zip(values, limits.lower, limits.upper, strict=True):
        t = lo if lo > x else x  # min(max(x, lo), hi), as the builtins compute it
        clamped.append(hi if hi < t else t)
    if clamped != values:
        bound.append("joint_position")
        q_new = np.array(clamped)
        vel = [(c - x) / dt for x, c in zip(a, clamped, strict=True)]
    return JointStep(q_new, vel, tuple(dict.fromkeys(bound)))


def _caps(a: list[float], dt: float, limits: JointLimits) -> list[tuple[float, float]]:
    """Each joint's :func:`_room_speed` toward its lower and its upper limit, the same
    arithmetic inlined (this runs every control step, and the 14 calls were a third of it)."""
    dt2, sqrt = dt * dt, math.sqrt
    out = []
    for x, lo, hi, acc in zip(a, limits.lower, limits.upper, limits.acceleration, strict=True):
        down, up = x - lo, hi - x
        down = 0.0 if down < 0.0 else down  # max(room, 0.0), signed zeros and NaN alike
        up = 0.0 if up < 0.0 else up
        out.append((acc * (sqrt(dt2 + 2.0 * down / acc) - dt), acc * (sqrt(dt2 + 2.0 * up / acc) - dt)))
    return out


def _room_speed(room: float, acc: float, dt: float) -> float:
    """The largest speed toward a limit ``room`` away after which the joint can still stop
    before it, braking at ``acc`` from the next step: ``v²/(2a) + v·dt ≤ room``. (A braking
    step keeps this true at any dt: the room left exceeds the new stopping distance by a·dt²/2.)"""
    room = max(room, 0.0)
    return acc * (math.sqrt(dt * dt + 2.0 * room / acc) - dt)


def _brake(a: list[float], v_prev: list[float], dt: float,
           limits: JointLimits) -> tuple[np.ndarray, list[float]]:
    """The previous joint velocity scaled down by the most the acceleration limits allow — one
    factor for all, so the motion keeps its direction as it slows; the one exception, a joint
    that would keep too little room to stop before its limit, brakes at its own full rate."""
    k = 1.0
    for pi, acc in zip(v_prev, limits.acceleration, strict=True):
        if abs(pi) > acc * dt:
            k = min(k, acc * dt / abs(pi))
    vel = []
    for x, pi, acc, lo, hi in zip(a, v_prev, limits.acceleration, limits.lower, limits.upper, strict=True):
        vi = pi * (1.0 - k)
        room = _room_speed(hi - x, acc, dt) if vi > 0.0 else _room_speed(x - lo, acc, dt)
        if abs(vi) > room:
            vi = math.copysign(max(abs(pi) - acc * dt, 0.0), pi)
        vel.append(vi)
    return np.array([x + vi * dt for x, vi in zip(a, vel, strict=True)]), vel


def brake_step(q: np.ndarray, v_prev: list[float], dt: float, limits: JointLimits) -> JointStep:
    """A stop: the previous motion braked at the acceleration limits (every joint slowing)."""
    a = q.tolist()
    q_new, vel = _brake(a, v_prev, dt, limits)
    return _clamped(a, q_new, vel, dt, limits, ["brake"])
