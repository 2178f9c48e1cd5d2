"""A 3Dconnexion SpaceMouse through ``pyspacemouse`` (optional extra: ``care-kb[spacemouse]``).

Axis mapping and signs. The device is opened with pyspacemouse's ``HID_Z_UP`` convention
(right-handed, seen from the user): ``x`` cap pushed **right**, ``y`` pushed **away** from
you, ``z`` pulled **up**; ``roll``/``pitch``/``yaw`` right-handed about those axes (yaw
positive = counter-clockwise seen from above). Values are in [-1, 1] (pyspacemouse's scale).
With an older pyspacemouse that only has its legacy convention, the translations are the
same and the rotations are converted (``HID_Z_UP`` roll = −legacy pitch, pitch = legacy roll,
yaw = −legacy yaw).

Device → world: the operator looks at the scene along the world direction of yaw
``view_yaw`` (radians, default 0: looking along world +x). Pushing the cap *away* moves the
hand along that direction, *right* moves it to the viewer's right (world −y for
``view_yaw = 0``), *up* is world +z; rotations turn with the same matrix. Scaling: full
deflection = ``scale_linear`` m/s (default 0.15) and ``scale_angular`` rad/s (default 0.6);
``deadband`` (default 0.05, in [-1, 1] units) ignores the cap's rest noise. With the default
DoF mask (``xyz``) the rotations are off, as in the thesis experiments (5.3).

Buttons: the latest button states are kept in ``buttons`` (a list of 0/1) for the caller.
"""

from __future__ import annotations

import contextlib
import warnings
from typing import Any

import numpy as np

from care_kb.errors import UserError

from .base import DofMask, InputDevice, Twist, as_twist, view_rotation

_HINT = "connect one or use --input keyboard|scripted"


def _open_device(pyspacemouse: Any) -> tuple[Any, bool]:
    """Open the first SpaceMouse; (device, uses_z_up_convention)."""
    convention = getattr(pyspacemouse, "AxisConvention", None)
    if convention is not None and hasattr(convention, "HID_Z_UP"):
        try:
            return pyspacemouse.open(axis_convention=convention.HID_Z_UP), True
        except TypeError:  # an open() without the keyword
            pass
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return pyspacemouse.open(), False


class SpaceMouseDevice(InputDevice):
    """A SpaceMouse as an input device (see the module docstring for axes and signs)."""

    name = "spacemouse"

    def __init__(
        self,
        *,
        view_yaw: float = 0.0,
        dof: str | DofMask = "xyz",
        scale_linear: float = 0.15,
        scale_angular: float = 0.6,
        deadband: float = 0.05,
    ) -> None:
        super().__init__(dof=dof, scale_linear=scale_linear, scale_angular=scale_angular, deadband=deadband)
        try:
            import pyspacemouse
        except Exception as exc:  # ImportError, or OSError/AttributeError from a missing hidapi
            raise UserError(
                f"no SpaceMouse found: pyspacemouse is not usable ({exc}; "
                f"pip install 'care-kb[spacemouse]'); {_HINT}"
            ) from exc
        try:
            device, z_up = _open_device(pyspacemouse)
        except Exception as exc:  # RuntimeError("No connected or supported devices found."), HID errors
            raise UserError(f"no SpaceMouse found: {str(exc).rstrip('.')}; {_HINT}") from exc
        if device is None:  # pyspacemouse < 1.1 returns None when nothing is connected
            raise UserError(f"no SpaceMouse found: pyspacemouse.open() returned nothing; {_HINT}")
        self._device = device
        self._z_up = z_up
        self._rotation = view_rotation(view_yaw)
        self.view_yaw = float(view_yaw)
        self.buttons: list[int] = []
        product = getattr(device, "name", None)
        if isinstance(product, str) and product:
            self.name = f"spacemouse:{product}"

    def _read_raw(self, now: float) -> Twist | None:
        if self.closed:
            return None
        state = self._device.read()
        if state is None:
            return None
        x, y, z = float(state.x), float(state.y), float(state.z)
        roll, pitch, yaw = float(state.roll), float(state.pitch), float(state.yaw)
        if not self._z_up:  # legacy convention → HID_Z_UP
            roll, pitch, yaw = -pitch, roll, -yaw
        self.buttons = [int(b) for b in getattr(state, "buttons", [])]
        device_twist = np.array([x, y, z, roll, pitch, yaw])
        # Deadband in device units before the rotation into the world (base class applies it
        # after _read_raw, which is equivalent only for axis-aligned views), so do it here.
        if self.deadband > 0.0:
            device_twist = np.sign(device_twist) * np.maximum(np.abs(device_twist) - self.deadband, 0.0)
        out: Twist = self._rotation @ device_twist
        return out

    def read(self, now: float) -> Twist | None:
        """As ``InputDevice.read``, the deadband applied in device units (in ``_read_raw``)."""
        raw = self._read_raw(now)
        if raw is None:
            return None
        return self._scale_and_mask(as_twist(raw))

    def close(self) -> None:
        if not self.closed:
            with contextlib.suppress(Exception):
                self._device.close()
        super().close()
