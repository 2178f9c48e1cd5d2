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

The operator sees only :class:`~care_kb.devices.base.Observation` objects — object poses (as
this person misjudges them: ``perception_noise``), the hand's pose, what it holds, the levels in
the containers, the streams, how far drawers are open — handed to it by the control loop
(``care_kb.control.run``); never the controller, its activity, phase or candidates.

``--operator NAME|FILE`` picks a family: a name among the shipped files in
``care_kb/evaluation/operators/`` (``careful``, ``bci``, ``tremor``; each documents its values
and why), or a TOML file of :class:`OperatorParams` fields (any subset; the rest keep their
defaults). A value may be a range, drawn per trial from the trial seed::

    # a less careful, noisier person
    max_speed = 0.10                # m/s
    direction_noise = 0.35          # relative to the unit direction
    reaction_delay = [0.3, 0.5]     # s, drawn per trial
    wrong_move_rate = 0.1           # per second

``--operator careful,bci,tremor`` runs every trial once per family (:func:`load_operators`).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from care_kb.control.tasks import Task
from care_kb.devices.base import DofMask, InputDevice
from care_kb.devices.scripted import OperatorParams, ScriptedOperator, SubGoal
from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase

SHARED_DOF = "xyz"
DIRECT_DOF = "xyzrpy"


FAMILIES_DIR = Path(__file__).with_name("operators")
"""The shipped operator families, one documented TOML file each (``--operator NAME``)."""
DEFAULT_FAMILY = "careful"


@dataclass(frozen=True)
class OperatorModel:
    """An operator family: its parameters, the ranges drawn per trial, its name and file.

    ``params`` holds every fixed value and, for a field given as a range ``[low, high]``, the
    range's middle (what the report shows); :meth:`draw` gives one trial's person, each ranged
    field drawn uniformly from the trial seed (e.g. a BCI user's delay, 0.2–0.4 s).
    """

    params: OperatorParams
    source: str = "defaults"
    name: str = DEFAULT_FAMILY
    ranges: tuple[tuple[str, float, float], ...] = ()

    def draw(self, seed: int) -> OperatorParams:
        """The person of the trial with seed ``seed`` (``params`` itself without ranges)."""
        if not self.ranges:
            return self.params
        rng = np.random.default_rng([seed, 0x0FA3])
        return replace(self.params, **{key: float(rng.uniform(lo, hi)) for key, lo, hi in self.ranges})

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "source": self.source, "params": asdict(self.params),
                "ranges": {key: [lo, hi] for key, lo, hi in self.ranges}}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> OperatorModel:
        """The model :meth:`to_dict` wrote (a study's journal keeps its families so)."""
        params = OperatorParams(**data["params"])
        ranges = tuple((str(k), float(lo), float(hi)) for k, (lo, hi) in data["ranges"].items())
        return cls(params, str(data["source"]), str(data["name"]), ranges)


def families() -> list[str]:
    """The names of the shipped operator families."""
    return sorted(p.stem for p in FAMILIES_DIR.glob("*.toml"))


def default_operator() -> OperatorModel:
    """The careful SpaceMouse user (``operators/careful.toml``: the model's own defaults)."""
    return load_operator(DEFAULT_FAMILY)


def _number(source: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise UserError(f"{source}: {key} = {value!r}: expected a finite number or a range [low, high]")
    return float(value)


def parse_operator(text: str, source: str = "<string>", name: str = "custom") -> OperatorModel:
    """An operator model from TOML text; unknown keys and bad values are refused by name. A
    value is a number, or a range ``[low, high]`` drawn per trial."""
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
    ranges: list[tuple[str, float, float]] = []
    for key, value in data.items():
        if isinstance(value, list):
            if len(value) != 2:
                raise UserError(f"{source}: {key} = {value!r}: expected a number or a range [low, high]")
            lo, hi = (_number(source, key, v) for v in value)
            if lo > hi:
                raise UserError(f"{source}: {key} = {value!r}: a range [low, high] needs low <= high")
            ranges.append((key, lo, hi))
            values[key] = 0.5 * (lo + hi)
        else:
            values[key] = _number(source, key, value)
    try:
        params = OperatorParams(**values)
        for key, lo, hi in ranges:  # both ends must be valid people, not only the middle
            OperatorParams(**{**values, key: lo})
            OperatorParams(**{**values, key: hi})
    except UserError as exc:
        raise UserError(f"{source}: {exc}") from None
    return OperatorModel(params, source, name, tuple(ranges))


def load_operator(spec: str | Path | None) -> OperatorModel:
    """The model of ``--operator NAME|FILE``: a shipped family by name (:func:`families`), or a
    TOML file by path; the careful family when ``spec`` is None."""
    if spec is None:
        spec = DEFAULT_FAMILY
    text = str(spec)
    shipped = FAMILIES_DIR / f"{text}.toml"
    if "/" not in text and not text.endswith(".toml") and shipped.is_file():
        return parse_operator(shipped.read_text(encoding="utf-8"), f"operators/{text}.toml", text)
    p = Path(spec)
    if not p.exists() and p.suffix != ".toml":
        raise UserError(f"--operator {text}: no such family or file; expected a TOML file or one of: "
                        f"{', '.join(families())}")
    try:
        content = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise UserError(f"--operator {text}: cannot read it ({exc.strerror or exc})") from None
    return parse_operator(content, text, p.stem)


def load_operators(spec: str | None) -> tuple[OperatorModel, ...]:
    """``--operator careful,bci,tremor`` (names or files, comma-separated): each family once,
    in the order given; names must differ (they label the report's rows)."""
    items = [t.strip() for t in (spec or DEFAULT_FAMILY).split(",") if t.strip()]
    if not items:
        raise UserError("--operator: expected a family name or a TOML file; families: "
                        f"{', '.join(families())}")
    models = [load_operator(item) for item in dict.fromkeys(items)]
    names = [m.name for m in models]
    clash = sorted({n for n in names if names.count(n) > 1})
    if clash:
        raise UserError(f"--operator: two families named {', '.join(clash)}; rename a file")
    return tuple(models)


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
