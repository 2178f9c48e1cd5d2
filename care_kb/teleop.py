"""``python -m care_kb.teleop``: teleoperate the simulated arm with shared autonomy.

With no arguments and no display it runs headless: the scripted operator performs the default
scene's task, a live status line shows time, activity, phase and the most probable
candidates with their probabilities (the command-history posterior), then a summary; exit
code 0 on success, 1 on failure. ``--json`` ends with the summary as one JSON object on the
last line.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import IO

from care_kb.control.report import StepReport
from care_kb.control.run import run
from care_kb.control.session import MODES, Session, observe
from care_kb.control.tasks import DEFAULT_TASK_OF_SCENE, TASKS, task
from care_kb.devices.base import DofMask, InputDevice
from care_kb.devices.factory import DEVICE_SPECS, open_device
from care_kb.devices.scripted import ScriptedOperator
from care_kb.errors import UserError
from care_kb.kb.loading import scene_names

DEFAULT_SCENE = "pouring"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m care_kb.teleop", description=__doc__.splitlines()[0])
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scene", help=f"built-in scene (default {DEFAULT_SCENE})")
    where.add_argument("--world", type=Path, help="a world file (Turtle)")
    parser.add_argument("--mode", default="shared", help="shared (default) or direct")
    parser.add_argument("--input", default="auto", help="auto|keyboard|spacemouse|lsl|scripted|replay:FILE")
    parser.add_argument("--task", help=f"one of {', '.join(TASKS)} "
                        "(default: the scene's; alone, it picks its own scene)")
    parser.add_argument("--dof", default=None, help="xyz (default: rotations off) or xyzrpy")
    parser.add_argument("--gui", action="store_true", help="show the PyBullet GUI")
    parser.add_argument("--seconds", type=float, default=120.0, help="time limit (simulated seconds)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--log", type=Path, help="write one JSON line per step")
    parser.add_argument("--snapshot", type=Path, help="write PNG snapshots (start, end) into DIR")
    parser.add_argument("--json", action="store_true", help="end with the summary as one JSON line")
    return parser


def _validate(args: argparse.Namespace) -> tuple[str, str]:
    if args.mode not in MODES:
        raise UserError(f"unknown mode {args.mode!r}; expected one of: {', '.join(MODES)}")
    if args.task is not None:
        task(args.task)  # unknown task → UserError with the valid ones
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
    return scene, name


DEFAULT_SPECS = tuple(s.split(":", 1)[0] for s in DEVICE_SPECS)


def status_top(report: StepReport, n: int = 2) -> str:
    """The status line's inference part: the posterior's top candidates with their
    probabilities (shared mode), else the nearest candidates with their distances."""
    if report.posterior:
        return ", ".join(f"{c.action} {c.probability:.2f}" for c in report.posterior[:n])
    return ", ".join(f"{c.action} {c.distance:.2f}m" for c in report.candidates[:n])


def _status(stream: IO[str]) -> object:
    last = [-1.0]

    def show(report: StepReport) -> None:
        if report.t - last[0] < 0.25:
            return
        last[0] = report.t
        line = (f"\r t={report.t:6.2f}s  {report.activity or '-':<36.36} "
                f"phase {report.phase} {report.phase_label:<9.9} | {status_top(report):<64.64}")
        stream.write(line)
        stream.flush()

    return show


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return _main(args)
    except UserError as exc:
        print(f"teleop: error: {exc}", file=sys.stderr)
        return 2


def _main(args: argparse.Namespace) -> int:
    scene, task_name = _validate(args)
    the_task = task(task_name)
    headless = not args.gui
    if args.gui and not os.environ.get("DISPLAY"):
        raise UserError("--gui needs a display (DISPLAY is not set); run without --gui for headless")
    with ExitStack() as stack:
        session = stack.enter_context(
            Session.from_scene(scene, mode=args.mode, headless=headless, seed=args.seed))
        spec = args.input
        if spec == "auto" and headless and (not os.environ.get("DISPLAY") or not sys.stdin.isatty()):
            spec = "scripted"  # no display (or no terminal): the scripted operator does the task
        options: dict[str, object] = {}
        if args.dof is not None:
            options["dof"] = args.dof
        device: InputDevice
        if spec == "scripted":
            dof = args.dof or ("xyz" if args.mode == "shared" else "xyzrpy")
            device = ScriptedOperator(the_task.subgoals(session.world), seed=args.seed, dof=dof)
        else:
            if args.gui:
                options["physics_client"] = session.sim.client
                options["gui"] = True
            device = open_device(spec, **options)
        stack.callback(device.close)
        log = stack.enter_context(args.log.open("w", encoding="utf-8")) if args.log else None
        if args.snapshot:
            args.snapshot.mkdir(parents=True, exist_ok=True)
            session.sim.snapshot(args.snapshot / "start.png")
        device.observe(observe(session), 0.0)
        summary = run(session, the_task, device, seconds=args.seconds, log=log,
                      on_step=_status(sys.stderr))  # type: ignore[arg-type]
        sys.stderr.write("\n")
        if args.snapshot:
            session.sim.snapshot(args.snapshot / "end.png")
    result = summary.to_dict()
    verdict = "succeeded" if summary.success else "failed"
    print(f"{the_task.name} in {summary.scene} ({summary.mode}): {verdict} after {summary.seconds:.1f} s, "
          f"path {summary.path_length:.2f} m, effort {summary.effort:.2f} m, "
          f"{summary.ik_failures} IK failures, {summary.safety_holds} safety holds")
    if args.json:
        print(json.dumps(result))
    return 0 if summary.success else 1


if __name__ == "__main__":
    sys.exit(main())
