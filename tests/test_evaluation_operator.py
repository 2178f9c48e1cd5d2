"""The operator model: its TOML config, what it is given (observations only), and what it
commands in each mode (translations in shared mode; rotations and the grip in direct mode)."""

from __future__ import annotations

import types
from pathlib import Path
from typing import Any, ClassVar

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
from care_kb.evaluation.operator import (
    DirectOperator,
    families,
    load_operator,
    load_operators,
    make_operator,
    parse_operator,
)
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


# ---------------------------------------------------------------- the operator families
def test_the_shipped_families_all_load_and_are_what_the_issue_asks() -> None:
    assert families() == ["bci", "careful", "tremor"]
    models = {name: load_operator(name) for name in families()}
    assert all(m.name == n and m.source == f"operators/{n}.toml" for n, m in models.items())
    assert models["careful"].params == OperatorParams() and not models["careful"].ranges
    bci = dict((k, (lo, hi)) for k, lo, hi in models["bci"].ranges)
    assert bci["update_rate"] == (20.0, 50.0) and bci["reaction_delay"] == (0.2, 0.4)
    p = models["bci"].params
    assert p.speed_noise > 0 and p.direction_noise > 0 and p.pause_rate > 0 and bci["direction_bias"][0] > 0
    tremor = dict((k, (lo, hi)) for k, lo, hi in models["tremor"].ranges)
    assert tremor["tremor_frequency"] == (4.0, 8.0) and tremor["tremor_amplitude"][0] > 0
    assert load_operator(None) == models["careful"]


def test_ranges_are_drawn_per_trial_from_the_trial_seed() -> None:
    bci = load_operator("bci")
    a, b, again = bci.draw(1000), bci.draw(1001), bci.draw(1000)
    assert a == again and a != b
    draws = [bci.draw(seed) for seed in range(200)]
    delays = [d.reaction_delay for d in draws]
    rates = [d.update_rate for d in draws]
    assert 0.2 <= min(delays) < 0.22 and 0.38 < max(delays) <= 0.4
    assert 20.0 <= min(rates) < 22.0 and 48.0 < max(rates) <= 50.0
    assert {d.speed_noise for d in draws} == {bci.params.speed_noise}  # a fixed value stays fixed
    careful = load_operator("careful")
    assert careful.draw(5) is careful.params


def test_bad_family_files_are_refused_by_name(tmp_path: Path) -> None:
    with pytest.raises(UserError, match=r"x\.toml: reaction_delay = \[0\.4, 0\.2\]: a range \[low, high\]"):
        parse_operator("reaction_delay = [0.4, 0.2]", "x.toml")
    with pytest.raises(UserError, match=r"update_rate = \[20, 30, 40\]: expected a number or a range"):
        parse_operator("update_rate = [20, 30, 40]")
    with pytest.raises(UserError, match=r"tremor_amplitude expected a finite number >= 0, got -0\.1"):
        parse_operator("tremor_amplitude = [-0.1, 0.2]")  # both ends must be valid, not only the middle
    with pytest.raises(UserError, match=r"pause_rate = 'often'"):
        parse_operator('pause_rate = "often"')
    with pytest.raises(UserError, match=r"--operator clumsy: no such family or file; expected a TOML file "
                                         r"or one of: bci, careful, tremor"):
        load_operator("clumsy")
    (tmp_path / "bci.toml").write_text("max_speed = 0.05\n")
    with pytest.raises(UserError, match="two families named bci"):
        load_operators(f"bci,{tmp_path / 'bci.toml'}")
    models = load_operators("careful, bci,careful")
    assert [m.name for m in models] == ["careful", "bci"]


