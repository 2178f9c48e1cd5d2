"""Keeping the intention graph in step with the KB (thesis 4.4.2, end).

:class:`LiveGraph` subscribes to the KB's change events. For each committed change:

1. objects whose instance is gone lose their node and every path naming them;
2. the facts the change added and removed (``facts_of_change``: direct lookups, no SPARQL)
   move exactly the edges keyed by their conditions between the tables — no re-grounding;
3. objects that moved drop their cached distance-point geometry;
4. new objects get only the grounded actions that involve them (the grounder's
   ``ground_facts(types, static, objects={new})`` on the types and static facts cached here:
   the same as ``ground(kb, objects={new})`` without its SPARQL);
5. with a reach radius, the graph covers only the objects within reach of the manipulator's
   base (thesis 4.4.4): when the base moves, objects entering reach are added and those leaving
   are removed, as in 1 and 4 — the graph is never rebuilt.

Everything that needs SPARQL (the objects' types, the state, the activities' roles) is read in
the constructor.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
from rdflib import RDF, RDFS, BNode, URIRef

from care_kb.errors import UserError
from care_kb.inference.graph import IntentionGraph
from care_kb.inference.points import DistancePoints
from care_kb.inference.roles import ActionRoles, read_roles
from care_kb.kb import CARE, WORLD, Change, KnowledgeBase
from care_kb.symbolic.domain import Domain, domain
from care_kb.symbolic.facts import facts_of_change, object_types, pddl_type, state
from care_kb.symbolic.grounding import ground_facts
from care_kb.symbolic.types import Fact

HOLD_PREDICATE = "bound"
"""``(bound ?o ?m)``: ``?o`` is held by manipulator ``?m``."""
MANIPULATOR_TYPE = "manipulator"

_WORLD = str(WORLD)
_POSE = CARE.pose  # a Namespace attribute builds a new URIRef each time it is read
_POSE_VALUES = frozenset({CARE.x, CARE.y, CARE.z, CARE.qx, CARE.qy, CARE.qz, CARE.qw})


def _name(node: Any) -> str | None:
    if isinstance(node, URIRef):
        text = str(node)
        if text.startswith(_WORLD):
            return text[len(_WORLD) :]
    return None


def moved_objects(kb: KnowledgeBase, change: Change) -> set[str]:
    """Objects whose pose the change replaced or edited."""
    moved: set[str] = set()
    nodes: set[BNode] = set()  # pose nodes edited in place: each looked up once
    pose = _POSE
    for triples in (change.added, change.removed):
        for s, p, _ in triples:
            if p == pose:
                name = _name(s)
                if name is not None:
                    moved.add(name)
            elif p in _POSE_VALUES and isinstance(s, BNode):
                nodes.add(s)
    for node in nodes:
        for owner in kb.graph.subjects(pose, node):
            name = _name(owner)
            if name is not None:
                moved.add(name)
    return moved


def within_reach(
    points: DistancePoints,
    dom: Domain,
    name: str,
    pddl_type: str,
    base: np.ndarray | None,
    radius: float,
) -> bool:
    """The reach rule: the object's distance point (seen from the base) within ``radius`` of
    the base. Manipulators and objects without a pose (contents) are always within reach."""
    if base is None or dom.is_subtype(pddl_type, MANIPULATOR_TYPE):
        return True
    if points.frame(name) is None:
        return True
    return points.distance(name, base) <= radius


class LiveGraph:
    """An :class:`IntentionGraph` of a KB, kept in sync with the KB's change events.

    ``reach`` (metres): cover only the objects whose distance point is within ``reach`` of
    the manipulator's base, and follow the reachable set as the base (or an object) moves.
    None covers the whole world.
    """

    def __init__(
        self,
        kb: KnowledgeBase,
        *,
        reach: float | None = None,
        manipulator: str | None = None,
        subscribe: bool = True,
        dom: Domain | None = None,
    ) -> None:
        self.kb = kb
        self.dom = dom or domain()
        self.reach = None if reach is None else float(reach)
        self.roles: dict[str, ActionRoles] = read_roles(
            kb, {name: schema.parameter_names for name, schema in self.dom.actions.items()}
        )
        #: every PDDL object of the world (covered or not): name -> PDDL type
        self.types: dict[str, str] = object_types(kb)
        self.manipulator = self._pick_manipulator(manipulator)
        self.points = DistancePoints(kb)
        self.points.learn(self.types)
        facts = state(kb)
        self.static: set[Fact] = {f for f in facts if f.predicate in self.dom.static}
        self.held: dict[str, set[str]] = {}
        for fact in facts:
            if fact.predicate == HOLD_PREDICATE:
                self.held.setdefault(fact.args[1], set()).add(fact.args[0])
        #: the objects the graph covers (all of ``types`` without a reach radius)
        self.scope: set[str] = self.reachable()
        self.graph = IntentionGraph.build(
            self.scope,
            ground_facts(self._scope_types(), self.static, dom=self.dom),
            facts,
            self.roles,
            self.dom.geometric,
        )
        #: the properties whose triples can change a fact (the rest, e.g. poses, cannot)
        self._fact_properties = frozenset(
            {prop for name, prop in self.dom.predicate_properties.items() if name in self.dom.fluent}
            | {CARE.accepts, RDFS.subClassOf}
        )
        #: called with the names whose class-level data may have changed (removed, added,
        #: retyped or edited objects): caches of geometric functions drop them
        self.listeners: list[Callable[[set[str]], None]] = []
        self.events = 0
        self._subscribed = False
        if subscribe:
            kb.subscribe(self.on_change)
            self._subscribed = True

    # ----------------------------------------------------------------------- setup
    def _pick_manipulator(self, manipulator: str | None) -> str | None:
        arms = sorted(n for n, t in self.types.items() if self.dom.is_subtype(t, MANIPULATOR_TYPE))
        if manipulator is not None:
            if manipulator not in arms:
                raise UserError(
                    f"unknown manipulator {manipulator!r}; expected one of: {', '.join(arms) or 'none'}"
                )
            return manipulator
        if self.reach is not None and len(arms) != 1:
            raise UserError(
                f"a reach radius needs one manipulator; the world has {len(arms)} "
                f"({', '.join(arms) or 'none'}): name one"
            )
        return arms[0] if arms else None

    @property
    def subscribed(self) -> bool:
        """Whether the graph follows the KB's change events (then :attr:`events` counts them)."""
        return self._subscribed

    def close(self) -> None:
        """Stop following the KB."""
        if self._subscribed:
            self.kb.unsubscribe(self.on_change)
            self._subscribed = False

    # ------------------------------------------------------------------------ reach
    def base(self) -> np.ndarray | None:
        """The manipulator's base position (None without a manipulator)."""
        return None if self.manipulator is None else self.points.frame(self.manipulator)

    def in_reach(self, name: str, base: np.ndarray | None = None, radius: float | None = None) -> bool:
        """Within ``radius`` (default: the graph's reach) of the base; pose-less objects
        (contents) and manipulators always are."""
        radius = self.reach if radius is None else radius
        if radius is None:
            return True
        base = self.base() if base is None else base
        return within_reach(self.points, self.dom, name, self.types.get(name, ""), base, radius)

    def reachable(self, names: Iterable[str] | None = None) -> set[str]:
        """The objects (of ``names``, default all) the graph should cover now."""
        names = self.types if names is None else names
        if self.reach is None:
            return set(names)
        base = self.base()
        return {n for n in names if self.in_reach(n, base)}

    def _scope_types(self, names: Iterable[str] | None = None) -> dict[str, str]:
        return {n: self.types[n] for n in (self.scope if names is None else names)}

    # --------------------------------------------------------------------- changes
    def on_change(self, change: Change) -> None:
        """Follow one committed KB change (the KB calls this after each transaction)."""
        self.events += 1
        kb = self.kb
        if self._may_change_facts(change):
            added, removed = facts_of_change(kb, change)
        else:  # e.g. the simulator writing poses: no fact to translate
            added, removed = set(), set()

        # Objects whose instance appeared or disappeared (rdf:type triples).
        gone: set[str] = set()
        new: set[str] = set()
        retyped: set[str] = set()
        for s, p, _ in change.removed:
            if p == RDF.type:
                name = _name(s)
                if name is not None and name in self.types:
                    if kb.has_instance(name):
                        retyped.add(name)
                    else:
                        gone.add(name)
        for s, p, _ in change.added:
            if p == RDF.type:
                name = _name(s)
                if name is not None and name not in gone:
                    if name in self.types:
                        retyped.add(name)
                    else:
                        new.add(name)
        for name in retyped:  # a changed class: its actions may differ; re-add it
            t = pddl_type(kb, name)
            if t != self.types.get(name):
                gone.add(name)
                if t is not None:
                    new.add(name)

        # 1. removed objects take their nodes and paths with them.
        for name in gone:
            self._drop(name)
            del self.types[name]
            self.points.forget(name)

        # 2. facts: move exactly their edges.
        self.graph.apply(added, removed)
        for fact in removed:
            if fact.predicate in self.dom.static:
                self.static.discard(fact)
            elif fact.predicate == HOLD_PREDICATE:
                self.held.get(fact.args[1], set()).discard(fact.args[0])
        for fact in added:
            if fact.predicate in self.dom.static:
                self.static.add(fact)
            elif fact.predicate == HOLD_PREDICATE:
                self.held.setdefault(fact.args[1], set()).add(fact.args[0])

        # 3. moved objects drop their cached geometry; class data of edited instances reload.
        moved = moved_objects(kb, change) - gone
        self.points.moved(moved)
        edited: set[str] = set()
        class_edit = False
        for s, p, _ in (*change.added, *change.removed):
            if p in self._fact_properties or p == _POSE or p in _POSE_VALUES:
                continue
            n = _name(s)
            if n is not None:
                if n in self.types:
                    edited.add(n)
            elif isinstance(s, URIRef) and p != RDF.type:
                class_edit = True  # an ODB class changed at run time: every object may differ
        if class_edit:
            self.points.reset()
            edited = set(self.types)
        if edited - new:
            self.points.learn(n for n in edited - new if kb.has_instance(n))
        if self.listeners and (edited or gone or new):
            for listener in self.listeners:
                listener(edited | gone | new)

        # 4. new objects: only the actions that involve them.
        entering: set[str] = set()
        for name in new:
            t = pddl_type(kb, name)
            if t is None:
                continue  # not a PDDL object
            self.types[name] = t
            self.points.learn([name])
            entering.add(name)

        # 5. reach: follow the reachable set.
        leaving: set[str] = set()
        if self.reach is not None:
            if self.manipulator in gone:
                raise UserError(
                    f"the manipulator {self.manipulator} was removed: the reach graph cannot follow"
                )
            if self.manipulator in moved:
                now = self.reachable()
                entering = now - self.scope
                leaving = self.scope - now
            else:
                check = (moved & set(self.types)) | entering
                now = self.reachable(check)
                entering = now - self.scope
                leaving = (check - now) & self.scope
        for name in leaving:
            self._drop(name)
        self.scope -= leaving
        if entering:
            self._add(entering)

    def _may_change_facts(self, change: Change) -> bool:
        props = self._fact_properties
        for triples in (change.added, change.removed):
            for s, p, _ in triples:
                if p in props or (p == RDF.type and isinstance(s, URIRef)):
                    return True
        return False

    def _drop(self, name: str) -> None:
        self.graph.remove_object(name)
        self.scope.discard(name)

    def _add(self, names: set[str]) -> None:
        self.scope |= names
        for name in sorted(names):
            self.graph.add_object(name)
        actions = ground_facts(self._scope_types(), self.static, objects=names, dom=self.dom)
        for action in actions:
            self.graph.add_action(action)

    # ---------------------------------------------------------------------- reading
    def holding(self, manipulator: str | None = None) -> str | None:
        """The object the manipulator holds (the first by name if several)."""
        arm = manipulator or self.manipulator
        held = self.held.get(arm, ()) if arm is not None else ()
        return min(held) if held else None
