"""Goal recognition as planning: hand-checked costs and posteriors on a small blocks world, the
exchange format (directory and .tar.bz2), the KB's own domain, the CLI and its refusals."""

from __future__ import annotations

import io
import json
import math
import shutil
import tarfile
from pathlib import Path

import pytest

from care_kb.cli.main import main
from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.symbolic.recognition import Observation
from care_kb.symbolic.recognition_problems import (
    ExchangeProblem,
    kb_observation,
    kb_recognizer,
    load_exchange,
)

BLOCKS = Path(__file__).parent / "data" / "recognition" / "blocks"
"""Four blocks on the table; hypotheses (on a b)∧(on b c), (on c d), (on d a)∧(on b c), (on a d);
observed: (pick-up b), (stack b c); the true goal the first."""


@pytest.fixture(scope="module")
def blocks() -> ExchangeProblem:
    return load_exchange(BLOCKS)


def test_costs_by_hand(blocks: ExchangeProblem) -> None:
    r = blocks.recognizer
    obs = blocks.observations
    # (on a b)∧(on b c): pick-up b, stack b c, pick-up a, stack a b — the observations are its start
    assert r.cost(0, ()) == 4 and r.cost(0, obs) == 4
    # (on c d): 2 alone; embedding the tower b-on-c costs 2 more (c first, then b onto it)
    assert r.cost(1, ()) == 2 and r.cost(1, obs) == 4
    assert r.cost(3, ()) == 2 and r.cost(3, obs) == 4


def test_posterior_by_hand_and_the_true_goal_among_the_best(blocks: ExchangeProblem) -> None:
    result = blocks.recognizer.recognize(blocks.observations)
    p = {g.goal: g.probability for g in result.goals}
    # weights e^0, e^-2, e^0, e^-2 (beta 1): the two towers with b on c share the mass
    assert p["(on a b), (on b c)"] == pytest.approx(1 / (2 + 2 * math.exp(-2)))
    assert p["(on c d)"] == pytest.approx(math.exp(-2) / (2 + 2 * math.exp(-2)))
    assert sum(p.values()) == pytest.approx(1.0)
    assert set(result.best) == {"(on a b), (on b c)", "(on d a), (on b c)"}
    assert blocks.true_goal in result.best and result.explained


def test_with_nothing_observed_every_reachable_goal_is_as_likely(blocks: ExchangeProblem) -> None:
    result = blocks.recognizer.recognize(())
    assert [g.probability for g in result.goals] == pytest.approx([0.25] * 4)


def test_the_order_of_the_observations_matters(blocks: ExchangeProblem) -> None:
    r = blocks.recognizer
    backwards = (Observation("stack", ("b", "c")), Observation("pick-up", ("b",)))
    # b stacked first (picked up before it), then picked up again: unstack, put down, pick up
    assert r.cost(0, backwards) > r.cost(0, blocks.observations)


def test_costs_are_cached_one_search_per_hypothesis_and_observation_prefix(blocks: ExchangeProblem) -> None:
    fresh = load_exchange(BLOCKS).recognizer
    fresh.recognize(blocks.observations[:1])
    searches = fresh.searches
    assert searches == 8  # c(G) and c(G, O) for 4 hypotheses
    fresh.recognize(blocks.observations[:1])
    assert fresh.searches == searches  # asked again: nothing planned
    fresh.recognize(blocks.observations)
    assert fresh.searches == searches + 4  # one more observation: one search per hypothesis


def test_an_unreachable_hypothesis_gets_nothing(tmp_path: Path) -> None:
    shutil.copytree(BLOCKS, tmp_path / "p")
    with (tmp_path / "p" / "hyps.dat").open("a") as f:
        f.write("(on a a)\n")  # a block on itself: no action makes it
    problem = load_exchange(tmp_path / "p")
    result = problem.recognizer.recognize(problem.observations)
    assert {g.goal: g.probability for g in result.goals}["(on a a)"] == 0.0
    assert math.isinf(result.goals[-1].cost)


def test_the_archive_gives_what_the_directory_gives(tmp_path: Path, blocks: ExchangeProblem) -> None:
    archive = tmp_path / "blocks-p01.tar.bz2"
    with tarfile.open(archive, "w:bz2") as tar:
        tar.add(BLOCKS, arcname="blocks-p01")
    packed = load_exchange(archive)
    a = packed.recognizer.recognize(packed.observations)
    b = blocks.recognizer.recognize(blocks.observations)
    assert [(g.goal, g.probability) for g in a.goals] == [(g.goal, g.probability) for g in b.goals]
    assert packed.true_goal == blocks.true_goal and packed.name == "blocks-p01"


def test_an_archive_reaching_outside_itself_is_refused(tmp_path: Path) -> None:
    archive = tmp_path / "evil.tar.bz2"
    with tarfile.open(archive, "w:bz2") as tar:
        data = b"(define (domain x))"
        info = tarfile.TarInfo("../outside.pddl")
        info.size = len(data)
        tar.addfile(info, io.BytesIO(data))
    with pytest.raises(UserError, match="unsafe member"):
        load_exchange(archive)
    assert not (tmp_path.parent / "outside.pddl").exists()


