"""Reading JSON Lines files a person hands in (a recorded teleop log, a command history).

One object per line, blank lines skipped; a file that cannot be read or a line that is not a
JSON object is one ``UserError`` naming the file, the line and what was expected.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from care_kb.errors import UserError


def read_json_lines(path: str | Path, label: str, expected: str) -> Iterator[tuple[int, dict[str, Any]]]:
    """``(line number, object)`` for each non-blank line of ``path``; ``label`` names the file
    in messages (``"replay log PATH"``), ``expected`` says what a line should be."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise UserError(f"{label}: cannot read it ({exc.strerror or exc})") from None
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{label}, line {number}"
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as exc:
            raise UserError(f"{where}: not valid JSON ({exc.msg}); {expected}") from None
        if not isinstance(obj, dict):
            raise UserError(f"{where}: got a JSON {type(obj).__name__}; {expected}")
        yield number, obj
