"""What the safety layer reports: one event class per kind, each a plain record with
``to_dict()`` for step reports and logs (``kind`` names it)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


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
