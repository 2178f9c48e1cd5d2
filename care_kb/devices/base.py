"""The one interface every input device implements, the DoF mask and the operator's observation.

A device turns whatever the person (or a simulated person) does into a **twist**: a 6-D
velocity command ``[vx, vy, vz, wx, wy, wz]`` in the world frame, in m/s and rad/s. The control
loop calls ``device.read(now)`` once per step; ``None`` means "no new command since the last
read" (the safety filter then holds the last command until its deadman timeout, see
``care_kb.control.safety``). Every device's output goes through the same post-processing, in
this order: per-axis deadband (raw device units) → scaling → DoF mask. A device with a grasp
button also gives a **grip** command (``device.grip(now)``: close, open, or None for none),
which direct control — the baseline without shared autonomy — needs to grasp and let go.
"""

from __future__ import annotations

import math
import re
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import TracebackType

import numpy as np
import numpy.typing as npt

from care_kb.errors import UserError

Twist = npt.NDArray[np.float64]
"""A world-frame velocity command ``[vx, vy, vz, wx, wy, wz]`` (m/s, rad/s), shape ``(6,)``."""

AXIS_NAMES: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw")
"""The six axes of a twist, in order."""

_TOKENS = {
    "x": 0, "vx": 0, "y": 1, "vy": 1, "z": 2, "vz": 2,
    "roll": 3, "rx": 3, "wx": 3, "pitch": 4, "ry": 4, "wy": 4, "yaw": 5, "rz": 5, "wz": 5,
}  # fmt: skip
_COMPACT = re.compile(r"^(x?)(y?)(z?)(r?)(p?)(y?)$")


