"""A study's journal: its configuration, and each trial's result the moment it finishes.

    DIR/study.json     the StudyConfig (written before the first trial runs)
    DIR/trials.jsonl   one TrialResult per line, appended and flushed as each trial ends

A study of thousands of trials is interrupted now and then (a reboot, a time limit, a
Ctrl-C); ``care-kb eval --resume DIR`` reads both files and runs only the trials missing from
the journal, and ``care-kb report DIR`` rebuilds report.md, the figures and results.json from
them alone. Trials are independent and seeded (``study.trial_specs``), so a resumed study's
results are the ones an uninterrupted run gives, trial for trial. A line cut short by the
interruption (the last one) is dropped and its trial run again; any other damage is refused.
Studies of another kind (``--tasks inference``) are not journalled: a resume runs them whole.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import IO, Any

from care_kb.errors import UserError

from .operator import OperatorModel
from .study import GOAL_WORLD, StudyConfig
from .trial import TrialKey, TrialResult

CONFIG_FILE = "study.json"
TRIALS_FILE = "trials.jsonl"
FORMAT = 1
"""The journal's format (``study.json``'s ``journal_format``): a reader refuses another."""

Key = TrialKey


def config_from_dict(data: dict[str, Any], source: str) -> StudyConfig:
    """The StudyConfig ``StudyConfig.to_dict`` wrote (``workers`` is the resumer's own choice)."""
    try:
        return StudyConfig(
            tasks=tuple(data["tasks"]), modes=tuple(data["modes"]), trials=int(data["trials"]),
            seed=int(data["seed"]), operators=tuple(OperatorModel.from_dict(op) for op in data["operators"]),
            time_limits={str(k): float(v) for k, v in data["time_limits"].items()},
            quick=bool(data["quick"]), placements=str(data["placements"]),
            sweep=tuple(tuple((str(k), v) for k, v in point) for point in data.get("sweep", [])),
            goals=tuple(data.get("goals", ())), world=str(data.get("world", GOAL_WORLD)),
            hypotheses=tuple(data.get("hypotheses", ())),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(f"{source}: not a study configuration care-kb wrote ({exc!r})") from None


class Journal:
    """The journal of one study in ``out``: started afresh, or opened to resume."""

    def __init__(self, out: Path, config: StudyConfig, done: Iterable[TrialResult] = ()) -> None:
        self.out, self.config = out, config
        self.done: dict[Key, TrialResult] = {r.key: r for r in done}
        self._file: IO[str] | None = None

    @classmethod
    def start(cls, out: Path, config: StudyConfig) -> Journal:
        """A new study in ``out``: its configuration written, an empty journal (an older
        study's journal there is replaced)."""
        out.mkdir(parents=True, exist_ok=True)
        document = {"journal_format": FORMAT, **config.to_dict()}
        temporary = out / f".{CONFIG_FILE}.tmp"
        temporary.write_text(json.dumps(document, indent=1) + "\n")
        os.replace(temporary, out / CONFIG_FILE)
        (out / TRIALS_FILE).write_text("")
        return cls(out, config)

    @classmethod
    def resume(cls, out: Path) -> Journal:
        """The study journalled in ``out``, with the trials it has finished."""
        config, results = read(out)
        # rewritten whole, so that a line cut short by the interruption is not left mid-file
        temporary = out / f".{TRIALS_FILE}.tmp"
        temporary.write_text("".join(json.dumps(r.to_dict(), separators=(",", ":")) + "\n" for r in results))
        os.replace(temporary, out / TRIALS_FILE)
        return cls(out, config, results)

    def pending(self, key: Key) -> bool:
        return key not in self.done

    def append(self, result: TrialResult) -> None:
        """Record a finished trial (one line, flushed to the disk before the next trial ends)."""
        if self._file is None:
            self._file = (self.out / TRIALS_FILE).open("a")
        self._file.write(json.dumps(result.to_dict(), separators=(",", ":")) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        self.done[result.key] = result

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def read(out: Path) -> tuple[StudyConfig, list[TrialResult]]:
    """A journalled study's configuration and its finished trials (each key once: the last)."""
    config_path, trials_path = out / CONFIG_FILE, out / TRIALS_FILE
    if not config_path.is_file() or not trials_path.is_file():
        raise UserError(f"{out}: no study journal here (expected {CONFIG_FILE} and {TRIALS_FILE}, "
                        "which `care-kb eval --out DIR` writes)")
    try:
        document = json.loads(config_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise UserError(f"{config_path}: unreadable ({exc})") from None
    if not isinstance(document, dict) or document.get("journal_format") != FORMAT:
        raise UserError(f"{config_path}: expected a journal of format {FORMAT}, "
                        f"got {document.get('journal_format') if isinstance(document, dict) else document!r}")
    config = config_from_dict(document, str(config_path))
    lines = trials_path.read_text().split("\n")
    results: dict[Key, TrialResult] = {}
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            result = TrialResult.from_dict(json.loads(line))
        except (json.JSONDecodeError, TypeError) as exc:
            if number == len(lines):  # the last line, cut short by the interruption: run it again
                break
            raise UserError(f"{trials_path}:{number}: not a trial result ({exc})") from None
        results[result.key] = result
    return config, list(results.values())
