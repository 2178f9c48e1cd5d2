"""The study's seed protocol: a development set to build with, a held-out set to report (issue 15).

A figure can only be trusted if the code was not tuned on the trials behind it, so every
study seed belongs to exactly one set, by a fixed rule:

* **development** — study seeds 0–99 (trial seeds 0–99 999): build, debug, tune and look at
  failures here;
* **held-out** — study seeds ≥ 1000 (trial seeds ≥ 1 000 000): only for reporting. A
  held-out seed is run once for a reported figure; a failure seen on it is listed with the
  seed that reproduces it, never fixed by tuning on it, and the next report takes a fresh one;
* study seeds 100–999 belong to neither and are refused, so no figure is of unknown set.

Trial ``i`` of study seed ``s`` has trial seed ``s·1000 + i`` (``study.trial_seed``, ``i`` <
1000), so the two sets share no trial. Which seeds have been used so far is kept in
docs/evaluation.md (the ledger); :data:`LOOKED_AT` is its development part at the time the
protocol was introduced.
"""

from __future__ import annotations

from care_kb.errors import UserError

DEVELOPMENT = range(0, 100)
"""Study seeds to build with."""
HELD_OUT_FROM = 1000
"""The first held-out study seed."""
LOOKED_AT = range(0, 8)
"""Study seeds whose trials had been looked at when the protocol began (issues 7–15), some of
them once reported as held-out: all development now."""
SETS = ("development", "held-out")


def seed_set(study_seed: int) -> str:
    """``"development"`` or ``"held-out"`` for a study seed; one clear error for any other."""
    if isinstance(study_seed, bool) or not isinstance(study_seed, int) or study_seed < 0:
        raise UserError(f"--seed: expected an integer >= 0, got {study_seed!r}")
    if study_seed in DEVELOPMENT:
        return "development"
    if study_seed >= HELD_OUT_FROM:
        return "held-out"
    raise UserError(f"--seed {study_seed}: study seeds {DEVELOPMENT.stop}-{HELD_OUT_FROM - 1} are in "
                    f"neither set; expected a development seed 0-{DEVELOPMENT.stop - 1} or a held-out "
                    f"seed >= {HELD_OUT_FROM} (docs/evaluation.md, the seed protocol)")

