"""``care-kb eval``: the simulated-operator study of shared autonomy against direct control.

    care-kb eval                                   # 4 tasks × 2 modes × 20 trials → eval/
    care-kb eval --tasks pour,drawer --trials 5 --seed 3 --out /tmp/study --json
    care-kb eval --quick                           # 1 trial of 2 short tasks (the test suite's)
    care-kb eval --operator bci                    # a shipped operator family (careful, bci, tremor)
    care-kb eval --operator careful,bci,tremor     # every trial once per family
    care-kb eval --operator noisy.toml             # another operator model (TOML)
    care-kb eval --placements wide --seed 1000     # the wide placements, a held-out seed
    care-kb eval --resume /tmp/study               # an interrupted study: the trials it lacks
    care-kb report /tmp/study                      # the report again, from the journal alone

Every argument is checked before a trial runs. Each trial's result is journalled in
``DIR/trials.jsonl`` as it ends (``DIR/study.json`` holds the study's options;
:mod:`care_kb.evaluation.journal`); report.md, the figures and results.json are written when
the study is done. Progress goes to stderr (:mod:`care_kb.progress`: a bar with the time to go
and the success so far per task and mode on a terminal, plain lines to a pipe or a file); with
``--json`` the last line on stdout is the summary object. See docs/evaluation.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from care_kb.cli.common import print_json
from care_kb.cli.options import add_option, progress_from
from care_kb.errors import UserError


def register(subparsers: argparse._SubParsersAction) -> None:
    from care_kb.evaluation.study import DEFAULT_TRIALS, EXTRA_STUDIES, GOAL_WORLD, MODES, QUICK_TASKS, TASKS

    parser = subparsers.add_parser(
        "eval",
        help="simulated-operator study: shared autonomy against direct control",
        description="Run the study headless: per trial a seeded placement, the operator model, "
        "a time limit; report.md, figures and results.json in --out.",
    )
    parser.add_argument(
        "--tasks",
        default=None,
        help=f"comma-separated, among {', '.join((*TASKS, *EXTRA_STUDIES))} "
        f"(default: {','.join(TASKS)}; with --quick: {','.join(QUICK_TASKS)})",
    )
    parser.add_argument(
        "--goal", action="append", default=None, metavar="PDDL",
        help='a goal as a task, e.g. "(filled bowl cereal)" (repeatable; beside --tasks, or alone): '
        "the simulated person plans for it and carries out each action; judged by the goal holding "
        "in the simulated world (docs/evaluation.md)",
    )
    parser.add_argument("--world", default=None, metavar="SCENE|FILE",
                        help=f"the world of the --goal trials: a built-in scene or a world file "
                        f"(default: {GOAL_WORLD})")
    parser.add_argument("--goals", default=None, metavar="FILE",
                        help="goal hypotheses (one PDDL goal a line) every trial's session recognizes, "
                        "weighing the intention posterior with the plan prior")
    parser.add_argument(
        "--modes", default=",".join(MODES), help="comma-separated: shared, direct (default both)"
    )
    add_option(parser, "--trials", "task × mode × operator family (× sweep point); in the "
               "inference study intention × noise level × family", default=str(DEFAULT_TRIALS),
               metavar="N")
    add_option(parser, "--seed", "the study seed; trial i of each cell has seed N*1000 + i (0-99 "
               "the development set, >= 1000 the held-out one: docs/evaluation.md)", default="0",
               metavar="N")
    parser.add_argument(
        "--placements",
        default="standard",
        help="placement set: standard, wide or all (default standard)",
    )
    parser.add_argument(
        "--operator",
        metavar="NAME|FILE",
        help="operator families, comma-separated: shipped names (careful, bci, tremor) or TOML files "
        "(default: careful)",
    )
    add_option(parser, "--out", "report.md, the figures, results.json and the journal (default: "
               "eval/)", default="eval", metavar="DIR")
    add_option(parser, "--workers", "on Ray's local mode (--backend ray without --address) the CPUs "
               "it starts with", default=None, metavar="N")
    add_option(parser, "--quick", "1 trial each, 45 s limit (2 short tasks unless named)")
    parser.add_argument(
        "--backend", default="local",
        help="where trials run: local (worker processes, the default) or ray (Ray's local mode, "
        "or the cluster --address names; pip install 'care-kb[cluster]')",
    )
    parser.add_argument("--address", default=None, metavar="ADDR",
                        help="with --backend ray: the Ray cluster to join (e.g. ray://head:10001)")
    parser.add_argument("--sweep", metavar="FILE.toml", default=None,
                        help="run the study at every point of a grid of operator, assistance and "
                        "placement parameters (docs/evaluation.md); the report plots against each")
    parser.add_argument(
        "--resume", metavar="DIR", default=None,
        help="go on with the study journalled in DIR (its study.json and trials.jsonl): only the "
        "trials missing there run; its options are the study's own (only --workers, --backend, "
        "--address, --json and --progress apply)",
    )
    add_option(parser, "--json", "the study's summary, one object")
    add_option(parser, "--progress")
    parser.set_defaults(func=cmd_eval)


def _int(text: str, what: str, low: int, high: int | None = None) -> int:
    try:
        value = int(text)
    except (TypeError, ValueError):
        value = None
    if value is None or value < low or (high is not None and value > high):
        bound = f"{low}..{high}" if high is not None else f">= {low}"
        raise UserError(f"--{what}: expected an integer {bound}, got {text!r}")
    return value


def _out_dir(text: str) -> Path:
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {text}: exists and is not a directory")
    parent = next((p for p in (out, *out.parents) if p.exists()), Path("."))
    if not parent.is_dir():
        raise UserError(f"--out {text}: {parent} is not a directory")
    if not os.access(parent, os.W_OK):
        raise UserError(f"--out {text}: {parent} is not writable")
    return out


def config_from_args(args: argparse.Namespace) -> Any:
    """The StudyConfig the arguments ask for; UserError on the first bad one."""
    from care_kb.evaluation.operator import load_operators
    from care_kb.evaluation.placements import placement_set_named
    from care_kb.evaluation.protocol import seed_set
    from care_kb.evaluation.study import (
        EXTRA_STUDIES,
        GOAL_WORLD,
        MAX_TRIALS,
        MODES,
        TASKS,
        TIME_LIMITS,
        StudyConfig,
        default_workers,
        goal_time_limit,
        parse_list,
        quick_config,
    )
    from care_kb.evaluation.sweep import load_sweep

    goals = tuple(dict.fromkeys(g.strip() for g in args.goal or ()))
    if any(not g for g in goals):
        raise UserError('--goal: expected a PDDL goal, e.g. "(filled bowl water)"')
    if args.world is not None and not goals:
        raise UserError("--world is the world of the --goal trials: give a --goal")
    named = TASKS if args.tasks is None and not goals else () if args.tasks is None \
        else parse_list(args.tasks, (*TASKS, *EXTRA_STUDIES), "tasks")
    tasks = (*named, *goals)
    modes = parse_list(args.modes, MODES, "modes")
    trials = _int(args.trials, "trials", 1, MAX_TRIALS)
    seed = _int(args.seed, "seed", 0, 10**9)
    seed_set(seed)
    placements = placement_set_named(args.placements)
    workers = default_workers() if args.workers is None else _int(args.workers, "workers", 1, 64)
    operators = load_operators(args.operator)
    backend, address = _backend(args)
    sweep = () if args.sweep is None else load_sweep(Path(args.sweep))
    world = args.world or GOAL_WORLD
    limits = dict(TIME_LIMITS)
    for goal in goals:  # planned now: a goal with no plan fails before a trial runs
        limits[goal] = goal_time_limit(world, goal)
    hypotheses: tuple[str, ...] = ()
    if args.goals is not None:
        from care_kb.evaluation.goal_trials import open_world
        from care_kb.symbolic.recognition_problems import kb_recognizer, read_goals

        hypotheses = tuple(read_goals(Path(args.goals)))
        kb_recognizer(open_world(world)[0], hypotheses)  # every hypothesis fits the world
    config = StudyConfig(
        tasks=tasks, modes=modes, trials=trials, seed=seed, operators=operators, workers=workers,
        placements=placements, backend=backend, address=address, sweep=sweep, time_limits=limits,
        goals=goals, world=world, hypotheses=hypotheses,
    )
    return quick_config(config, tasks_given=args.tasks is not None or bool(goals)) if args.quick else config


def _backend(args: argparse.Namespace) -> tuple[str, str | None]:
    from care_kb.evaluation.backends import BACKENDS

    if args.backend not in BACKENDS:
        raise UserError(f"--backend: unknown {args.backend!r}; expected one of: {', '.join(BACKENDS)}")
    if args.address is not None and args.backend != "ray":
        raise UserError("--address names a Ray cluster: give it with --backend ray")
    return args.backend, args.address


def _resumed(args: argparse.Namespace) -> Any:
    """The journal ``--resume DIR`` names, with the resumer's ``--workers``; the study's other
    options are its own: giving one is refused rather than silently ignored."""
    from care_kb.evaluation.journal import Journal
    from care_kb.evaluation.study import MODES, default_workers

    defaults = {"tasks": None, "goal": None, "world": None, "goals": None,
                "modes": ",".join(MODES), "trials": "20", "seed": "0",
                "placements": "standard", "operator": None, "out": "eval", "quick": False, "sweep": None}
    given = [f"--{k}" for k, default in defaults.items() if getattr(args, k) != default]
    if given:
        raise UserError(f"--resume {args.resume}: the study's options come from its study.json; "
                        f"drop {', '.join(given)} (only --workers, --backend, --address, --json and "
                        "--progress apply)")
    journal = Journal.resume(Path(args.resume))
    workers = default_workers() if args.workers is None else _int(args.workers, "workers", 1, 64)
    backend, address = _backend(args)
    journal.config = replace(journal.config, workers=workers, backend=backend, address=address)
    return journal


def cmd_eval(args: argparse.Namespace) -> int:
    from care_kb.evaluation.journal import Journal
    from care_kb.evaluation.metrics import summarize
    from care_kb.evaluation.protocol import seed_set
    from care_kb.evaluation.report import table1, write_report
    from care_kb.evaluation.study import run_extras, run_study, trial_specs

    if args.resume is not None:
        journal = _resumed(args)
        config, out = journal.config, journal.out
    else:
        config = config_from_args(args)
        out = _out_dir(args.out)
    if config.extra_studies:  # fail now, not after the simulated trials, if one is missing
        from care_kb.evaluation.study import extra_runner

        for name in config.extra_studies:
            extra_runner(name)

    if args.resume is None:
        journal = Journal.start(out, config)
    started = time.perf_counter()
    if journal.done:
        print(f"resuming {out}: {len(journal.done)} of {len(trial_specs(config))} trials journalled",
              file=sys.stderr)
    with progress_from(args) as progress:
        try:
            results = run_study(config, progress=progress, record=journal)
        finally:
            journal.close()
        extras = run_extras(config, progress)
    if config.sweep:
        from care_kb.evaluation.sweep import report_section

        extras.append(report_section(results, config.sweep))
    wall = time.perf_counter() - started
    summary = summarize(results) + [row for e in extras for row in e.rows]
    files = write_report(out, config, results, summary, wall, extras)
    if args.json:
        print_json(
            {
                "summary": summary,
                "seed": config.seed,
                "seed_set": seed_set(config.seed),
                "placements": config.placements,
                "trials": config.trials,
                "out": str(out),
                "files": [str(f) for f in files],
                "wall_seconds": round(wall, 1),
            }
        )
    else:
        for op in config.operators:
            if len(config.operators) > 1:
                print(f"\noperator {op.name}:")
            print(table1(summary, config.simulated_tasks, config.modes, op.name))
        print(f"\n{len(results)} trials ({seed_set(config.seed)} seed {config.seed}, {config.placements} "
              f"placements) in {wall:.0f} s; report in {out}/report.md")
    return 0
