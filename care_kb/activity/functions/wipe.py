"""Wipe (thesis 4.5.3, Figs. 27 and 28): the toolframe kept on the surface and inside its ROI."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from care_kb.activity.args import FrameArg, RoiArg
from care_kb.activity.context import ActivityContext
from care_kb.activity.registry import REGISTRY
from care_kb.geometry import correct_roi as correct_roi_geometry
from care_kb.geometry import invert, signed_distance_to_plane

Array = np.ndarray

#: A command breaks contact when it points away from the surface within this angle's cosine
#: of the normal (45°): mostly away, not a slip of a stroke along the surface (Fig. 27a).
BREAK_CONTACT_COS = 0.7071067811865476


def breaks_contact(displacement: Array, away: Array) -> bool:
    """Whether a toolframe displacement leaves the surface (mostly along ``away``)."""
    n = float(np.linalg.norm(displacement))
    return n > 1e-12 and float(displacement @ away) > BREAK_CONTACT_COS * n


@REGISTRY.geometric("correct_roi")
def correct_roi(ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array) -> Array:
    """The four steps of 4.5.3: apply the motion to the tool's toolframe, project it on the
    surface plane ((45) corrected), keep it inside the ROI correcting only the offending
    components (Fig. 27b), and return the hand frame that puts the toolframe there.

    A command pointing away from the surface (on the hand's side, within 45° of the normal)
    passes through: the user breaks contact (Fig. 27a) and the phase-shift test ends wiping.
    """
    _tool_obj, tool, _surface, roi = args
    assert isinstance(tool, FrameArg) and isinstance(roi, RoiArg)
    T_now = tool.world(ctx)
    X = invert(current) @ T_now  # the toolframe in the hand frame (held: constant)
    T_cmd = commanded @ X
    surface = roi.geometry(ctx)
    n = surface.normal
    side = signed_distance_to_plane(current[:3, 3], surface.p1, n)
    away = n if side >= 0.0 else -n
    if breaks_contact(T_cmd[:3, 3] - T_now[:3, 3], away):
        return np.array(commanded, dtype=float)
    T_new = correct_roi_geometry(T_now, T_cmd, surface)
    return np.asarray(T_new @ invert(X), dtype=float)
