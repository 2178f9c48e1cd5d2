"""The pour's aim (issue 20): the stream's landing, predicted from the liquid model, is put
inside the target's mouth — for a cup's 3.7 cm as for a bowl's 7.4 cm — hand-checked cases,
a property over mouths, tilts, drops and fills, and a shared-mode pour into the cup."""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_activity_support import holding, pouring_kb

from care_kb.activity import ActivityContext
from care_kb.activity.args import resolve_ref
from care_kb.activity.context import LiquidReading
from care_kb.activity.functions import pour
from care_kb.geometry import GRAVITY, make_pose, rot_y, rot_z, stream_landing, tilt_angle
from care_kb.kb import KnowledgeBase
from care_kb.sim.liquid import ContainerModel, Liquids, container_model
from care_kb.sim.vessel import exit_speed

CEREAL = KnowledgeBase.from_scene("cereal")
BOTTLE = container_model(CEREAL, "milk_bottle")
CUP = container_model(CEREAL, "cup")
BOWL = container_model(CEREAL, "bowl")
assert BOTTLE is not None and CUP is not None and BOWL is not None
CUP_MOUTH = 0.82  # the cup's opening on the desk (0.72 + its 0.10 toolframe)


def tilted(angle: float, mouth_at: np.ndarray, model: ContainerModel = BOTTLE) -> np.ndarray:
    """A source frame tilted by ``angle`` toward +x with its mouth's centre at ``mouth_at``."""
    R = rot_y(angle)[:3, :3]
    return make_pose(R, np.asarray(mouth_at, dtype=float) - R @ model.mouth)


def liquids(volume: float = 3.5e-4, source: ContainerModel = BOTTLE) -> Liquids:
    """A bottle of milk and the object database's cup at (0.5, 0, 0.72) on a desk at 0.72."""
    return Liquids({"bottle": source, "cup": CUP}, {"bottle": volume}, {"bottle": "milk"},
                   lambda x, y, z, ignore: ("desk", 0.72))


def reading(world: Liquids, poured: float = 0.0) -> LiquidReading:
    """What the controller's view gives a pour constraint (``control.worldview``)."""
    return LiquidReading(volume=world.volume("bottle"), critical_angle=world.critical_angle("bottle"),
                         poured=poured, flow=0.0, opening=world.models["bottle"].opening,
                         stream_speed=functools.partial(world.stream_speed, "bottle"))


def frames(F: np.ndarray) -> Any:
    cup = make_pose(np.eye(3), [0.5, 0.0, 0.72])
    return lambda name: F if name == "bottle" else cup


TOOL = np.eye(4)
TOOL[:3, 3] = BOTTLE.mouth  # the bottle's toolframe: its mouth's centre


def landing_on(world: Liquids, angle: float, x: float, height: float) -> np.ndarray:
    """The bottle tilted by ``angle`` with its mouth ``height`` above the cup's opening, moved
    along x so that its stream would land at ``x`` (the prediction, checked against the
    simulator in a test below)."""
    F = tilted(angle, np.array([0.0, 0.0, CUP_MOUTH + height]))
    _lip, landing = pour.predicted_landing(reading(world), F, TOOL, CUP_MOUTH)
    F[0, 3] += x - landing[0]
    return F


# ------------------------------------------------------------------ where a stream lands
def test_a_stream_from_a_bottle_on_its_side_lands_beyond_a_cups_radius() -> None:
    # On its side (90°) toward +x, mouth centre at (0.5, 0, 1.06): the lip is the rim's lowest
    # point, 12 mm straight below; a 1 cm head leaves it at √(2g·0.01) = 0.443 m/s and falls
    # 1.048 − 0.82 = 0.228 m in √(2·0.228/g) = 0.2156 s: 9.55 cm out, past the cup's 3.7 cm.
    T = tilted(math.pi / 2, np.array([0.5, 0.0, 1.06]))
    lip, landing = stream_landing(T, BOTTLE.mouth, 0.012, exit_speed(0.01), CUP_MOUTH)
    assert lip == pytest.approx([0.5, 0.0, 1.048])
    assert landing is not None
    assert landing == pytest.approx([0.5 + 0.44294 * 0.21560, 0.0, CUP_MOUTH], abs=1e-4)
    assert landing[0] - 0.5 > CUP.opening
    # no speed: straight down; the opening above the lip: no landing
    assert stream_landing(T, BOTTLE.mouth, 0.012, 0.0, 0.82)[1] == pytest.approx([0.5, 0.0, 0.82])
    assert stream_landing(T, BOTTLE.mouth, 0.012, 1.0, 1.1)[1] is None


