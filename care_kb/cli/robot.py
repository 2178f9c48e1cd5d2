"""``care-kb robot``: the robot model, forward and inverse kinematics from the shell.

Poses here are in the robot's **base** frame (``info`` prints the base pose in the world), so
the figures do not depend on where a scene puts the pedestal.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from care_kb.cli.common import add_json, print_json
from care_kb.errors import UserError
from care_kb.robot import (
    EE_FRAME,
    Kinematics,
    Workspace,
    load_robot,
    pos_quat_from_pose,
    pose_from_pos_quat,
)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("robot", help="robot model, forward and inverse kinematics")
    sub = parser.add_subparsers(dest="robot_command", metavar="SUBCOMMAND")
    sub.required = True

    info = sub.add_parser("info", help="URDF, joints and limits, base pose, end-effector frame")
    add_json(info)
    info.set_defaults(func=cmd_info)

    fk = sub.add_parser("fk", help="pose of the ee frame (base frame) for 7 joint angles")
    fk.add_argument("q", nargs="*", metavar="Q", help="7 joint angles (rad)")
    add_json(fk)
    fk.set_defaults(func=cmd_fk)

    ik = sub.add_parser("ik", help="joint angles putting ee at a pose given in the base frame")
    ik.add_argument("pose", nargs="*", metavar="X Y Z QX QY QZ QW",
                    help="position (m) and unit quaternion [x, y, z, w]")
    ik.add_argument("--seed", nargs="*", metavar="Q",
                    help="7 joint angles to start from (default: mid-limits, random restarts)")
    add_json(ik)
    ik.set_defaults(func=cmd_ik)


def _floats(values: list[str] | None, count: int, what: str) -> np.ndarray:
    """Parse exactly ``count`` finite floats, or raise a UserError naming ``what``."""
    values = values or []
    if len(values) != count:
        raise UserError(f"{what}: expected {count} numbers, got {len(values)}")
    out = []
    for text in values:
        try:
            v = float(text)
        except ValueError:
            raise UserError(f"{what}: {text!r} is not a number") from None
        if not math.isfinite(v):
            raise UserError(f"{what}: {text!r} is not a finite number")
        out.append(v)
    return np.array(out)


def _joints(kin: Kinematics, values: list[str] | None, what: str) -> np.ndarray:
    q = _floats(values, kin.robot.nq, what)
    try:
        return kin.robot.check_q(q)
    except ValueError as exc:
        raise UserError(f"{what}: {exc}") from None


def _pose_json(pose: np.ndarray) -> dict[str, list[float]]:
    pos, quat = pos_quat_from_pose(pose)
    return {"position": [float(v) for v in pos], "quaternion": [float(v) for v in quat]}


def cmd_info(args: argparse.Namespace) -> int:
    robot = load_robot()
    joints = [
        {"name": n, "lower": float(lo), "upper": float(hi), "velocity": float(v)}
        for n, lo, hi, v in zip(robot.joint_names, robot.lower, robot.upper, robot.velocity,
                                strict=True)
    ]
    base = _pose_json(robot.base_pose)
    if args.json:
        print_json({"urdf": str(robot.urdf), "joints": joints, "base_pose": base,
                    "ee_frame": EE_FRAME})
        return 0
    print(f"URDF:      {robot.urdf}")
    print(f"base pose: position {_fmt(base['position'])}  quaternion {_fmt(base['quaternion'])}")
    print(f"ee frame:  {EE_FRAME}")
    print("joints (rad, rad/s):")
    for j in joints:
        print(f"  {j['name']:18s} [{j['lower']:+.4f}, {j['upper']:+.4f}]  v≤{j['velocity']:.4f}")
    return 0


def cmd_fk(args: argparse.Namespace) -> int:
    kin = Kinematics()
    q = _joints(kin, args.q, "joint angles")
    out = _pose_json(kin.fk(q, EE_FRAME, in_base=True))
    if args.json:
        print_json(out)
    else:
        print(f"ee position   {_fmt(out['position'])}")
        print(f"ee quaternion {_fmt(out['quaternion'])}  [x, y, z, w], base frame")
    return 0


def cmd_ik(args: argparse.Namespace) -> int:
    kin = Kinematics()
    values = _floats(args.pose, 7, "target pose X Y Z QX QY QZ QW")
    try:
        target = pose_from_pos_quat(values[:3], values[3:])
    except ValueError as exc:
        raise UserError(f"target pose: {exc}") from None
    seed = None if args.seed is None else _joints(kin, args.seed, "--seed")
    result = kin.ik(target, seed, in_base=True, restarts=True)
    message = result.message
    if not result.success:
        ws = Workspace(kin.robot)
        reach = float(np.linalg.norm(ws.wrist_centre(target) - ws.shoulder))
        if not ws.min_reach <= reach <= ws.max_reach:
            message = (f"out of reach: the wrist centre would be {reach:.3f} m from the "
                       f"shoulder, the arm reaches {ws.min_reach:.3f}–{ws.max_reach:.3f} m")
    out = {
        "success": result.success,
        "q": [float(v) for v in result.q] if result.success else None,
        "joint_names": list(kin.robot.joint_names),
        "position_error": result.position_error,
        "rotation_error": result.rotation_error,
        "iterations": result.iterations,
        "restarts": result.restarts,
        "time_ms": result.time_ms,
        "message": message,
        "seed": kin.ik_solver.seed,
    }
    if args.json:
        print_json(out)
    elif result.success:
        print(f"q = {_fmt(result.q)}")
        print(f"error {result.position_error:.1e} m, {result.rotation_error:.1e} rad "
              f"({result.iterations} iterations, {result.time_ms:.2f} ms)")
    else:
        print(f"care-kb: robot ik: no solution: {message}", file=sys.stderr)
    return 0 if result.success else 1


def _fmt(values: list[float] | np.ndarray) -> str:
    return "[" + ", ".join(f"{v:+.6f}" for v in values) + "]"
