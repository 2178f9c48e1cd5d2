"""Seeded, randomized object placements for the study's trials, as thesis 5.3 varies them.

Thesis 5.3: "Each task was performed 5 times where the involved objects were placed in
different arbitrary positions" — the bottle and the bowl close together and far apart, the
bottle between the user and the bowl and the reverse; the window and the wiper at arbitrary
angles; the night stand facing the user, facing away and sideways. Here each trial gets one
:class:`Placement`, a pure function of the task family and the trial's seed, so shared and
direct mode see the very same scene, and so ``pour`` and ``pick-place`` (both in the
``pouring`` scene) share their placements.

    placement = placement_for("pour", 7)
    kb = KnowledgeBase.from_scene(placement.scene)
    apply(kb, placement)                       # one KB transaction, validated
    session = Session(kb, mode="shared", seed=7)

Each family has a few named conditions (``care_kb.evaluation.placement_conditions``: their
ranges, and how trial seeds cycle through them); a condition's continuous parameters are
drawn from a generator seeded by ``(seed, family, condition)``.

**Reachable by construction.** A candidate is kept only if (cheap tests first):

1. every moved object rests inside its support's region of interest, keeps
   :data:`~.placement_sampling.CLEARANCE` to the other objects' footprints
   (``care_kb.kb.placement``) and :data:`~.placement_sampling.START_CLEARANCE` to the arm as
   it stands at the start, and — for the night stand — keeps
   :data:`~.placement_sampling.PEDESTAL_CLEARANCE` to the arm's pedestal;
2. every key frame of the task (the grasp, the lift, the bottle tilted at the bowl's pouring
   frame, the wiper's edge on the glass at both ends of a stroke, the handle closed, half
   open and open) is reached by cold IK (:class:`~care_kb.evaluation.reach.ReachChecker`);
3. the hand can be tracked through those frames in order, from the session's start pose, by
   warm-started IK as the controller does it;

otherwise it is drawn again (the samplers of ``care_kb.evaluation.placement_sampling``;
rejection sampling, at most :data:`MAX_ATTEMPTS` draws). All of
it is deterministic: the same family and seed give the same placement on any machine, at
any load, in any worker process. The frames checked for reach are built in
``care_kb.evaluation.placement_frames``.
"""

from __future__ import annotations

import functools
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.kb.placement import pose_at

from .placement_conditions import (
    DEFAULT_SET,
    FAMILIES,
    PLACEMENT_SETS,
    SCENE_FAMILY,
    TASK_FAMILY,
    conditions,
)
from .placement_sampling import SAMPLERS, World

Array = np.ndarray
Range = tuple[float, float]

MAX_ATTEMPTS = 4000
"""Draws before giving up on a seed (never reached: the standard ranges need up to ~25, the wide
ones up to ~700 in 40 seeds per condition, the steep windows the most: 370 / 687 for the 45-90°
bands ccw / cw over seeds 0-39)."""
# --------------------------------------------------------------------------- placement
@dataclass(frozen=True)
class Placement:
    """Where one trial's objects stand. ``poses`` maps object names to upright poses
    ``(x, y, z, yaw)`` (m, rad; the KB frames of ``care_kb.kb``), ``params`` the sampled
    values in readable units, ``attempts`` the draws it took."""

    family: str
    scene: str
    seed: int
    variant: str
    poses: Mapping[str, tuple[float, float, float, float]]
    params: Mapping[str, float] = field(default_factory=dict)
    attempts: int = 1

    def pose(self, name: str) -> Array:
        """The 4×4 world pose of ``name``."""
        return pose_at(*self.poses[name])

    def to_dict(self) -> dict[str, Any]:
        return {"family": self.family, "scene": self.scene, "seed": self.seed, "variant": self.variant,
                "poses": {k: list(v) for k, v in self.poses.items()}, "params": dict(self.params),
                "attempts": self.attempts}


def family_of(task: str) -> str:
    try:
        return TASK_FAMILY[task]
    except KeyError:
        raise UserError(f"no placements for task {task!r}; expected one of: "
                        f"{', '.join(TASK_FAMILY)}") from None


def variants(task: str, placement_set: str = DEFAULT_SET) -> tuple[str, ...]:
    """The named conditions of ``task``'s placements in ``placement_set`` (standard, wide, all),
    in the order seeds cycle through them."""
    return conditions(family_of(task), placement_set_named(placement_set))


def placement_set_named(name: str) -> str:
    """``name`` if it is a placement set, else one clear error."""
    if name not in PLACEMENT_SETS:
        raise UserError(f"--placements: unknown placement set {name!r}; expected one of: "
                        f"{', '.join(PLACEMENT_SETS)}")
    return name


def placement_for(task: str, trial_seed: int, variant: str | None = None,
                  placement_set: str = DEFAULT_SET) -> Placement:
    """The placement of trial ``trial_seed`` of ``task`` (deterministic; see the module doc).

    ``variant`` picks the condition (of any set); by default it is
    ``variants(task, placement_set)[trial_seed % n]``.
    """
    family = family_of(task)
    if isinstance(trial_seed, bool) or not isinstance(trial_seed, (int, np.integer)) or trial_seed < 0:
        raise UserError(f"trial seed must be an integer >= 0, got {trial_seed!r}")
    names = variants(task, placement_set)
    if variant is None:
        variant = names[int(trial_seed) % len(names)]
    elif variant not in conditions(family, "all"):
        raise UserError(f"unknown {family} variant {variant!r}; expected one of: "
                        f"{', '.join(conditions(family, 'all'))}")
    return _cached_placement(family, int(trial_seed), variant)


@functools.lru_cache(maxsize=256)
def _cached_placement(family: str, seed: int, variant: str) -> Placement:
    sampler = SAMPLERS[family]
    world = World.of(FAMILIES[family]["scene"])
    key = zlib.crc32(f"{family}/{variant}".encode())
    rng = np.random.default_rng(np.random.SeedSequence([seed, key]))
    kept: dict[str, float] = {}  # what a condition draws once per placement, not per attempt
    for attempt in range(1, MAX_ATTEMPTS + 1):
        candidate = sampler(world, rng, variant, kept)
        if candidate is not None:
            poses, params = candidate
            return Placement(family, world.scene, seed, variant, poses, params, attempt)
    raise UserError(f"no reachable {family} placement ({variant}) for seed {seed} in {MAX_ATTEMPTS} "
                    f"draws: the ranges in care_kb.evaluation.placement_conditions are too wide")


def apply(kb: KnowledgeBase, placement: Placement) -> None:
    """Move the placement's objects in ``kb``: one validated transaction (all or nothing)."""
    missing = [name for name in placement.poses if not kb.has_instance(name)]
    if missing:
        raise UserError(f"the world has no {', '.join(missing)}: a {placement.family} placement is "
                        f"for the {placement.scene!r} scene")
    kb.set_poses([(name, placement.pose(name)) for name in placement.poses], validate=True)


def placement_for_scene(scene: str, trial_seed: int, placement_set: str = DEFAULT_SET) -> Placement | None:
    """The placement of a ``--goal`` trial in ``scene`` (None: a scene without placements, run
    as it stands; :data:`~.placement_conditions.SCENE_FAMILY`)."""
    family = SCENE_FAMILY.get(scene)
    if family is None:
        return None
    names = conditions(family, placement_set_named(placement_set))
    return _cached_placement(family, int(trial_seed), names[int(trial_seed) % len(names)])


