"""The README's "Adding an object class (no Python)" mug, as written, put into a world through
the command line only (`care-kb classes add`, `world new`, `objects add`): the class added as
data that the goal tests pour into. Import ``home`` into a test module to use it as a fixture."""

from __future__ import annotations

from pathlib import Path

import pytest

from care_kb.cli.main import main


@pytest.fixture
def home(tmp_path, monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    """A fresh ``$CARE_KB_HOME`` (where `care-kb classes add` keeps classes) for one test."""
    from care_kb.kb import loading

    monkeypatch.setenv("CARE_KB_HOME", str(tmp_path / "home"))
    loading.reset_static()
    yield tmp_path / "home"
    loading.reset_static()


def kitchen_with_mug(tmp_path: Path) -> Path:
    """``tmp_path/kitchen.ttl``: the pouring scene with the README's mug at (0.70, 0.32) on the
    desk, its class added from the README's Turtle (use with the ``home`` fixture)."""
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    start = readme.index("```turtle\n@prefix care:") + len("```turtle\n")
    mug = tmp_path / "mug.ttl"
    mug.write_text(readme[start:readme.index("```", start)])
    world = tmp_path / "kitchen.ttl"
    assert main(["classes", "add", str(mug)]) == 0
    assert main(["world", "new", str(world), "--scene", "pouring"]) == 0
    assert main(["objects", "add", "mug", "--class", "Mug", "--at", "0.70,0.32,0.72",
                 "--world", str(world)]) == 0
    return world
