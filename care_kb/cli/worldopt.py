"""The ``--world`` option shared by the KB commands: open a world, save it atomically.

``--world PATH`` names a world file (Turtle). A command that changes it holds the file's writer
lock (:mod:`care_kb.kb.worldlock`) from reading it to saving it. Without it the built-in
``pouring`` scene is used, read-only; ``--world NAME`` where NAME is no file but a built-in
scene's name opens that scene, read-only too. A command that changes a world refuses a
read-only one and says to pass a file.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase, loading, worldlock

DEFAULT_SCENE = "pouring"


def add_world(parser: argparse.ArgumentParser, writes: bool = False) -> None:
    what = "the world file to change" if writes else "the world file (or a built-in scene's name)"
    parser.add_argument(
        "--world",
        metavar="PATH",
        help=f"{what}; default: the built-in {DEFAULT_SCENE!r} scene, read-only",
    )


@dataclass
class World:
    """An opened world: its KB, and the file it is saved to (``None``: a read-only scene)."""

    kb: KnowledgeBase
    path: Path | None
    label: str
    locked: bool = False

    def save(self) -> None:
        """Write the world back atomically (temp file + rename), then give up the writer lock."""
        if self.path is None:  # guarded by open_world(writes=True)
            raise UserError(f"{self.label} is read-only: pass --world PATH")
        self.kb.save(self.path)
        self.close()

    def close(self) -> None:
        """Give up the writer lock (taken by ``open_world(writes=True)``; the process's end
        gives it up too)."""
        if self.path is not None and self.locked:
            worldlock.release(self.path)
            self.locked = False


def open_world(args: argparse.Namespace, writes: bool = False, command: str = "") -> World:
    """The world ``--world`` names, or the default scene; ``writes``: refuse read-only ones."""
    given = getattr(args, "world", None)
    if given is None or (not Path(given).exists() and given in loading.scene_names()):
        scene = DEFAULT_SCENE if given is None else given
        if writes:
            raise UserError(
                f"`care-kb {command}` changes a world, and the built-in scene {scene!r} is read-only: "
                f"pass --world PATH (make one with `care-kb world new PATH --scene {scene}`)"
            )
        return World(KnowledgeBase.from_scene(scene), None, f"built-in scene {scene} (read-only)")
    path = Path(given)
    if path.is_dir():
        raise UserError(f"--world {given}: is a directory; expected a world file (Turtle)")
    if not path.is_file():
        raise UserError(
            f"--world {given}: no such world file; make one with `care-kb world new {given} --scene "
            f"{DEFAULT_SCENE}` (built-in scenes: {', '.join(loading.scene_names())})"
        )
    if not writes:
        return World(KnowledgeBase.from_file(path), path, str(path))
    worldlock.acquire(path)  # before reading: a concurrent writer's save is not lost
    try:
        return World(KnowledgeBase.from_file(path), path, str(path), locked=True)
    except BaseException:
        worldlock.release(path)
        raise


def read_text_arg(text: str | None, file: str | None, what: str) -> str:
    """A positional text or ``--file F`` (``-`` reads standard input); exactly one of them."""
    import sys

    if (text is None) == (file is None):
        raise UserError(f"give the {what} either as an argument or with --file F (not both)")
    if file is None:
        assert text is not None
        return text
    if file == "-":
        return sys.stdin.read()
    path = Path(file)
    if not path.is_file():
        raise UserError(f"--file {file}: no such file (expected a {what})")
    return path.read_text(encoding="utf-8")
