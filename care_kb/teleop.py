"""``python -m care_kb.teleop`` (also ``care-kb teleop``): teleoperate the simulated arm with shared autonomy.

With no arguments and no display it runs headless: the simulated person performs the default
scene's task, a status line that fits the terminal shows who drives, the time, activity,
phase and the most probable candidates, then a summary; exit code 0 on success or when the
person stops it (``q``), 1 on failure. With a person's device (keyboard, SpaceMouse, LSL) or
``--realtime`` the loop follows the wall clock at ``--rate`` Hz; ``--view`` serves a live 3-D
view in the browser; ``--sound`` plays cues. ``--json`` ends with the summary as one JSON
object on the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from pathlib import Path

from care_kb.control.goal_task import goal_task
from care_kb.control.pacing import MAX_RATE
from care_kb.control.report import StepReport
from care_kb.control.run import DEFAULT_RATE, RunSummary, run
from care_kb.control.session import MODES, Session
from care_kb.control.tasks import DEFAULT_TASK_OF_SCENE, TASKS, Task, task
from care_kb.devices.base import DofMask, InputDevice
from care_kb.devices.factory import DEVICE_SPECS, open_device
from care_kb.devices.scripted import ScriptedOperator
from care_kb.devices.threaded import ThreadedDevice
from care_kb.errors import UserError
from care_kb.evaluation.operator import default_operator, make_operator
from care_kb.evaluation.outcomes import judge_for
from care_kb.kb.loading import scene_names
from care_kb.symbolic.recognition_problems import read_goals
from care_kb.terminal import status_printer

DEFAULT_SCENE = "pouring"
DEFAULT_SPECS = tuple(s.split(":", 1)[0] for s in DEVICE_SPECS)
SIMULATED = ("scripted", "replay")
"""Inputs that are not a person at a device: unpaced unless ``--realtime``."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """teleop's options, shared by ``python -m care_kb.teleop`` and ``care-kb teleop``."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scene", help=f"built-in scene (default {DEFAULT_SCENE})")
    where.add_argument("--world", type=Path, help="a world file (Turtle)")
    parser.add_argument("--mode", default="shared", help="shared (default) or direct")
    parser.add_argument("--input", default="auto", help="auto|keyboard|spacemouse|lsl|scripted|replay:FILE")
    parser.add_argument("--task", help=f"one of {', '.join(TASKS)} "
                        "(default: the scene's; alone, it picks its own scene)")
    parser.add_argument("--goal", help="a PDDL goal instead of a task, e.g. \"(filled bowl water)\": "
                        "the simulated person plans for it and carries out each action (shared mode)")
    parser.add_argument("--dof", default=None, help="xyz (default: rotations off) or xyzrpy")
    parser.add_argument("--gui", action="store_true", help="show the PyBullet GUI")
    parser.add_argument("--seconds", type=float, default=120.0, help="time limit (seconds of simulated time)")
    parser.add_argument("--rate", type=float, default=DEFAULT_RATE,
                        help=f"control rate in Hz (default {DEFAULT_RATE:g}; up to {MAX_RATE:g})")
    parser.add_argument("--realtime", action="store_true",
                        help="follow the wall clock with scripted or replayed input too")
    parser.add_argument("--view", action="store_true", help="serve a live 3-D view in the browser")
    parser.add_argument("--view-host", default="127.0.0.1",
                        help="address the view listens on (default loopback)")
    parser.add_argument("--view-port", type=int, default=8080, help="port of the view (default 8080)")
    parser.add_argument("--sound", action="store_true", help="cues on engage, phase change and completion")
    parser.add_argument("--goals", type=Path, metavar="FILE",
                        help="goal hypotheses, one PDDL goal a line: the status line and the log "
                        "carry the most probable (goal recognition from the activities completed)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--log", type=Path, help="write one JSON line per step")
    parser.add_argument("--snapshot", type=Path, help="write PNG snapshots (start, end) into DIR")
    parser.add_argument("--json", action="store_true", help="end with the summary as one JSON line")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m care_kb.teleop", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return parser


def _validate(args: argparse.Namespace) -> tuple[str, str]:
    if args.mode not in MODES:
        raise UserError(f"unknown mode {args.mode!r}; expected one of: {', '.join(MODES)}")
    if args.task is not None:
        task(args.task)  # unknown task → UserError with the valid ones
    if args.goal is not None and (args.task is not None or args.mode != "shared"):
        raise UserError("--goal is a task of its own, in shared mode: drop --task"
                        if args.task is not None else "--goal runs in shared mode only (a direct-mode "
                        "person for each planned action is not built yet)")
    # A task named alone runs in its own scene (``--task wipe`` means the wiping scene).
    default_scene = TASKS[args.task].scene if args.task else DEFAULT_SCENE
    scene = str(args.world) if args.world else (args.scene or default_scene)
    if not args.world and scene not in scene_names():
        raise UserError(f"unknown scene {scene!r}; expected one of: {', '.join(scene_names())}")
    name = args.task or DEFAULT_TASK_OF_SCENE.get(Path(scene).stem, "pick-place")
    spec = args.input.split(":", 1)[0]
    if spec not in DEFAULT_SPECS:
        raise UserError(f"unknown input {args.input!r}; expected one of: {', '.join(DEFAULT_SPECS)}")
    if args.dof is not None:
        DofMask.parse(args.dof)
    if not (args.seconds > 0):
        raise UserError(f"--seconds must be positive, got {args.seconds}")
    if not (0 < args.rate <= MAX_RATE):
        raise UserError(f"--rate must be a number of Hz in (0, {MAX_RATE:g}], got {args.rate}")
    if not (0 < args.view_port < 65536):
        raise UserError(f"--view-port must be a port number (1-65535), got {args.view_port}")
    return scene, name


