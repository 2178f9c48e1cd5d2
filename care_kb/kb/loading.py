"""Turtle in and out: the static graph (ontology, ODB, user classes), scenes, atomic writes.

User classes accepted by ``care-kb classes add`` are kept as Turtle files in
``$CARE_KB_HOME/classes/`` (default ``~/.local/share/care-kb/classes/``) and load after the
shipped ODB, so they stay available to later commands.
"""

from __future__ import annotations

import functools
import os
import re
import stat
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


#: The largest world or class file read (bytes), refused before it is parsed: the shipped
#: scenes are about 1.5 kB; the 10,000-object world of ``benchmarks/kb.py`` saves to 3.6 MB.
MAX_FILE_BYTES = 10_000_000
#: The most triples a world or class file may hold (checked after parsing, before any use):
#: that 10,000-object world file has 136,891.
MAX_FILE_TRIPLES = 150_000


def parse_turtle(path: Path, into: Graph | None = None, *, limit: bool = False) -> Graph:
    """Parse a Turtle file, turning a syntax error into one clear message.

    The message gives the line and the parser's reason but never the file's text: ``--world``
    may name a file that is no world at all (a system file), and its content is not ours to
    print. ``limit`` (user-given files): refuse files over :data:`MAX_FILE_BYTES` bytes or
    :data:`MAX_FILE_TRIPLES` triples.
    """
    if not path.is_file():
        raise UserError(f"no such file: {path} (expected a Turtle file)")
    if limit and path.stat().st_size > MAX_FILE_BYTES:
        raise UserError(
            f"{path} is {path.stat().st_size:,} bytes: world and class files are limited to "
            f"{MAX_FILE_BYTES:,} bytes"
        )
    parsed = Graph() if limit or into is None else into  # a limited file is counted alone
    graph = parsed if into is None else into
    try:
        parsed.parse(path, format="turtle")
    except UnicodeDecodeError as exc:
        raise UserError(f"malformed Turtle in {path}: it is not UTF-8 text") from exc
    except Exception as exc:
        raise UserError(f"malformed Turtle in {path}: {_syntax_reason(exc)}") from exc
    if limit and len(parsed) > MAX_FILE_TRIPLES:
        raise UserError(
            f"{path} holds {len(parsed):,} triples: world and class files are limited to "
            f"{MAX_FILE_TRIPLES:,} triples"
        )
    if parsed is not graph:
        for triple in parsed:
            graph.add(triple)
    return graph


def _syntax_reason(exc: Exception) -> str:
    """rdflib's syntax error without the quoted file text: ``at line 3: bad syntax (...)``."""
    text = str(exc)
    line = re.search(r"at line (\d+)", text)
    reason = re.search(r"Bad syntax \((.*?)\) at \^", text, re.S)
    where = f"at line {line.group(1)}: " if line else ""
    if reason is None:
        return f"{where}not Turtle ({type(exc).__name__})"
    why = reason.group(1)
    if "not bound" in why:
        why = "a prefix is used but not declared (@prefix NAME: <IRI> .)"
    else:
        why = re.sub(r'"[^"]*"|\'[^\']*\'', "…", " ".join(why.split()))
    return f"{where}bad syntax ({why})"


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


def temp_prefix(path: Path) -> str:
    """The name prefix of :func:`write_atomically`'s temp files for ``path`` (``.w.ttl.``)."""
    return f".{path.name}."


def write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temp file in the same directory and a rename.

    The file keeps its permission bits (a group-writable world stays so); a new file gets what
    the umask gives (``mkstemp``'s 0600 would otherwise replace them).
    """
    path = path.resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        mode = stat.S_IMODE(path.stat().st_mode)
    except FileNotFoundError:
        mode = 0o666 & ~_umask()
    fd, tmp = tempfile.mkstemp(prefix=temp_prefix(path), suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        with _suppress():
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class _suppress:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> bool:
        return True
