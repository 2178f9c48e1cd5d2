"""care_kb.evaluation.cells: the per-cell lines README and BENCHMARKS quote, checked by hand."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from care_kb.evaluation.cells import cells, line, main


def _trial(seed: int, success: bool, seconds: float, ik: int, operator: str = "bci",
           knocked: list[str] | None = None) -> dict:
    judge = {} if knocked is None else {"knocked_off": knocked}
    return {"operator": operator, "task": "pour", "mode": "shared", "seed": seed,
            "success": success, "seconds": seconds, "ik_failures": ik, "judge": judge}


def test_a_cell_by_hand() -> None:
    trials = [_trial(1, True, 20.0, 0), _trial(2, True, 30.0, 20), _trial(3, False, 90.0, 900),
              _trial(4, True, 25.0, 0, operator="careful")]
    bci, careful = cells(trials)
    assert (bci["operator"], bci["successes"], bci["trials"]) == ("bci", 2, 3)
    assert bci["median_seconds"] == 25.0  # of the two successes
    # 0 / 2000 steps, 20 / 3000 steps, 900 / 9000 steps: mean of 0, 1/150, 1/10
    assert bci["ik_failure_fraction"] == pytest.approx((0.0 + 20 / 3000 + 0.1) / 3)
    assert bci["failed_seeds"] == [3]
    low, high = bci["wilson"]
    assert low == pytest.approx(0.2077, abs=1e-3) and high == pytest.approx(0.9385, abs=1e-3)
    assert bci["knocked_off_trials"] is None  # a study from before the judges watched
    assert line(bci) == ("bci      pour       shared 2/3 (67 %, 21–94 %) med 25.0 s  ik/step 3.56 %  "
                         "knocked –  fails 3")
    assert careful["failed_seeds"] == [] and line(careful).endswith("fails")


def test_the_knocked_off_column_counts_trials_not_objects() -> None:
    trials = [_trial(1, True, 20.0, 0, knocked=[]), _trial(2, False, 90.0, 0, knocked=["bowl", "desk"]),
              _trial(3, True, 30.0, 0, knocked=["bowl"]), _trial(4, True, 30.0, 0, knocked=[])]
    (cell,) = cells(trials)
    assert cell["knocked_off_trials"] == 2
    assert "  knocked 2  fails 2" in line(cell)
    (clean,) = cells([_trial(1, True, 20.0, 0, knocked=[])])
    assert clean["knocked_off_trials"] == 0 and "  knocked 0  " in line(clean)


def test_a_file_that_is_not_a_study_is_refused_in_one_line(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "results.json"
    bad.write_text(json.dumps({"summary": []}), encoding="utf-8")
    assert main([str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a study's results.json" in err[0]
    assert json.loads(bad.read_text(encoding="utf-8")) == {"summary": []}  # nothing changed
