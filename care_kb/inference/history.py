"""Replaying a command history into the posterior (``care-kb infer --history LOG.jsonl``).

The history is a teleop ``--log`` file: one JSON object per control step with at least ``t``
(s), ``command`` (the twist after the safety filter), ``commanded`` and ``executed`` (frames:
``position``, ``quaternion`` ``[x, y, z, w]``), ``held`` (the object in the hand, or null) and
``events`` (``activity_done`` events name the action completed).

The replay is kinematic and needs no simulator: the hand is where the log says it was; each
step's commanded displacement is ``commanded`` against the previous step's ``executed`` frame
(the first step's against ``commanded − command·dt``); a held object follows the hand rigidly
from the moment the log says it is held (its grip taken from the KB pose it had then) and is
written back to the KB where it was let go; the hand's facts (``bound``, ``free``, ``on``)
follow the log's ``held`` as the simulator's read-back had them follow the hand, and
``activity_done`` actions have their other PDDL effects applied, so the intention graph's
candidates follow the world as they did during the run. The
geometric preconditions use the engine's default registry (distance-based, no IK), so a pour's
reachability may differ from the run's at the edge of the workspace.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rdflib import Literal

from care_kb.errors import UserError
from care_kb.geometry import pose_from_xyz_quat
from care_kb.inference.engine import IntentionEngine
from care_kb.inference.motion import Motion
from care_kb.inference.posterior import Belief, PosteriorParams
from care_kb.jsonlines import read_json_lines
from care_kb.kb import CARE, WORLD, KnowledgeBase
from care_kb.kb.placement import support_under
from care_kb.symbolic import apply_effects

Array = np.ndarray

WRITE_BACK_PERIOD = 0.1
"""Seconds of history between writes of the held object's pose into the KB (as the controller)."""
HAND_PREDICATES = ("bound", "free", "on")
"""The facts the log itself shows (its ``held``): the replay writes them when the hand takes
or lets go, not when an action's effects say so — as the simulator's read-back does."""


@dataclass(frozen=True)
class TopSpan:
    """A stretch of the history during which one candidate was the posterior's top."""

    start: float
    end: float
    action: str
    peak: float

    def as_dict(self) -> dict[str, Any]:
        return {"from": round(self.start, 4), "to": round(self.end, 4), "action": self.action,
                "peak": round(self.peak, 4)}


@dataclass
class Replay:
    """What a replay found: the final posterior, the top candidate's spans, the actions done."""

    steps: int = 0
    seconds: float = 0.0
    belief: Belief = field(default_factory=Belief)
    spans: list[TopSpan] = field(default_factory=list)
    completed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)


def read_history(path: str | Path) -> Iterator[dict[str, Any]]:
    """The rows of a JSON Lines history; UserError naming the line of a malformed one."""
    for number, row in read_json_lines(path, f"--history {path}", "expected a JSON object per line"):
        row["_line"] = number
        yield row


def _frame(row: dict[str, Any], key: str) -> Array:
    try:
        value = row[key]
        position = [float(v) for v in value["position"]]
        quaternion = [float(v) for v in value["quaternion"]]
    except (KeyError, TypeError, ValueError):
        raise UserError(f"history line {row.get('_line', '?')}: {key!r} must be a frame with "
                        "'position' [x, y, z] and 'quaternion' [x, y, z, w]") from None
    if len(position) != 3 or len(quaternion) != 4 or not all(map(math.isfinite, position + quaternion)):
        raise UserError(f"history line {row.get('_line', '?')}: {key!r}: expected 3 + 4 finite numbers")
    return pose_from_xyz_quat(position, quaternion)


def _number(row: dict[str, Any], key: str) -> float:
    try:
        value = float(row[key])
    except (KeyError, TypeError, ValueError):
        raise UserError(f"history line {row.get('_line', '?')}: expected a number {key!r}") from None
    if not math.isfinite(value):
        raise UserError(f"history line {row.get('_line', '?')}: {key!r} is not finite")
    return value


