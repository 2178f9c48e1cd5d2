"""The world as the controller sees it in one step: the simulator's poses and hand frames.

Constraint functions read poses through :class:`care_kb.activity.context.WorldView`; during
teleoperation the truth is the simulator (the KB is written back at a lower rate), so this
view asks PyBullet directly — cheap calls, no SPARQL.

One control step asks for the same few poses many times (the held object's frame by three
constraint functions and the phase test, the hand's frame by each grasp test…), and each
PyBullet read costs 20–45 µs with its conversions. :meth:`SimWorldView.step_cache` therefore
remembers every answer for as long as nothing can move the simulator: the controller opens it
around inference and the constraints, and closes it before the IK moves the arm.

Within a step the hand frame ``ee`` is the controller's own (``step_cache(ee=…)``): the
forward kinematics of the joint targets it sent, the ``current`` frame every constraint
function receives. PyBullet's link state of the same configuration differs from it by up to
0.5 µm (measured over a pour); one hand frame per step keeps the phase tests consistent with
the constraints, and lets them share the target-grasp answers of that frame.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from care_kb.activity.context import LiquidReading
from care_kb.sim.executor import Executor

Array = np.ndarray


class SimWorldView:
    """A :class:`~care_kb.activity.context.WorldView` on a running :class:`Executor`.

    Outside :meth:`step_cache` every call reads the simulator. Inside it, each object pose and
    robot frame is read once; callers get copies, so changing one never changes the cache.
    """

    def __init__(self, sim: Executor) -> None:
        self.sim = sim
        self._poses: dict[str, Array] | None = None
        self._frames: dict[str, Array] | None = None
        self._gaps: dict[tuple[str, str], float | None] | None = None

    @contextmanager
    def step_cache(self, ee: Array | None = None) -> Iterator[None]:
        """Remember poses and frames until the block ends; ``ee``, if given, is the hand frame.

        Invalidation: the cache lives only inside the block, so the caller must not move the
        simulator (arm targets, physics, bind/release, object poses) inside it.
        """
        self._poses, self._frames, self._gaps = {}, {}, {}
        if ee is not None:
            self._frames["ee"] = np.array(ee, dtype=float)
        try:
            yield
        finally:
            self._poses = self._frames = self._gaps = None

    def pose(self, name: str) -> Array:
        cache = self._poses
        if cache is None:
            return self._read_pose(name)
        T = cache.get(name)
        if T is None:
            T = cache[name] = self._read_pose(name)
        return T.copy()

    def _read_pose(self, name: str) -> Array:
        if name in self.sim.objects:
            return self.sim.object_pose(name)
        return self.sim.kb.pose(name)

    def frame(self, name: str) -> Array:
        cache = self._frames
        if cache is None:
            return self.sim.link_pose(name)
        T = cache.get(name)
        if T is None:
            T = cache[name] = self.sim.link_pose(name)
        return T.copy()

    def held(self) -> str | None:
        return self.sim.bound

    def gap(self, a: str, b: str) -> float | None:
        """The clearance (m) between two objects' collision shapes (≤ 0: touching); None when
        one of them is not simulated."""
        cache = self._gaps
        if cache is not None and (a, b) in cache:
            return cache[(a, b)]  # the put-down's rest_on and its release test ask alike
        objects = self.sim.objects
        gap = self.sim.gap(a, b) if a in objects and b in objects else None
        if cache is not None:
            cache[(a, b)] = gap
        return gap

    def liquid(self, name: str) -> LiquidReading | None:
        """The simulator's liquid in ``name`` (None: not a container of the liquid model)."""
        liquids = self.sim.liquids
        if name not in liquids.models:
            return None
        return LiquidReading(
            volume=liquids.volume(name), critical_angle=liquids.critical_angle(name),
            poured=liquids.poured_since_upright(name), flow=liquids.flowing(name),
            opening=liquids.models[name].opening,
            stream_speed=functools.partial(liquids.stream_speed, name))