def test_the_predicted_landing_is_where_the_simulated_stream_lands() -> None:
    # the aim's prediction (stream_speed at the tilt and fill) against the stream Liquids.step
    # makes: the same point, and the cup catches it
    world = liquids()
    F = landing_on(world, math.radians(100.0), 0.51, 0.18)
    _lip, predicted = pour.predicted_landing(reading(world), F, TOOL, CUP_MOUTH)
    assert predicted == pytest.approx([0.51, 0.0, CUP_MOUTH])
    (stream,) = world.step(0.01, frames(F))
    assert stream.into == "cup"
    assert stream.landing == pytest.approx(predicted, abs=1e-9)


def test_below_the_critical_angle_no_stream_would_flow() -> None:
    world = liquids()
    crit = world.critical_angle("bottle")
    assert world.stream_speed("bottle", crit - 0.01) == 0.0
    speed = world.stream_speed("bottle", crit + 0.2)
    head = world.models["bottle"].vessel.head(3.5e-4, crit + 0.2)
    assert speed == pytest.approx(math.sqrt(2 * GRAVITY * head)) and speed > 0.0


# ------------------------------------------------------------------ the aim
def _aim(world: Liquids, F: np.ndarray, radius: float, centre: np.ndarray, steps: int = 400) -> np.ndarray:
    for _ in range(steps):
        G = pour.aimed(reading(world), F, TOOL, centre, radius)
        moved = G[:3, 3] - F[:3, 3]
        assert math.hypot(moved[0], moved[1]) <= pour.AIM_STEP + 1e-12 and moved[2] == 0.0
        assert np.array_equal(G[:3, :3], F[:3, :3])  # level moves only: the user sets the tilt
        F = G
    return F


def test_the_lip_over_the_cups_middle_spills_and_the_aim_puts_the_stream_inside() -> None:
    """The old aim's case: the rim over the cup's middle, 24 cm up, tilted to 95° — the stream
    lands outside the mouth (the simulator spills it); aimed, it lands inside, with the margin."""
    world = liquids()
    centre = np.array([0.5, 0.0, CUP_MOUTH])
    F = tilted(math.radians(95.0), np.array([0.5, 0.0, CUP_MOUTH + 0.245]))
    (stream,) = world.step(0.01, frames(F))
    assert stream.into is None and math.hypot(stream.landing[0] - 0.5, stream.landing[1]) > CUP.opening
    world = liquids()
    F = _aim(world, F, CUP.opening, centre)
    _lip, landing = pour.predicted_landing(reading(world), F, TOOL, CUP_MOUTH)
    assert math.hypot(landing[0] - 0.5, landing[1]) == pytest.approx(pour.AIM_WITHIN * CUP.opening, abs=1e-4)
    assert F[0, 3] < tilted(math.radians(95.0), np.array([0.5, 0.0, 1.0]))[0, 3]  # set back
    (stream,) = world.step(0.01, frames(F))
    assert stream.into == "cup"


def test_a_landing_inside_the_margin_is_left_alone_and_a_stopped_stream_holds_still() -> None:
    world = liquids()
    F = landing_on(world, math.radians(100.0), 0.51, 0.18)  # lands 1 cm from the middle
    middle = np.array([0.5, 0.0, CUP_MOUTH])
    assert np.array_equal(pour.aimed(reading(world), F, TOOL, middle, CUP.opening), F)
    # at the end of a pour (something poured, tilted back below the critical angle) the lip is
    # far from the middle, yet the source is not swung back over it while it turns upright
    back = tilted(world.critical_angle("bottle") - 0.05, np.array([0.40, 0.0, 1.0]))
    held = pour.aimed(reading(world, poured=1e-4), back, TOOL, middle, CUP.opening)
    assert np.array_equal(held, back)
    # before any pour the lip is brought over the opening (the stream will start under it)
    moved = pour.aimed(reading(world), back, TOOL, middle, CUP.opening)
    assert moved[0, 3] - back[0, 3] == pytest.approx(pour.AIM_STEP)


