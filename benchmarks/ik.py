"""IK benchmark, TRAC-IK protocol: random configurations → their ee poses → IK.

Cases (one JSON object per line with ``--json``):

* ``cold_mid_seed`` — every solve starts from the mid-limit configuration (the iiwa's is all
  zeros, arm straight up: a singular seed) with random restarts within a 5 ms budget;
* ``cold_mid_seed_wall`` — the same with the 5 ms budget counted in wall-clock time
  (``time.perf_counter``, ``IKOptions.wall_clock``) as TRAC-IK counts it; beside PyBullet's one
  try, the fair baseline ``baseline_restarts_*``: PyBullet's IK from the mid seed, then from
  random configurations within the limits, until a solve checks out or the same 5 ms of wall
  clock have passed;
* ``warm_teleop`` — the seed is within 0.15 rad (per joint) of the generating configuration,
  as on the teleoperation hot path; no restarts.

A solve counts when the returned configuration is within the joint limits and its ee pose,
re-checked here with forward kinematics, is within 1e-5 m and 1e-5 rad of the target. The
baseline, ``pybullet.calculateInverseKinematics`` (damped least squares, joint
damping 1e-6, 100 iterations), runs on the same targets from the same seeds in the same process.
Its null-space variant (``lowerLimits``/``upperLimits``/``jointRanges``/``restPoses``) stalls
near 3e-4 m and solves nothing at 1e-5, so the main baseline is the variant without limits
(its results outside the limits count as failures); the null-space variant is reported as
``baseline_limits_*``.
Times are wall-clock (``*_ms``); ``cpu_mean_ms`` is this thread's CPU time per solve, which
a loaded machine does not inflate (the IK budget is counted in it too, except in
``cold_mid_seed_wall``: ``budget_clock``).
Reference (TRAC-IK README, iiwa 14): TRAC-IK 99.84 % at 0.31 ms, KDL 37.64 % at 3.38 ms.

    python benchmarks/ik.py [--quick] [--json] [--n N] [--seed S]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np
import pybullet as pb

from care_kb.cli.options import add_option, progress_from
from care_kb.robot import (
    ARM_JOINTS,
    EE_FRAME,
    FINGER_JOINTS,
    IKOptions,
    IKSolver,
    Kinematics,
    load_robot,
    pos_quat_from_pose,
)

TOL = 1e-5
BUDGET_S = 0.005
WARM_RADIUS = 0.15
PYBULLET_ITERATIONS = 100


def pose_errors(kin: Kinematics, q: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    """Position (m) and rotation (rad) error of ``q``'s ee pose from ``target``."""
    pose = kin.fk(q)
    pos = float(np.linalg.norm(pose[:3, 3] - target[:3, 3]))
    cos = (np.trace(pose[:3, :3].T @ target[:3, :3]) - 1.0) / 2.0
    return pos, float(np.arccos(np.clip(cos, -1.0, 1.0)))


def solved(kin: Kinematics, q: np.ndarray, target: np.ndarray) -> bool:
    if not kin.robot.within_limits(q):
        return False
    pos, rot = pose_errors(kin, q, target)
    return pos <= TOL and rot <= TOL


