"""The LSL device against a real local LSL outlet published by this test process."""

from __future__ import annotations

import time
import uuid

import numpy as np
import pylsl
import pytest

from care_kb.devices import LslDevice, open_device
from care_kb.errors import UserError

RESOLVE = 5.0  # LSL discovery can take a moment


def outlet(channels: int, name: str, stream_type: str = "Velocity", fmt: str = "float32"):
    info = pylsl.StreamInfo(name, stream_type, channels, 0.0, fmt, f"src-{name}")
    return pylsl.StreamOutlet(info)


def unique(prefix="carekb-test"):
    return f"{prefix}-{uuid.uuid4().hex[:10]}"


def read_until(dev, deadline=5.0):
    end = time.monotonic() + deadline
    while time.monotonic() < end:
        u = dev.read(time.monotonic())
        if u is not None:
            return u
        time.sleep(0.01)
    raise AssertionError("no sample arrived")


def push_until_read(out, dev, sample, deadline=5.0):
    """Push ``sample`` repeatedly until the device reads something (the inlet may need a moment)."""
    end = time.monotonic() + deadline
    while time.monotonic() < end:
        out.push_sample(sample)
        time.sleep(0.02)
        u = dev.read(time.monotonic())
        if u is not None:
            return u
    raise AssertionError("no sample arrived")


def test_three_channels_are_translations():
    name = unique()
    out = outlet(3, name)
    with LslDevice(stream_name=name, timeout=RESOLVE) as dev:
        assert dev.channel_count == 3 and dev.name == f"lsl:{name}"
        u = push_until_read(out, dev, [0.1, -0.2, 0.05])
        assert np.allclose(u, [0.1, -0.2, 0.05, 0, 0, 0], atol=1e-6)
        assert dev.read(time.monotonic()) is None  # nothing new since


def test_six_channels_with_rotations_enabled_and_masked_by_default():
    name = unique()
    out = outlet(6, name, fmt="double64")
    sample = [0.1, 0.0, 0.0, 0.0, 0.0, 0.4]
    with LslDevice(stream_name=name, timeout=RESOLVE, dof="xyzrpy") as dev:
        assert np.allclose(push_until_read(out, dev, sample), sample)
    with LslDevice(stream_name=name, timeout=RESOLVE) as dev:  # default mask: rotations off
        assert np.allclose(push_until_read(out, dev, sample), [0.1, 0, 0, 0, 0, 0])


def test_latest_sample_wins_and_scaling_and_axes():
    name = unique()
    out = outlet(4, name, stream_type="BCI")
    with LslDevice(stream_name=name, stream_type="BCI", axes="xyzy", dof="xyzy", timeout=RESOLVE,
                   scale_linear=0.2) as dev:  # fmt: skip
        push_until_read(out, dev, [0.0, 0.0, 0.0, 0.0])
        for k in range(5):
            out.push_sample([k, 0.0, 0.0, 0.5])
        time.sleep(0.2)
        u = read_until(dev)
        assert np.allclose(u, [0.8, 0, 0, 0, 0, 0.5])


def test_resolve_by_type_through_the_factory():
    stream_type = unique("CareKBType")
    out = outlet(3, unique(), stream_type=stream_type)
    dev = open_device("lsl", stream_type=stream_type, timeout=RESOLVE, seed=3)  # seed: not for lsl
    try:
        assert np.allclose(push_until_read(out, dev, [0.0, 0.0, 0.3]), [0, 0, 0.3, 0, 0, 0], atol=1e-6)
    finally:
        dev.close()


def test_no_stream_is_a_clear_error():
    with pytest.raises(UserError, match=r"no LSL stream with name 'carekb-absent-.*' found within 0\.5 s"):
        LslDevice(stream_name=unique("carekb-absent"), timeout=0.5)


def test_wrong_channel_count_or_format():
    name = unique()
    _keep = outlet(2, name)
    with pytest.raises(UserError, match="has 2 channels; expected 3"):
        LslDevice(stream_name=name, timeout=RESOLVE)
    name2 = unique()
    _keep2 = outlet(3, name2, fmt="string")
    with pytest.raises(UserError, match="strings"):
        LslDevice(stream_name=name2, timeout=RESOLVE)
    name3 = unique()
    _keep3 = outlet(3, name3)
    with pytest.raises(UserError, match="name 4 axes"):
        LslDevice(stream_name=name3, axes="xyzr", timeout=RESOLVE)


def test_type_mismatch_with_name():
    name = unique()
    _keep = outlet(3, name, stream_type="EEG")
    with pytest.raises(UserError, match="type 'Velocity'"):
        LslDevice(stream_name=name, stream_type="Velocity", timeout=1.0)
