"""The operator model: its TOML config, what it is given (observations only), and what it
commands in each mode (translations in shared mode; rotations and the grip in direct mode)."""

from __future__ import annotations

import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from care_kb.control.controller import Controller
from care_kb.control.report import StepReport
from care_kb.control.run import run
from care_kb.control.session import Session
from care_kb.control.tasks import task
from care_kb.devices.base import Observation
from care_kb.devices.scripted import OperatorParams
from care_kb.errors import UserError
from care_kb.evaluation.operator import DirectOperator, load_operator, make_operator, parse_operator
from care_kb.evaluation.placements import apply, placement_for
from care_kb.inference import IntentionEngine
from care_kb.kb import KnowledgeBase
from care_kb.sim.executor import Executor

SEEN_FACTS = {"holding", "filled", "volume", "pouring", "stream", "opening"}
"""What a person sees: what the hand holds, the containers' levels (and so whether they are
filled), the streams out of them and where they land, how far drawers are out."""
INTERNALS = (Session, Controller, IntentionEngine, Executor, StepReport)


def test_toml_config_and_its_errors(tmp_path: Path) -> None:
    path = tmp_path / "op.toml"
    path.write_text("# a noisier person\nmax_speed = 0.1\ndirection_noise = 0.4\nreaction_delay = 1\n")
    model = load_operator(path)
    assert model.params == OperatorParams(max_speed=0.1, direction_noise=0.4, reaction_delay=1.0)
    assert model.source == str(path)
    assert load_operator(None).params == OperatorParams()
    with pytest.raises(UserError, match=r"unknown operator parameter.*max_sped"):
        parse_operator("max_sped = 0.1")
    with pytest.raises(UserError, match=r"direction_noise.*finite number"):
        parse_operator('direction_noise = "lots"')
    with pytest.raises(UserError, match="reaction_delay"):
        parse_operator("reaction_delay = -0.5")
    with pytest.raises(UserError, match="not valid TOML"):
        parse_operator("max_speed = ")
    with pytest.raises(UserError, match="cannot read"):
        load_operator(tmp_path / "missing.toml")


class _Recorder:
    """Wraps a device: every call the control loop makes, and what came back."""

    def __init__(self, device: Any) -> None:
        self.device = device
        self.seen: list[tuple[float, Observation]] = []
        self.commands: list[tuple[float, Any, Any]] = []

    def observe(self, observation: Observation, now: float) -> None:
        self.seen.append((now, observation))
        self.device.observe(observation, now)

    def read(self, now: float) -> Any:
        twist = self.device.read(now)
        self._twist = twist
        return twist

    def grip(self, now: float) -> Any:
        g = self.device.grip(now)
        self.commands.append((now, None if self._twist is None else self._twist.copy(), g))
        return g

    @property
    def finished(self) -> bool:
        return bool(self.device.finished)


def _reachable_objects(root: Any, limit: int = 20000) -> list[Any]:
    """Everything reachable from ``root`` through attributes, containers and closures."""
    seen: set[int] = set()
    stack, out = [root], []
    while stack and len(out) < limit:
        obj = stack.pop()
        if id(obj) in seen or isinstance(obj, (str, bytes, int, float, bool, type(None), np.ndarray, type)):
            continue
        seen.add(id(obj))
        out.append(obj)
        if isinstance(obj, dict):
            stack.extend(obj.values())
        elif isinstance(obj, (list, tuple, set, frozenset)):
            stack.extend(obj)
        elif isinstance(obj, types.FunctionType):
            stack.extend(c.cell_contents for c in (obj.__closure__ or ()) if c.cell_contents is not None)
        elif hasattr(obj, "__dict__") and not isinstance(obj, types.ModuleType):
            stack.extend(vars(obj).values())
    return out


@pytest.mark.parametrize("mode", ["shared", "direct"])
def test_operator_sees_observations_only_and_they_determine_its_commands(mode: str) -> None:
    the_task = task("drawer")
    placement = placement_for("drawer", 5)
    before = KnowledgeBase.from_scene(the_task.scene)  # what the person sees before the trial
    apply(before, placement)
    operator = make_operator(the_task, mode, before, load_operator(None), seed=5)
    # nothing it holds — attributes, sub-goal closures — is part of a session
    assert not [o for o in _reachable_objects(operator) if isinstance(o, INTERNALS)]
    world = KnowledgeBase.from_scene(the_task.scene)
    apply(world, placement)
    recorder = _Recorder(operator)
    with Session(world, mode=mode, seed=5) as session:
        run(session, the_task, recorder, seconds=11.0)  # type: ignore[arg-type]
    assert recorder.seen and recorder.commands
    for _, o in recorder.seen:
        assert type(o) is Observation
        assert set(o.facts) <= SEEN_FACTS
        assert o.ee_pose is not None and o.ee_pose.shape == (4, 4)
        assert all(np.asarray(T).shape == (4, 4) for T in o.objects.values())
        assert not [x for x in _reachable_objects(o) if isinstance(x, INTERNALS)]
    # The same observations at the same times, shown to a fresh operator with the same seed,
    # give the same commands: nothing else reached it.
    fresh = make_operator(the_task, mode, before, load_operator(None), seed=5)
    replayed = []
    for (now, o), (t, _, _) in zip(recorder.seen, recorder.commands, strict=True):
        assert now == t
        fresh.observe(o, now)
        twist = fresh.read(now)
        replayed.append((now, None if twist is None else twist.copy(), fresh.grip(now)))
    for (t, a, ga), (_, b, gb) in zip(recorder.commands, replayed, strict=True):
        assert ga == gb, t
        assert (a is None) == (b is None) and (a is None or np.array_equal(a, b)), t
    twists = np.array([c[1] for c in recorder.commands if c[1] is not None])
    if mode == "shared":
        assert np.all(twists[:, 3:] == 0.0)  # rotations off, as the thesis's participants had
        assert all(c[2] is None for c in recorder.commands)  # no grip button: the hand acts itself
    else:
        assert isinstance(operator, DirectOperator)
        assert np.abs(twists[:, 3:]).max() > 0.01  # the person turns the hand to the handle
        assert {c[2] for c in recorder.commands} == {False, True}  # opened, then gripped
