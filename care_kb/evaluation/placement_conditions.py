"""The named placement conditions of the study's task families and their ranges (thesis 5.3).

**Variants.** Each family has a few named conditions; trial seed ``s`` gets condition
``VARIANTS[s % n]`` (consecutive seeds cycle through them, so a study is balanced), and the
continuous parameters are drawn within that condition's ranges from a generator seeded by
``(s, family, condition)``. The ranges are in :data:`POURING`, :data:`WIPING` and :data:`DRAWER` and in
``docs/evaluation.md``; they are modest on purpose — the arm's base is at (0, 0, 0.60), the
scenes' objects sit 0.72–0.90 m from it, and a side grasp at the far edge of that band is
close to the iiwa's reach.

**Sets.** The conditions come in sets (``--placements``): ``standard`` (the default, so
earlier figures reproduce), ``wide`` (issue 18: the same ideas over the whole reachable
workspace; their names start with ``wide-``) and ``all`` (both). Trial seed ``s`` gets
``conditions(family, set)[s % n]``; a condition's draws do not depend on the set it was
chosen from.

**"Facing away".** A night stand whose front faces away from the arm cannot be opened by it
(the handle is behind the carcass), so the thesis's "facing away from the user" is read
relative to the user's *seat* (``care_kb.sim.camera.user_seat``: beside the pedestal, on its
−y side): the night stand on the user's side of the arm (bearing −30…−15°), its front turned
towards +y by 50–60° from facing the arm, far enough that its face is hidden from the seat
(its outward normal points away from the eye) while the arm, standing nearer, still reaches
the handle. That condition is checked for every ``away`` placement; "sideways" turns the
front 25–45° to either side.
"""

from __future__ import annotations

from typing import Any

POURING: dict[str, Any] = {
    "scene": "pouring",
    "variants": ("near-bottle-front", "near-bowl-front", "far-bottle-front", "far-bowl-front"),
    "midpoint_x": (0.72, 0.84),   # the point halfway between the bottle and the bowl (world, m)
    "midpoint_y": (-0.15, 0.10),
    "near": (0.16, 0.21),         # centre-to-centre distance, bottle to bowl (m): rims 4.5-9.5 cm apart
    "far": (0.26, 0.31),          # rims 14.5-19.5 cm apart
    # The pair's direction, from the one in front to the one behind, about the user's line of
    # sight to it (deg, + = counter-clockwise). Skewed towards +y: the desk is 0.70 m deep and
    # the bottle's side grasp needs it >= 0.66 m from the base, so a pair straight along the
    # line of sight (about 27 deg from +x) does not fit when far apart.
    "jitter_deg": (-20.0, 40.0),
}
"""Pouring scene (tasks ``pour`` and ``pick-place``): the bottle and the bowl on the desk.
"Bottle in front" puts the bottle between the user's eye and the bowl, along the line of
sight to the pair give or take ``jitter_deg``; "bowl in front" the reverse."""

WIPING: dict[str, Any] = {
    "scene": "wiping",
    "variants": ("window-ccw", "window-cw"),
    "window_x": (0.74, 0.82),     # the window's frame: the bottom centre of its pane (m)
    "window_y": (-0.02, 0.06),    # the pane is 0.60 m wide: it stays on the 0.80 m table
    "window_yaw_deg": (6.0, 25.0),  # about z, counter-clockwise (ccw) or clockwise (cw) seen from above
    "wiper_x": (0.56, 0.66),
    "wiper_y": (-0.30, -0.20),
    "wiper_yaw_deg": (-30.0, 30.0),
    "max_relative_yaw_deg": 35.0,  # |wiper yaw - window yaw|: the edge meets the glass at most this skew
}
"""Wiping scene: the window and the wiper on the table, each turned about the vertical."""

