"""Wipe (thesis 4.5.3, Figs. 27 and 28): in contact, the toolframe kept on the surface and
inside its ROI, and the tool turned flat onto the surface (thesis 5.3)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from care_kb.activity.args import FrameArg, RoiArg
from care_kb.activity.context import ActivityContext
from care_kb.activity.registry import REGISTRY
from care_kb.geometry import correct_roi as correct_roi_geometry
from care_kb.geometry import invert, perpendicular, rodrigues, signed_distance_to_plane

Array = np.ndarray

#: A command breaks contact when it points away from the surface within this angle's cosine
#: of the normal (45°): mostly away, not a slip of a stroke along the surface (Fig. 27a).
BREAK_CONTACT_COS = 0.7071067811865476


def breaks_contact(displacement: Array, away: Array) -> bool:
    """Whether a toolframe displacement leaves the surface (mostly along ``away``)."""
    n = float(np.linalg.norm(displacement))
    return n > 1e-12 and float(displacement @ away) > BREAK_CONTACT_COS * n


def _into_surface(surface_normal: Array, p1: Array, hand: Array) -> Array:
    """The surface's unit normal pointing away from the hand's side: into the surface."""
    n = np.asarray(surface_normal, dtype=float)
    return -n if signed_distance_to_plane(hand, p1, n) >= 0.0 else n


ALIGN_STEP = 0.005
"""The most the wiping tool turns toward flat in one control step (rad; 0.5 rad/s at 100 Hz).
A turn about the tool's edge swings the hand (16 cm from a wiper's edge): asked all at once,
the safety filter limits the turn and the swing apart, the hand turns about itself, and the
edge leaves the glass it has just touched. At this rate the turn and its swing (8 cm/s) stay
within the limits beside the user's own motion."""
ALIGN_PER_METRE = 10.0
"""The turn is driven by the user's motion: at most this many radians per metre the edge is
commanded to move (0.6° a millimetre). A user who holds still holds the tool still — no
constraint moves the hand under a zero command but the autonomous segments (thesis 4.3)."""
ALIGN_CONTACT = 0.002
"""The tool turns only with its toolframe this close to the surface's plane (m): contact
begins 1 cm out, and correct_roi first brings the edge onto the glass. Turning while the
hand still closes that centimetre added the swing to the approach, the safety filter's
acceleration limit carried the hand on past the plane, and the edge went through the glass."""


def flat_on(tool_pose: Array, into: Array, max_angle: float = math.inf) -> Array:
    """``tool_pose`` turned about its own origin, by the least rotation (at most
    ``max_angle``), toward its z axis — the tool's contact normal — pointing along ``into``:
    the heading about the normal is kept and the contact point does not move."""
    z = tool_pose[:3, 2]
    axis = np.cross(z, into)
    s, c = float(np.linalg.norm(axis)), float(z @ into)
    out = np.array(tool_pose, dtype=float)
    if s < 1e-12 and c > 0.0:
        return out
    angle = min(math.atan2(s, c), max_angle)
    out[:3, :3] = rodrigues(axis / s if s >= 1e-12 else perpendicular(into), angle) @ tool_pose[:3, :3]
    return out


@REGISTRY.geometric("align_to_surface")
def align_to_surface(ctx: ActivityContext, args: Sequence[Any], commanded: Array, current: Array) -> Array:
    """Thesis 5.3: "re-oriented … to align with the glass of the window each time the user
    approached the window to wipe it". In contact, the held tool is turned so that its
    contact normal (the toolframe's z axis) points into the surface — the wiper's edge lies
    on the glass flat at whatever angle it was picked up — by the least rotation about the
    toolframe's origin, so that the point the user steers stays where they steer it, by at
    most :data:`ALIGN_STEP` a step and :data:`ALIGN_PER_METRE` of the edge's commanded motion
    (none while the user holds still), once the toolframe is on the plane
    (:data:`ALIGN_CONTACT`). The user's translation passes through."""
    _tool_obj, tool, _surface, roi = args
    assert isinstance(tool, FrameArg) and isinstance(roi, RoiArg)
    T_now = tool.world(ctx)
    surface = roi.geometry(ctx)
    if abs(signed_distance_to_plane(T_now[:3, 3], surface.p1, surface.normal)) > ALIGN_CONTACT:
        return np.array(commanded, dtype=float)  # first onto the surface (correct_roi), then turn
    X = invert(current) @ T_now  # the toolframe in the hand frame (held: constant)
    T_cmd = commanded @ X
    moved = float(np.linalg.norm(T_cmd[:3, 3] - T_now[:3, 3]))
    if moved < 1e-9:  # the user holds still (rounding aside): so does the tool
        return np.array(commanded, dtype=float)
    turn = min(ALIGN_STEP, ALIGN_PER_METRE * moved)  # the user's motion drives the turn
    into = _into_surface(surface.normal, surface.p1, current[:3, 3])
    return np.asarray(flat_on(T_cmd, into, turn) @ invert(X), dtype=float)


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
    away = -_into_surface(surface.normal, surface.p1, current[:3, 3])
    if breaks_contact(T_cmd[:3, 3] - T_now[:3, 3], away):
        return np.array(commanded, dtype=float)
    T_new = correct_roi_geometry(T_now, T_cmd, surface)
    return np.asarray(T_new @ invert(X), dtype=float)
