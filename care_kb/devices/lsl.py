"""A Lab Streaming Layer inlet: the transport of a real BCI (or EMG, eye-tracker…) decoder.

Stream format a decoder publishes (see ``docs/devices.md``):

* a numeric stream (``float32`` or ``double64``; any nominal rate, irregular is fine) with
  **3 to 6 channels**, in the order ``vx, vy, vz, wx, wy, wz``: 3 channels are translations,
  6 are translations + rotations, 4 or 5 the first 4 or 5 of that list — or any other axes when
  the device is given ``axes`` (a DoF spelling such as ``"xyzy"`` = vx, vy, vz, yaw);
* values in m/s and rad/s in the world frame (for a decoder that outputs normalised values in
  [-1, 1], give ``scale_linear``/``scale_angular``, the speeds at full scale);
* found by ``stream_name`` (default ``"CareKBVelocity"``) and/or ``stream_type`` (default ``"Velocity"``
  when no name is given) within ``timeout`` seconds.

Each ``read`` drains the inlet and returns the newest sample, or None when no sample arrived
since the last read (the safety filter holds the last one until its deadman timeout, so a
decoder at 10–50 Hz drives a faster control loop). A lost stream also reads as None.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from care_kb.errors import UserError

from .base import DofMask, InputDevice, Twist

DEFAULT_NAME = "CareKBVelocity"
DEFAULT_TYPE = "Velocity"


def _import_pylsl() -> Any:
    try:
        import pylsl
    except (ImportError, OSError, RuntimeError) as exc:  # liblsl missing raises RuntimeError
        raise UserError(
            f"LSL input needs pylsl and liblsl ({exc}); install the extra: pip install 'care-kb[lsl]'"
        ) from exc
    return pylsl


class LslDevice(InputDevice):
    """Velocity commands from an LSL stream (see the module docstring).

    ``stream_name``/``stream_type`` select the stream (``stream_type`` alone matches by type; both
    must match when both are given); ``timeout`` (s) bounds the search; ``axes`` says which
    twist axes the channels are (default: the first *n* of ``vx vy vz wx wy wz``).
    """

    def __init__(
        self,
        stream_name: str | None = None,
        stream_type: str | None = None,
        *,
        timeout: float = 5.0,
        axes: str | DofMask | None = None,
        dof: str | DofMask = "xyz",
        scale_linear: float = 1.0,
        scale_angular: float = 1.0,
        deadband: float = 0.0,
    ) -> None:
        super().__init__(dof=dof, scale_linear=scale_linear, scale_angular=scale_angular, deadband=deadband)
        pylsl = _import_pylsl()
        self._pylsl = pylsl
        name = stream_name
        if name is None and stream_type is None:
            name = DEFAULT_NAME
        wanted = " and ".join(
            f"{k} {v!r}" for k, v in (("name", name), ("type", stream_type)) if v is not None
        )
        # Resolve by one property, filter by the other in Python: no XPath built from user text.
        prop, value = ("name", name) if name is not None else ("type", stream_type)
        assert value is not None
        infos = pylsl.resolve_byprop(prop, value, 1, float(timeout))
        if stream_type is not None and name is not None:
            infos = [i for i in infos if i.type() == stream_type]
        if not infos:
            raise UserError(
                f"no LSL stream with {wanted} found within {timeout:g} s; start the decoder's outlet "
                f"(3-6 float channels vx vy vz [wx wy wz]) or use --input keyboard|scripted"
            )
        info = infos[0]
        n = int(info.channel_count())
        if not 3 <= n <= 6:
            raise UserError(
                f"LSL stream {info.name()!r} has {n} channels; expected 3 (vx vy vz) to 6 (vx vy vz wx wy wz)"
            )
        if info.channel_format() == pylsl.cf_string:
            raise UserError(f"LSL stream {info.name()!r} carries strings; expected float channels")
        if axes is None:
            index = list(range(n))
        else:
            mask = DofMask.parse(axes)
            index = [i for i, on in enumerate(mask.axes) if on]
            if len(index) != n:
                raise UserError(
                    f"LSL axes {str(mask)!r} name {len(index)} axes "
                    f"but stream {info.name()!r} has {n} channels"
                )
        self._index = np.array(index, dtype=int)
        self.channel_count = n
        self.stream_name = str(info.name())
        self.stream_type = str(info.type())
        self.name = f"lsl:{self.stream_name}"
        self._inlet = pylsl.StreamInlet(info, max_buflen=1, recover=True)
        try:
            self._inlet.open_stream(timeout=float(timeout))
        except Exception as exc:  # pylsl.TimeoutError / LostError
            raise UserError(f"LSL stream {self.stream_name!r}: could not open the inlet ({exc})") from exc
        self.lost = False
        self.last_timestamp: float | None = None

    def _read_raw(self, now: float) -> Twist | None:
        if self.closed:
            return None
        newest = None
        try:
            while True:
                sample, timestamp = self._inlet.pull_sample(timeout=0.0)
                if sample is None:
                    break
                newest = sample
                self.last_timestamp = float(timestamp)
        except RuntimeError:  # pylsl's LostError: the outlet went away (not recoverable)
            self.lost = True
            return None
        if newest is None:
            return None
        out = np.zeros(6)
        out[self._index] = np.asarray(newest, dtype=float)[: len(self._index)]
        return out

    def close(self) -> None:
        if not self.closed:
            try:
                self._inlet.close_stream()
            finally:
                del self._inlet
        super().close()