DRAWER: dict[str, Any] = {
    "scene": "drawer",
    "variants": ("facing", "sideways-right", "sideways-left", "away"),
    # Per condition: the distance from the arm's base axis to the drawer front's centre (m,
    # in xy), that centre's azimuth about the base (deg, 0 = +x) and the turn of the front's
    # outward normal from pointing at the base (deg, + = towards -y, the user's side).
    "facing": {"distance": (0.76, 0.86), "bearing_deg": (-15.0, 10.0), "turn_deg": (-8.0, 8.0)},
    "sideways-right": {"distance": (0.76, 0.84), "bearing_deg": (-15.0, 10.0), "turn_deg": (25.0, 45.0)},
    "sideways-left": {"distance": (0.76, 0.84), "bearing_deg": (-15.0, 10.0), "turn_deg": (-45.0, -25.0)},
    # On the user's side of the desk area, turned away from them towards the arm.
    "away": {"distance": (0.70, 0.76), "bearing_deg": (-30.0, -15.0), "turn_deg": (-60.0, -50.0)},
}
"""Drawer scene: the night stand with its drawer, placed by the drawer front's centre and the
direction its front faces."""

# ------------------------------------------------------------------------ wide set
WIDE_POURING: dict[str, Any] = {
    "scene": "pouring",
    "variants": ("wide-near-bottle-front", "wide-near-bowl-front", "wide-far-bottle-front",
                 "wide-far-bowl-front"),
    "midpoint_x": (0.34, 0.96),   # the whole desk (x 0.30-1.00, y -0.60-0.60) less a bottle's radius
    "midpoint_y": (-0.56, 0.56),
    "near": (0.16, 0.21),
    "far": (0.26, 0.40),          # rims 14.5-28.5 cm apart
    "jitter_deg": (-60.0, 60.0),  # < 90: the one "in front" stays the nearer to the eye
}
"""Wide pouring: the pair anywhere on the desk the arm reaches (the reach checks decide), near
or far apart, either in front, its direction up to 60° off the line of sight."""

WIDE_WIPING: dict[str, Any] = {
    "scene": "wiping",
    "variants": ("wide-window-ccw-0-45", "wide-window-cw-0-45", "wide-window-ccw-45-90",
                 "wide-window-cw-45-90"),
    "window_x": (0.35, 1.15),     # the table (x 0.35-1.15, y -0.40-0.40), cut to where each
    "window_y": (-0.40, 0.40),    # object's footprint, turned as drawn, fits 4 cm from its edges
    "wiper_x": (0.35, 1.15),
    "wiper_y": (-0.40, 0.40),
    "where_it_fits": True,
    "wiper_yaw_deg": (-90.0, 90.0),
    "max_relative_yaw_deg": 180.0,  # no limit: shared mode turns the edge flat on the glass
    "wide-window-ccw-0-45": {"window_yaw_deg": (0.0, 45.0)},
    # Turned 45-90°, the far end of the 0.6 m pane is out of reach anywhere on the scene's table
    # (no draw of seed 1 in 4000 reached the pane-wiping path): the table is moved, with the
    # window and the wiper on it, so that the pane's centre is pane_distance from the arm's base
    # axis at a bearing from which the glass is turned facing_deg from facing the arm; the wiper
    # within 45° of the window's heading (shared mode carries it to the glass as it was picked);
    # the window in the half of the table its glass faces. The turn is drawn once per placement
    # (placement_sampling._wiping), the rest until the arm reaches it.
    "wide-window-ccw-45-90": {"window_yaw_deg": (45.0, 90.0), "pane_distance": (0.55, 0.85),
                              "facing_deg": (-30.0, 30.0), "max_relative_yaw_deg": 45.0,
                              "window_x": (0.35, 0.75), "window_y": (-0.40, 0.0)},
    "wide-window-cw-0-45": {"window_yaw_deg": (0.0, 45.0)},
    "wide-window-cw-45-90": {"window_yaw_deg": (45.0, 90.0), "pane_distance": (0.55, 0.85),
                             "facing_deg": (-30.0, 30.0), "max_relative_yaw_deg": 45.0,
                             "window_x": (0.35, 0.75), "window_y": (0.0, 0.40)},
}
"""Wide wiping: the window turned up to 90° either way, the wiper anywhere on the table turned
up to 90° either way. In the 45–90° bands the table itself is moved (translated, the window and
the wiper where they were drawn on it) so that the glass faces the arm within 45°: on the
scene's table the pane's far end is out of reach."""

