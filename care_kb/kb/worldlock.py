"""One writer at a time per world file: an advisory lock from reading the file to replacing it.

Two ``care-kb objects add`` on one world would otherwise each read the file, each add their
object and each save: the second save drops the first one's object (a lost update). A command
that changes a world takes an exclusive ``fcntl.flock`` on the world file itself *before* it
reads it, and gives it up after the atomic replace (or when the process ends, which frees the
lock whatever killed it). A second writer waits for it, at most :func:`timeout` seconds
(``CARE_KB_LOCK_TIMEOUT``, default 10), then stops with one line. Readers take no lock: a save
is an atomic rename, so they see the old file or the new one.

The lock is on the file, not on a sidecar ``.lock`` file, so that a command pointed at a file
that is no world creates nothing beside it. A rename replaces the file's inode, so a waiter
that had opened the old one checks, once it holds the lock, that its inode is still the
file's, and otherwise opens the new one and waits again. A file that does not exist yet (``world
new``) needs no lock: it is created by one rename.

Holding the lock also means that no other writer is between its temp file and its rename, so
temp files of ``write_atomically`` found then are a dead writer's, and are removed.

The lock is re-entrant within a process (``KnowledgeBase.save`` inside a command that holds it),
and it is advisory: it orders care-kb processes, not an editor that writes the file.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time
from collections.abc import Iterator
from pathlib import Path

from care_kb.errors import UserError
from care_kb.kb import loading

_POLL_S = 0.05
_held: dict[Path, tuple[int, int]] = {}  # world path -> (lock fd, depth)


def timeout() -> float:
    """Seconds a writer waits for another one (``CARE_KB_LOCK_TIMEOUT``; default 10)."""
    text = os.environ.get("CARE_KB_LOCK_TIMEOUT", "10")
    try:
        value = float(text)
    except ValueError:
        raise UserError(f"CARE_KB_LOCK_TIMEOUT={text!r}: expected a number of seconds") from None
    return max(0.0, value)


def acquire(world: Path) -> None:
    """Take the world's writer lock (waiting up to :func:`timeout` s); then clean stale temps.

    No lock (and nothing to clean) when the file does not exist."""
    key = world.resolve()
    if key in _held:
        fd, depth = _held[key]
        _held[key] = (fd, depth + 1)
        return
    limit = timeout()
    deadline = time.monotonic() + limit
    while True:
        try:
            fd = os.open(key, os.O_RDONLY)
        except FileNotFoundError:
            return
        except OSError as exc:
            raise UserError(f"cannot lock {world} for writing: {exc.strerror}") from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            if time.monotonic() >= deadline:
                raise UserError(
                    f"{world} is being changed by another care-kb command (it holds the file's lock); "
                    f"waited {limit:g} s: try again when it has finished"
                ) from None
            time.sleep(_POLL_S)
            continue
        if _same_file(fd, key):
            break
        os.close(fd)  # replaced while we waited: lock the file as it is now
    _held[key] = (fd, 1)
    _remove_stale_temps(key)


def _same_file(fd: int, path: Path) -> bool:
    try:
        now = os.stat(path)
    except FileNotFoundError:
        return False
    held = os.fstat(fd)
    return (held.st_dev, held.st_ino) == (now.st_dev, now.st_ino)


def release(world: Path) -> None:
    """Give the lock back (the outermost release unlocks); releasing an unheld lock is a no-op."""
    key = world.resolve()
    if key not in _held:
        return
    fd, depth = _held[key]
    if depth > 1:
        _held[key] = (fd, depth - 1)
        return
    del _held[key]
    fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)


@contextlib.contextmanager
def locked(world: Path) -> Iterator[None]:
    """Hold the world's writer lock for the ``with`` block."""
    acquire(world)
    try:
        yield
    finally:
        release(world)


def _remove_stale_temps(world: Path) -> None:
    prefix = loading.temp_prefix(world)
    for tmp in world.parent.glob(f"{prefix}*.tmp"):
        with contextlib.suppress(OSError):
            tmp.unlink()
