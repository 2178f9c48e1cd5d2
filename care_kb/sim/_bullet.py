"""PyBullet, imported without its banner.

``import pybullet`` prints "pybullet build time: …" on the process's standard error; a CLI
that promises one clear line on stderr cannot have it. The first import here runs with file
descriptor 2 pointed at the null device; every sim module takes ``p`` from here.
"""

from __future__ import annotations

import os
import sys
import types


def _import_quietly() -> types.ModuleType:
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no real stderr (embedded, captured)
        import pybullet

        return pybullet
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet

        return pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


p = _import_quietly()

__all__ = ["p"]
