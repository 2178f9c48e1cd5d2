"""Short sound cues for ``--sound``: an activity engages, changes phase, completes.

The thesis's participants asked for auditory feedback on what the assistance is doing. Each
cue is a few sine tones (:data:`CUES`, 16-bit mono at :data:`SAMPLE_RATE`), synthesised here,
so nothing but a way to play samples is needed. Playback, tried in order: the
``sounddevice`` library (PortAudio; ``pip install 'care-kb[sound]'`` and Debian's
``libportaudio2``), then Debian's ``aplay`` (alsa-utils) where a sound card exists. Where
neither can play, :class:`Speaker` stays silent and says so once, in one line. Cues are
played by a thread beside the loop: the loop only names the cue.
"""

from __future__ import annotations

import io
import queue
import shutil
import subprocess
import threading
import wave
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

SAMPLE_RATE = 22050
Tone = tuple[float, float]
"""A tone: frequency (Hz) and duration (s)."""

CUES: dict[str, tuple[Tone, ...]] = {
    "engage": ((660.0, 0.08), (880.0, 0.10)),          # rising: the assistance takes hold
    "phase": ((990.0, 0.07),),                           # one short tick: the next phase
    "complete": ((660.0, 0.08), (830.0, 0.08), (990.0, 0.14)),  # a rising triad: done
}
"""The cues by name: a rising pair on engage, a tick on a phase change, a triad on completion."""
RAMP = 0.005
"""Seconds of fade in and out on each tone (no click)."""


def samples(cue: str, rate: int = SAMPLE_RATE, volume: float = 0.4) -> np.ndarray:
    """The cue's samples as int16; ``KeyError`` naming the cues for an unknown one."""
    if cue not in CUES:
        raise KeyError(f"unknown cue {cue!r}; expected one of: {', '.join(CUES)}")
    parts = []
    for freq, seconds in CUES[cue]:
        t = np.arange(round(seconds * rate)) / rate
        envelope = np.minimum(1.0, np.minimum(t, seconds - t) / RAMP)
        parts.append(np.sin(2 * np.pi * freq * t) * np.clip(envelope, 0.0, 1.0))
    wave_ = np.concatenate(parts) * volume
    out: np.ndarray = np.round(wave_ * 32767).astype(np.int16)
    return out


def wav_bytes(cue: str, rate: int = SAMPLE_RATE) -> bytes:
    """The cue as a WAV file's bytes."""
    buffer = io.BytesIO()
    with wave.open(buffer, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(samples(cue, rate).tobytes())
    return buffer.getvalue()


def write_wav(cue: str, path: str | Path) -> None:
    Path(path).write_bytes(wav_bytes(cue))


def _sounddevice_player() -> Callable[[str], None] | None:
    try:
        import sounddevice as sd

        sd.query_devices(kind="output")  # raises when there is no output device
    except Exception:  # ImportError, OSError (no PortAudio), sounddevice.PortAudioError
        return None
    return lambda cue: sd.play(samples(cue), SAMPLE_RATE, blocking=True)


def _aplay_player() -> Callable[[str], None] | None:
    aplay = shutil.which("aplay")
    if aplay is None or not Path("/dev/snd").is_dir():
        return None

    def play(cue: str) -> None:
        subprocess.run([aplay, "-q", "-"], input=wav_bytes(cue), check=False,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    return play


def find_player() -> tuple[Callable[[str], None] | None, str]:
    """A way to play cues and its name, or None and why there is none."""
    for name, find in (("sounddevice", _sounddevice_player), ("aplay", _aplay_player)):
        player = find()
        if player is not None:
            return player, name
    return None, ("no audio device: --sound stays silent (sounddevice found no output device, "
                  "and there is no aplay with a sound card)")


class Speaker:
    """Plays cues in a thread; silent, with one note on ``warn``, where nothing can play."""

    def __init__(self, player: Callable[[str], None] | None = None, *, note: str = "",
                 warn: Callable[[str], None] | None = None) -> None:
        self.player = player
        self.note = note
        self.played: list[str] = []
        self._queue: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        if player is None:
            if warn is not None and note:
                warn(note)
            self._thread = None
            return
        self._thread = threading.Thread(target=self._run, name="sound", daemon=True)
        self._thread.start()

    @classmethod
    def open(cls, warn: Callable[[str], None] | None = None) -> Speaker:
        player, note = find_player()
        return cls(player, note="" if player else note, warn=warn)

    def _run(self) -> None:
        assert self.player is not None
        while (cue := self._queue.get()) is not None:
            try:
                self.player(cue)
            except Exception:  # a device that went away: stay silent, never stop the loop
                self.player = None
                return

    def play(self, cue: str) -> None:
        self.played.append(cue)
        if self._thread is not None:
            self._queue.put(cue)

    def close(self) -> None:
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join(timeout=1.0)


class CueWatcher:
    """Turns a run's step reports into cues: ``engage`` when an activity becomes active,
    ``phase`` when its phase changes, ``complete`` when it is done."""

    def __init__(self, play: Callable[[str], None]) -> None:
        self._play = play
        self._activity: str | None = None
        self._phase = 0

    def __call__(self, report: Any) -> None:
        for cue in self.cues(report.activity, report.phase, report.events):
            self._play(cue)

    def cues(self, activity: str | None, phase: int, events: Iterable[dict[str, Any]]) -> list[str]:
        out = []
        if any(e.get("kind") == "activity_done" for e in events):
            out.append("complete")
        elif activity is not None and activity != self._activity:
            out.append("engage")
        elif activity is not None and phase != self._phase:
            out.append("phase")
        self._activity, self._phase = activity, phase
        return out