class PyBulletIK:
    """``calculateInverseKinematics`` on the same URDF, started from a given configuration."""

    def __init__(self, kin: Kinematics) -> None:
        robot = kin.robot
        self.client = pb.connect(pb.DIRECT)
        base_pos, base_quat = pos_quat_from_pose(robot.base_pose)
        self.body = pb.loadURDF(str(robot.urdf), base_pos.tolist(), base_quat.tolist(),
                                useFixedBase=True, physicsClientId=self.client)
        index = {}
        for j in range(pb.getNumJoints(self.body, physicsClientId=self.client)):
            info = pb.getJointInfo(self.body, j, physicsClientId=self.client)
            index[info[1].decode()] = j
            index["link:" + info[12].decode()] = j
        self.arm = [index[n] for n in ARM_JOINTS]
        self.ee = index["link:" + EE_FRAME]
        # every movable joint in PyBullet's order: the arm, then the fingers (held at 0)
        lower = [*robot.lower.tolist(), 0.0, 0.0]
        upper = [*robot.upper.tolist(), 0.05, 0.05]
        self.limits = {"lowerLimits": lower, "upperLimits": upper,
                       "jointRanges": [u - lo for lo, u in zip(lower, upper, strict=True)]}
        self.fingers = [index[n] for n in FINGER_JOINTS]

    def solve(self, target: np.ndarray, seed: np.ndarray, limits: bool = False
              ) -> tuple[np.ndarray, float]:
        for j, v in zip(self.arm, seed.tolist(), strict=True):
            pb.resetJointState(self.body, j, v, physicsClientId=self.client)
        pos, quat = pos_quat_from_pose(target)
        extra = dict(self.limits, restPoses=[*seed.tolist(), 0.0, 0.0]) if limits else {}
        t0 = time.perf_counter()
        out = pb.calculateInverseKinematics(
            self.body, self.ee, pos.tolist(), quat.tolist(), jointDamping=[1e-6] * 9,
            maxNumIterations=PYBULLET_ITERATIONS, residualThreshold=TOL,
            physicsClientId=self.client, **extra)
        elapsed = time.perf_counter() - t0
        return np.array(out[:7]), elapsed

    def solve_with_restarts(self, kin: Kinematics, target: np.ndarray, seed: np.ndarray,
                            rng: np.random.Generator, budget: float) -> tuple[bool, float, int]:
        """PyBullet's IK given what ours gets: from ``seed`` first, then from random
        configurations within the limits, until a solve checks out or ``budget`` seconds of
        wall-clock time (``time.perf_counter``) have passed. (solved, seconds, restarts)."""
        robot = kin.robot
        t0 = time.perf_counter()
        q0, restarts = seed, 0
        while True:
            q, _ = self.solve(target, q0)
            if solved(kin, q, target):
                return True, time.perf_counter() - t0, restarts
            if time.perf_counter() - t0 >= budget:
                return False, time.perf_counter() - t0, restarts
            q0, restarts = rng.uniform(robot.lower, robot.upper), restarts + 1

    def close(self) -> None:
        pb.disconnect(self.client)


