"""Liquid in the world (care_kb.sim.liquid): streams, where they land, conservation, spills —
on hand-built containers, then in the simulator with the KB following it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.geometry import make_pose, rot_y
from care_kb.kb import CARE, KnowledgeBase
from care_kb.sim.executor import Executor
from care_kb.sim.liquid import ContainerModel, Liquids, landing_at, lip_point
from care_kb.sim.vessel import Vessel

BOTTLE = ContainerModel(Vessel.of_capacity(0.032, 7.0e-4, 0.012), np.array([0.0, 0.0, 0.24]))
BOWL = ContainerModel(Vessel.of_capacity(0.074, 1.0e-3, 0.074), np.array([0.0, 0.0, 0.07]))


def tilted(angle: float, mouth_at: np.ndarray) -> np.ndarray:
    """A bottle frame tilted by ``angle`` toward +x with its mouth's centre at ``mouth_at``."""
    R = rot_y(angle)[:3, :3]
    return make_pose(R, np.asarray(mouth_at) - R @ BOTTLE.mouth)


def test_landing_of_a_level_stream() -> None:
    # from 1 m up at 0.5 m/s, falling to 0.8 m: t = √(2·0.2/g), x = 0.5 t
    hit = landing_at(np.array([0.0, 0.0, 1.0]), np.array([0.5, 0.0, 0.0]), 0.8)
    assert hit is not None
    assert hit[0] == pytest.approx(0.5 * math.sqrt(0.4 / 9.81))
    assert hit[2] == pytest.approx(0.8)
    assert landing_at(np.array([0.0, 0.0, 1.0]), np.array([0.5, 0.0, 0.0]), 1.1) is None


def test_lip_of_a_bottle_tilted_toward_x() -> None:
    # tilted 60° toward +x, the lowest point of the mouth's rim is 12 mm from its centre,
    # along (cos 60°, 0, −sin 60°), and the stream leaves toward +x (where the mouth faces)
    T = tilted(math.radians(60.0), np.array([0.5, 0.0, 1.0]))
    lip, direction = lip_point(T, BOTTLE.mouth, 0.012)
    assert lip == pytest.approx([0.5 + 0.012 * 0.5, 0.0, 1.0 - 0.012 * math.sin(math.radians(60.0))])
    assert direction == pytest.approx([1.0, 0.0, 0.0])
    # past horizontal the lowest point swaps to the base's side; the mouth still faces +x
    lip, direction = lip_point(tilted(math.radians(120.0), np.zeros(3)), BOTTLE.mouth, 0.012)
    assert lip[0] < 0.0 and direction == pytest.approx([1.0, 0.0, 0.0])


def _world(bowl_at: np.ndarray, frames: dict[str, np.ndarray]) -> tuple[Liquids, list[tuple[float, float]]]:
    rays: list[tuple[float, float]] = []

    def below(x: float, y: float, z: float, ignore: str | None) -> tuple[str | None, float]:
        rays.append((x, y))
        return "desk", 0.72

    liquids = Liquids({"bottle": BOTTLE, "bowl": BOWL}, {"bottle": 3.5e-4}, {"bottle": "water"}, below)
    frames["bowl"] = make_pose(np.eye(3), bowl_at)
    return liquids, rays


def test_a_stream_over_the_bowl_fills_it_and_one_beside_it_spills() -> None:
    frames: dict[str, np.ndarray] = {}
    liquids, _ = _world(np.array([0.0, 0.0, 0.72]), frames)
    frames["bottle"] = tilted(math.radians(95.0), np.array([-0.02, 0.0, 0.86]))
    for _ in range(100):
        liquids.step(0.01, frames.__getitem__)
    assert liquids.volume("bowl") > 1e-5 and liquids.spilled == 0.0
    assert liquids.content("bowl") == "water"
    # the same pour 30 cm beside the bowl lands on the desk, where the ray found it
    liquids, rays = _world(np.array([0.3, 0.0, 0.72]), frames)
    for _ in range(100):
        liquids.step(0.01, frames.__getitem__)
    assert liquids.volume("bowl") == 0.0 and liquids.spilled > 1e-5
    spill = liquids.spills["desk"]
    assert spill.content == "water" and spill.position[2] == pytest.approx(0.72)
    assert rays and liquids.total() == pytest.approx(3.5e-4)


