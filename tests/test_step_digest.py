"""The step digest's own tests (benchmarks/step_digest.py, the judge of "a cheaper step, the
same results"): the same run gives the same digest, and a one-ulp change of every executed
joint step, or another seed, gives another."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from care_kb.control import motion
from care_kb.robot.limits import JointStep

SECONDS = 1.0  # 100 steps of 10 ms: the approach, enough to show a difference in the joints


def _load() -> ModuleType:
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "step_digest.py"
    spec = importlib.util.spec_from_file_location("step_digest", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


step_digest = _load()


def test_the_same_run_gives_the_same_digest() -> None:
    first = step_digest.digest("shared", 0, SECONDS)
    assert first["steps"] == 100 and len(str(first["digest"])) == 64
    assert step_digest.digest("shared", 0, SECONDS) == first


def test_a_one_ulp_change_of_the_joint_steps_or_another_seed_changes_it(
        monkeypatch: pytest.MonkeyPatch) -> None:
    plain = step_digest.digest("shared", 0, SECONDS)["digest"]
    assert step_digest.digest("shared", 1, SECONDS)["digest"] != plain
    limit = motion.limit_joint_step

    def nudged(*args: object, **kwargs: object) -> JointStep:
        step = limit(*args, **kwargs)  # type: ignore[arg-type]
        return JointStep(np.nextafter(step.q, np.inf), step.velocity, step.bound)

    monkeypatch.setattr(motion, "limit_joint_step", nudged)
    assert step_digest.digest("shared", 0, SECONDS)["digest"] != plain
