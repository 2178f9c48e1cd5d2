"""The seed protocol (issue 15 item 3): development and held-out study seeds by a fixed rule,
seeds of neither set refused, and a report that names its set and gives every success rate
with its Wilson 95 % interval."""

from __future__ import annotations

import pytest

from care_kb.errors import UserError
from care_kb.evaluation.metrics import summarize
from care_kb.evaluation.protocol import seed_set
from care_kb.evaluation.report import markdown, success_cell, wilson
from care_kb.evaluation.study import StudyConfig, trial_specs
from care_kb.evaluation.trial import TrialResult


@pytest.mark.parametrize("seed, expected", [(0, "development"), (7, "development"), (99, "development"),
                                            (1000, "held-out"), (1001, "held-out"), (10**9, "held-out")])
def test_seed_sets(seed: int, expected: str) -> None:
    assert seed_set(seed) == expected


@pytest.mark.parametrize("seed", [100, 500, 999, -1])
def test_seeds_of_neither_set_are_refused(seed: int) -> None:
    with pytest.raises(UserError, match="--seed"):
        seed_set(seed)
    with pytest.raises(UserError, match="--seed"):
        trial_specs(StudyConfig(tasks=("drawer",), trials=1, seed=seed))


def test_trial_specs_carry_the_placement_set_and_refuse_a_bad_one() -> None:
    config = StudyConfig(tasks=("drawer",), modes=("shared",), trials=2, seed=1000, placements="wide")
    specs = trial_specs(config)
    assert [(s.seed, s.placements) for s in specs] == [(1_000_000, "wide"), (1_000_001, "wide")]
    with pytest.raises(UserError, match="--placements"):
        trial_specs(StudyConfig(tasks=("drawer",), trials=1, placements="huge"))


def test_wilson_by_hand() -> None:
    # 2 of 3: p = 2/3, z = 1.96 -> centre 0.5731, half-width 0.3654 (worked by hand)
    lo, hi = wilson(2, 3)
    assert lo == pytest.approx(0.2077, abs=1e-3) and hi == pytest.approx(0.9385, abs=1e-3)
    # 20 of 20: the lower bound n / (n + z²) = 20 / 23.8416
    assert wilson(20, 20) == pytest.approx((20 / 23.8416, 1.0), abs=1e-4)
    assert success_cell(2, 3) == "2/3 (67 %; 21–94 %)"


def _trial(index: int, success: bool, variant: str, placements: str) -> TrialResult:
    return TrialResult(task="drawer", mode="shared", index=index, seed=1000 * 1000 + index, variant=variant,
                       placement={}, success=success, kb_success=success, seconds=12.0, time_limit=40.0,
                       path_length=1.0, effort=1.0, corrections=0, ik_failures=0, safety_holds=0,
                       completed=[], subgoals=[], judge={}, events={}, wall_seconds=1.0,
                       placements=placements)


def test_the_report_names_its_sets_and_gives_intervals() -> None:
    results = [_trial(0, True, "wide-facing", "wide"), _trial(1, True, "wide-away", "wide"),
               _trial(2, False, "wide-facing", "wide")]
    config = StudyConfig(tasks=("drawer",), modes=("shared",), trials=3, seed=1000, placements="wide")
    text = markdown(config, results, summarize(results), [], 10.0)
    assert "**Seed set: held-out**" in text and "**Placements: wide**" in text
    assert "| Drawer opening | 2/3 (67 %; 21–94 %) |" in text
    assert "| drawer | shared | wide-facing | 1/2 (50 %; 9–91 %) |" in text
    assert "| drawer | shared | wide-away | 1/1 (100 %; 21–100 %) |" in text
    assert "| drawer | shared | 1000002 | wide | wide-facing | 12 | 0 | – |" in text  # the one failure
    assert "| 1000000 |" not in text and "| 1000001 |" not in text
    dev = markdown(StudyConfig(tasks=("drawer",), modes=("shared",), trials=3, seed=3), results,
                   summarize(results), [], 10.0)
    assert "**Seed set: development**" in dev