@settings(max_examples=40, deadline=None)
@given(mouth=st.floats(0.015, 0.08), over=st.floats(math.radians(1.0), math.radians(30.0)),
       drop=st.floats(0.05, 0.30), fill=st.floats(0.2, 0.9), heading=st.floats(-math.pi, math.pi),
       start=st.floats(-0.1, 0.1))
def test_for_any_mouth_the_aimed_stream_lands_within_its_margin(
        mouth: float, over: float, drop: float, fill: float, heading: float, start: float) -> None:
    """Whatever the target's mouth (1.5–8 cm), the fill, the tilt past the critical angle and
    how far the stream falls, the aim brings the landing to within AIM_WITHIN of the mouth's
    radius of its middle (a point on it, from outside), by level steps of at most AIM_STEP."""
    world = liquids(fill * BOTTLE.vessel.capacity)
    tilt = min(world.critical_angle("bottle") + over, pour.MAX_POUR_TILT)
    F = make_pose(rot_z(heading)[:3, :3] @ rot_y(tilt)[:3, :3], [0.0, 0.0, 0.0])
    centre = np.array([0.3, -0.2, 0.8])
    rim = centre + np.array([start, -start, drop])
    F[:3, 3] = rim - F[:3, :3] @ BOTTLE.mouth
    F = _aim(world, F, mouth, centre)
    _lip, landing = pour.predicted_landing(reading(world), F, TOOL, float(centre[2]))
    assert math.hypot(landing[0] - centre[0], landing[1] - centre[1]) <= pour.AIM_WITHIN * mouth + 1e-4
    assert tilt_angle(F) == pytest.approx(tilt)


# ------------------------------------------------------------------ phase 2's test
class _Pouring:
    """A KB-backed view with a liquid model (the simulator's capability ``liquid(name)``)."""

    def __init__(self, view: Any, reading: LiquidReading) -> None:
        self._view, self._reading = view, reading

    def __getattr__(self, name: str) -> Any:
        return getattr(self._view, name)

    def liquid(self, name: str) -> LiquidReading | None:
        return self._reading if name == "bottle" else None


def test_phase_2_holds_while_the_stream_would_land_over_the_target() -> None:
    """stream_over on the pouring scene's bowl (its toolframe at (0.62, 0.15, 0.79), radius
    8 cm): the predicted landing's distance beyond the radius, or the lip's height below."""
    kb = pouring_kb()
    bowl = kb.pose("bowl") @ np.array([0.0, 0.0, 0.07, 1.0])
    world = Liquids({"bottle": container_model(kb, "bottle")}, {"bottle": 3.5e-4}, {"bottle": "water"},  # type: ignore[dict-item]
                    lambda x, y, z, ignore: ("desk", 0.72))

    def value(F: np.ndarray, poured: float = 0.0, liquid: bool = True) -> float:
        view = holding(kb, "bottle", F)
        ctx = ActivityContext(_Pouring(view, reading(world, poured)) if liquid else view, kb)
        args = tuple(resolve_ref(ctx, n, {"src": "bottle", "goal": "bowl"})
                     for n in ("src", "src.toolframe", "goal.toolframe", "goal.radius"))
        return pour.stream_over(ctx, args)

    crit = world.critical_angle("bottle")
    # short of the critical angle nothing flows: the lip, straight down, 5 cm off the axis
    F = tilted(crit - 0.02, bowl[:3] + np.array([0.05, 0.0, 0.25]))
    lip_x = (F @ np.append(BOTTLE.mouth, 1.0))[0] + 0.012 * math.cos(crit - 0.02)
    assert value(F) == pytest.approx(lip_x - bowl[0] - 0.08, abs=1e-6)
    assert value(F) < 0.0
    # tilted on, the stream's travel (toward +x) carries its landing past the bowl's rim
    F = tilted(crit + 0.25, bowl[:3] + np.array([0.05, 0.0, 0.25]))
    _lip, landing = pour.predicted_landing(reading(world), F, TOOL, float(bowl[2]))
    assert value(F) == pytest.approx(landing[0] - bowl[0] - 0.08, abs=1e-6) and value(F) > 0.0
    # once it has poured the pour is under way: the lip above the opening is enough ...
    assert value(F, poured=1e-4) == pytest.approx(-0.08)
    # ... and the lip below it never is
    low = tilted(crit + 0.25, bowl[:3] + np.array([0.0, 0.0, -0.02]))
    assert value(low, poured=1e-4) > 0.0
    # without a liquid model: the thesis's rim test (above)
    rim = tilted(0.3, bowl[:3] + np.array([0.05, 0.0, 0.25]))
    assert value(rim, liquid=False) == pytest.approx(0.05 - 0.08, abs=1e-9)


