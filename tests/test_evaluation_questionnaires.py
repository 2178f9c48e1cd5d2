"""SUS scoring and the task questionnaire (thesis Appendix A), on hand-computed cases."""

from __future__ import annotations

from pathlib import Path

import pytest

from care_kb.cli.main import main
from care_kb.errors import UserError
from care_kb.evaluation.questionnaires import score_sus, summarize_tasks, sus_score

HEADER = "respondent," + ",".join(f"q{i}" for i in range(1, 11))


def _csv(*rows: str, header: str = HEADER) -> str:
    return "\n".join([header, *rows]) + "\n"


def test_sus_hand_computed() -> None:
    assert sus_score([3] * 10) == 50.0  # all neutral
    assert sus_score([5, 1] * 5) == 100.0  # best possible: agree with odd, disagree with even
    assert sus_score([1, 5] * 5) == 0.0  # worst possible
    # odd items 4,5,4,4,5 → 3+4+3+3+4 = 17; even items 2,1,2,2,1 → 3+4+3+3+4 = 17; 34 × 2.5
    assert sus_score([4, 2, 5, 1, 4, 2, 4, 2, 5, 1]) == 85.0


def test_sus_file_scores_and_summary() -> None:
    text = _csv("P1,3,3,3,3,3,3,3,3,3,3", "P2,5,1,5,1,5,1,5,1,5,1", "P3,4,2,5,1,4,2,4,2,5,1")
    result = score_sus(text)
    assert [(r["respondent"], r["score"]) for r in result["respondents"]] == [
        ("P1", 50.0), ("P2", 100.0), ("P3", 85.0)]
    assert result["summary"]["n"] == 3
    assert result["summary"]["mean"] == pytest.approx((50 + 100 + 85) / 3, abs=1e-4)
    assert result["summary"]["median"] == 85.0
    # the thesis form's order (Strongly Agree on the left): 1 means strongly agree
    reversed_best = score_sus(_csv("P2,1,5,1,5,1,5,1,5,1,5"), reversed_scale=True)
    assert reversed_best["respondents"][0]["score"] == 100.0


@pytest.mark.parametrize("bad", ["0", "6", "3.5", "x", "-1", "inf"])
def test_sus_rejects_out_of_range_answers_by_row_and_column(bad: str) -> None:
    text = _csv("P1,3,3,3,3,3,3,3,3,3,3", f"P2,3,3,3,{bad},3,3,3,3,3,3")
    with pytest.raises(UserError) as err:
        score_sus(text)
    assert "row 3, column q4" in str(err.value)


def test_sus_rejects_missing_answers_and_columns() -> None:
    with pytest.raises(UserError, match="row 2, column q10: no answer"):
        score_sus(_csv("P1,3,3,3,3,3,3,3,3,3,"))
    nine = "respondent," + ",".join(f"q{i}" for i in range(1, 10))
    with pytest.raises(UserError, match=r"missing column.*q10"):
        score_sus(_csv("P1,3,3,3,3,3,3,3,3,3", header=nine))
    with pytest.raises(UserError, match="empty"):
        score_sus("")
    with pytest.raises(UserError, match="no responses"):
        score_sus(HEADER + "\n")
    with pytest.raises(UserError, match="unknown"):
        score_sus(_csv("P1,3,3,3,3,3,3,3,3,3,3,3", header=HEADER + ",mood"))


def test_task_questionnaire_per_task() -> None:
    header = "respondent,task," + ",".join(f"q{i}" for i in range(1, 11))
    text = _csv(
        "P1,pour,2,3,4,2,3,2,4,2,4,2",
        "P2,pour,1,2,5,1,2,1,5,1,5,1",
        "P3,pour,3,3,3,3,3,3,3,3,2,4",
        "P1,drawer,1,2,4,2,,2,4,2,4,3",
        header=header,
    )
    result = summarize_tasks(text)
    tasks = {t["task"]: t for t in result["tasks"]}
    assert set(tasks) == {"pour", "drawer"}
    pour = tasks["pour"]
    assert pour["respondents"] == 3
    intuitive = pour["items"][2]
    assert intuitive["favourable"] and intuitive["mean"] == 4.0 and intuitive["n"] == 3
    # P2 is all-favourable: items 3, 7, 9 answered 5 and the others 1 or 2 → oriented mean
    # (5+4+5+5+4+5+5+5+5+5)/10 = 4.8; P3 all 3 except q9 = 2, q10 = 4 → (3·8 + 2 + 2)/10 = 2.8
    fav = pour["favourability"]
    assert fav["max"] == pytest.approx(4.8) and fav["min"] == pytest.approx(2.8)
    # q9 4,5,2 against q10 2,1,4: exactly opposite ranks
    assert pour["q9_q10_spearman"] == pytest.approx(-1.0)
    drawer = tasks["drawer"]
    assert drawer["items"][4]["n"] == 0  # the blank answer is left out
    assert drawer["q9_q10_spearman"] is None


def test_task_questionnaire_needs_a_task_column() -> None:
    with pytest.raises(UserError, match="task"):
        summarize_tasks(_csv("P1,3,3,3,3,3,3,3,3,3,3"))
    header = "respondent,task," + ",".join(f"q{i}" for i in range(1, 11))
    with pytest.raises(UserError, match="row 2, column q1: '9'"):
        summarize_tasks(_csv("P1,pour,9,3,3,3,3,3,3,3,3,3", header=header))


def test_cli_study_sus_and_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = tmp_path / "sus.csv"
    good.write_text(_csv("P1,3,3,3,3,3,3,3,3,3,3", "P2,5,1,5,1,5,1,5,1,5,1"))
    assert main(["study", "sus", str(good), "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()[-1]
    assert '"score": 50.0' in out and '"score": 100.0' in out
    bad = tmp_path / "bad.csv"
    bad.write_text(_csv("P1,3,3,3,3,3,3,3,3,3,7"))
    assert main(["study", "sus", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "row 2, column q10" in err and "'7'" in err
    assert main(["study", "tasks", str(tmp_path / "missing.csv")]) == 2
    assert "cannot read" in capsys.readouterr().err
