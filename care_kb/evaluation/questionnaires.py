"""The questionnaires of a study with people (thesis Appendix A): SUS and the task questionnaire.

Both are CSV files, one respondent (and, for the task questionnaire, one task) a row, the
answers coded **1 = strongly disagree … 5 = strongly agree** (the usual coding). The
thesis's printed forms put "Strongly Agree" on the *left*; answers transcribed left to right
from those forms are 1 = strongly agree, and ``reversed=True`` (``--reversed``) turns them
round (6 − answer).

**System Usability Scale** (A.2.2; Brooke 1996) — columns ``q1`` … ``q10`` (also ``1`` …
``10`` or ``sus1`` … ``sus10``) and optionally ``respondent``. Each respondent's score:
odd items contribute ``answer − 1``, even items ``5 − answer``; the sum times 2.5 gives
0–100 (all neutral → 50; best possible → 100). Every item must be answered.

**Task questionnaire** (A.2.1, after each task) — columns ``task``, ``q1`` … ``q10``,
optionally ``respondent``; blanks are unanswered items, left out of that item's figures. The
ten statements (thesis A.2.1):

1. I felt that the task was physically demanding.
2. I felt that the task was mentally demanding.
3. Teleoperating the arm was intuitive.
4. Performing the task was difficult or frustrating.
5. I needed some auditory/haptic feedback.
6. I felt that the arm was unresponsive or that the motion should be faster than it was.
7. The motion of the robot arm was natural.
8. The actions were not predictable.
9. The system assisted me to sufficiently finish the task; I didn't feel that I needed more help.
10. I needed more training time to finish the task better.

Items 3, 7 and 9 are worded in the system's favour, the others against it. Per task: each
item's n, mean, median, std and range (the thesis reports e.g. "intuitive: 3.7/5"), a
favourability score (the mean over items of the answer, or 6 − answer for items worded
against the system: 5 = best), and the Spearman correlation of items 9 and 10 (thesis 5.4:
those who felt less assisted wanted more training).

Malformed input — a missing column, an answer that is not an integer 1–5, a missing SUS
answer, an empty file — is refused with every problem named by row (as numbered in the
file, the header is row 1) and column.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from care_kb.errors import UserError

from .metrics import describe

ITEMS = 10
SCALE = (1, 5)
TASK_ITEMS: tuple[str, ...] = (
    "I felt that the task was physically demanding.",
    "I felt that the task was mentally demanding.",
    "Teleoperating the arm was intuitive.",
    "Performing the task was difficult or frustrating.",
    "I needed some auditory/haptic feedback.",
    "I felt that the arm was unresponsive or that the motion should be faster than it was.",
    "The motion of the robot arm was natural.",
    "The actions were not predictable.",
    "The system assisted me to sufficiently finish the task; I didn't feel that I needed more help.",
    "I needed more training time to finish the task better.",
)
FAVOURABLE_ITEMS = frozenset({3, 7, 9})
"""Task questionnaire items worded in the system's favour (agreeing is good)."""
SUS_ITEMS: tuple[str, ...] = (
    "I think that I would like to use this system frequently.",
    "I found the system unnecessarily complex.",
    "I thought the system was easy to use.",
    "I think that I would need the support of a technical person to be able to use this system.",
    "I found the various functions in this system were well integrated.",
    "I thought there was too much inconsistency in this system.",
    "I would imagine that most people would learn to use this system very quickly.",
    "I found the system very cumbersome to use.",
    "I felt very confident using the system.",
    "I needed to learn a lot of things before I could get going with this system.",
)
MAX_PROBLEMS = 20
"""At most this many problems are listed (and how many more there were)."""

_ITEM_COLUMN = re.compile(r"^(?:q|sus|item)?\s*_?(\d+)$", re.IGNORECASE)


@dataclass(frozen=True)
class Table:
    """A parsed CSV: the item columns' positions, the id/task columns, the data rows."""

    source: str
    header: list[str]
    items: dict[int, int]  # item number → column index
    respondent: int | None
    task: int | None
    rows: list[tuple[int, list[str]]]  # (row number in the file, cells)


