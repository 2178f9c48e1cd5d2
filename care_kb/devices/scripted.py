"""A scripted operator: a simulated person with a low-DoF, noisy interface.

It works through a list of **sub-goals** (go to the bottle, lift it, go over the bowl, …),
commanding a velocity towards the current one the way a careful person with a 3-DoF device
would: it slows down near the target, its direction wanders (temporally correlated noise, like a
hand on a SpaceMouse or a decoded BCI signal), it reacts to what it *saw* a moment ago (reaction
delay), and now and then it makes a wrong move. It only sees what a person would see — the
``Observation`` (object poses, the hand's position) handed to ``observe()`` or returned by the
``observe`` callable — never the controller's internals (activity, phase, constraints).

A sub-goal's target is a position (3-vector), a 4×4 pose (its rotation is followed only when
the DoF mask enables rotations and the observation carries ``ee_pose``), or a callable
``f(observation) -> position | pose`` evaluated on every step (e.g. "5 cm above the bottle":
``lambda o: o.position_of("bottle") + [0, 0, 0.05]``), or once when the sub-goal starts if
``latch=True`` (e.g. "10 cm above where I am now").

Deterministic: the same seed, sub-goals and sequence of ``observe``/``read`` calls give the same
commands. Defaults are chosen for a careful person with a translation-only (3-DoF) interface,
the setting of the thesis experiments (5.3).
"""

from __future__ import annotations

import math
import zlib
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from care_kb.errors import UserError

from .base import DofMask, InputDevice, Observation, Twist
from .impairments import Impairments

Target = npt.ArrayLike | Callable[[Observation], npt.ArrayLike]


@dataclass
class SubGoal:
    """One step of the operator's plan.

    * ``target`` — where to go: a position ``(3,)``, a pose ``(4, 4)``, or a callable of the
      observation returning either.
    * ``tolerance`` — reached when the hand is within this distance (m) of the target
      position (and, with rotations enabled, within ``angle_tolerance`` of its rotation).
    * ``dwell`` — seconds the person stays still inside the tolerance before moving on (they
      check they are there; also lets a grasp or release happen).
    * ``latch`` — evaluate a callable target once, when the sub-goal starts.
    * ``done`` — optional predicate on the observation that completes the sub-goal instead of
      the position test (e.g. "the bottle is tilted"), the target still giving the direction.
    * ``skip`` — optional predicate on the observation that makes the sub-goal moot: a person
      lining the hand up in front of a bottle who finds it already in hand moves on (recorded
      as ``"skipped"``).
    * ``patience`` — optional seconds: when the hand has not moved 5 mm in this long while the
      person is commanding toward the target (the arm held: an IK limit, a contact), they back
      off for :data:`BACK_OFF_SECONDS` — up, over what stopped them, and a little away from
      the target (:func:`back_off_direction`) — and try again.
    * ``timeout`` — give up after this many seconds and move on (recorded as ``"timeout"``).
    * ``label`` — a name for reports.
    """

    target: Target
    tolerance: float = 0.01
    dwell: float = 0.3
    latch: bool = False
    done: Callable[[Observation], bool] | None = None
    skip: Callable[[Observation], bool] | None = None
    patience: float | None = None
    timeout: float | None = None
    label: str = ""


BACK_OFF_SECONDS = 1.0
"""How long a person whose hand is stuck (``SubGoal.patience``) backs off before retrying."""
OVER_HEIGHT = 0.08
OVER_RADIUS = 0.15
"""After backing off, the person goes on toward the target no lower than this (m) above where
the hand was stopped, until the target is within ``OVER_RADIUS`` (m) horizontally: over the bowl
the hand met, not into it again (:meth:`ScriptedOperator._over_it`). Not nearer: the person
aims at the bottle's middle but the hand takes it from the side, 10 cm in front of it, and a
descent that began within 6 cm came down on the bottle and knocked it over (dev trial 9009)."""
BACK_OFF_LIFT = 4.0
"""How much more a stuck person's back-off rises than it draws back (the ratio of its up and
its horizontal parts, :func:`back_off_direction`)."""
STUCK_DISTANCE = 0.005
"""The hand counts as stuck while it stays within this distance (m)."""


