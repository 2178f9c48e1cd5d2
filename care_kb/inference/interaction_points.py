"""Where each PDDL action is engaged, as the ODB says it: its interaction points.

An activity's phases start when their ``distance`` phase-shift tests pass; the args of its
*last* such test are the action's mover and target (:mod:`care_kb.inference.interaction`
explains the table and how the posterior uses them). Read with one SPARQL query.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from rdflib import URIRef

from care_kb.inference.roles import ActionRoles, fallback_roles
from care_kb.kb import CARE, KnowledgeBase

HAND_FRAMES = frozenset({"ee", "thumb", "forefinger"})

INTERACTIONS_QUERY = """
SELECT DISTINCT ?action ?order ?mover ?target ?band WHERE {
  ?activity a care:Activity ; care:action ?action .
  OPTIONAL { ?activity care:sweepBand ?band }
  OPTIONAL {
    ?activity care:phase ?phase .
    ?phase care:order ?order ; care:constraint ?c .
    ?c care:constraintType care:PhaseShift ; care:function "distance" ; care:args ?args .
    ?args rdf:first ?mover ; rdf:rest/rdf:first ?target .
  }
}
"""


@dataclass(frozen=True)
class Point:
    """One interaction point: ``param`` an argument position (None: the hand), ``attribute``
    None (the object's frame), ``distance_point``, ``grasp`` or a pose-valued property."""

    param: int | None
    attribute: str | None = None


@dataclass(frozen=True)
class Interaction:
    """How one PDDL action is engaged: its mover, its target, its sweep band (None: not a
    sweeping activity)."""

    action: str
    mover: Point
    target: Point
    sweep_band: float | None = None


def attribute_property(attribute: str) -> URIRef:
    """``pouring_frame`` → ``care:pouringFrame``: the ODB property an interaction point's
    attribute names."""
    head, *rest = attribute.split("_")
    return CARE[head + "".join(w.capitalize() for w in rest)]


def parse_point(text: str, params: Sequence[str]) -> Point | None:
    """``"ee"`` / ``"o"`` / ``"o.toolframe"`` → :class:`Point`; None when it names no
    parameter of the action (then the fallback geometry is used)."""
    text = text.strip()
    if text in HAND_FRAMES:
        return Point(None)
    match = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_-]*)(?:\.([a-z_][a-z0-9_]*))?", text)
    if match is None or match.group(1) not in params:
        return None
    return Point(list(params).index(match.group(1)), match.group(2))


def fallback_interaction(action: str, roles: ActionRoles, band: float | None = None) -> Interaction:
    """The ranking's geometry: the hand (the held object, when there is one) toward the focus."""
    return Interaction(action, Point(None, "reference"), Point(roles.focus, "distance_point"), band)


def read_interactions(
    kb: KnowledgeBase, params: Mapping[str, Sequence[str]], roles: Mapping[str, ActionRoles]
) -> dict[str, Interaction]:
    """Every action's interaction points from the ODB (one SPARQL query), fallbacks for the rest."""
    rows: dict[str, list[tuple[int, str, str]]] = {}
    bands: dict[str, float] = {}
    for row in kb.query(INTERACTIONS_QUERY):
        action, order, mover, target, band = row  # type: ignore[misc]
        name = str(action)
        rows.setdefault(name, [])
        if mover is not None and target is not None and order is not None:
            rows[name].append((-int(order), str(mover), str(target)))
        if band is not None:
            bands[name] = float(band)
    out: dict[str, Interaction] = {}
    for action, names in params.items():
        r = roles.get(action) or fallback_roles(action, names)
        band = bands.get(action)
        chosen = None
        for _, mover_text, target_text in sorted(rows.get(action, [])):  # the last phase first
            mover, target = parse_point(mover_text, names), parse_point(target_text, names)
            if mover is not None and target is not None and target.param is not None:
                chosen = Interaction(action, mover, target, band)
                break
        out[action] = chosen if chosen is not None else fallback_interaction(action, r, band)
    return out