def main(argv: Sequence[str] | None = None) -> int:
    return run_args(build_parser().parse_args(argv))


def run_args(args: argparse.Namespace) -> int:
    """teleop with parsed arguments (``care-kb teleop`` calls this too)."""
    try:
        return _main(args)
    except UserError as exc:
        print(f"teleop: error: {exc}", file=sys.stderr)
        return 2


def _simulated_person(the_task: Task, session: Session, args: argparse.Namespace) -> InputDevice:
    """The study's simulated person for this mode (direct: rotations and a grip button)."""
    if args.dof is not None and args.mode == "shared":
        return ScriptedOperator(the_task.subgoals(session.world), seed=args.seed, dof=args.dof)
    # The session's KB before its first step is the world as the person sees it at the start.
    return make_operator(the_task, args.mode, session.world, default_operator(), args.seed)


def _judged(the_task: Task, session: Session) -> Task:
    """The task judged as the study judges it, by the physical world (the same test in both
    modes: direct control writes no activity's effects into the KB); the KB's own success test
    where the world lacks what the judge looks at."""
    try:
        judge = judge_for(the_task.name, session.world)
    except (UserError, KeyError, ValueError):
        return the_task
    return Task(the_task.name, the_task.scene, the_task.description, the_task.subgoals, judge)


def _device(the_task: Task, session: Session, args: argparse.Namespace, headless: bool) -> InputDevice:
    spec = args.input
    if spec == "auto" and headless and (not os.environ.get("DISPLAY") or not sys.stdin.isatty()):
        spec = "scripted"  # no display (or no terminal): the simulated person does the task
    if spec == "scripted":
        return _simulated_person(the_task, session, args)
    options: dict[str, object] = {}
    if args.dof is not None:
        options["dof"] = args.dof
    if args.gui:
        options["physics_client"] = session.sim.client
        options["gui"] = True
    device = open_device(spec, **options)
    if device.name.split(":")[0] in SIMULATED or device.name == "keyboard:gui":
        return device  # replayed input, or PyBullet's key events (one thread for PyBullet)
    return ThreadedDevice(device)


def _is_simulated(device: InputDevice) -> bool:
    return device.name.split(":")[0] in SIMULATED or isinstance(device, ScriptedOperator)


def _on_step(*hooks: Callable[[StepReport], None]) -> Callable[[StepReport], None]:
    def each(report: StepReport) -> None:
        for hook in hooks:
            hook(report)

    return each


def _main(args: argparse.Namespace) -> int:
    scene, task_name = _validate(args)
    the_task = task(task_name)
    headless = not args.gui
    if args.gui and not os.environ.get("DISPLAY"):
        raise UserError("--gui needs a display (DISPLAY is not set); run without --gui for headless")
    goals = read_goals(args.goals) if args.goals is not None else None
    with ExitStack() as stack:
        session = stack.enter_context(
            Session.from_scene(scene, mode=args.mode, headless=headless, seed=args.seed, goals=goals))
        if args.goal is not None:  # planned on the world as the session starts
            the_task = goal_task(session.world, args.goal, scene)
        device = _device(the_task, session, args, headless)
        stack.callback(device.close)
        simulated = _is_simulated(device)
        paced = args.realtime or not simulated
        hooks: list[Callable[[StepReport], None]] = [status_printer(sys.stderr, simulated and not paced,
                                                                       session.manipulator)]
        if args.view:
            from care_kb.view import LiveView

            note = "a simulated person drives; time is simulated" if simulated and not paced else ""
            view = LiveView(session, host=args.view_host, port=args.view_port, note=note)
            stack.callback(view.close)
            print(f"teleop: live view at {view.url}", file=sys.stderr)
            hooks.append(view.publish)
        if args.sound:
            from care_kb.sound import CueWatcher, Speaker

            speaker = Speaker.open(warn=lambda note: print(f"teleop: {note}", file=sys.stderr))
            stack.callback(speaker.close)
            hooks.append(CueWatcher(speaker.play))
        log = stack.enter_context(args.log.open("w", encoding="utf-8")) if args.log else None
        if args.snapshot:
            args.snapshot.mkdir(parents=True, exist_ok=True)
            session.sim.snapshot(args.snapshot / "start.png")
        summary = run(session, _judged(the_task, session), device, seconds=args.seconds,
                      dt=1.0 / args.rate, log=log, on_step=_on_step(*hooks), paced=paced)
        sys.stderr.write("\n")
        if args.snapshot:
            session.sim.snapshot(args.snapshot / "end.png")
    _print_summary(the_task, summary, simulated and not paced)
    if args.json:
        print(json.dumps(summary.to_dict()))
    return 0 if summary.success or summary.stopped else 1


def _print_summary(the_task: Task, summary: RunSummary, simulated_time: bool) -> None:
    verdict = ("succeeded" if summary.success else "stopped by the user" if summary.stopped else "failed")
    clock = "simulated " if simulated_time else ""
    print(f"{the_task.name} in {summary.scene} ({summary.mode}): {verdict} after {summary.seconds:.1f} "
          f"{clock}s, path {summary.path_length:.2f} m, effort {summary.effort:.2f} m, "
          f"{summary.ik_failures} IK failures, {summary.safety_holds} safety holds")
    if summary.timing is not None:
        print(f"loop: {summary.timing.describe()}")


if __name__ == "__main__":
    sys.exit(main())
