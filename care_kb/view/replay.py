"""Replaying a ``--log`` file in the browser view, with play/pause and a time slider.

The log's first line names the world it ran in (``scene``: a built-in scene's name or a world
file's stem; ``--scene``/``--world`` override it); every line carries the step's report with
the objects' poses, the hand's opening and the fill levels (``care_kb.control.run``). Playing
advances at the wall clock (times ``speed``) and moves the slider; dragging the slider shows
the step at that time.
"""

from __future__ import annotations

import bisect
import threading
import time
from pathlib import Path

from care_kb.errors import UserError
from care_kb.jsonlines import read_json_lines
from care_kb.kb import KnowledgeBase
from care_kb.kb.loading import scene_names

from .frame import ViewFrame
from .scene import SceneView, scene_spec

EXPECTED = "expected a line of a teleop --log file (t, q, commanded, executed, …)"


def load_frames(path: str | Path) -> tuple[list[ViewFrame], str | None]:
    """The frames of a log and the world its first line names; ``UserError`` on a bad line."""
    p = Path(path)
    frames: list[ViewFrame] = []
    world: str | None = None
    for number, line in read_json_lines(p, f"log {p}", EXPECTED):
        if world is None and isinstance(line.get("scene"), str):
            world = line["scene"]
        try:
            frames.append(ViewFrame.from_log(line))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise UserError(f"log {p}, line {number}: {type(exc).__name__} {exc}; {EXPECTED}") from None
    if not frames:
        raise UserError(f"log {p}: no steps; {EXPECTED}")
    return frames, world


def world_for(named: str | None, override: str | None) -> KnowledgeBase:
    """The KB of the replayed run: ``override`` (a scene or a file), else the log's own."""
    name = override or named
    if name is None:
        raise UserError("the log names no world; give --scene NAME or --world FILE")
    if name in scene_names():
        return KnowledgeBase.from_scene(name)
    if Path(name).exists():
        return KnowledgeBase.from_file(name)
    raise UserError(f"the log's world {name!r} is neither a built-in scene nor a file; "
                    "give --scene NAME or --world FILE")


class ReplayView:
    """A log's frames in a :class:`SceneView`, with play/pause, speed and a time slider."""

    def __init__(self, frames: list[ViewFrame], kb: KnowledgeBase, *, host: str = "127.0.0.1",
                 port: int = 8080, speed: float = 1.0, note: str = "") -> None:
        self.frames = frames
        self.times = [f.t for f in frames]
        self.scene = SceneView(scene_spec(kb), host=host, port=port, note=note or "replay of a recorded run")
        gui = self.scene.server.gui
        end = self.times[-1]
        self.playing = False
        self.speed = float(speed)
        self.play = gui.add_button("Play / pause")
        self.slider = gui.add_slider("time (s)", min=self.times[0], max=max(end, self.times[0] + 1e-3),
                                     step=0.01, initial_value=self.times[0])
        self.play.on_click(lambda _: self.toggle())
        self.slider.on_update(lambda _: self.seek(float(self.slider.value)))
        self.shown = -1
        self.seek(self.times[0])
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="replay", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return self.scene.url

    def index_at(self, t: float) -> int:
        """The last frame at or before ``t``."""
        return max(0, bisect.bisect_right(self.times, t + 1e-9) - 1)

    def seek(self, t: float) -> None:
        i = self.index_at(t)
        if i != self.shown:
            self.shown = i
            self.scene.show(self.frames[i])

    def toggle(self) -> None:
        if not self.playing and self.shown >= len(self.frames) - 1:
            self.slider.value = self.times[0]  # type: ignore[misc]  # at the end, play starts over
        self.playing = not self.playing

    def _run(self) -> None:
        last = time.perf_counter()
        while not self._stop.wait(1.0 / 30.0):
            now = time.perf_counter()
            if self.playing:
                t = min(float(self.slider.value) + (now - last) * self.speed, self.times[-1])
                self.slider.value = t  # type: ignore[misc]  # viser has the setter
                self.seek(t)
                if t >= self.times[-1]:
                    self.playing = False
            last = now

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.scene.close()
