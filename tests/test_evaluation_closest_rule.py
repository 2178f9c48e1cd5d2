"""The closest-object rule's fair tie-break: nearest first, ties by a random order drawn from
the trial's seed — the same seed the same choice, and over seeds each tied action wins."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from care_kb.evaluation.closest_rule import TIE, SeededTieBreak
from care_kb.evaluation.inference import InferenceSpec, run_inference_trial

WIPE, PLACE = "(wipe sponge table robot_arm)", "(place sponge table robot_arm)"


@dataclass(frozen=True)
class C:
    action: str
    distance: float


def test_without_a_tie_the_nearest_wins_whatever_the_seed() -> None:
    ranked = [C("(pick b desk m)", 0.10), C("(pick a desk m)", 0.10 + 10 * TIE)]
    assert {SeededTieBreak(s).choose(ranked) for s in range(50)} == {"(pick b desk m)"}
    assert SeededTieBreak(0).choose([]) == ""


def test_a_tie_is_broken_the_same_way_for_the_same_seed() -> None:
    tied = [C(PLACE, 0.2), C(WIPE, 0.2 + TIE / 2)]
    for seed in range(20):
        first = SeededTieBreak(seed).choose(tied)
        assert SeededTieBreak(seed).choose(list(reversed(tied))) == first  # not by order given
        rule = SeededTieBreak(seed)
        assert [rule.choose(tied) for _ in range(5)] == [first] * 5  # kept within a trial


def test_over_seeds_each_tied_action_wins_about_half_the_time() -> None:
    """Not by name: "place" sorts first, yet "wipe" wins in about half of 400 seeds (binomial,
    p = ½: 200 ± 10 std; the bounds are ±5 std)."""
    tied = [C(PLACE, 0.2), C(WIPE, 0.2)]
    wins = sum(SeededTieBreak(s).choose(tied) == WIPE for s in range(400))
    assert 150 <= wins <= 250


def test_three_tied_actions_are_all_reachable() -> None:
    tied = [C(a, 0.3) for a in ("(a)", "(b)", "(c)")]
    assert {SeededTieBreak(s).choose(tied) for s in range(60)} == {"(a)", "(b)", "(c)"}


@pytest.mark.parametrize(("seed", "wipe_first"), [(7, True), (9, False)])
def test_on_the_pipeline_the_seed_decides_the_sponge_table_tie(seed: int, wipe_first: bool) -> None:
    """Wiping the table and putting the sponge on it share their focus: by name the rule says
    place all along; seeded, seed 7 orders wipe first and seed 9 place (a property of the two
    seeds, checked first), and the rule's accuracy on a wiping trial follows."""
    rule = SeededTieBreak(seed)
    assert (rule.priority(WIPE) < rule.priority(PLACE)) is wipe_first
    trial = run_inference_trial(InferenceSpec("sponge_table", "wipe table", 0.1, 0, seed))
    assert trial.closest_accuracy == 0.0  # ties by name: place
    assert trial.closest_seeded_accuracy == (1.0 if wipe_first else 0.0)