# ------------------------------------------------------------------ in the simulator
def test_a_shared_mode_pour_into_the_cup_lands_in_it() -> None:
    """The cereal scene's milk into its cup (the object database's Cup: a 3.7 cm mouth), shared
    mode, the careful person, development trial seed 21002 (study seed 21): before the aim
    predicted the landing, the cup took 37 mL and 304 mL spilled; now a glass, nothing lost."""
    from care_kb.evaluation.study import goal_time_limit
    from care_kb.evaluation.trial import TrialSpec, run_trial

    goal = "(filled cup milk)"
    result = run_trial(TrialSpec(task=goal, mode="shared", index=2, seed=21002, goal=goal, world="cereal",
                                 time_limit=goal_time_limit("cereal", goal)))
    poured = result.judge["pours"]["milk_bottle->cup"]
    assert poured["poured_ml"] >= 160.0, poured
    assert poured["spilled_ml"] <= 0.05 * poured["left_source_ml"], poured
    assert result.success, result.judge


def test_a_pour_that_has_moved_liquid_is_latched_and_still_ends_when_the_user_tilts_back() -> None:
    """Once liquid has left the source the pour is latched (``changes_world``): its phase does
    not fall back and nothing cancels it — on dev trial 23004 the cup's pour was taken for the
    bowl's mid-stream and poured into both. Before it pours it is not latched and cancels as
    before. Latched, it is not a trap: the user's command away from the target tilts it back,
    the pour ends and it returns upright and completes."""
    from test_activity_support import SIDE_GRASP, along, drive, runner_for

    kb = pouring_kb()
    bowl = kb.pose("bowl") @ np.array([0.0, 0.0, 0.07, 1.0])
    model = container_model(kb, "bottle")
    assert model is not None
    world = Liquids({"bottle": model}, {"bottle": 3.5e-4}, {"bottle": "water"},
                    lambda x, y, z, ignore: ("desk", 0.72))
    crit = world.critical_angle("bottle")
    over = bowl[:3] + np.array([0.03, 0.0, 0.20])
    # 40 cm off the bowl, its lip below the opening: phase 2's test fails, and phase 1's
    far = tilted(crit + 0.1, bowl[:3] + np.array([0.40, 0.0, -0.05]), model)

    def start(angle: float, poured: float) -> tuple[Any, Any]:
        F = tilted(angle, over, model)
        view = _Pouring(holding(kb, "bottle", F), reading(world, poured))
        runner, _ctx = runner_for(kb, "pour", ("bottle", "bowl", "water", "robot_arm"), view)  # type: ignore[arg-type]
        hand = F @ SIDE_GRASP
        assert runner.step(hand, hand).phase == 2
        return runner, view

    # nothing poured yet (short of the critical angle): not latched, and taken away it cancels
    runner, view = start(crit - 0.1, 0.0)
    assert not runner.latched
    view.set_frames(far @ SIDE_GRASP)
    assert runner.step(far @ SIDE_GRASP, far @ SIDE_GRASP).cancelled
    # pouring, 2 mL and more gone: latched, and the same move neither falls back nor cancels
    runner, view = start(crit + 0.1, 1e-4)
    assert runner.latched and runner.phase == 2
    view.set_frames(far @ SIDE_GRASP)
    result = runner.step(far @ SIDE_GRASP, far @ SIDE_GRASP)
    assert result.phase == 2 and not result.cancelled and not result.done
    # turning away: commands away from the bowl (-x) tilt it back, the pour ends, and the
    # bottle returns upright on its own; the activity completes
    runner, view = start(crit + 0.1, 1e-4)
    results = drive(runner, view, along(np.array([-1.0, 0.0, 0.0])), 200)
    phases = [r.phase for r in results]
    assert 3 in phases and phases[: phases.index(3)] == [2] * phases.index(3), phases
    assert results[-1].done and not any(r.cancelled for r in results)
    assert tilt_angle(view.pose("bottle")) < 0.01
