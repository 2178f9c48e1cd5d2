"""The operator model of the study: a documented, configurable stand-in for a person with a
low-dimensional interface (issue 7).

The model is :class:`care_kb.devices.scripted.ScriptedOperator` with its
:class:`~care_kb.devices.scripted.OperatorParams`: goal-directed toward the next sub-goal of
the task, with direction noise (an Ornstein–Uhlenbeck wander of the commanded direction), a
speed limit, a reaction delay and occasional wrong moves. The same parameters — the same
person — drive both modes:

* **shared** mode: translations only (``dof xyz``), as the thesis's participants had
  (rotations off, 5.3); the sub-goals are the task's own (``care_kb.control.tasks``) and the
  hand grasps and lets go by itself (shared autonomy's end-effector constraints);
* **direct** mode: all six axes (``dof xyzrpy``), because without shared autonomy the person
  must also turn the hand to the grasp, tilt the bottle to pour and set the wiper flat on the
  glass; the sub-goals are poses (:mod:`care_kb.evaluation.direct_goals`) and a grip button
  (:class:`DirectOperator`), with the same noise on the rotation axes.

The operator sees only :class:`~care_kb.devices.base.Observation` objects — object poses, the
hand's pose, what it holds, full containers and open drawers — handed to it by the control
loop (``care_kb.control.run``); never the controller, its activity, phase or candidates.

``--operator FILE`` reads a TOML file of :class:`OperatorParams` fields (any subset; the rest
keep their defaults)::

    # a less careful, noisier person
    max_speed = 0.10          # m/s
    direction_noise = 0.35    # relative to the unit direction
    reaction_delay = 0.4      # s
    wrong_move_rate = 0.1     # per second
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from care_kb.control.tasks import Task
from care_kb.devices.base import DofMask, InputDevice
from care_kb.devices.scripted import OperatorParams, ScriptedOperator, SubGoal
from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase

SHARED_DOF = "xyz"
DIRECT_DOF = "xyzrpy"


@dataclass(frozen=True)
class OperatorModel:
    """The operator's parameters and where they came from (``defaults`` or a file path)."""

    params: OperatorParams
    source: str = "defaults"

    def to_dict(self) -> dict[str, Any]:
        return {"source": self.source, "params": asdict(self.params)}


def default_operator() -> OperatorModel:
    return OperatorModel(OperatorParams())


def parse_operator(text: str, source: str = "<string>") -> OperatorModel:
    """An operator model from TOML text; unknown keys and bad values are refused by name."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{source}: not valid TOML: {exc}") from None
    known = {f.name for f in fields(OperatorParams)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise UserError(f"{source}: unknown operator parameter(s) {', '.join(unknown)}; "
                        f"expected among: {', '.join(sorted(known))}")
    values: dict[str, float] = {}
    for key, value in data.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise UserError(f"{source}: {key} = {value!r}: expected a finite number")
        values[key] = float(value)
    try:
        params = OperatorParams(**values)
    except UserError as exc:
        raise UserError(f"{source}: {exc}") from None
    return OperatorModel(params, source)


def load_operator(path: str | Path | None) -> OperatorModel:
    """The model of ``--operator FILE`` (the defaults when ``path`` is None)."""
    if path is None:
        return default_operator()
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise UserError(f"--operator {path}: cannot read it ({exc.strerror or exc})") from None
    return parse_operator(text, str(path))


@dataclass
class DirectGoal:
    """A direct-mode sub-goal: where the hand goes (a pose) and the grip held meanwhile."""

    goal: SubGoal
    grip: bool


class DirectOperator(ScriptedOperator):
    """The scripted operator with a grip button: each sub-goal says whether the hand is to be
    closed (True) or open (False) while the person works on it; after the last one, open."""

    name = "scripted-direct"

    def __init__(self, goals: Sequence[DirectGoal], *, seed: int = 0, params: OperatorParams | None = None,
                 dof: str | DofMask = DIRECT_DOF) -> None:
        super().__init__([g.goal for g in goals], seed=seed, params=params, dof=dof)
        self._grips = [g.grip for g in goals]

    def grip(self, now: float) -> bool | None:
        i = self.current_index
        return self._grips[i] if i < len(self._grips) else False


def make_operator(task: Task, mode: str, kb: KnowledgeBase, model: OperatorModel, seed: int) -> InputDevice:
    """The simulated person for one trial: ``kb`` is the world as it stands before the trial
    (what the person sees at the start), never the session that will run it."""
    if mode == "shared":
        return ScriptedOperator(task.subgoals(kb), seed=seed, params=model.params, dof=SHARED_DOF)
    if mode == "direct":
        from care_kb.evaluation.direct_goals import direct_goals

        return DirectOperator(direct_goals(task.name, kb), seed=seed, params=model.params)
    raise UserError(f"unknown mode {mode!r}; expected shared or direct")
