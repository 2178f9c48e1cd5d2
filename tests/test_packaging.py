"""A non-editable install carries the data directories: the CLI works from another directory."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Build the wheel and unpack it (no dependencies: they come from this venv)."""
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(out), str(ROOT)],
        check=True,
    )
    (wheel,) = out.glob("care_kb-*.whl")
    site = out / "site"
    with zipfile.ZipFile(wheel) as archive:
        archive.extractall(site)
    return site


def test_wheel_ships_the_data_directories(installed: Path) -> None:
    data = installed / "care_kb" / "data"
    assert (data / "ontology" / "care.ttl").is_file()
    assert (data / "ontology" / "shapes.ttl").is_file()
    assert (data / "domains" / "pddl" / "care.pddl").is_file()
    assert sorted(p.name for p in (data / "sim" / "scenes").glob("*.ttl"))
    assert list((data / "objects").glob("*.ttl"))
    families = installed / "care_kb" / "evaluation" / "operators"
    assert sorted(p.name for p in families.glob("*.toml")) == ["bci.toml", "careful.toml", "tremor.toml"]


def test_installed_cli_runs_from_another_directory(installed: Path, tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(installed), CARE_KB_HOME=str(tmp_path / "home"))
    probe = subprocess.run(
        [sys.executable, "-c", "import care_kb.paths as p; print(p.data_dir('ontology'))"],
        cwd=tmp_path, env=env, capture_output=True, text=True, check=True,
    )
    assert probe.stdout.strip().startswith(str(installed)), probe.stdout
    result = subprocess.run(
        [sys.executable, "-m", "care_kb", "validate"],
        cwd=tmp_path, env=env, capture_output=True, text=True,
    )
    assert result.returncode == 0, result.stderr
