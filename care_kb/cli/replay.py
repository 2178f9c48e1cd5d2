"""``care-kb replay FILE``: a teleop ``--log`` file, summarised or (``--view``) replayed in the browser."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from care_kb.cli.common import add_json, print_json
from care_kb.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "replay", help="summarise a teleop --log file, or replay it in the browser (--view)",
        description="Summarise a teleop --log file (its duration, steps and the activities it went "
        "through), or with --view replay it in the browser's 3-D view with play/pause and a time slider.")
    parser.add_argument("file", help="a JSON-Lines log written by teleop --log")
    parser.add_argument("--view", action="store_true", help="serve the replay in the browser")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scene", help="the built-in scene it ran in (default: the one the log names)")
    where.add_argument("--world", help="the world file it ran in (default: the one the log names)")
    parser.add_argument("--view-host", default="127.0.0.1",
                        help="address the view listens on (default loopback)")
    parser.add_argument("--view-port", type=int, default=8080, help="port of the view (default 8080)")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed (default 1: the wall clock)")
    parser.add_argument("--serve-seconds", type=float, default=None,
                        help="stop serving after this many seconds (default: until Ctrl-C)")
    add_json(parser)
    parser.set_defaults(func=run)


def summary(frames: list[Any]) -> dict[str, Any]:
    activities: list[str] = []
    for f in frames:
        if f.activity and (not activities or activities[-1] != f.activity):
            activities.append(f.activity)
    return {"steps": len(frames), "start": frames[0].t, "end": frames[-1].t, "activities": activities}


def run(args: argparse.Namespace) -> int:
    from care_kb.view.replay import ReplayView, load_frames, world_for

    if not (args.speed > 0):
        raise UserError(f"--speed must be positive, got {args.speed}")
    if not (0 < args.view_port < 65536):
        raise UserError(f"--view-port must be a port number (1-65535), got {args.view_port}")
    frames, named = load_frames(args.file)
    info = summary(frames)
    if not args.view:
        if args.json:
            print_json(info)
        else:
            print(f"{args.file}: {info['steps']} steps, t = {info['start']:.2f} … {info['end']:.2f} s; "
                  f"activities: {', '.join(info['activities']) or 'none'}")
        return 0
    kb = world_for(named, args.scene or args.world)
    view = ReplayView(frames, kb, host=args.view_host, port=args.view_port, speed=args.speed)
    print(f"replay: view at {view.url} (Ctrl-C to stop)", file=sys.stderr, flush=True)
    try:
        deadline = None if args.serve_seconds is None else time.monotonic() + args.serve_seconds
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        view.close()
    return 0