def test_eval_refuses_an_unknown_family_in_one_line(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    from care_kb.cli.main import main

    out = tmp_path / "eval"
    assert main(["eval", "--out", str(out), "--operator", "careful,clumsy", "--trials", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "clumsy" in err[0] and "bci, careful, tremor" in err[0]
    assert not out.exists()


def test_a_study_of_several_families_runs_each_on_the_same_seeds() -> None:
    from care_kb.evaluation.study import StudyConfig, trial_specs

    config = StudyConfig(tasks=("drawer",), modes=("shared",), trials=3, seed=4,
                         operators=load_operators("careful,bci"))
    specs = trial_specs(config)
    assert [(s.family, s.seed) for s in specs] == [("careful", 4000), ("careful", 4001), ("careful", 4002),
                                                   ("bci", 4000), ("bci", 4001), ("bci", 4002)]
    assert all(s.operator == OperatorParams() for s in specs[:3])
    assert [s.operator for s in specs[3:]] == [load_operator("bci").draw(seed) for seed in (4000, 4001, 4002)]
    assert len({s.key for s in specs}) == 6


class _Watched(dict):  # type: ignore[type-arg]
    """An observation's facts that note which of them the person looks at."""

    looked: ClassVar[set[str]] = set()

    def get(self, key: Any, default: Any = None) -> Any:
        self.looked.add(key)
        return super().get(key, default)

    def __getitem__(self, key: Any) -> Any:
        self.looked.add(key)
        return super().__getitem__(key)


CONTROLLER_WRITES = {"open", "clean", "phase", "activity", "candidates"}
"""What only the controller writes or knows: the KB's care:open and care:clean (activities'
effects), its phase, activity and candidates."""


@pytest.mark.parametrize("name", ["pour", "drawer", "wipe", "pick-place"])
def test_the_person_looks_only_at_what_a_person_sees(name: str) -> None:
    the_task = task(name)
    placement = placement_for(name, 2)
    before = KnowledgeBase.from_scene(the_task.scene)
    apply(before, placement)
    operator = make_operator(the_task, "shared", before, load_operator(None), seed=2)
    _Watched.looked = set()

    class Watching(_Recorder):
        def observe(self, observation: Observation, now: float) -> None:
            watched = Observation(observation.ee_position, observation.objects, observation.ee_pose,
                                  _Watched(observation.facts))
            super().observe(watched, now)

    world = KnowledgeBase.from_scene(the_task.scene)
    apply(world, placement)
    with Session(world, mode="shared", seed=2) as session:
        run(session, the_task, Watching(operator), seconds=40.0)  # type: ignore[arg-type]
    assert _Watched.looked, "the person looked at nothing it sees"
    assert _Watched.looked <= SEEN_FACTS and not _Watched.looked & CONTROLLER_WRITES
    assert "open" not in SEEN_FACTS  # a drawer's opening is its slide, seen; not the KB's fact


def _result(operator: str, mode: str, index: int, success: bool) -> Any:
    from care_kb.evaluation.trial import TrialResult

    return TrialResult(task="drawer", mode=mode, index=index, seed=index, variant="facing", placement={},
                       success=success, kb_success=success, seconds=10.0 + index, time_limit=40.0,
                       path_length=1.0, effort=1.0, corrections=0, ik_failures=0, safety_holds=0,
                       completed=[], subgoals=[], judge={}, events={}, wall_seconds=1.0, operator=operator)


def test_the_summary_and_the_report_keep_every_family_apart() -> None:
    from care_kb.evaluation.metrics import summarize
    from care_kb.evaluation.report import markdown
    from care_kb.evaluation.study import StudyConfig

    results = [_result("careful", "shared", i, True) for i in range(3)] + \
        [_result("bci", "shared", i, i == 0) for i in range(3)]
    rows = summarize(results)
    assert [(r["operator"], r["successes"], r["trials"]) for r in rows] == [("careful", 3, 3), ("bci", 1, 3)]
    config = StudyConfig(tasks=("drawer",), modes=("shared",), trials=3,
                         operators=load_operators("careful,bci"))
    text = markdown(config, results, rows, [], 1.0)
    careful, bci = text.index("### Operator: careful"), text.index("### Operator: bci")
    assert "3/3 (100 %; 44–100 %)" in text[careful:bci] and "1/3 (33 %; 6–79 %)" in text[bci:]
    assert "| careful | drawer | shared | facing | 3/3 (100 %; 44–100 %) |" in text
    assert "| bci | drawer | shared | facing | 1/3 (33 %; 6–79 %) |" in text
    assert "bci (operators/bci.toml); ranges drawn per trial from the trial seed: update_rate 20–50" in text