@pytest.mark.parametrize("edit, message", [
    (("obs.dat", "(stack b c\n"), "obs.dat line 1: expected one ground action"),
    (("obs.dat", "(stack b zz)\n"), "unknown object 'zz'"),
    (("obs.dat", "(fly b)\n"), "observed action 'fly' is not in the domain"),
    (("obs.dat", "(stack b)\n"), "stack takes 2 argument"),
    (("hyps.dat", "(on a b) (on b c)\n"), "hyps.dat line 1: expected atoms separated by commas"),
    (("hyps.dat", "(under a b)\n"), "unknown predicate 'under'"),
    (("real_hyp.dat", "(on d c)\n"), "real_hyp.dat names no hypothesis"),
    (("template.pddl", "(define (problem p) (:domain blocks) (:objects a - block) (:init) (:goal (and)))"),
     "template.pddl has no <HYPOTHESIS>"),
])
def test_bad_problems_are_refused_in_one_line(tmp_path: Path, edit: tuple[str, str], message: str) -> None:
    shutil.copytree(BLOCKS, tmp_path / "p")
    (tmp_path / "p" / edit[0]).write_text(edit[1])
    with pytest.raises(UserError, match=message):
        load_exchange(tmp_path / "p")


def test_a_missing_file_and_the_time_limit_are_named(tmp_path: Path) -> None:
    shutil.copytree(BLOCKS, tmp_path / "p")
    (tmp_path / "p" / "obs.dat").unlink()
    with pytest.raises(UserError, match=r"missing obs\.dat"):
        load_exchange(tmp_path / "p")
    problem = load_exchange(BLOCKS, time_limit=1e-6)
    with pytest.raises(UserError, match=r"time limit \(1e-06 s\) was hit"):
        problem.recognizer.recognize(problem.observations)


# ----------------------------------------------------------------------------- the KB's domain
def test_on_the_pouring_world_a_picked_bottle_points_to_pouring() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    goals = ["(filled bowl water)", "(on bottle desk)", "(bound bowl robot_arm)"]
    recognizer = kb_recognizer(kb, goals)
    before = recognizer.recognize(())
    picked = recognizer.recognize([kb_observation(kb, "(pick bottle desk robot_arm)")])
    p0 = {g.goal: g.probability for g in before.goals}
    p1 = {g.goal: g.probability for g in picked.goals}
    assert p1["(filled bowl water)"] > p0["(filled bowl water)"]
    assert picked.best == ("(filled bowl water)",)
    # picking the bottle is on the way to pouring (plan pick, pour), off the way to holding the bowl
    pour = goals.index("(filled bowl water)")
    assert recognizer.cost(pour, ()) == recognizer.cost(pour, picked.observations)
    with pytest.raises(UserError, match="unknown action 'fly'"):
        kb_observation(kb, "(fly bottle)")


def test_cli_on_a_world_and_on_a_problem(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    goals = tmp_path / "goals.txt"
    goals.write_text("# what the person may want\n(filled bowl water)\n(bound bowl robot_arm)\n")
    picked = "(pick bottle desk robot_arm)"
    assert main(["recognize", "--goals", str(goals), "--observed", picked, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["best"] == ["(filled bowl water)"] and out["observations"] == ["(pick bottle desk robot_arm)"]
    assert main(["recognize", "--problem", str(BLOCKS), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["true_goal_among_best"] is True and out["true_goal"] == "(on a b), (on b c)"


@pytest.mark.parametrize("args, message", [
    ([], "expected --goals FILE"),
    (["--problem", str(BLOCKS), "--goals", "x"], "--problem brings its own hypotheses"),
    (["--problem", "/nonexistent/p"], "no such file or directory"),
    (["--goals", "/nonexistent/goals.txt"], "cannot read it"),
    (["--problem", str(BLOCKS), "--time-limit", "0"], "--time-limit: expected a positive number"),
])
def test_cli_refuses_bad_input_in_one_line(args: list[str], message: str,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["recognize", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_the_next_actions_are_those_after_the_observed_ones_on_each_goals_plan(
        blocks: ExchangeProblem) -> None:
    r = load_exchange(BLOCKS).recognizer
    result = r.recognize(blocks.observations)  # (pick-up b), (stack b c)
    p = {g.goal: g.probability for g in result.goals}
    nxt = r.next_actions(result)
    # the tower a-b-c goes on with a (b had to be on c first); (on c d) is reached only by
    # stacking c before b is put on it: nothing of it is left after the observations
    assert nxt["(pick-up a)"] >= p["(on a b), (on b c)"] - 1e-12
    assert "(pick-up c)" not in nxt and "(stack c d)" not in nxt
    assert sum(nxt.values()) <= 1.0 + 1e-9
    first = r.next_actions(r.recognize(()))  # nothing observed: each plan's first action
    assert first["(pick-up b)"] >= 0.25 - 1e-12 and first.get("(pick-up c)", 0.0) >= 0.25 - 1e-12
