"""The shipped constraint functions, registered in :data:`care_kb.activity.registry.REGISTRY`.

One module per activity family; importing this package registers them all. Signatures (see
:mod:`care_kb.activity.registry`): geometric ``f(ctx, args, commanded, current) -> 4×4``,
phase shift ``f(ctx, args) -> float``, end effector ``f(ctx, args) -> list[Skill]``. ``args``
are the values :mod:`care_kb.activity.args` resolved, in the ODB's order.

Geometric functions that move the hand on their own (the lift after a grasp, the return
upright after pouring) are *autonomous*: they carry a ``finished(ctx, args, current)``
predicate (:func:`~care_kb.activity.functions.common.autonomous`) that the runner uses to
end the segment.
"""

from care_kb.activity.functions import common, opening, pick, place, pour, wipe
from care_kb.activity.functions.common import autonomous, finished_predicate, target_grasp

__all__ = [
    "autonomous",
    "common",
    "finished_predicate",
    "opening",
    "pick",
    "place",
    "pour",
    "target_grasp",
    "wipe",
]
