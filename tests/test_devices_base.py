"""The device interface: DoF mask spellings, deadband/scaling, the import contract."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from care_kb.devices import DofMask, InputDevice, Observation, view_rotation
from care_kb.errors import UserError


class Constant(InputDevice):
    name = "constant"

    def __init__(self, value, **kw):
        super().__init__(**kw)
        self.value = value

    def _read_raw(self, now):
        return self.value


@pytest.mark.parametrize(
    ("spec", "axes"),
    [
        ("xyz", "xyz"),
        ("xyzrpy", "xyzrpy"),
        ("xy", "xy"),
        ("z", "z"),
        ("y", "y"),
        ("rpy", "rpy"),
        ("xyzy", "xyzy"),  # translations + yaw
        ("zy", "zy"),  # z + yaw
        ("x,y,z,yaw", "xyzy"),
        ("roll", "r"),
        ("XYZ", "xyz"),
    ],
)
def test_dof_mask_spellings(spec, axes):
    mask = DofMask.parse(spec)
    assert str(mask) == axes


def test_dof_mask_default_is_translation_only():
    assert DofMask().translation_only and str(DofMask()) == "xyz"
    assert DofMask.parse("xyzrpy").names() == ["x", "y", "z", "roll", "pitch", "yaw"]


@pytest.mark.parametrize("bad", ["", "abc", "zyx", "x,q", "rpx"])
def test_dof_mask_bad_spellings(bad):
    with pytest.raises(UserError, match="DoF mask"):
        DofMask.parse(bad)


def test_mask_deadband_and_scaling_apply_to_every_device():
    dev = Constant([0.5, -0.05, 1.0, 1.0, 1.0, 1.0], dof="xy", deadband=0.1, scale_linear=0.2)
    out = dev.read(0.0)
    assert np.allclose(out, [0.08, 0.0, 0.0, 0.0, 0.0, 0.0])
    rot = Constant([0, 0, 0, 1.0, 0, -2.0], dof="xyzrpy", scale_angular=0.5).read(0.0)
    assert np.allclose(rot, [0, 0, 0, 0.5, 0, -1.0])
    assert Constant(None).read(0.0) is None


def test_non_finite_survives_on_enabled_axes_only():
    out = Constant([math.nan, 0, 0, math.inf, 0, 0]).read(0.0)  # roll disabled by "xyz"
    assert math.isnan(out[0]) and out[3] == 0.0


def test_view_rotation():
    R = view_rotation(0.0)
    assert np.allclose(R @ [0, 1, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0])  # away -> world +x
    assert np.allclose(R @ [1, 0, 0, 0, 0, 0], [0, -1, 0, 0, 0, 0])  # right -> world -y
    assert np.allclose(R @ [0, 0, 1, 0, 0, 1], [0, 0, 1, 0, 0, 1])
    assert np.allclose(view_rotation(math.pi / 2) @ [0, 1, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0])
    assert np.isclose(np.linalg.det(R[:3, :3]), 1.0)


def test_observation_position_of():
    T = np.eye(4)
    T[:3, 3] = [1, 2, 3]
    obs = Observation(ee_position=np.zeros(3), objects={"cup": T})
    assert np.allclose(obs.position_of("cup"), [1, 2, 3])
    with pytest.raises(KeyError, match="visible"):
        obs.position_of("bottle")


def test_package_imports_without_optional_libraries():
    code = (
        "import sys\n"
        "for m in ('pybullet', 'pylsl', 'pyspacemouse'): sys.modules[m] = None\n"
        "import care_kb.devices, care_kb.control.safety\n"
        "from care_kb.devices import open_device\n"
        "d = open_device('scripted', seed=1)\n"
        "print(type(d).__name__)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ScriptedOperator"
