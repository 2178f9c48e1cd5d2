"""The world as the controller sees it in one step: the simulator's poses and hand frames.

Constraint functions read poses through :class:`care_kb.activity.context.WorldView`; during
teleoperation the truth is the simulator (the KB is written back at a lower rate), so this
view asks PyBullet directly — cheap calls, no SPARQL.
"""

from __future__ import annotations

import numpy as np

from care_kb.sim.executor import Executor

Array = np.ndarray


class SimWorldView:
    """A :class:`~care_kb.activity.context.WorldView` on a running :class:`Executor`."""

    def __init__(self, sim: Executor) -> None:
        self.sim = sim

    def pose(self, name: str) -> Array:
        if name in self.sim.objects:
            return self.sim.object_pose(name)
        return self.sim.kb.pose(name)

    def frame(self, name: str) -> Array:
        return self.sim.link_pose(name)

    def held(self) -> str | None:
        return self.sim.bound
