"""The inference study's 95 % intervals (a percentile bootstrap over trials): cases worked out
by hand, properties over random samples, and the intervals in the summary and the report."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.evaluation.inference import InferenceTrial, markdown, per_intention, summarize
from care_kb.evaluation.inference_intervals import bootstrap_mean, cell_intervals, paired_difference, percent

fractions = st.lists(st.floats(0.0, 1.0), min_size=1, max_size=30)


def test_all_equal_data_give_a_zero_width_interval_at_that_value() -> None:
    i = bootstrap_mean([0.7] * 12)
    assert (i.mean, i.low, i.high) == (0.7, 0.7, 0.7)
    assert bootstrap_mean([0.25]) == bootstrap_mean([0.25] * 3)  # one trial: no spread to see
    d = paired_difference([0.9, 0.8, 0.6], [0.4, 0.3, 0.1])  # every trial 0.5 apart
    assert (d.low, d.high) == pytest.approx((0.5, 0.5))


def test_two_values_the_interval_spans_both() -> None:
    # resampling (0, 1) gives means 0, 0.5, 1 with chances 1/4, 1/2, 1/4: the 2.5th and
    # 97.5th percentiles of 2000 such means are 0 and 1
    i = bootstrap_mean([0.0, 1.0])
    assert (i.mean, i.low, i.high) == (0.5, 0.0, 1.0)


def test_a_known_small_sample() -> None:
    # (0, 0, 0, 1): a resample's mean is k/4, k ~ Binomial(4, 1/4): P(k = 0) = 0.316,
    # P(k ≤ 2) = 0.949, P(k ≤ 3) = 0.996 — so the 2.5th percentile is 0 and the 97.5th 3/4
    # (2000 resamples put the empirical P(k ≤ 2) within ±0.015 of 0.949, well clear of 0.975)
    i = bootstrap_mean([0.0, 0.0, 0.0, 1.0])
    assert (i.mean, i.low, i.high) == (0.25, 0.0, 0.75)


def test_the_interval_is_a_function_of_the_data_and_the_seed() -> None:
    data = [0.2, 0.9, 0.55, 0.7, 1.0, 0.35]
    assert bootstrap_mean(data) == bootstrap_mean(list(data))
    assert bootstrap_mean(data, seed=3) == bootstrap_mean(data, seed=3)
    assert bootstrap_mean(data, seed=3) != bootstrap_mean(data, seed=4)  # seeded, not fixed by hand


def test_the_paired_difference_resamples_trials_together() -> None:
    # posterior and closest rule move together over trials: the difference is steady (0.2 or
    # 0.3 each trial) while each rule alone spans much more
    a = [0.3, 0.9, 0.5, 1.0, 0.4, 0.8]
    b = [0.1, 0.6, 0.3, 0.7, 0.2, 0.5]
    d = paired_difference(a, b)
    assert d.mean == pytest.approx(0.25)
    assert 0.2 <= d.low < d.high <= 0.3
    assert bootstrap_mean(a).high - bootstrap_mean(a).low > 2 * (d.high - d.low)


def test_bad_input_is_refused_with_one_clear_error() -> None:
    with pytest.raises(ValueError, match="non-empty"):
        bootstrap_mean([])
    with pytest.raises(ValueError, match="finite"):
        bootstrap_mean([0.5, float("nan")])
    with pytest.raises(ValueError, match="same length"):
        paired_difference([0.5, 0.6], [0.5])
    with pytest.raises(ValueError, match="level"):
        bootstrap_mean([0.5], level=1.0)
    with pytest.raises(ValueError, match="resamples"):
        bootstrap_mean([0.5], resamples=0)


@settings(max_examples=60, deadline=None)
@given(fractions)
def test_the_interval_lies_within_the_data(values: list[float]) -> None:
    i = bootstrap_mean(values, resamples=200)
    assert min(values) - 1e-12 <= i.low <= i.high <= max(values) + 1e-12
    assert i.mean == pytest.approx(sum(values) / len(values))


@settings(max_examples=60, deadline=None)
@given(fractions, st.floats(-1.0, 1.0))
def test_shifting_the_data_shifts_the_interval(values: list[float], shift: float) -> None:
    i = bootstrap_mean(values, resamples=200)
    j = bootstrap_mean([v + shift for v in values], resamples=200)
    assert (j.low, j.high) == pytest.approx((i.low + shift, i.high + shift), abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(fractions)
def test_a_rule_against_itself_differs_by_nothing(values: list[float]) -> None:
    d = paired_difference(values, values, resamples=200)
    assert (d.mean, d.low, d.high) == (0.0, 0.0, 0.0)


def _trial(accuracy: float, closest: float, index: int) -> InferenceTrial:
    return InferenceTrial("pouring", "pick bottle", "(pick bottle desk robot_arm)", 0.25, index, index,
                          2.0, 200, "engaged", accuracy, closest, accuracy, 1.0, None, [], 0.1,
                          closest_seeded_accuracy=closest)


def test_the_summary_and_the_report_carry_the_intervals() -> None:
    trials = [_trial(a, c, i) for i, (a, c) in enumerate([(1.0, 0.5), (0.8, 0.5), (0.9, 0.2)])]
    row = summarize(trials)[0]
    expected = cell_intervals([1.0, 0.8, 0.9], [0.5, 0.5, 0.2], [0.5, 0.5, 0.2])
    assert {k: row[k] for k in expected} == expected
    low, high = row["posterior_ci"]
    assert 0.8 <= low < row["posterior_accuracy"] < high <= 1.0
    assert row["posterior_minus_seeded"]["mean"] == pytest.approx(0.5)
    text = markdown([row], per_intention(trials))
    cell = percent({"mean": row["posterior_accuracy"], "low": low, "high": high})
    assert f"| 3 | {cell} |" in text  # the summary table's posterior column, with its interval
    assert percent(row["posterior_minus_seeded"], signed=True) in text
    assert "95 % interval" in text
    assert per_intention(trials)[0]["posterior_ci"] == [low, high]


def test_percent_formats_a_rate_and_a_difference() -> None:
    assert percent({"mean": 0.9333, "low": 0.8667, "high": 1.0}) == "93.3% [86.7, 100.0]"
    assert percent({"mean": 0.41, "low": 0.301, "high": 0.523}, signed=True) == "+41.0 [+30.1, +52.3]"