def run_case(name: str, kin: Kinematics, targets: list[np.ndarray], seeds: list[np.ndarray | None],
             ours: Callable[[np.ndarray, np.ndarray | None], np.ndarray], baseline: PyBulletIK,
             seed: int, clock: str = "cpu", restarts: bool = False) -> dict[str, object]:
    times, cpu, ok = [], [], 0
    for target, q0 in zip(targets, seeds, strict=True):
        t0, c0 = time.perf_counter(), time.thread_time()
        q = ours(target, q0)
        times.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        ok += solved(kin, q, target)
    mid = kin.robot.mid
    b_ok, b_times, l_ok, l_times = 0, [], 0, []
    for target, q0 in zip(targets, seeds, strict=True):
        q, elapsed = baseline.solve(target, mid if q0 is None else q0)
        b_times.append(elapsed)
        b_ok += solved(kin, q, target)
        q, elapsed = baseline.solve(target, mid if q0 is None else q0, limits=True)
        l_times.append(elapsed)
        l_ok += solved(kin, q, target)
    n = len(targets)
    ms = sorted(t * 1e3 for t in times)
    b_ms = [t * 1e3 for t in b_times]
    mean, b_mean = statistics.fmean(ms), statistics.fmean(b_ms)
    fair: dict[str, object] = {}
    if restarts:  # the fair baseline: PyBullet with random restarts in the same wall-clock budget
        rng = np.random.default_rng(seed + 1)
        r_ok, r_times, r_restarts = 0, [], []
        for target, q0 in zip(targets, seeds, strict=True):
            start = mid if q0 is None else q0
            ok_r, elapsed, k = baseline.solve_with_restarts(kin, target, start, rng, BUDGET_S)
            r_ok += ok_r
            r_times.append(elapsed * 1e3)
            r_restarts.append(k)
        fair = {"baseline_restarts": "pybullet_with_random_restarts_same_wall_budget",
                "baseline_restarts_solve_rate": round(r_ok / n, 5),
                "baseline_restarts_mean_ms": round(statistics.fmean(r_times), 4),
                "baseline_restarts_median_ms": round(statistics.median(r_times), 4),
                "baseline_restarts_mean_restarts": round(statistics.fmean(r_restarts), 2)}
    return {
        "bench": "ik", "case": name, "n": n, "seed": seed,
        "tolerance": TOL, "budget_ms": BUDGET_S * 1e3, "budget_clock": clock,
        "solve_rate": round(ok / n, 5),
        "mean_ms": round(mean, 4), "median_ms": round(statistics.median(ms), 4),
        "p99_ms": round(ms[min(n - 1, int(0.99 * n))], 4),
        "cpu_mean_ms": round(statistics.fmean(cpu) * 1e3, 4),
        "baseline": "pybullet_calculateInverseKinematics",
        "baseline_solve_rate": round(b_ok / n, 5),
        "baseline_mean_ms": round(b_mean, 4),
        "baseline_median_ms": round(statistics.median(b_ms), 4),
        "speedup": round(b_mean / mean, 2),
        "baseline_limits_solve_rate": round(l_ok / n, 5),
        "baseline_limits_mean_ms": round(statistics.fmean(l_times) * 1e3, 4),
        **fair,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_option(parser, "--quick", "500 targets instead of 10,000")
    add_option(parser, "--json", "one per case (else a line of text per case)")
    parser.add_argument("--n", type=int, help="number of targets (overrides --quick)")
    add_option(parser, "--seed", "of the targets, the warm seeds and the restarts", type=int, default=0)
    add_option(parser, "--progress")
    args = parser.parse_args(argv)
    n = args.n or (500 if args.quick else 10_000)

    robot = load_robot()
    kin = Kinematics(robot)
    solver = IKSolver(robot, IKOptions(tol_position=TOL, tol_rotation=TOL, time_budget=BUDGET_S),
                      seed=args.seed)
    wall_solver = IKSolver(robot, IKOptions(tol_position=TOL, tol_rotation=TOL, time_budget=BUDGET_S,
                                            wall_clock=True), seed=args.seed)
    rng = np.random.default_rng(args.seed)
    q_true = rng.uniform(robot.lower, robot.upper, size=(n, robot.nq))
    targets = [kin.fk(q) for q in q_true]
    warm = [np.clip(q + rng.uniform(-WARM_RADIUS, WARM_RADIUS, robot.nq), robot.lower,
                    robot.upper) for q in q_true]
    baseline = PyBulletIK(kin)
    for target in targets[:20]:  # warm up caches and allocators before timing
        solver.solve(target)

    def ik(target: np.ndarray, q0: np.ndarray | None) -> np.ndarray:
        return solver.solve(target, q0).q

    def ik_wall(target: np.ndarray, q0: np.ndarray | None) -> np.ndarray:
        return wall_solver.solve(target, q0).q

    runs: list[tuple[str, Callable[[], dict[str, object]]]] = [
        ("cold_mid_seed", lambda: run_case("cold_mid_seed", kin, targets, [None] * n, ik, baseline,
                                           args.seed)),
        ("cold_mid_seed_wall", lambda: run_case("cold_mid_seed_wall", kin, targets, [None] * n, ik_wall,
                                                baseline, args.seed, clock="wall", restarts=True)),
        ("warm_teleop", lambda: run_case("warm_teleop", kin, targets, list(warm), ik, baseline, args.seed)),
    ]
    cases = []
    with progress_from(args) as progress:  # the restarts case costs about two of the others
        progress.start("ik", len(runs), work=4)
        for name, measure in runs:
            cases.append(measure())
            progress.advance(f"{name}: solve rate {cases[-1]['solve_rate']:.2%}",
                             work=2 if name == "cold_mid_seed_wall" else 1)
    baseline.close()
    for case in cases:
        if args.json:
            print(json.dumps(case))
        else:
            print(f"{case['case']:14s} n={case['n']}  solve rate {case['solve_rate']:.2%}  "
                  f"mean {case['mean_ms']:.3f} ms  median {case['median_ms']:.3f} ms  "
                  f"p99 {case['p99_ms']:.3f} ms | pybullet {case['baseline_solve_rate']:.2%} "
                  f"mean {case['baseline_mean_ms']:.3f} ms"
                  + (f" | pybullet + restarts {case['baseline_restarts_solve_rate']:.2%} "
                     f"mean {case['baseline_restarts_mean_ms']:.3f} ms"
                     if "baseline_restarts" in case else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
