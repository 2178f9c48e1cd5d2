"""Where a study's trials run (care_kb.evaluation.backends): Ray gives the local backend's
results trial for trial, a worker that dies has its trial run again, and no trial is lost or
counted twice."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from care_kb.cli.main import main
from care_kb.evaluation.backends import RAY_RETRIES, run_local, run_ray
from care_kb.evaluation.study import StudyConfig, quick_config, run_study

ray = pytest.importorskip("ray", reason="Ray is the cluster extra (pip install 'care-kb[cluster]')")


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import tests/
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield
    ray.shutdown()


def die_once(item: tuple[str, int]) -> tuple[int, int]:
    """The first run for each item kills its worker process; the next returns (value, pid)."""
    marker = Path(item[0]) / f"{item[1]}.ran"
    if not marker.exists():
        marker.write_text("")
        os._exit(1)  # a crash: no exception, the process is gone
    return item[1], os.getpid()


def always_die(item: tuple[str, int]) -> int:
    os._exit(1)


def test_a_worker_that_dies_has_its_trial_run_again_and_each_is_collected_once(
        local_ray: None, tmp_path: Path) -> None:
    items = [(str(tmp_path), i) for i in range(4)]
    got: list[tuple[int, int]] = []
    run_ray(items, die_once, got.append, key=lambda it: it[1], lost=lambda it, why: ("lost", why))
    assert sorted(v for v, _ in got) == [0, 1, 2, 3]  # none lost, none twice
    assert all((tmp_path / f"{i}.ran").exists() for i in range(4))  # each died once first


def test_a_trial_whose_worker_keeps_dying_is_reported_lost_not_dropped(local_ray: None) -> None:
    got: list[object] = []
    run_ray([("x", 7)], always_die, got.append, key=lambda it: it[1], lost=lambda it, why: ("lost", it, why))
    assert len(got) == 1 and got[0][0] == "lost" and f"{RAY_RETRIES} retries" in got[0][2]  # type: ignore[index]


def test_ray_gives_the_local_backends_results_trial_for_trial(local_ray: None) -> None:
    config = quick_config(StudyConfig(tasks=("drawer",), modes=("shared", "direct"), seed=9, workers=1),
                          tasks_given=True)
    local = run_study(config)
    on_ray = run_study(replace(config, backend="ray", workers=2))
    volatile = ("wall_seconds", "cpu_seconds")
    assert [{k: v for k, v in r.to_dict().items() if k not in volatile} for r in on_ray] == [
        {k: v for k, v in r.to_dict().items() if k not in volatile} for r in local]


def test_the_local_backend_runs_in_this_process_with_one_worker() -> None:
    got: list[int] = []
    run_local([1, 2, 3], lambda x: x * 10, got.append, workers=1)
    assert got == [10, 20, 30]


@pytest.mark.parametrize("args, message", [
    (["--backend", "slurm"], "--backend: unknown 'slurm'; expected one of: local, ray"),
    (["--address", "ray://head:10001"], "--address names a Ray cluster: give it with --backend ray"),
])
def test_bad_backend_options_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         args: list[str], message: str) -> None:
    out = tmp_path / "eval"
    assert main(["eval", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()
