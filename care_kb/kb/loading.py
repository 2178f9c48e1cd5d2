"""Turtle in and out: the static graph (ontology, ODB, user classes), scenes, atomic writes.

User classes accepted by ``care-kb classes add`` are kept as Turtle files in
``$CARE_KB_HOME/classes/`` (default ``~/.local/share/care-kb/classes/``) and load after the
shipped ODB, so they stay available to later commands.
"""

from __future__ import annotations

import functools
import os
import tempfile
from pathlib import Path
from typing import Any

from rdflib import Graph

from care_kb import paths
from care_kb.errors import UserError


def care_home() -> Path:
    return Path(os.environ.get("CARE_KB_HOME", Path.home() / ".local" / "share" / "care-kb"))


def user_classes_dir() -> Path:
    return care_home() / "classes"


def parse_turtle(path: Path, into: Graph | None = None) -> Graph:
    """Parse a Turtle file, turning a syntax error into one clear message."""
    graph = into if into is not None else Graph()
    if not path.is_file():
        raise UserError(f"no such file: {path} (expected a Turtle file)")
    try:
        graph.parse(path, format="turtle")
    except Exception as exc:
        detail = " ".join(str(exc).split())
        raise UserError(f"malformed Turtle in {path}: {detail}") from exc
    return graph


def static_files() -> list[Path]:
    """Ontology, then the shipped ODB, then user classes, each sorted by name."""
    files = sorted(paths.ontology_dir().glob("care.ttl"))
    files += sorted(paths.objects_dir().glob("*.ttl"))
    user = user_classes_dir()
    if user.is_dir():
        files += sorted(user.glob("*.ttl"))
    return files


@functools.lru_cache(maxsize=1)
def _static() -> tuple[tuple[Any, ...], frozenset[Any]]:
    graph = Graph()
    for path in static_files():
        parse_turtle(path, graph)
    triples = tuple(graph)
    return triples, frozenset(triples)


def static_graph() -> tuple[Any, ...]:
    """The static triples (parsed once per process; blank nodes shared by every KB)."""
    return _static()[0]


def static_triples() -> frozenset[Any]:
    return _static()[1]


def reset_static() -> None:
    """Forget the parsed static graph (after a class file was added)."""
    _static.cache_clear()


def shapes_graph() -> Graph:
    return parse_turtle(paths.ontology_dir() / "shapes.ttl")


def scene_names() -> list[str]:
    return sorted(p.stem for p in paths.scenes_dir().glob("*.ttl"))


def scene_path(name: str) -> Path:
    path = paths.scenes_dir() / f"{name}.ttl"
    if not path.is_file():
        raise UserError(f"unknown scene {name!r}; expected one of: {', '.join(scene_names())}")
    return path


def write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temp file in the same directory and a rename."""
    path = path.resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        with _suppress():
            os.unlink(tmp)
        raise


class _suppress:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> bool:
        return True
