"""Where the shipped data directories are, in a checkout and in an installed wheel.

In a checkout (and an editable install) the data lives at the top of the repository, as
docs/architecture.md lays it out; a non-editable wheel carries copies under ``care_kb/data/``.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """Return the shipped data directory ``name`` (``ontology``, ``objects``, ``domains``, ``sim``)."""
    for candidate in (_PACKAGE / "data" / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"data directory {name!r} not found beside {_PACKAGE}")


def ontology_dir() -> Path:
    return data_dir("ontology")


def objects_dir() -> Path:
    return data_dir("objects")


def pddl_domain() -> Path:
    return data_dir("domains") / "pddl" / "care.pddl"


def scenes_dir() -> Path:
    return data_dir("sim") / "scenes"


def robot_dir() -> Path:
    return data_dir("sim") / "robot"
