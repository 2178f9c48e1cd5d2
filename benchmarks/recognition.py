"""Goal recognition accuracy by observability, and the time an update takes (issue 20, item 5).

    python benchmarks/recognition.py [--quick] [--seed N] --json

Problems of our own making, in two domains:

- ``blocks``: a blocks world of six blocks in random stacks (seeded), five hypotheses each a
  random tower of three blocks, one of them true;
- ``two_cups``: the CARE domain on the built-in ``two_cups`` world (a bottle of water, a cup of
  juice, an empty cup, an empty cereal bowl), five hypotheses (fill the empty cup; fill it and
  put the bottle back; fill it and take it; hold the full cup; hold the bowl), each in turn the
  true one — goals that share their first actions, as a person's do.

The observations are an optimal plan for the true goal (up-pyperplan, A* + LM-cut), of which
10, 30, 50, 70 and 100 % of the actions are kept (at least one, in their order, drawn at
random) — the field's observability levels. In the ``+detours`` cases the person is not
optimal: before each action of the plan, with probability 0.3, they make a detour — an
applicable action and the one that undoes it (pick a block up and put it back; take a cup and
set it down), found with unified-planning's sequential simulator — and the observations are
drawn from that longer plan. Per domain and level: how often the true goal is
among the most probable (``accuracy``), the mean number tied there (``spread``: 1 is a single
answer; guessing among all five has spread 5 and accuracy 1), and the posterior's mass on the
true goal. Baseline: the prior (uniform) — accuracy 1 with spread 5, mass 0.2. Time: a cold
recognition (nothing observed yet: c(G) planned for every hypothesis) and an update (one more
observation, the costs before it cached: one search per hypothesis), medians in ms.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from care_kb.cli.options import add_option, progress_from
from care_kb.kb import KnowledgeBase
from care_kb.symbolic.recognition import Hypothesis, Observation, Recognizer, optimal_plan
from care_kb.symbolic.recognition_problems import kb_recognizer

LEVELS = (0.1, 0.3, 0.5, 0.7, 1.0)
BLOCKS_DOMAIN = Path(__file__).parents[1] / "tests" / "data" / "recognition" / "blocks" / "domain.pddl"
CUPS_GOALS = ("(filled cup_empty water)", "(and (filled cup_empty water) (on bottle desk))",
              "(and (filled cup_empty water) (bound cup_empty robot_arm))",
              "(bound cup_full robot_arm)", "(bound cereal_bowl robot_arm)")


@dataclass
class Case:
    recognizer: Recognizer
    true: int
    plan: list[Observation]


def blocks_problem(rng: np.random.Generator, n_blocks: int = 6, n_goals: int = 5
                   ) -> tuple[Any, list[Hypothesis]]:
    from unified_planning.io import PDDLReader

    names = [chr(ord("a") + i) for i in range(n_blocks)]
    order = list(rng.permutation(names))
    init, stacks = ["(handempty)"], []
    while order:  # random stacks: each block on the table or on the one before it
        height = int(rng.integers(1, 4))
        stacks.append(order[:height])
        order = order[height:]
    for stack in stacks:
        init.append(f"(ontable {stack[0]})")
        init += [f"(on {top} {below})" for below, top in itertools.pairwise(stack)]
        init.append(f"(clear {stack[-1]})")
    text = (f"(define (problem b) (:domain blocks) (:objects {' '.join(names)} - block) "
            f"(:init {' '.join(init)}) (:goal (and)))")
    problem = PDDLReader().parse_problem_string(BLOCKS_DOMAIN.read_text(), text)
    on = problem.fluent("on")
    goals: list[Hypothesis] = []
    seen: set[tuple[str, ...]] = set()
    while len(goals) < n_goals:
        tower = tuple(str(x) for x in rng.choice(names, size=3, replace=False))
        if tower in seen:
            continue
        seen.add(tower)
        text_goal = f"(on {tower[0]} {tower[1]}), (on {tower[1]} {tower[2]})"
        goals.append(Hypothesis(text_goal, (on(problem.object(tower[0]), problem.object(tower[1])),
                                            on(problem.object(tower[1]), problem.object(tower[2])))))
    return problem, goals


def cases(domain: str, count: int, rng: np.random.Generator) -> list[Case]:
    out: list[Case] = []
    if domain == "blocks":
        while len(out) < count:
            problem, goals = blocks_problem(rng)
            true = int(rng.integers(len(goals)))
            plan = optimal_plan(problem, goals[true].goals)
            if plan:  # a goal that already holds has nothing to observe
                out.append(Case(Recognizer(problem, goals), true, plan))
        return out
    kb = KnowledgeBase.from_scene("two_cups")
    for i in range(count):
        recognizer = kb_recognizer(kb, CUPS_GOALS)
        true = i % len(CUPS_GOALS)
        plan = optimal_plan(recognizer.problem, recognizer.hypotheses[true].goals)
        assert plan, CUPS_GOALS[true]
        out.append(Case(recognizer, true, plan))
    return out


DETOUR_RATE = 0.3


def with_detours(problem: Any, plan: list[Observation], rng: np.random.Generator,
                 rate: float = DETOUR_RATE) -> list[Observation]:
    """``plan`` with reversible detours: before each action, with probability ``rate``, an
    applicable action and one that brings the state back (the plan stays valid after it)."""
    from unified_planning.shortcuts import SequentialSimulator

    out: list[Observation] = []
    with SequentialSimulator(problem=problem) as sim:
        state = sim.get_initial_state()
        for step in plan:
            if rng.random() < rate:
                options = list(sim.get_applicable_actions(state))
                for k in rng.permutation(len(options)):
                    action, params = options[int(k)]
                    there = sim.apply(state, action, params)
                    back = [(b, q) for b, q in sim.get_applicable_actions(there)
                            if sim.apply(there, b, q) == state]
                    if back:
                        out.append(Observation(action.name, tuple(str(x) for x in params)))
                        b, q = back[0]
                        out.append(Observation(b.name, tuple(str(x) for x in q)))
                        break
            action = problem.action(step.action)
            params = tuple(problem.object(a) for a in step.args)
            state = sim.apply(state, action, params)
            out.append(step)
    return out


def observed(plan: list[Observation], level: float, rng: np.random.Generator) -> list[Observation]:
    k = max(1, round(level * len(plan)))
    keep = sorted(rng.choice(len(plan), size=k, replace=False))
    return [plan[i] for i in keep]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_option(parser, "--quick", "5 problems per domain instead of 20")
    add_option(parser, "--seed", "of the problems, the hypotheses and the observations drawn", type=int,
               default=0)
    add_option(parser, "--json", "one per domain and level, one per domain's times (the output "
               "without it too)")
    add_option(parser, "--progress")
    args = parser.parse_args()
    count = 5 if args.quick else 20
    domains = (("blocks", False), ("blocks", True), ("two_cups", False), ("two_cups", True))
    progress = progress_from(args)  # success: the true goal among the most probable at every level
    progress.start("recognition", count * len(domains))
    for domain, detours in domains:
        rng = np.random.default_rng([args.seed, len(domain), detours])
        rows: dict[float, list[tuple[bool, int, float]]] = {lv: [] for lv in LEVELS}
        cold, update = [], []
        name = domain + ("+detours" if detours else "")
        for case in cases(domain, count, rng):
            goal = case.recognizer.hypotheses[case.true].text
            plan = with_detours(case.recognizer.problem, case.plan, rng) if detours else case.plan
            for level in LEVELS:
                obs = observed(plan, level, rng)
                started = time.perf_counter()
                case.recognizer.recognize(obs[:-1])  # the first time: every c(G) planned, cold
                if level == LEVELS[0]:
                    cold.append((time.perf_counter() - started) * 1e3)
                started = time.perf_counter()
                result = case.recognizer.recognize(obs)  # one observation more: an update
                update.append((time.perf_counter() - started) * 1e3)
                mass = next(g.probability for g in result.goals if g.goal == goal)
                rows[level].append((goal in result.best, len(result.best), mass))
            progress.advance(f"{name}: true goal {goal}", all(rows[lv][-1][0] for lv in LEVELS), name)
        for level, outcomes in rows.items():
            progress.echo(json.dumps({
                "bench": "recognition", "case": f"{name}@{round(level * 100)}%", "problems": len(outcomes),
                "accuracy": round(sum(o[0] for o in outcomes) / len(outcomes), 3),
                "spread": round(statistics.mean(o[1] for o in outcomes), 2),
                "true_mass": round(statistics.mean(o[2] for o in outcomes), 3),
                "baseline": "uniform prior", "baseline_spread": 5, "baseline_true_mass": 0.2,
            }))
        progress.echo(json.dumps({"bench": "recognition", "case": f"{name}:time", "cold_median_ms": round(
            statistics.median(cold), 2), "update_median_ms": round(statistics.median(update), 2),
            "updates": len(update), "loadavg": [round(x, 2) for x in os.getloadavg()]}))
    progress.finish()


if __name__ == "__main__":
    main()