def _read(path_or_text: str | Path, source: str | None = None) -> tuple[str, list[list[str]]]:
    if isinstance(path_or_text, Path):
        try:
            text = path_or_text.read_text(encoding="utf-8-sig")
        except OSError as exc:
            raise UserError(f"{path_or_text}: cannot read it ({exc.strerror or exc})") from None
        source = source or str(path_or_text)
    else:
        text = path_or_text
        source = source or "<responses>"
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise UserError(f"{source}: not a CSV file ({exc})") from None
    return source, rows


def parse_table(path_or_text: str | Path, *, need_task: bool, source: str | None = None) -> Table:
    """The CSV's columns located and checked (not yet its answers)."""
    source, raw = _read(path_or_text, source)
    numbered = [(i + 1, r) for i, r in enumerate(raw) if any(c.strip() for c in r)]
    if not numbered:
        raise UserError(
            f"{source}: empty; expected a header row (respondent, q1..q10) and one row per respondent"
        )
    (header_row, header_cells), data = numbered[0], numbered[1:]
    header = [c.strip() for c in header_cells]
    items: dict[int, int] = {}
    respondent = task = None
    problems = []
    for col, name in enumerate(header):
        low = name.lower()
        m = _ITEM_COLUMN.match(low)
        if m and 1 <= int(m.group(1)) <= ITEMS:
            if int(m.group(1)) in items:
                problems.append(f"column {col + 1} ({name!r}): item {m.group(1)} appears twice")
            items[int(m.group(1))] = col
        elif low in ("respondent", "participant", "id", "subject"):
            respondent = col
        elif low == "task":
            task = col
        else:
            problems.append(
                f"column {col + 1} ({name!r}): unknown; expected respondent, "
                + ("task, " if need_task else "")
                + "q1..q10"
            )
    missing = [f"q{i}" for i in range(1, ITEMS + 1) if i not in items]
    if missing:
        problems.append(f"header: missing column(s) {', '.join(missing)}")
    if need_task and task is None:
        problems.append("header: missing column 'task'")
    if problems:
        raise UserError(f"{source}: malformed header (row {header_row}):\n  " + "\n  ".join(problems))
    if not data:
        raise UserError(f"{source}: no responses (only a header row)")
    return Table(source, header, items, respondent, task, data)


def _answers(
    table: Table, *, allow_blank: bool, reversed_scale: bool
) -> tuple[list[dict[int, int | None]], list[str]]:
    """Each row's answers by item (None: blank), and the problems found, by row and column."""
    lo, hi = SCALE
    out: list[dict[int, int | None]] = []
    problems: list[str] = []
    for line, cells in table.rows:
        answers: dict[int, int | None] = {}
        if len(cells) > len(table.header):
            problems.append(f"row {line}: {len(cells)} cells, the header has {len(table.header)}")
        for item, col in sorted(table.items.items()):
            raw = cells[col].strip() if col < len(cells) else ""
            where = f"row {line}, column {table.header[col]}"
            if raw == "":
                if not allow_blank:
                    problems.append(f"{where}: no answer (every item must be answered)")
                answers[item] = None
                continue
            try:
                value = float(raw)
            except ValueError:
                value = math.nan
            if not (math.isfinite(value) and value == int(value) and lo <= value <= hi):
                problems.append(f"{where}: {raw!r} is not an answer {lo}..{hi}")
                answers[item] = None
                continue
            v = int(value)
            answers[item] = (lo + hi - v) if reversed_scale else v
        if table.task is not None and (table.task >= len(cells) or not cells[table.task].strip()):
            problems.append(f"row {line}, column task: no task named")
        out.append(answers)
    return out, problems


def _refuse(source: str, problems: list[str]) -> None:
    if problems:
        shown = problems[:MAX_PROBLEMS]
        more = f"\n  … and {len(problems) - MAX_PROBLEMS} more" if len(problems) > MAX_PROBLEMS else ""
        raise UserError(f"{source}: {len(problems)} malformed response(s):\n  " + "\n  ".join(shown) + more)


def _respondent(table: Table, index: int) -> str:
    line, cells = table.rows[index]
    if table.respondent is not None and table.respondent < len(cells) and cells[table.respondent].strip():
        return cells[table.respondent].strip()
    return f"row {line}"