def back_off_direction(toward: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """The unit direction in which a person whose hand is stopped on its way ``toward`` a
    target backs off: up, over what stopped it, and a little back from the target
    (:data:`BACK_OFF_LIFT` to 1) — as one lifts a hand caught on the edge of a table or a bowl
    rather than pulling it back along the table. Drawing straight back pressed an elbow
    lying on the desk deeper, so the arm never left it (dev trial 10003, wide placements);
    lifting frees it. With no horizontal part (the target straight below), straight up."""
    d = np.asarray(toward, dtype=float)
    away = np.array([-d[0], -d[1], 0.0])
    n = float(np.linalg.norm(away))
    out = np.array([0.0, 0.0, BACK_OFF_LIFT]) + (away / n if n > 1e-9 else 0.0)
    result: npt.NDArray[np.float64] = out / float(np.linalg.norm(out))
    return result


@dataclass
class SubGoalRecord:
    """What happened to one sub-goal: ``status`` is ``reached``, ``done``, ``skipped`` or ``timeout``."""

    index: int
    label: str
    started: float
    ended: float
    status: str


@dataclass
class OperatorParams:
    """Behaviour of the simulated person (defaults: careful, 3-DoF interface).

    * ``max_speed`` 0.08 m/s — speed limit of the hand command (a careful person keeps well
      under the safety layer's 0.2 m/s).
    * ``gain`` 1.5 1/s — speed ``= gain · distance`` near the target (slows down from ~5 cm).
    * ``min_speed`` 0.01 m/s — does not creep slower than this while not yet arrived.
    * ``max_angular_speed`` 0.3 rad/s, ``angular_gain`` 1.5 1/s, ``angle_tolerance``
      0.05 rad — the same for rotations (used only when the DoF mask enables them).
    * ``direction_noise`` 0.25 — standard deviation of the direction error, relative to the
      unit direction (≈ 14° of wander); 0 for a perfect operator.
    * ``noise_tau`` 0.5 s — correlation time of that error (an Ornstein–Uhlenbeck process:
      slow wander, not white jitter).
    * ``reaction_delay`` 0.25 s — commands follow the observation from this long ago.
    * ``wrong_move_rate`` 0.05 /s — chance per second of starting a wrong move (one every
      20 s on average); 0 for none.
    * ``wrong_move_duration`` 0.3 s, ``wrong_move_speed`` 0.5 — a wrong move goes in a
      random direction at this fraction of ``max_speed``, for this long.
    * ``arrive_hysteresis`` 1.5 — once arrived, the person only corrects again when the
      hand is more than this many tolerances away.

    What the interface and the body add (:mod:`care_kb.devices.impairments`; all off by default):

    * ``update_rate`` Hz — the command is decoded this often and held in between (0: every step);
    * ``speed_noise`` — relative error of the speed (an OU process, ``noise_tau``);
    * ``direction_bias`` rad — a constant turn of the translation about the vertical (either sign);
    * ``pause_rate`` /s, ``pause_duration`` s — pauses of zero command;
    * ``tremor_frequency`` Hz, ``tremor_amplitude`` m/s — an oscillation added to the translation.

    And what the eyes add: ``perception_noise`` m — each object is seen displaced by a constant
    error (per object and trial, each axis normal with this standard deviation): a person
    misjudges where a thing stands, and keeps misjudging it the same way.
    """

    max_speed: float = 0.08
    gain: float = 1.5
    min_speed: float = 0.01
    max_angular_speed: float = 0.3
    angular_gain: float = 1.5
    angle_tolerance: float = 0.05
    direction_noise: float = 0.25
    noise_tau: float = 0.5
    reaction_delay: float = 0.25
    wrong_move_rate: float = 0.05
    wrong_move_duration: float = 0.3
    wrong_move_speed: float = 0.5
    arrive_hysteresis: float = 1.5
    update_rate: float = 0.0
    speed_noise: float = 0.0
    direction_bias: float = 0.0
    pause_rate: float = 0.0
    pause_duration: float = 0.0
    tremor_frequency: float = 0.0
    tremor_amplitude: float = 0.0
    perception_noise: float = 0.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if name == "direction_bias":  # an angle, to either side
                ok, expected = math.isfinite(value) and abs(value) <= math.pi, "a finite angle within ±π"
            else:
                ok, expected = math.isfinite(value) and value >= 0.0, "a finite number >= 0"
            if not ok:
                raise UserError(f"scripted operator: {name} expected {expected}, got {value}")
        if self.max_speed <= 0.0 or self.noise_tau <= 0.0:
            raise UserError("scripted operator: max_speed and noise_tau must be > 0")


def _rotation_vector(R: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The axis·angle vector of rotation matrix ``R`` (angle in [0, π])."""
    c = max(-1.0, min(1.0, 0.5 * (float(np.trace(R)) - 1.0)))
    angle = math.acos(c)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = float(np.linalg.norm(axis))
    if angle < 1e-9:
        return np.zeros(3)
    if s < 1e-9:  # angle ≈ π: axis from the symmetric part
        M = 0.5 * (R + np.eye(3))
        k = int(np.argmax(np.diag(M)))
        a = M[:, k] / math.sqrt(max(M[k, k], 1e-12))
        return a / np.linalg.norm(a) * angle
    result: npt.NDArray[np.float64] = axis / s * angle
    return result


class ScriptedOperator(InputDevice):
    """A goal-directed, noisy, low-DoF simulated operator (see the module docstring).

    ``subgoals`` — ``SubGoal`` objects, or bare targets (positions, poses, callables) taken
    with the default tolerances. ``observe`` — optional callable ``f(now) -> Observation``
    polled on every ``read``; otherwise the control loop calls ``observe(observation, now)``.
    ``seed`` seeds the operator's own ``numpy.random.Generator``. Until an observation at
    least ``reaction_delay`` old exists, and after the last sub-goal, it commands zero.
    """

    name = "scripted"

    def __init__(
        self,
        subgoals: Sequence[SubGoal | Target] = (),
        *,
        observe: Callable[[float], Observation] | None = None,
        seed: int = 0,
        params: OperatorParams | None = None,
        dof: str | DofMask = "xyz",
        scale_linear: float = 1.0,
        scale_angular: float = 1.0,
        deadband: float = 0.0,
        **param_overrides: float,
    ) -> None:
        super().__init__(dof=dof, scale_linear=scale_linear, scale_angular=scale_angular, deadband=deadband)
        base = params or OperatorParams()
        unknown = set(param_overrides) - set(vars(base))
        if unknown:
            raise UserError(
                f"scripted operator: unknown parameter(s) {sorted(unknown)}; "
                f"expected among {sorted(vars(base))}"
            )
        self.params = OperatorParams(**{**vars(base), **param_overrides})
        self.subgoals: list[SubGoal] = [g if isinstance(g, SubGoal) else SubGoal(g) for g in subgoals]
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._poll = observe
        self._seen: deque[tuple[float, Observation]] = deque()
        self._index = 0
        self._started: float | None = None
        self._latched: npt.NDArray[np.float64] | None = None
        self._inside_since: float | None = None
        self._arrived = False
        self._noise = np.zeros(6)
        self._last_now: float | None = None
        self._wrong_until = -math.inf
        self._wrong_dir = np.zeros(6)
        self.history: list[SubGoalRecord] = []
        self._anchor: tuple[float, npt.NDArray[np.float64]] | None = None  # (since, where)
        self._over: float | None = None  # the height of a detour over what stopped the hand
        self.back_offs = 0
        self.impairments = Impairments(self.params, seed, self.dof.vector[:3])
        self._decoded = np.zeros(6)
        self._misjudged: dict[str, npt.NDArray[np.float64]] = {}
        self._perceived_now: Observation | None = None
        self._working = False

    # -- what the person sees ------------------------------------------------------------------

    def observe(self, observation: Observation, now: float) -> None:
        """Record what the person sees at ``now``; it acts on it ``reaction_delay`` later."""
        if self.params.perception_noise > 0.0:
            observation = self._misjudge(observation)
        self._seen.append((now, observation))

    def _misjudge(self, observation: Observation) -> Observation:
        """``observation`` with every object where this person thinks it is: displaced by its
        own constant error (``perception_noise``), drawn once per object from the seed and the
        name, so it does not depend on the order in which objects come into view."""
        objects = {}
        for name, pose in observation.objects.items():
            error = self._misjudged.get(name)
            if error is None:
                rng = np.random.default_rng([self.seed, zlib.crc32(name.encode())])
                error = self._misjudged[name] = self.params.perception_noise * rng.standard_normal(3)
            seen = np.array(pose, dtype=float)
            seen[:3, 3] += error
            objects[name] = seen
        return replace(observation, objects=objects)

    def _perceived(self, now: float) -> Observation | None:
        """The newest observation at least ``reaction_delay`` old (older ones are dropped)."""
        horizon = now - self.params.reaction_delay + 1e-12
        while len(self._seen) > 1 and self._seen[1][0] <= horizon:
            self._seen.popleft()
        if self._seen and self._seen[0][0] <= horizon:
            return self._seen[0][1]
        return None

    # -- progress --------------------------------------------------------------------------------

    @property
    def current(self) -> SubGoal | None:
        """The sub-goal being worked on, or None when all are done."""
        return self.subgoals[self._index] if self._index < len(self.subgoals) else None

    @property
    def current_index(self) -> int:
        """Index of the current sub-goal (``len(subgoals)`` when finished)."""
        return self._index

    @property
    def finished(self) -> bool:
        return self._index >= len(self.subgoals)

    def _advance(self, now: float, status: str) -> None:
        goal = self.subgoals[self._index]
        self.history.append(
            SubGoalRecord(
                self._index, goal.label, self._started if self._started is not None else now, now, status
            )
        )
        self._index += 1
        self._anchor = None
        self._over = None
        self._started = None
        self._latched = None
        self._inside_since = None
        self._arrived = False

    def _stuck(self, now: float, ee: npt.NDArray[np.float64], patience: float) -> bool:
        """Whether the hand has stayed within :data:`STUCK_DISTANCE` for ``patience`` seconds
        (then the clock restarts, so a back-off is followed by a fresh try)."""
        if self._anchor is None or float(np.linalg.norm(ee - self._anchor[1])) > STUCK_DISTANCE:
            self._anchor = (now, ee.copy())
            return False
        if now - self._anchor[0] >= patience:
            self._anchor = None
            return True
        return False

    def _target_of(self, goal: SubGoal, obs: Observation) -> npt.NDArray[np.float64]:
        if callable(goal.target):
            if goal.latch and self._latched is not None:
                return self._latched
            value = np.asarray(goal.target(obs), dtype=float)
            if goal.latch:
                self._latched = value
        else:
            value = np.asarray(goal.target, dtype=float)
        if value.shape not in ((3,), (4, 4)):
            raise UserError(
                f"scripted operator: sub-goal {goal.label or self._index} target has shape {value.shape}; "
                "expected a position (3,) or a pose (4, 4)"
            )
        return value

    def _over_it(self, err_p: npt.NDArray[np.float64],
                 ee: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Where the person heads (relative to the hand): at the target, or — after backing off
        from something that stopped the hand — over it: no lower than :data:`OVER_HEIGHT` above
        where the hand was stopped until the target is within :data:`OVER_RADIUS` horizontally,
        then down to it (the detour ends there, and with the sub-goal)."""
        if self._over is None:
            return err_p
        if float(np.hypot(err_p[0], err_p[1])) <= OVER_RADIUS:
            self._over = None
            return err_p
        aim = np.array(err_p, dtype=float)
        aim[2] = max(aim[2], self._over - float(ee[2]))
        return aim

    # -- the command -----------------------------------------------------------------------------

    def _read_raw(self, now: float) -> Twist:
        """The intended command (decoded at the update rate, held between), lost in a pause,
        with the tremor on top (:mod:`care_kb.devices.impairments`)."""
        impair = self.impairments
        if impair.update_due(now):
            intended = self._intended(now)
            working = self._perceived_now is not None and not self.finished
            self._decoded = impair.distort(intended, now) if working else np.zeros(6)
            self._working = working
        if impair.paused(now):
            return np.zeros(6)
        out = self._decoded.copy()
        if self._working:
            out += impair.tremor(now) * self.dof.vector
        return out

    def _intended(self, now: float) -> Twist:
        """The command the person means to give at ``now``, from what they saw a reaction
        delay ago: toward the current sub-goal, with the direction's wander and wrong moves."""
        p = self.params
        if self._poll is not None:
            self.observe(self._poll(now), now)
        dt = 0.0 if self._last_now is None else max(0.0, now - self._last_now)
        self._last_now = now
        mask = self.dof.vector
        # The direction error evolves every step (an exact OU update), whatever the branch.
        if p.direction_noise > 0.0:
            a = math.exp(-dt / p.noise_tau)
            kick = p.direction_noise * math.sqrt(1.0 - a * a) * self._rng.standard_normal(6)
            self._noise = a * self._noise + kick
        p_wrong = 1.0 - math.exp(-p.wrong_move_rate * dt)
        wrong_starts = p.wrong_move_rate > 0.0 and self._rng.random() < p_wrong

        obs = self._perceived_now = self._perceived(now)
        goal = self.current
        if obs is None or goal is None:
            return np.zeros(6)
        if self._started is None:
            self._started = now
        if goal.timeout is not None and now - self._started > goal.timeout:
            self._advance(now, "timeout")
            return np.zeros(6)
        if goal.skip is not None and goal.skip(obs):
            self._advance(now, "skipped")
            return np.zeros(6)

        if wrong_starts and now >= self._wrong_until:
            d = self._rng.standard_normal(6) * mask
            n = float(np.linalg.norm(d))
            if n > 1e-12:
                self._wrong_dir = d / n
                self._wrong_until = now + p.wrong_move_duration
        if now < self._wrong_until:
            out = self._wrong_dir * (p.wrong_move_speed * p.max_speed)
            out[3:] *= p.max_angular_speed / p.max_speed
            return out

        target = self._target_of(goal, obs)
        ee = np.asarray(obs.ee_position, dtype=float)
        err_p = (target[:3, 3] if target.shape == (4, 4) else target) - ee
        err_p = err_p * mask[:3]
        err_r = np.zeros(3)
        use_rot = target.shape == (4, 4) and not self.dof.translation_only and obs.ee_pose is not None
        if use_rot:
            R_ee = np.asarray(obs.ee_pose, dtype=float)[:3, :3]
            err_r = _rotation_vector(target[:3, :3] @ R_ee.T) * mask[3:]
        dist, ang = float(np.linalg.norm(err_p)), float(np.linalg.norm(err_r))

        if goal.done is not None:
            if goal.done(obs):
                self._advance(now, "done")
                return np.zeros(6)
            inside = False
        else:
            slack = p.arrive_hysteresis if self._arrived else 1.0
            inside = dist <= goal.tolerance * slack and (not use_rot or ang <= p.angle_tolerance * slack)
        if inside:
            self._arrived = True
            if self._inside_since is None:
                self._inside_since = now
            if now - self._inside_since >= goal.dwell:
                self._advance(now, "reached")
            return np.zeros(6)
        self._arrived = False
        self._inside_since = None

        if goal.patience is not None and dist > goal.tolerance and self._stuck(now, ee, goal.patience):
            self._wrong_dir = np.zeros(6)
            self._wrong_dir[:3] = back_off_direction(err_p) * mask[:3]
            self._wrong_until = now + BACK_OFF_SECONDS
            self.back_offs += 1
            self._over = float(ee[2]) + OVER_HEIGHT
        aim = self._over_it(err_p, ee)
        out = np.zeros(6)
        if dist > 1e-12 and (goal.done is not None or dist > goal.tolerance):
            reach = float(np.linalg.norm(aim))
            speed = min(p.max_speed, max(p.min_speed, p.gain * reach))
            direction = aim / reach + self._noise[:3] * mask[:3]
            n = float(np.linalg.norm(direction))
            if n > 1e-12:
                out[:3] = direction / n * speed
        if use_rot and ang > p.angle_tolerance:
            speed = min(p.max_angular_speed, p.angular_gain * ang)
            direction = err_r / ang + self._noise[3:] * mask[3:]
            n = float(np.linalg.norm(direction))
            if n > 1e-12:
                out[3:] = direction / n * speed
        return out
