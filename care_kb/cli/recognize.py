"""``care-kb recognize``: which goal is the person pursuing, given the actions seen so far?

    care-kb recognize --world w.ttl --goals goals.txt --observed "(pick bottle desk robot_arm)"
    care-kb recognize --problem blocks-p01.tar.bz2      # the field's exchange format

Goal recognition as planning (:mod:`care_kb.symbolic.recognition`): each hypothesis ranked by
how much the observations add to its optimal plan's cost. On a world the goals file holds one
PDDL goal a line; on an exchange-format problem (a directory or ``.tar.bz2``:
:mod:`care_kb.symbolic.recognition_problems`) the hypotheses and observations are its own, and
the output says whether the true goal is among the best.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from care_kb.cli.common import add_json, print_json
from care_kb.cli.worldopt import add_world, open_world
from care_kb.errors import UserError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "recognize",
        help="goal recognition: rank goal hypotheses by the observed actions (Ramírez & Geffner)",
        description="Rank goal hypotheses by how much the observed actions add to their optimal "
        "plans' cost: on the world (--goals, --observed) or on an exchange-format problem (--problem).",
    )
    add_world(parser)
    parser.add_argument("--goals", metavar="FILE", help="one PDDL goal hypothesis a line")
    parser.add_argument("--observed", metavar="ACTION", action="append", default=[],
                        help="an observed ground action, in the order seen (repeat the option)")
    parser.add_argument("--problem", metavar="PATH",
                        help="an exchange-format problem: a directory or .tar.bz2 with domain.pddl, "
                        "template.pddl, hyps.dat, obs.dat (and real_hyp.dat)")
    parser.add_argument("--time-limit", metavar="SECONDS", default="60",
                        help="planning time for the whole problem (default 60)")
    add_json(parser)
    parser.set_defaults(func=cmd_recognize)


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise UserError(f"--time-limit: expected a positive number of seconds, got {text!r}")
    return value


def cmd_recognize(args: argparse.Namespace) -> int:
    from care_kb.symbolic.recognition_problems import kb_observation, kb_recognizer, load_exchange, read_goals

    limit = _seconds(args.time_limit)
    if args.problem is not None:
        if args.goals is not None or args.observed:
            raise UserError("--problem brings its own hypotheses and observations: "
                            "drop --goals and --observed")
        problem = load_exchange(Path(args.problem), time_limit=limit)
        result = problem.recognizer.recognize(problem.observations)
        hit = None if problem.true_goal is None else problem.true_goal in result.best
        if args.json:
            print_json({"problem": problem.name, **result.to_json(), "true_goal": problem.true_goal,
                        "true_goal_among_best": hit})
            return 0
        _print(result)
        if problem.true_goal is not None:
            print(f"true goal {problem.true_goal}: {'among' if hit else 'not among'} the best")
        return 0
    if args.goals is None:
        raise UserError("expected --goals FILE (with --observed ACTION ...) or --problem PATH")
    kb = open_world(args).kb
    recognizer = kb_recognizer(kb, read_goals(Path(args.goals)), time_limit=limit)
    observations = [kb_observation(kb, text) for text in args.observed]
    result = recognizer.recognize(observations)
    if args.json:
        print_json(result.to_json())
    else:
        _print(result)
    return 0


def _print(result: object) -> None:
    from care_kb.symbolic.recognition import Recognition

    assert isinstance(result, Recognition)
    seen = ", ".join(str(o) for o in result.observations) or "nothing"
    print(f"observed: {seen}" + ("" if result.explained else " (no hypothesis explains it: the prior)"))
    for g in result.goals:
        extra = "unreachable" if g.cost == float("inf") else (
            "not with these observations" if g.cost_observed == float("inf")
            else f"plan {g.cost:.0f}, with the observations {g.cost_observed:.0f}")
        print(f"  {g.probability:6.3f}  {g.goal}  ({extra})")
