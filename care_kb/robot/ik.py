"""Inverse kinematics of ``ee``: damped least squares with joint limits and restarts.

Why this shape: teleoperation calls IK every control step from the current configuration, so
the warm path must be a handful of Gauss–Newton steps with nothing allocated that need not be
(Pinocchio free functions on a pre-built ``Data``, one reused Cholesky factorisation). Cold
queries (reachability, planning) instead get random restarts within a time budget. Every
iterate is clamped to the joint limits, so no result — failed or not — is ever outside them.

Per iteration, with the error ``e = log6(oMee⁻¹·oMtarget)`` in the ``ee`` frame and the local
Jacobian ``J`` (times ``Jlog6`` so far-off targets converge too)::

    λ² = λ²_min + c_e·|e|² (+ λ²_sing near a singularity, from the condition of J Jᵀ)
    v  = z + Jᵀ (J Jᵀ + λ² I)⁻¹ (e − J z)        z: null-space push away from the limits
    q ← clamp(q + step_limited(v), lower, upper)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import eigenpy  # Pinocchio's own Eigen bindings: a reusable 6×6 Cholesky, ~10× numpy's solve
import numpy as np
import pinocchio as pin

from care_kb.robot.model import RobotModel


@dataclass(frozen=True)
class IKOptions:
    """Solver settings; the defaults are those of the benchmark (docs/bench_ik.md)."""

    tol_position: float = 1e-5
    """Success when the position error (m) is at most this …"""
    tol_rotation: float = 1e-5
    """… and the rotation error (rad, angle of the residual rotation) at most this."""
    time_budget: float = 0.005
    """Seconds for one solve, restarts included, in this thread's CPU time (or wall-clock time
    with :attr:`wall_clock`): a loaded machine then makes solves slower but not less successful
    (wall-clock deadlines are the control loop's business)."""
    wall_clock: bool = False
    """Count :attr:`time_budget` in wall-clock time (``time.perf_counter``), as TRAC-IK does,
    instead of this thread's CPU time: the benchmark's protocol against TRAC-IK's figures."""
    max_iterations: int = 40
    """Iterations per attempt before restarting (or failing, without restarts)."""
    stall_iterations: int = 6
    """Restart early when the error has not shrunk by ``stall_ratio`` for this many steps."""
    stall_ratio: float = 0.95
    damping: float = 1e-10
    """λ² floor."""
    error_damping: float = 1e-3
    """λ² grows by this × |e|²: long steps far from the target are damped (Levenberg–Marquardt)."""
    singular_damping: float = 1e-2
    """Largest λ² added near a singularity …"""
    singular_rcond: float = 1e-4
    """… which is where the reciprocal condition number of J Jᵀ falls below this."""
    nullspace_gain: float = 0.1
    """Joint speed (rad/step) of the push away from a limit, at the limit."""
    limit_margin: float = 0.1
    """Fraction of each joint's range, near either end, where the push acts."""
    push_full_error: float = 0.05
    """Task error (m / rad) from which the push acts at full strength (less below it)."""
    max_step: float = 0.6
    """Largest change of any joint in one iteration (rad)."""
    jlog6_above: float = 1e-2
    """Error above which the Jacobian includes Jlog6 (below it Jlog6 ≈ I: skip the cost)."""


@dataclass(frozen=True)
class IKResult:
    """Outcome of one solve. ``q`` is always within the joint limits: the solution when
    ``success``, otherwise the best iterate found (lowest error)."""

    success: bool
    q: np.ndarray
    position_error: float
    rotation_error: float
    iterations: int
    restarts: int
    time_ms: float
    message: str
    pose: np.ndarray | None = None
    """``ee`` in the base frame at ``q``, from the solver's last forward kinematics (a converged
    solve computes it anyway); None when not converged."""


class IKSolver:
    """DLS IK for the robot's ``ee`` frame; holds its own scratch, so one per thread.

    ``seed`` seeds the random restarts (reported as ``self.seed``) so runs are reproducible.
    """

    def __init__(self, robot: RobotModel, options: IKOptions | None = None, seed: int = 0
                 ) -> None:
        self.robot = robot
        self.options = options or IKOptions()
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._model = robot.arm
        self._data = robot.arm.createData()
        self._fid = robot.ee_id_arm
        self._lower = np.array(robot.lower)
        self._upper = np.array(robot.upper)
        self._mid = 0.5 * (self._lower + self._upper)
        span = self._upper - self._lower
        self._margin = self.options.limit_margin * span
        self._lo_in = self._lower + self._margin
        self._hi_in = self._upper - self._margin
        self._lo_in_l = self._lo_in.tolist()
        self._hi_in_l = self._hi_in.tolist()
        self._margin_l = self._margin.tolist()
        self._lower_l = self._lower.tolist()
        self._upper_l = self._upper.tolist()
        self._llt = eigenpy.LLT(np.eye(6))
        self._eye6 = np.eye(6)
        self._base_inv = np.linalg.inv(robot.base_pose)
        self._clock = time.perf_counter if self.options.wall_clock else time.thread_time

    def solve(self, target: np.ndarray, q0: np.ndarray | None = None, *, in_base: bool = False,
              restarts: bool | None = None, time_budget: float | None = None) -> IKResult:
        """Solve for ``target`` (4×4, world frame unless ``in_base``).

        ``q0`` is the warm start (the current configuration; clamped into the limits); without
        it the solve is cold and starts from mid-limits. ``restarts`` (default: only for cold
        solves) retries from random configurations until ``time_budget`` runs out.
        """
        t0 = time.perf_counter()
        opt = self.options
        budget = opt.time_budget if time_budget is None else time_budget
        clock = self._clock
        deadline = clock() + budget
        target = np.asarray(target, dtype=float)
        if target.shape != (4, 4) or not math.isfinite(target.sum()):
            raise ValueError("IK target must be a finite 4×4 pose")
        goal = pin.SE3(target if in_base else self._base_inv.dot(target))
        if q0 is None:
            q = self._mid.copy()
            allow_restarts = True if restarts is None else restarts
        else:
            q = np.array(q0, dtype=float).reshape(-1)
            if q.shape != self._mid.shape or not math.isfinite(q.sum()):
                raise ValueError(f"IK seed must be {self._mid.size} finite joint values")
            np.minimum(np.maximum(q, self._lower, out=q), self._upper, out=q)
            allow_restarts = False if restarts is None else restarts
        push = q0 is not None  # keep a teleoperated arm off its limits; cold solves need not

        best_q, best_cost, best_pe, best_re = q, np.inf, np.inf, np.inf
        total_iters, n_restarts = 0, 0
        while True:
            q, it, pe, re, ok = self._descend(q, goal, deadline, push)
            total_iters += it
            cost = pe * pe + re * re
            if cost < best_cost:
                best_q, best_cost, best_pe, best_re = q, cost, pe, re
            if ok:
                reached = np.array(self._data.oMf[self._fid].homogeneous)  # FK(q): just computed
                return IKResult(True, q, pe, re, total_iters, n_restarts,
                                (time.perf_counter() - t0) * 1e3, "converged", reached)
            if not allow_restarts or clock() >= deadline:
                break
            n_restarts += 1
            q, push = self._rng.uniform(self._lower, self._upper), False
        elapsed = (time.perf_counter() - t0) * 1e3
        why = "time budget exhausted" if clock() >= deadline else "did not converge"
        best_pe, best_re = self._errors(best_q, goal)
        return IKResult(False, best_q, best_pe, best_re, total_iters, n_restarts, elapsed,
                        f"{why}: position error {best_pe:.2e} m, rotation error {best_re:.2e} rad")

    def _errors(self, q: np.ndarray, goal: pin.SE3) -> tuple[float, float]:
        """Exact position (m) and rotation (rad) error of ``q``'s ee from ``goal``."""
        pin.forwardKinematics(self._model, self._data, q)
        i_m_d = pin.updateFramePlacement(self._model, self._data, self._fid).actInv(goal)
        return (float(np.linalg.norm(i_m_d.translation)),
                float(np.linalg.norm(pin.log3(i_m_d.rotation))))

    def _descend(self, q: np.ndarray, goal: pin.SE3, deadline: float, push: bool
                 ) -> tuple[np.ndarray, int, float, float, bool]:
        """One attempt from ``q``: (q, iterations, position err, rotation err, converged).

        Written for speed: 7-vectors are checked as Python lists and matrices multiplied with
        ``.dot`` (numpy's function dispatch costs more than this 6×7 arithmetic), and every
        iterate is a fresh array, so the best one is kept without a copy.
        """
        opt = self.options
        model, data, fid, llt, eye6 = self._model, self._data, self._fid, self._llt, self._eye6
        lower, upper, clock = self._lower, self._upper, self._clock
        tol_p2, tol_r2 = opt.tol_position ** 2, opt.tol_rotation ** 2
        jlog_cost = opt.jlog6_above ** 2
        best_cost, stall = np.inf, 0
        best_q, best_p2, best_r2 = q, np.inf, np.inf
        ql = q.tolist()
        it = 0
        for it in range(opt.max_iterations + 1):
            pin.forwardKinematics(model, data, q)
            i_m_d = pin.updateFramePlacement(model, data, fid).actInv(goal)
            err = pin.log6(i_m_d).vector
            e0, e1, e2, e3, e4, e5 = err.tolist()
            p2 = e0 * e0 + e1 * e1 + e2 * e2  # log6's linear part: the translation error
            r2 = e3 * e3 + e4 * e4 + e5 * e5  # at the goal (equal to first order there)
            cost = p2 + r2
            if cost < best_cost:
                stall = 0 if cost < opt.stall_ratio * best_cost else stall + 1
                best_q, best_p2, best_r2, best_cost = q, p2, r2, cost
            else:
                stall += 1
            if r2 <= tol_r2 and p2 <= 4 * tol_p2:
                trans = i_m_d.translation
                p2 = float(trans.dot(trans))
                if p2 <= tol_p2:
                    return q, it, p2 ** 0.5, r2 ** 0.5, True
            if it == opt.max_iterations or stall >= opt.stall_iterations:
                break
            if clock() >= deadline:
                break
            jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
            if cost > jlog_cost:  # far off: linearise log6 too (≈ identity near the goal)
                jac = pin.Jlog6(i_m_d.inverse()).dot(jac)
            jjt = jac.dot(jac.T)
            diag = jjt.ravel()[::7]  # a view of the diagonal: damp in place
            lam2 = opt.damping + opt.error_damping * cost
            diag += lam2
            llt.compute(jjt)
            if opt.singular_damping * cost > opt.damping:  # else it could not matter
                rcond = llt.rcond()
                if rcond < opt.singular_rcond:  # near a singularity: damp harder, still ∝ |e|²
                    extra = opt.singular_damping * (1.0 - rcond / opt.singular_rcond) * cost
                    diag += extra
                    lam2 += extra
                    llt.compute(jjt)
            # the push is negligible (≤ gain·|e|/push_full_error) once within a millimetre
            z = self._limit_push(ql, cost) if push and cost > 1e-6 else None
            v = llt.solve(err if z is None else err - jac.dot(z)).dot(jac)
            if z is not None:
                v += z
            q_new, ql, outside = self._step(q, v)
            if outside is not None:  # clamping loop: pin those joints at the limit, re-solve
                np.minimum(np.maximum(q_new, lower, out=q_new), upper, out=q_new)
                v_lim = (q_new - q) * outside
                jac_free = jac * ~outside
                llt.compute(jac_free.dot(jac_free.T) + lam2 * eye6)
                v = v_lim + llt.solve(err - jac.dot(v_lim)).dot(jac_free)
                q_new, ql, outside = self._step(q, v)
                if outside is not None:
                    np.minimum(np.maximum(q_new, lower, out=q_new), upper, out=q_new)
                    ql = q_new.tolist()
            q = q_new
        return best_q, it, best_p2 ** 0.5, best_r2 ** 0.5, False

    def _step(self, q: np.ndarray, v: np.ndarray
              ) -> tuple[np.ndarray, list[float], np.ndarray | None]:
        """``q + v`` with the step limited; also as a list, and the mask of joints it would
        take past a limit (None if none)."""
        vl = v.tolist()
        vmax = max(map(abs, vl))
        if vmax > self.options.max_step:
            v = v * (self.options.max_step / vmax)
        q_new = q + v
        ql = q_new.tolist()
        for x, lo, hi in zip(ql, self._lower_l, self._upper_l, strict=True):
            if x < lo or x > hi:
                return q_new, ql, (q_new < self._lower) | (q_new > self._upper)
        return q_new, ql, None

    def _limit_push(self, ql: list[float], cost: float) -> np.ndarray | None:
        """Joint velocity away from nearby limits, None when every joint is clear of them.

        Scaled by the error (full strength at ``push_full_error``) so that the drift it
        causes vanishes at the goal and Gauss–Newton keeps converging quadratically.
        """
        opt = self.options
        if opt.nullspace_gain <= 0.0:
            return None
        push = None
        for i, (x, lo, hi) in enumerate(zip(ql, self._lo_in_l, self._hi_in_l, strict=True)):
            if lo < x < hi:
                continue
            if push is None:
                push = [0.0] * len(ql)
            push[i] = (lo - x) / self._margin_l[i] if x <= lo else (hi - x) / self._margin_l[i]
        if push is None:
            return None
        scale = opt.nullspace_gain * min(1.0, cost ** 0.5 / opt.push_full_error)
        return np.array(push) * scale