def view_rotation(view_yaw: float = 0.0) -> npt.NDArray[np.float64]:
    """The 6×6 map from a hand-held device's frame to a world-frame twist.

    Device frame, as the operator sees it: ``x`` to the **right**, ``y`` **away** from them,
    ``z`` **up**, rotations right-handed about those. The operator looks along the world
    direction of yaw ``view_yaw`` (rad; 0 = looking along world +x, so away → +x, right → −y,
    up → +z). Linear and angular parts turn with the same 3×3 rotation.
    """
    c, s = math.cos(view_yaw), math.sin(view_yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    base = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    R = Rz @ base
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    return out


def zero_twist() -> Twist:
    """A fresh zero twist."""
    return np.zeros(6)


def as_twist(values: npt.ArrayLike, name: str = "command") -> Twist:
    """``values`` as a float ``(6,)`` array; ``ValueError`` naming ``name`` otherwise.

    Non-finite values are kept (the safety filter rejects them, with an event).
    """
    a = np.asarray(values, dtype=float).reshape(-1)
    if a.shape != (6,):
        raise ValueError(f"{name}: expected 6 numbers [vx, vy, vz, wx, wy, wz], got shape {a.shape}")
    return a


@dataclass(frozen=True)
class DofMask:
    """Which of the six twist axes a device may command; the others are forced to zero.

    Spellings (``DofMask.parse``):

    * compact: translations ``x y z`` then rotations ``r p y``, each optional but in that
      order — ``"xyz"`` (the default: rotations off, as in the thesis experiments, 5.3),
      ``"xyzrpy"`` (all six), ``"xy"``, ``"z"``, ``"rpy"``, ``"xyzy"`` (translations + yaw).
      A ``y`` that follows ``z``, ``r`` or ``p`` is yaw; otherwise it is the y translation.
    * comma-separated names: ``"x,y,z,yaw"``; names are ``x y z roll pitch yaw`` (also
      ``vx vy vz wx wy wz`` and ``rx ry rz``).
    """

    axes: tuple[bool, bool, bool, bool, bool, bool] = (True, True, True, False, False, False)

    @classmethod
    def parse(cls, spec: str | DofMask) -> DofMask:
        """A mask from its spelling; ``UserError`` naming the bad spelling otherwise."""
        if isinstance(spec, DofMask):
            return spec
        text = str(spec).strip().lower()
        on = [False] * 6
        if "," in text or (text in _TOKENS and len(text) > 1):
            for token in (t.strip() for t in text.split(",")):
                if token not in _TOKENS:
                    raise UserError(
                        f"DoF mask {spec!r}: unknown axis {token!r}; expected names among "
                        "x, y, z, roll, pitch, yaw (or a compact string such as 'xyz' or 'xyzrpy')"
                    )
                on[_TOKENS[token]] = True
        else:
            m = _COMPACT.match(text)
            if m is None or not text:
                raise UserError(
                    f"DoF mask {spec!r}: expected translations 'x','y','z' then rotations 'r','p','y' "
                    "in that order (e.g. 'xyz', 'xyzrpy', 'xy', 'rpy') or names such as 'x,y,z,yaw'"
                )
            on = [bool(g) for g in m.groups()]
        if not any(on):
            raise UserError(f"DoF mask {spec!r}: enables no axis; expected at least one of x y z r p y")
        return cls(tuple(on))  # type: ignore[arg-type]

    @property
    def vector(self) -> Twist:
        """The mask as a 0/1 float ``(6,)`` array."""
        return np.array(self.axes, dtype=float)

    @property
    def translation_only(self) -> bool:
        """True when no rotation axis is enabled."""
        return not any(self.axes[3:])

    def apply(self, twist: npt.ArrayLike) -> Twist:
        """``twist`` with the disabled axes set to zero (a new array)."""
        out = as_twist(twist).copy()
        for i, enabled in enumerate(self.axes):
            if not enabled:
                out[i] = 0.0
        return out

    def __str__(self) -> str:
        compact = "".join(c for c, on in zip("xyzrpy", self.axes, strict=True) if on)
        return compact

    def names(self) -> list[str]:
        """The enabled axes by name, e.g. ``['x', 'y', 'z']``."""
        return [n for n, on in zip(AXIS_NAMES, self.axes, strict=True) if on]


@dataclass(frozen=True)
class Observation:
    """What a person watching the scene perceives: poses only, never controller internals.

    ``ee_position`` is the hand's position (world, metres); ``ee_pose`` its 4×4 pose when the
    orientation is visible too; ``objects`` maps instance names to 4×4 world poses; ``facts``
    holds things a person can see at a glance (e.g. ``{"holding": "bottle"}``) — it is for
    perceivable facts only, not for the inferred activity or phase.
    """

    ee_position: npt.NDArray[np.float64]
    objects: Mapping[str, npt.NDArray[np.float64]] = field(default_factory=dict)
    ee_pose: npt.NDArray[np.float64] | None = None
    facts: Mapping[str, object] = field(default_factory=dict)

    def position_of(self, name: str) -> npt.NDArray[np.float64]:
        """The position of object ``name``; ``KeyError`` naming the visible objects otherwise."""
        try:
            return np.asarray(self.objects[name], dtype=float)[:3, 3]
        except KeyError:
            raise KeyError(f"object {name!r} is not visible; visible: {sorted(self.objects)}") from None


class InputDevice(ABC):
    """Base class of every input device (keyboard, SpaceMouse, LSL, scripted, replay).

    Subclasses implement ``_read_raw(now)``; ``read(now)`` applies the common post-processing:
    per-axis ``deadband`` on the raw values (|value| ≤ deadband → 0, larger values shifted
    towards zero by the deadband so the output stays continuous), then ``scale_linear`` on
    the translations and ``scale_angular`` on the rotations, then the DoF mask. Devices are
    context managers; ``close()`` is idempotent.
    """

    name: str = "device"
    observes: bool = True
    """Whether the loop hands it an observation each step (a simulated person needs one)."""

    def __init__(
        self,
        *,
        dof: str | DofMask = "xyz",
        scale_linear: float = 1.0,
        scale_angular: float = 1.0,
        deadband: float = 0.0,
    ) -> None:
        if deadband < 0.0 or not np.isfinite(deadband):
            raise UserError(f"deadband: expected a finite value >= 0, got {deadband}")
        for label, value in (("scale_linear", scale_linear), ("scale_angular", scale_angular)):
            if not np.isfinite(value):
                raise UserError(f"{label}: expected a finite number, got {value}")
        self.dof = DofMask.parse(dof)
        self.scale_linear = float(scale_linear)
        self.scale_angular = float(scale_angular)
        self.deadband = float(deadband)
        self._gain = np.array([self.scale_linear] * 3 + [self.scale_angular] * 3) * self.dof.vector
        self.closed = False

    @abstractmethod
    def _read_raw(self, now: float) -> npt.ArrayLike | None:
        """The device's raw 6-vector at time ``now`` (seconds), or None if nothing new."""

    def read(self, now: float) -> Twist | None:
        """The new world-frame command at time ``now`` (seconds), or None if there is none."""
        raw = self._read_raw(now)
        if raw is None:
            return None
        u = as_twist(raw, f"{self.name} command")
        if self.deadband > 0.0:
            u = np.sign(u) * np.maximum(np.abs(u) - self.deadband, 0.0)
        return self._scale_and_mask(u)

    def _scale_and_mask(self, u: Twist) -> Twist:
        """Scaling and the DoF mask. NaN/inf stay visible to the safety filter on enabled
        axes; disabled axes become exactly 0 (not NaN), so a fault on an unused axis never
        blocks the person."""
        with np.errstate(invalid="ignore"):
            out: Twist = np.where(self._gain != 0.0, u * self._gain, 0.0)
        return out

    def grip(self, now: float) -> bool | None:
        """The hand command at time ``now``: True to close it on what is at hand, False to open
        it, None for no grip channel (shared autonomy grasps and releases by itself; direct
        control, the baseline, acts on this). Read once per step, after :meth:`read`."""
        return None

    def observe(self, observation: Observation, now: float) -> None:  # noqa: B027 - optional hook
        """Show the device what a person would see at time ``now``. Only simulated operators
        use it; the control loop may call it on every device every step."""

    @property
    def finished(self) -> bool:
        """True when the device has nothing more to give (a replay at its end, a scripted
        operator past its last sub-goal, a keyboard user who pressed quit)."""
        return False

    @property
    def stopped_by_user(self) -> bool:
        """True when ``finished`` because the person asked to stop (the keyboard's ``q``)."""
        return False

    def close(self) -> None:
        """Release the device (restore the terminal, close the HID handle or LSL inlet)."""
        self.closed = True

    def __enter__(self) -> InputDevice:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} dof={self.dof}>"