def replay(kb: KnowledgeBase, rows: Iterable[dict[str, Any]], params: PosteriorParams | None = None,
           engine: IntentionEngine | None = None) -> Replay:
    """Feed a command history into a fresh posterior over ``kb``'s candidates (``kb`` changes:
    effects of completed actions, poses of objects let go)."""
    own = engine is None
    engine = engine or IntentionEngine(kb)
    try:
        return _replay(kb, engine, rows, params)
    finally:
        if own:
            engine.close()


def _replay(kb: KnowledgeBase, engine: IntentionEngine, rows: Iterable[dict[str, Any]],
            params: PosteriorParams | None) -> Replay:
    posterior = engine.posterior(params)
    out = Replay()
    actions = {str(a): a for a in engine.graph.paths}
    held: str | None = None
    grip: Array | None = None
    previous: Array | None = None
    t_prev = 0.0
    last_write = 0.0
    for row in rows:
        t = _number(row, "t")
        commanded = _frame(row, "commanded")
        executed = _frame(row, "executed")
        dt = max(0.0, t - t_prev) if out.steps else max(t, 0.0)
        if previous is None:
            hand = commanded.copy()
            command = row.get("command") or [0.0] * 6
            hand[:3, 3] -= np.asarray([float(v) for v in command[:3]]) * dt
            if held is None:
                held = engine.live.holding()
                grip = None if held is None else np.linalg.inv(hand) @ kb.pose(held)
        else:
            hand = previous
        held_pose = hand @ grip if held is not None and grip is not None else None
        if held is not None and held_pose is not None and t - last_write >= WRITE_BACK_PERIOD:
            kb.set_pose(held, held_pose)
            last_write = t
        candidates = engine.candidates(ee=hand[:3, 3])
        belief = posterior.update(candidates, Motion(hand, commanded, held, held_pose), dt)
        _span(out, belief, t)
        # what happened in the step: the hand takes or lets go, actions complete
        now_held = row.get("held")
        if now_held != held:
            let_go = held
            if held is not None and grip is not None:
                kb.set_pose(held, executed @ grip)
            held = now_held if isinstance(now_held, str) and kb.has_instance(now_held) else None
            grip = None if held is None else np.linalg.inv(executed) @ kb.pose(held)
            _hand_facts(kb, engine.manipulator, let_go, held)
        for event in row.get("events") or ():
            if isinstance(event, dict) and event.get("kind") == "activity_done":
                name = str(event.get("action"))
                action = actions.get(name)
                if action is None:
                    out.skipped.append(name)
                    continue
                if held is not None and grip is not None:
                    kb.set_pose(held, executed @ grip)
                apply_effects(kb, action, skip=HAND_PREDICATES)
                out.completed.append(name)
                actions = {str(a): a for a in engine.graph.paths}
        previous = executed
        t_prev = t
        out.steps += 1
    out.seconds = t_prev
    if out.steps:
        out.belief = posterior.belief
    return out


def _hand_facts(kb: KnowledgeBase, manipulator: str | None, let_go: str | None, taken: str | None) -> None:
    """The facts of the hand as the log shows them, written when it takes or lets go (as the
    simulator's read-back writes them during a run): what it holds is ``bound`` and on
    nothing, the hand ``free`` when it holds nothing, an object let go ``on`` the support it
    rests on (if any)."""
    if manipulator is None:
        return
    arm = WORLD[manipulator]
    with kb.transaction() as graph:
        graph.remove((arm, CARE.free, None))
        graph.add((arm, CARE.free, Literal(taken is None)))
        if let_go is not None:
            graph.remove((WORLD[let_go], CARE.bound, None))
            support = support_under(kb, kb.pose(let_go)) if kb.is_a(let_go, CARE.Portable) else None
            if support is not None:
                graph.add((WORLD[let_go], CARE.on, WORLD[support]))
        if taken is not None:
            graph.remove((WORLD[taken], CARE.on, None))
            graph.add((WORLD[taken], CARE.bound, arm))


def _span(out: Replay, belief: Belief, t: float) -> None:
    top = belief.top
    if top is None:
        return
    name = str(top)
    p = belief.top_probability
    last = out.spans[-1] if out.spans else None
    if last is not None and last.action == name:
        out.spans[-1] = TopSpan(last.start, t, name, max(last.peak, p))
    else:
        out.spans.append(TopSpan(t, t, name, p))

