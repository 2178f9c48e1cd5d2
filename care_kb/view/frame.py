"""One moment of a run as the browser view shows it, from a live step or a ``--log`` line.

A :class:`ViewFrame` holds plain numbers only (positions, ``[x, y, z, w]`` quaternions,
probabilities), so the loop can hand one to the view's thread without sharing any of its
objects, and a log line (``care_kb.control.run`` writes the objects' poses, the hand's
opening and the fill levels beside each step's report) gives the same frame as the live step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from care_kb.control.report import StepReport, pose_dict
from care_kb.control.run import fill_levels
from care_kb.control.session import Session

Pose = tuple[tuple[float, float, float], tuple[float, float, float, float]]
"""A position and a unit quaternion ``[x, y, z, w]``."""


def _pose(d: dict[str, Any]) -> Pose:
    p, q = d["position"], d["quaternion"]
    return (float(p[0]), float(p[1]), float(p[2])), (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def _pose_of(T: np.ndarray) -> Pose:
    return _pose(pose_dict(T))


@dataclass(frozen=True)
class ViewFrame:
    """What the view draws at time ``t`` (simulated seconds)."""

    t: float
    q: tuple[float, ...]
    commanded: Pose
    executed: Pose
    objects: dict[str, Pose] = field(default_factory=dict)
    fill: dict[str, float] = field(default_factory=dict)
    opening: float | None = None
    activity: str | None = None
    phase: int = 0
    phase_label: str = ""
    posterior: tuple[tuple[str, float], ...] = ()
    candidates: tuple[tuple[str, float], ...] = ()
    assistance: float = 0.0
    held: str | None = None
    out_of_reach: str = ""
    goals: tuple[tuple[str, float], ...] = ()
    """The most probable goals of a session given hypotheses (:mod:`care_kb.control.goals`)."""

    @classmethod
    def from_step(cls, report: StepReport, session: Session) -> ViewFrame:
        """The frame of a live step: the report and the simulator's object poses now."""
        sim = session.sim
        return cls(
            t=float(report.t), q=tuple(float(v) for v in report.q),
            commanded=_pose_of(report.commanded), executed=_pose_of(report.ee_pose),
            objects={name: _pose_of(sim.object_pose(name)) for name in sim.objects},
            fill=fill_levels(session), opening=float(sim.finger_opening()),
            activity=report.activity, phase=report.phase, phase_label=report.phase_label,
            posterior=tuple((c.action, float(c.probability)) for c in report.posterior),
            candidates=tuple((c.action, float(c.distance)) for c in report.candidates),
            assistance=float(report.assistance), held=report.held, out_of_reach=report.out_of_reach,
            goals=tuple((g.goal, float(g.probability)) for g in report.goals),
        )

    @classmethod
    def from_log(cls, line: dict[str, Any]) -> ViewFrame:
        """The frame of one ``--log`` line (``KeyError``/``TypeError`` when it is not one)."""
        return cls(
            t=float(line["t"]), q=tuple(float(v) for v in line["q"]),
            commanded=_pose(line["commanded"]), executed=_pose(line["executed"]),
            objects={k: _pose(v) for k, v in line.get("objects", {}).items()},
            fill={k: float(v) for k, v in line.get("fill", {}).items()},
            opening=None if line.get("opening") is None else float(line["opening"]),
            activity=line.get("activity"), phase=int(line.get("phase", 0)),
            phase_label=str(line.get("phase_label", "")),
            posterior=tuple((str(c["action"]), float(c["p"])) for c in line.get("posterior", [])),
            candidates=tuple((str(c["action"]), float(c["distance"])) for c in line.get("candidates", [])),
            assistance=float(line.get("assistance", 0.0)), held=line.get("held"),
            out_of_reach=str(line.get("out_of_reach") or ""),
            goals=tuple((str(g["goal"]), float(g["p"])) for g in line.get("goals", [])),
        )
