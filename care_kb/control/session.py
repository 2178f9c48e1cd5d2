"""``care_kb.Session``: the Python API that teleop, tests and the evaluation all drive.

    with Session.from_scene("pouring", mode="shared", seed=1) as s:
        report = s.step([0.05, 0, 0, 0, 0, 0], dt=0.01)
        s.world.query("ASK { world:bowl care:filled world:water }")
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from rdflib import URIRef

from care_kb.control.arbitration import ArbitrationParams
from care_kb.control.controller import Controller
from care_kb.control.goals import PLAN_PRIOR_WEIGHT, GoalWatch
from care_kb.control.report import GoalReport, StepReport
from care_kb.control.safety import SafetyLimits
from care_kb.errors import UserError
from care_kb.inference import GeometricRegistry, IntentionEngine, PosteriorParams
from care_kb.kb import CARE, WORLD, KnowledgeBase
from care_kb.kb.loading import scene_names
from care_kb.kb.namespaces import local_name
from care_kb.robot import Kinematics, ik_reachability, load_robot
from care_kb.sim.executor import Executor
from care_kb.sim.world_facts import filled_with
from care_kb.symbolic.recognition import Recognition

MODES = ("shared", "direct")
TOP_GOALS = 3
"""How many goal hypotheses a step report carries (most probable first)."""
START_OFFSET = (0.62, 0.0, 0.40)
"""Where the hand starts, from the arm's base (m, base frame), pointing forward (+x): well
inside the workspace, clear of the desk, so that every built-in task starts with room to move."""


def start_configuration(kinematics: Kinematics, seed_q: np.ndarray) -> np.ndarray:
    """Joint angles putting the hand at :data:`START_OFFSET`, pointing forward."""
    base = kinematics.robot.base_pose
    target = np.array([[0.0, 0.0, 1.0, START_OFFSET[0]], [0.0, 1.0, 0.0, START_OFFSET[1]],
                       [-1.0, 0.0, 0.0, START_OFFSET[2]], [0.0, 0.0, 0.0, 1.0]])
    result = kinematics.ik(base @ target, seed=seed_q, restarts=True)
    return result.q if result.success else seed_q


def held_objects(kb: KnowledgeBase, manipulator: str) -> list[str]:
    """What the world says the manipulator's hand holds (``?o care:bound manipulator``)."""
    return sorted(local_name(o) for o in kb.graph.subjects(CARE.bound, WORLD[manipulator])
                  if isinstance(o, URIRef))


def holding_configuration(kinematics: Kinematics, kb: KnowledgeBase, name: str,
                          seed_q: np.ndarray) -> np.ndarray:
    """Joint angles putting the hand at a grasp of ``name`` where the world has it (the first
    of its grasps, by label, that the IK reaches): a world may start with an object in hand."""
    pose = kb.pose(name)
    for grasp in kb.grasps(name):
        result = kinematics.ik(pose @ grasp.frame, seed=seed_q, restarts=True)
        if result.success:
            return result.q
    raise UserError(f"the world has {name} in the hand (care:bound), but no grasp of it is "
                    f"reachable where it is ({', '.join(f'{v:.3f}' for v in pose[:3, 3])})")


Box = tuple[tuple[float, float, float], tuple[float, float, float]]


def default_workspace(kb: KnowledgeBase, manipulator: str) -> Box:
    """A box around the arm's base that the hand may not leave (metres, world frame)."""
    x, y, z = (float(v) for v in kb.pose(manipulator)[:3, 3])
    return (x - 0.35, y - 0.95, 0.05), (x + 1.05, y + 0.95, z + 1.25)


def check_dt(dt: Any) -> float:
    """``dt`` as a float: a real number of seconds > 0 and finite (bool, None, strings and
    sequences are not), else a :class:`UserError` saying so."""
    if isinstance(dt, bool) or not isinstance(dt, numbers.Real):
        raise UserError(f"dt must be a positive number of seconds, got {dt!r}")
    value = float(dt)
    if not (value > 0.0 and math.isfinite(value)):
        raise UserError(f"dt must be a positive number of seconds, got {dt!r}")
    return value