WIDE_DRAWER: dict[str, Any] = {
    "scene": "drawer",
    "variants": ("wide-facing", "wide-sideways-right", "wide-sideways-left", "wide-away"),
    "wide-facing": {"distance": (0.68, 0.92), "bearing_deg": (-40.0, 40.0), "turn_deg": (-20.0, 20.0)},
    "wide-sideways-right": {"distance": (0.68, 0.92), "bearing_deg": (-40.0, 40.0),
                            "turn_deg": (20.0, 60.0)},
    "wide-sideways-left": {"distance": (0.68, 0.92), "bearing_deg": (-40.0, 40.0),
                           "turn_deg": (-60.0, -20.0)},
    "wide-away": {"distance": (0.64, 0.82), "bearing_deg": (-40.0, -10.0), "turn_deg": (-60.0, -40.0)},
}
"""Wide drawer: the night stand at bearings up to ±40°, its front turned up to ±60° from facing
the arm; ``wide-away`` hidden from the user's seat, as ``away``."""

CEREAL: dict[str, Any] = {
    "scene": "cereal",
    "variants": ("box-left", "box-right"),
    "jitter": 0.04,               # each object this far (m) either way in x and y from its scene spot
}
"""Cereal scene (``--goal`` trials there, issue 20): the cereal box, the milk bottle, the bowl
and the cup each moved up to ``jitter`` from where the scene puts them; ``box-right`` swaps the
cereal box and the milk bottle (mirrored across y = 0). Every pour a goal hypothesis of
``cereal.goals`` needs (cereal into the bowl, milk into the bowl or the cup) must be reached."""

FAMILIES: dict[str, dict[str, Any]] = {"pouring": POURING, "wiping": WIPING, "drawer": DRAWER,
                                       "cereal": CEREAL}
"""The standard set: the conditions the study has used since issue 7 (the default)."""
WIDE: dict[str, dict[str, Any]] = {"pouring": WIDE_POURING, "wiping": WIDE_WIPING, "drawer": WIDE_DRAWER}
"""The wide set (issue 18): each standard condition's idea over the whole reachable workspace."""
TASK_FAMILY: dict[str, str] = {"pour": "pouring", "pick-place": "pouring", "wipe": "wiping",
                               "drawer": "drawer"}
SCENE_FAMILY: dict[str, str] = {"pouring": "pouring", "cereal": "cereal"}
"""The placements of a ``--goal`` trial, by its scene: a scene not named here (or a world
file) is run as it stands."""
PLACEMENT_SETS: tuple[str, ...] = ("standard", "wide", "all")
"""``--placements``: ``all`` is the standard conditions, then the wide ones."""
DEFAULT_SET = "standard"


def conditions(family: str, placement_set: str = DEFAULT_SET) -> tuple[str, ...]:
    """The conditions of ``family`` in ``placement_set``, in the order trial seeds cycle them."""
    standard = tuple(FAMILIES[family]["variants"])
    wide = tuple(WIDE[family]["variants"]) if family in WIDE else standard  # no wide set: the standard
    return {"standard": standard, "wide": wide, "all": tuple(dict.fromkeys(standard + wide))}[placement_set]


def ranges(family: str, condition: str) -> dict[str, Any]:
    """What ``condition`` draws from: its set's ranges for the family, overridden by the
    condition's own entry (the drawer's and the wide window's per-condition ranges)."""
    spec = WIDE[family] if family in WIDE and condition in WIDE[family]["variants"] else FAMILIES[family]
    shared = {k: v for k, v in spec.items() if k not in spec["variants"]}
    return {**shared, **spec.get(condition, {})}

