"""Input devices behind one interface (docs/architecture.md: the ``devices`` layer).

Every device is an ``InputDevice``: ``read(now) -> Twist | None`` (a world-frame velocity
``[vx, vy, vz, wx, wy, wz]`` in m/s and rad/s, or None when there is no new command),
``observe(observation, now)`` (only simulated operators use it), ``finished``, ``close()`` and
a ``name``. A ``DofMask`` (default ``"xyz"``: rotations off, as in the thesis experiments) is
applied to every device's output. ``open_device(spec, **options)`` builds one from the
``--input`` value. Device modules import their optional libraries (``pybullet``, ``pylsl``,
``pyspacemouse``) only when a device is opened, so this package imports without them.
See ``docs/devices.md`` for how to teleoperate with each device.
"""

from .base import AXIS_NAMES, DofMask, InputDevice, Observation, Twist, as_twist, view_rotation, zero_twist
from .factory import DEVICE_SPECS, open_device
from .keyboard import KeyboardDevice
from .lsl import LslDevice
from .replay import ReplayDevice, load_log
from .scripted import OperatorParams, ScriptedOperator, SubGoal, SubGoalRecord
from .spacemouse import SpaceMouseDevice

__all__ = [
    "AXIS_NAMES",
    "DEVICE_SPECS",
    "DofMask",
    "InputDevice",
    "KeyboardDevice",
    "LslDevice",
    "Observation",
    "OperatorParams",
    "ReplayDevice",
    "ScriptedOperator",
    "SpaceMouseDevice",
    "SubGoal",
    "SubGoalRecord",
    "Twist",
    "as_twist",
    "load_log",
    "open_device",
    "view_rotation",
    "zero_twist",
]
