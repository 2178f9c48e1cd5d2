"""Running one bound activity, step by step (thesis 4.3), without any simulator.

:class:`ActivityRunner` turns each commanded end-effector frame into the frame to send on and
the skills to run:

* **phase shift** constraints decide the active phase. From the current phase the runner
  enters the following phases in order, as long as each one's test passes (so one step may
  go 1 → 2 → 3, never skip a failing phase). When the current phase's test fails it falls
  back to the highest earlier phase whose test passes; falling out of phase 1 *cancels* the
  activity — unless the world has already changed (a skill completed, or a geometric
  function's ``changes_world`` predicate held: a pour has moved liquid) or an autonomous
  segment has begun: then the phase is latched. Leaving the last phase of an activity whose
  last phase has neither skills nor an autonomous segment (wiping: the user breaks contact)
  *completes* it. Before phase 1 is entered the runner is idle and passes commands through.
* **geometric** constraints of the active phase transform the commanded frame in turn (the
  ODB's order: by function name), each on the Cartesian axes in its ``range`` only:
  translation axes 0–2 are copied from the constrained frame's position; for rotations, when
  3, 4 and 5 are all in range the constrained orientation is taken. A *partial* rotation range
  keeps the components of the rotation vector ``log(R_f·R_cmdᵀ)`` (world axes) on the listed
  axes and applies them to the commanded orientation (exact for one axis; an approximation
  for two).
* **end-effector** constraints emit their skills once, when their phase is entered; all
  motion is held (the current frame is returned) until the executor reports every skill done
  with :meth:`ActivityRunner.skill_done`. Geometric constraints of the same phase run after.
  Every phase after the first is entered only when the caller's ``may_enter(index)`` says so
  (asked then, not every step): the controller commits to a full-strength fixture or a grasp
  only when the command history is sure the user means it, and holds a put-down while it
  still says the user may mean to keep the object (wipe with it).
* **hysteresis**: given the time (``now``), a phase change that reverses the one before it
  (back to a phase just left, or out of one just entered) waits until :data:`PHASE_DWELL`
  has passed since that change — a hand hovering at a phase's threshold does not flip the
  phase, its constraints and the blend on every step.
* **autonomous** geometric functions (the lift after a grasp, the return upright after
  pouring; see :func:`~care_kb.activity.functions.common.autonomous`) move on under a zero
  command and stop at their end.

``done`` comes when the last phase's skills have completed and its autonomous segments have
finished — the caller then applies the action's PDDL effects. An activity without
constraints passes commands through and never completes on its own.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from care_kb.activity.args import BoundConstraint, resolve_args
from care_kb.activity.context import ActivityContext, Skill
from care_kb.activity.functions.common import changed_predicate, finished_predicate
from care_kb.activity.model import Activity, ConstraintType
from care_kb.activity.registry import REGISTRY, ConstraintRegistry
from care_kb.geometry import orthonormalize, rodrigues, rotation_vector

Array = np.ndarray

__all__ = ["PHASE_DWELL", "ActivityRunner", "Skill", "StepResult", "apply_range"]

PHASE_DWELL = 0.5
"""Seconds a phase change stands before one reversing it may follow (issue 18: no phase flips
back and forth within half a second)."""


@dataclass(frozen=True, eq=False)
class StepResult:
    """One step's outcome: the frame to send on, the skills to start now, the phase (0: not
    engaged), whether the activity is complete or was cancelled."""

    frame: Array
    skills: tuple[Skill, ...] = ()
    phase: int = 0
    done: bool = False
    cancelled: bool = False
    label: str = ""
    autonomous: tuple[str, ...] = ()
    """The autonomous segments (geometric functions) moving the hand this step: what may move
    it under a zero command (the controller announces and bounds them)."""


def apply_range(commanded: Array, constrained: Array, axes: tuple[int, ...]) -> Array:
    """``commanded`` with the Cartesian axes in ``axes`` taken from ``constrained``."""
    out = np.array(commanded, dtype=float)
    for i in (0, 1, 2):
        if i in axes:
            out[i, 3] = constrained[i, 3]
    rot = [i - 3 for i in (3, 4, 5) if i in axes]
    if len(rot) == 3:
        out[:3, :3] = constrained[:3, :3]
    elif rot:
        w = rotation_vector(constrained[:3, :3] @ commanded[:3, :3].T)
        masked = np.zeros(3)
        masked[rot] = w[rot]
        n = float(np.linalg.norm(masked))
        if n > 0.0:
            out[:3, :3] = orthonormalize(rodrigues(masked, n) @ commanded[:3, :3])
    return out


@dataclass
class _PhaseState:
    emitted: bool = False
    pending: list[Skill] = field(default_factory=list)


class ActivityRunner:
    """One activity bound to objects (``bindings``: PDDL parameter → instance), stepped by
    the controller. ``activity`` None (no class defines one) passes commands through."""

    def __init__(
        self,
        activity: Activity | None,
        bindings: Mapping[str, str],
        context: ActivityContext,
        registry: ConstraintRegistry = REGISTRY,
    ) -> None:
        self.activity = activity
        self.bindings = dict(bindings)
        self.context = context
        self.registry = registry
        self._phases: tuple[tuple[BoundConstraint, ...], ...] = (
            resolve_args(context, activity, bindings) if activity is not None else ()
        )
        # Each constraint's function, and each phase's constraints by kind, looked up once:
        # here, so that a missing function fails at the start, not mid-activity; and the step
        # asks for them several times per control step. (A registry never replaces a name.)
        self._fns = {id(bc): registry.get(bc.constraint.type, bc.constraint.function)
                     for phase in self._phases for bc in phase}
        self._kinds = [{kind: tuple(bc for bc in phase if bc.constraint.type is kind)
                        for kind in ConstraintType} for phase in self._phases]
        self.phase = 0
        self.done = False
        self.cancelled = False
        self.world_changed = False
        self._autonomous_started = False
        self._state: dict[int, _PhaseState] = {}
        self.held_at_release = False
        """This step the next phase, a release, was ready but ``may_enter`` held it."""
        self._changed_at = -float("inf")
        self._direction = 0  # +1: the last change entered a later phase, −1: fell back

    def prepare(self) -> None:
        """Run the preparers of this activity's constraint functions (the registry's): what
        they would compute on their first step, paid now — before the control loop starts."""
        for phase in self._phases:
            for bc in phase:
                preparer = self.registry.preparer(bc.constraint.type, bc.constraint.function)
                if preparer is not None:
                    preparer(self.context, bc.args)

    # ------------------------------------------------------------------- queries
    @property
    def phase_count(self) -> int:
        return len(self._phases)

    @property
    def pending(self) -> tuple[Skill, ...]:
        """Skills emitted and not yet reported done."""
        st = self._state.get(self.phase)
        return tuple(st.pending) if st else ()

    def _of(self, index: int, kind: ConstraintType) -> tuple[BoundConstraint, ...]:
        return self._kinds[index - 1][kind]

    def _fn(self, bc: BoundConstraint) -> Callable[..., Any]:
        return self._fns[id(bc)]

    def _test(self, index: int) -> bool:
        """Whether phase ``index``'s phase-shift constraints all pass (none: it passes)."""
        for bc in self._of(index, ConstraintType.PHASE_SHIFT):
            if not bc.constraint.passes(float(self._fn(bc)(self.context, bc.args))):
                return False
        return True

    def _has_autonomous(self, index: int) -> bool:
        return any(finished_predicate(self._fn(bc)) for bc in self._of(index, ConstraintType.GEOMETRIC))

    def _open_ended(self, index: int) -> bool:
        return not self._of(index, ConstraintType.END_EFFECTOR) and not self._has_autonomous(index)

    @property
    def latched(self) -> bool:
        return self.world_changed or self._autonomous_started

    def releases(self) -> bool:
        """Whether the activity lets go of what the hand holds (an end-effector ``release``)."""
        return any(self.releases_in(i) for i in range(1, len(self._phases) + 1))

    def releases_in(self, index: int) -> bool:
        return any(bc.constraint.function == "release" for bc in self._of(index, ConstraintType.END_EFFECTOR))

    def binds_in(self, index: int) -> bool:
        """Whether phase ``index`` grasps an object (an end-effector ``bind``)."""
        return any(bc.constraint.function == "bind" for bc in self._of(index, ConstraintType.END_EFFECTOR))

    def ready(self) -> bool:
        """Whether the first phase would be entered now: the controller's test of which of
        several candidate activities the user is engaging in. Changes no state."""
        return bool(self._phases) and self._test(1)

    # ------------------------------------------------------------------ stepping
    def skill_done(self, skill: Skill | None = None) -> None:
        """The executor finished ``skill`` (None: every pending skill). The world changed."""
        st = self._state.get(self.phase)
        if st is None or not st.pending:
            return
        if skill is None:
            st.pending.clear()
        elif skill in st.pending:
            st.pending.remove(skill)
        self.world_changed = True

    def _result(self, frame: Array, skills: tuple[Skill, ...] = (),
                autonomous: tuple[str, ...] = ()) -> StepResult:
        label = self.activity.phases[self.phase - 1].label if self.activity and self.phase else ""
        return StepResult(np.array(frame, dtype=float), skills, self.phase, self.done, self.cancelled,
                          label, autonomous)

    def since_change(self, now: float) -> float:
        """Seconds since the phase last changed (entered, fallen back, engaged)."""
        return now - self._changed_at

    def _may_reverse(self, direction: int, now: float | None) -> bool:
        return now is None or direction == self._direction or now - self._changed_at >= PHASE_DWELL

    def _changed(self, direction: int, now: float | None) -> None:
        if now is not None:
            self._changed_at, self._direction = now, direction

    def _update_phase(self, may_enter: Callable[[int], bool] | None, now: float | None) -> None:
        n = len(self._phases)
        entered = False
        self.held_at_release = False
        while self.phase < n and self._test(self.phase + 1):
            if not entered and not self._may_reverse(+1, now):
                break  # it fell back from there a moment ago: not in again yet
            if self.phase >= 1 and may_enter is not None and not may_enter(self.phase + 1):
                self.held_at_release = self.releases_in(self.phase + 1)
                break  # held before it: the current phase goes on
            self.phase += 1
            entered = True
        if entered:
            self._changed(+1, now)
        if entered or self.phase == 0 or self.latched:
            return
        if self._test(self.phase) or not self._may_reverse(-1, now):
            return
        last = self.phase == n
        while self.phase > 0 and not self._test(self.phase):
            self.phase -= 1
        self._changed(-1, now)
        if last and self._open_ended(n):
            self.done = True
        elif self.phase == 0:
            self.cancelled = True

    def step(self, commanded: Array, current: Array,
             may_enter: Callable[[int], bool] | None = None, now: float | None = None) -> StepResult:
        """One control step: ``commanded`` is the user's frame ``e ⊕ u·dt``, ``current`` the
        hand's frame now; returns the frame to send on and the skills to start. ``may_enter``
        (None: always) is asked before a phase after the first is entered; ``now`` (seconds,
        None: no hysteresis) times the phase changes."""
        commanded = np.asarray(commanded, dtype=float)
        current = np.asarray(current, dtype=float)
        if self.done or self.cancelled or not self._phases:
            return self._result(commanded)
        st = self._state.get(self.phase)
        if st is not None and st.pending:
            return self._result(current)  # hold all motion until the skills are done
        self._update_phase(may_enter, now)
        if self.done or self.cancelled or self.phase == 0:
            return self._result(commanded)
        st = self._state.setdefault(self.phase, _PhaseState())
        if not st.emitted:
            st.emitted = True
            skills: list[Skill] = []
            for bc in self._of(self.phase, ConstraintType.END_EFFECTOR):
                skills.extend(self._fn(bc)(self.context, bc.args))
            if skills:
                st.pending = list(skills)
                return self._result(current, tuple(skills))
        frame = commanded
        autonomous_finished = True
        running: list[str] = []
        for bc in self._of(self.phase, ConstraintType.GEOMETRIC):
            fn = self._fn(bc)
            if not self.world_changed:
                changed = changed_predicate(fn)
                if changed is not None and changed(self.context, bc.args):
                    self.world_changed = True  # e.g. liquid has left the source: latched
            finished = finished_predicate(fn)
            if finished is not None:
                self._autonomous_started = True
                if finished(self.context, bc.args, current):  # stopped at its end: hold its axes
                    frame = apply_range(frame, current, bc.constraint.range)
                    continue
                autonomous_finished = False
                running.append(bc.constraint.function)
            frame = apply_range(frame, fn(self.context, bc.args, frame, current), bc.constraint.range)
        if frame is not commanded:  # against drift: chained inverses would amplify rounding
            frame = np.array(frame, dtype=float)
            frame[:3, :3] = orthonormalize(frame[:3, :3])
        if self.phase == len(self._phases) and not self._open_ended(self.phase) and autonomous_finished:
            # skills of the last phase completed (none pending) and its autonomous segments ended
            self.done = True
        return self._result(frame, autonomous=tuple(running))