# ------------------------------------------------------------------------------ SUS
def sus_score(answers: Sequence[int]) -> float:
    """The SUS score of ten answers (1..5, item 1 first): Σ(odd: a−1, even: 5−a) × 2.5."""
    if len(answers) != ITEMS:
        raise UserError(f"SUS: expected {ITEMS} answers, got {len(answers)}")
    total = 0
    for i, a in enumerate(answers, start=1):
        if isinstance(a, bool) or not isinstance(a, (int, np.integer)) or not SCALE[0] <= a <= SCALE[1]:
            raise UserError(f"SUS item {i}: {a!r} is not an answer {SCALE[0]}..{SCALE[1]}")
        total += (a - 1) if i % 2 == 1 else (5 - a)
    return total * 2.5


def score_sus(
    path_or_text: str | Path, *, reversed_scale: bool = False, source: str | None = None
) -> dict[str, Any]:
    """Per-respondent SUS scores and their summary (n, mean, median, std, quartiles, range)."""
    table = parse_table(path_or_text, need_task=False, source=source)
    rows, problems = _answers(table, allow_blank=False, reversed_scale=reversed_scale)
    _refuse(table.source, problems)
    respondents: list[dict[str, Any]] = []
    for i, answers in enumerate(rows):
        values = [answers[k] for k in range(1, ITEMS + 1)]
        respondents.append(
            {
                "respondent": _respondent(table, i),
                "row": table.rows[i][0],
                "score": sus_score([int(v) for v in values if v is not None]),
            }
        )
    summary = describe([float(r["score"]) for r in respondents]).to_dict()
    return {"questionnaire": "sus", "source": table.source, "respondents": respondents, "summary": summary}


# ---------------------------------------------------------------- task questionnaire
def _spearman(x: Sequence[float], y: Sequence[float]) -> float | None:
    """Spearman's rank correlation (average ranks for ties); None if undefined."""
    if len(x) < 3:
        return None

    def ranks(v: Sequence[float]) -> np.ndarray:
        a = np.asarray(v, dtype=float)
        order = a.argsort(kind="stable")
        r = np.empty(len(a))
        r[order] = np.arange(1, len(a) + 1)
        for value in np.unique(a):
            tie = a == value
            r[tie] = r[tie].mean()
        return r

    rx, ry = ranks(x), ranks(y)
    if rx.std() == 0 or ry.std() == 0:
        return None
    return round(float(np.corrcoef(rx, ry)[0, 1]), 4)


def summarize_tasks(
    path_or_text: str | Path, *, reversed_scale: bool = False, source: str | None = None
) -> dict[str, Any]:
    """Per task: each item's spread, the favourability score and the item 9–10 correlation."""
    table = parse_table(path_or_text, need_task=True, source=source)
    rows, problems = _answers(table, allow_blank=True, reversed_scale=reversed_scale)
    _refuse(table.source, problems)
    assert table.task is not None
    by_task: dict[str, list[dict[int, int | None]]] = {}
    for (_, cells), answers in zip(table.rows, rows, strict=True):
        by_task.setdefault(cells[table.task].strip(), []).append(answers)
    tasks = []
    for name, group in by_task.items():
        items = []
        for k in range(1, ITEMS + 1):
            values = [a[k] for a in group if a[k] is not None]
            items.append(
                {
                    "item": k,
                    "statement": TASK_ITEMS[k - 1],
                    "favourable": k in FAVOURABLE_ITEMS,
                    **describe([float(v) for v in values if v is not None]).to_dict(),
                }
            )
        favour = []
        for a in group:
            oriented = [
                (v if k in FAVOURABLE_ITEMS else SCALE[0] + SCALE[1] - v)
                for k, v in a.items()
                if v is not None
            ]
            if oriented:
                favour.append(float(np.mean(oriented)))
        pairs = [(a[9], a[10]) for a in group if a[9] is not None and a[10] is not None]
        tasks.append(
            {
                "task": name,
                "respondents": len(group),
                "items": items,
                "favourability": describe(favour).to_dict(),
                "q9_q10_spearman": _spearman([p[0] for p in pairs], [p[1] for p in pairs]),
            }
        )
    return {"questionnaire": "tasks", "source": table.source, "tasks": tasks}