@given(st.lists(st.floats(0.0, math.pi), min_size=1, max_size=40), st.floats(-0.2, 0.2))
@settings(max_examples=40, deadline=None)
def test_volume_is_conserved(tilts: list[float], offset: float) -> None:
    frames: dict[str, np.ndarray] = {}
    liquids, _ = _world(np.array([offset, 0.0, 0.72]), frames)
    before = liquids.total()
    for angle in tilts:
        frames["bottle"] = tilted(angle, np.array([0.0, 0.0, 0.9]))
        liquids.step(0.05, frames.__getitem__)
        assert liquids.volume("bottle") >= 0.0
    assert liquids.total() == pytest.approx(before, rel=1e-9)
    assert liquids.left["bottle"] == pytest.approx(liquids.received["bowl"] + liquids.spilled)


# ---------------------------------------------------------------- in the simulator, KB following
def test_pouring_onto_the_desk_is_recorded_as_a_spill_in_the_kb() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    with Executor(kb, mode="kinematic") as sim:
        away = np.array([0.50, -0.35, 0.97])  # over the desk, the stream heading +x: far from the bowl
        for k in range(200):
            sim.set_object_pose("bottle", tilted(min(math.radians(110.0), 0.02 * k), away))
            sim.advance(0.01)
        sim.read_back()
    rows = list(kb.query("SELECT ?v ?on WHERE { ?s a care:Spill ; care:volume ?v ; care:landedOn ?on }"))
    assert len(rows) == 1 and str(rows[0][1]).endswith("#desk")
    assert float(rows[0][0]) == pytest.approx(sim.liquids.spilled, abs=1e-8)
    assert kb.value("bowl", CARE.empty) is True and kb.value("bowl", CARE.filled) is None
    assert float(kb.value("bottle", CARE.volume)) + float(rows[0][0]) == pytest.approx(3.5e-4, abs=2e-8)


def test_pouring_into_the_bowl_fills_it_in_the_kb() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    with Executor(kb, mode="kinematic") as sim:
        bowl = sim.object_pose("bowl")[:3, 3]
        over = bowl + np.array([-0.03, 0.0, 0.14])
        for k in range(300):
            angle = min(math.radians(92.0), math.radians(70.0) + 0.005 * k)
            sim.set_object_pose("bottle", tilted(angle, over))
            sim.advance(0.01)
        sim.read_back()
        inside = sim.liquids.volume("bowl")
    assert inside > 0.05 * 1.0e-3  # more than the bowl's "empty" film
    assert kb.value("bowl", CARE.filled) == kb.iri("water") and kb.value("bowl", CARE.empty) is False
    assert float(kb.value("bowl", CARE.volume)) == pytest.approx(inside, abs=1e-8)
    assert sim.liquids.spilled == 0.0


@pytest.mark.parametrize("dt", [float("nan"), -0.01, float("inf")])
def test_advance_refuses_a_bad_dt_and_changes_nothing(dt: float) -> None:
    kb = KnowledgeBase.from_scene("pouring")
    with Executor(kb, mode="kinematic") as sim:
        before = (sim.time, sim.object_pose("bottle").copy(), sim.liquids.volume("bottle"))
        with pytest.raises(ValueError, match="dt must be a finite number of seconds >= 0"):
            sim.advance(dt)
        assert sim.time == before[0] and sim.liquids.volume("bottle") == before[2]
        assert np.array_equal(sim.object_pose("bottle"), before[1])