class Session:
    """A teleoperation session: a world, its simulation, the controller and the robot."""

    def __init__(self, kb: KnowledgeBase, *, mode: str = "shared", headless: bool = True,
                 seed: int = 0, limits: SafetyLimits | None = None, name: str = "",
                 goals: Sequence[str] | None = None, posterior: PosteriorParams | None = None,
                 arbitration: ArbitrationParams | None = None,
                 plan_prior_weight: float = PLAN_PRIOR_WEIGHT) -> None:
        if mode not in MODES:
            raise UserError(f"unknown mode {mode!r}; expected one of: {', '.join(MODES)}")
        manipulators = kb.instances(CARE.Manipulator)
        if not manipulators:
            raise UserError("the world has no manipulator (a care:Manipulator instance)")
        self.name = name
        self.mode = mode
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.manipulator = manipulators[0]
        self._kb = kb
        robot = load_robot(base_pose=kb.pose(self.manipulator))
        self.kinematics = Kinematics(robot, seed=seed)
        self.sim = Executor(kb, mode="kinematic", gui=not headless, robot=robot,
                            manipulator=self.manipulator)
        self.drawer_travel = drawer_travels(kb, self.sim)  # how far out a person sees a drawer
        held = held_objects(kb, self.manipulator)
        if held:  # the world starts with an object in hand: the hand at its grasp, bound to it
            q0 = holding_configuration(self.kinematics, kb, held[0], self.sim.joint_positions())
            self.sim.reset_joints(q0)
            self.sim.bind(held[0])
        else:
            self.sim.reset_joints(start_configuration(self.kinematics, self.sim.joint_positions()))
        registry = GeometricRegistry.default()
        registry.use_frame_reachability(ik_reachability(Kinematics(robot, seed=seed)))
        self.engine = IntentionEngine(kb, manipulator=self.manipulator, registry=registry)
        if limits is None:
            limits = SafetyLimits(workspace=default_workspace(kb, self.manipulator))
        self.controller = Controller(kb, self.sim, self.kinematics, self.engine, mode=mode, limits=limits,
                                     posterior=posterior, arbitration=arbitration)
        self.goals = GoalWatch(kb, goals, plan_prior_weight) if goals else None
        """Goal recognition over ``goals`` (PDDL), beside the loop (:mod:`care_kb.control.goals`)."""
        self._recognition: Recognition | None = None

    @classmethod
    def from_scene(cls, name_or_path: str | Path, mode: str = "shared", headless: bool = True,
                   seed: int = 0, limits: SafetyLimits | None = None,
                   goals: Sequence[str] | None = None) -> Session:
        """A built-in scene by name (``care-kb scenes``) or a world file by path."""
        text = str(name_or_path)
        if text in scene_names():
            kb = KnowledgeBase.from_scene(text)
        elif Path(text).suffix == ".ttl" or Path(text).exists():
            kb = KnowledgeBase.from_file(text)
        else:
            raise UserError(f"unknown scene {text!r}; expected a world file or one of: "
                            f"{', '.join(scene_names())}")
        return cls(kb, mode=mode, headless=headless, seed=seed, limits=limits, name=Path(text).stem,
                   goals=goals)

    @property
    def world(self) -> KnowledgeBase:
        """The knowledge base: the single source of truth for the world state."""
        return self._kb

    @property
    def t(self) -> float:
        return self.controller.t

    def step(self, twist: Any, dt: float = 0.01, grip: bool | None = None) -> StepReport:
        """One control step with a 6-D twist (m/s, rad/s; None = no new command). A twist that
        is not six finite numbers is the safety filter's to reject (a device fault: the arm
        holds, a ``rejected_command`` event says why); a bad ``dt`` is a :class:`UserError`."""
        report = self.controller.step(twist, check_dt(dt), grip)
        if self.goals is None:
            return report
        recognition = self.goals.update(self.controller.completed)
        if recognition is None:
            return report
        if recognition is not self._recognition:  # a new goal posterior: the plan prior follows
            self._recognition = recognition
            self.controller.posterior.plan_prior = self.goals.plan_prior()
            self.controller.context.next_use = self.goals.next_uses()
        return replace(report, goals=tuple(GoalReport(g.goal, g.probability)
                                           for g in recognition.goals[:TOP_GOALS]))

    def flush(self) -> None:
        """Commit the KB transactions still beside the loop (:mod:`care_kb.kb.commits`): the
        KB then says what the last step did (a completed activity's effects, the read-back)."""
        self.controller.flush()

    def close(self) -> None:
        if self.goals is not None:
            self.goals.close()
        self.controller.close()
        self.engine.close()
        self.sim.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def observe(session: Session) -> Any:
    """What a person watching the scene sees, read off the simulated world: object poses, the
    hand (from the arm's joints), what the hand holds, how much is in each container
    (``volume``, m³, the level they see; ``filled`` when it is not empty), the streams pouring
    out of them (``pouring``, m³/s; ``stream``, where each lands) and how far each drawer is
    out (``opening``, a fraction of its travel) — never the controller's activity or phase,
    nor a fact only the controller writes (the KB's ``care:open`` is an activity's effect)."""
    from care_kb.devices.base import Observation

    kb = session.world
    sim = session.sim
    liquids = sim.liquids
    volume = {c: liquids.volume(c) for c in liquids.models}
    pouring = {c: liquids.flowing(c) for c in liquids.models}
    stream = {s.source: s.landing.copy() for s in liquids.streams}
    filled = {c: filled_with(kb, liquids, c) is not None for c in liquids.models}
    opening = {d: sim.joint_value(d) / travel for d, travel in session.drawer_travel.items()}
    ee = session.kinematics.fk(sim.joint_positions())
    return Observation(
        ee_position=ee[:3, 3].copy(),
        objects={name: sim.object_pose(name) for name in sim.objects},
        ee_pose=ee.copy(),
        facts={"holding": sim.bound, "filled": filled, "volume": volume, "pouring": pouring, "stream": stream,
               "opening": opening},
    )


def drawer_travels(kb: KnowledgeBase, sim: Executor) -> dict[str, float]:
    """Each simulated drawer's travel (m, from its closed to its open handle)."""
    out: dict[str, float] = {}
    for d in kb.instances(CARE.Articulated):
        closed, opened = kb.relative_pose(d, CARE.handleClosed), kb.relative_pose(d, CARE.handleOpen)
        if d in sim.objects and closed is not None and opened is not None:
            out[d] = float(np.linalg.norm(opened[:3, 3] - closed[:3, 3]))
    return out
