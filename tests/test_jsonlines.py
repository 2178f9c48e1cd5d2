"""The JSON Lines reader shared by the replay device and ``care-kb infer --history``."""

from __future__ import annotations

from pathlib import Path

import pytest

from care_kb.errors import UserError
from care_kb.jsonlines import read_json_lines


def test_objects_come_with_their_line_numbers_blank_lines_skipped(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    path.write_text('{"t": 0}\n\n  \n{"t": 1, "x": [1, 2]}\n', encoding="utf-8")
    rows = list(read_json_lines(path, "log", "expected an object"))
    assert rows == [(1, {"t": 0}), (4, {"t": 1, "x": [1, 2]})]


@pytest.mark.parametrize(("text", "message"), [
    ('{"t": 0}\n{not json\n',
     "log, line 2: not valid JSON (Expecting property name enclosed in double quotes); expected an object"),
    ('{"t": 0}\n[1, 2]\n', "log, line 2: got a JSON list; expected an object"),
])
def test_a_bad_line_is_named_with_what_was_expected(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "log.jsonl"
    path.write_text(text, encoding="utf-8")
    before = path.read_bytes()
    with pytest.raises(UserError) as err:
        list(read_json_lines(path, "log", "expected an object"))
    assert str(err.value) == message
    assert path.read_bytes() == before  # read only


def test_an_unreadable_file_is_one_message(tmp_path: Path) -> None:
    with pytest.raises(UserError, match=r"^log: cannot read it \("):
        list(read_json_lines(tmp_path / "missing.jsonl", "log", "expected an object"))
