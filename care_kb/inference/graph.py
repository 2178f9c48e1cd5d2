"""The intention graph (thesis 4.4.1): objects as nodes, grounded preconditions as edges.

Each grounded action is a *path* from its subject object to its target object with one edge
per precondition (intermediate "step" nodes in between). Every edge carries the action
(``for``) and the grounded condition with its polarity (``cond``). The edges are kept in two
tables keyed by condition, *enabled* and *disabled* (thesis Snippet 4), so that a fact change
moves exactly the edges of its two conditions (``(f)`` and ``(not f)``) between the tables.

Shapes (thesis 4.4.1 as docs/thesis-corrections.md reads it; docs/decisions-inference.md):

* ``p`` preconditions, subject ``s`` ≠ target ``t``: ``s → step → … → step → t``, ``p`` edges,
  ``p − 1`` step nodes (``p = 1``: one edge ``s → t``, like the thesis' ``place``).
* subject = target (a single-object action): the same path closing on itself, a cycle through
  ``s`` (``p = 1``: a self-loop).
* no precondition: one edge ``s → t`` with ``cond`` None, kept in the *always* table (enabled
  forever).
* Within a path the symbolic preconditions come first, in the action's order, the geometric
  ones last: the search meets (and pays for) a geometric edge only when every symbolic
  precondition before it holds.
* Geometric edges are always enabled (thesis 4.4.3): they sit in the enabled table and are
  evaluated by the query when it reaches them.

The networkx ``MultiDiGraph`` holds the structure (nodes with ``kind``, edges with ``for`` and
``cond``). The query walks a parallel index of enabled out-edges per node, kept in step with the
tables, so it never looks at a disabled edge.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import networkx as nx

from care_kb.inference.roles import ActionRoles, fallback_roles
from care_kb.symbolic.types import Condition, Fact, GroundAction

STEP_PREFIX = "temp#"
"""Step (intermediate) node names: ``temp#5``. ``#`` is not allowed in object names."""

ENABLED = "enabled"
DISABLED = "disabled"
ALWAYS = "always"


@dataclass(eq=False, slots=True)
class Edge:
    """One precondition of one grounded action: a hop of the action's path."""

    key: int
    u: str
    v: str
    action: GroundAction  # the thesis' `for`
    cond: Condition | None  # None: the one edge of an action without preconditions
    geometric: bool = False
    enabled: bool = True
    aid: int = -1  # the action's id in its graph (hashing a GroundAction is not cheap)

    def as_dict(self) -> dict[str, str]:
        """``{from, to, for, cond}`` as in thesis Snippet 4."""
        return {
            "from": self.u,
            "to": self.v,
            "for": str(self.action),
            "cond": condition_label(self.cond),
        }

    def __repr__(self) -> str:
        state = "enabled" if self.enabled else "disabled"
        return f"Edge({self.u} -> {self.v}, for={self.action}, cond={condition_label(self.cond)}, {state})"


def condition_label(cond: Condition | None) -> str:
    return "(true)" if cond is None else str(cond)


@dataclass(frozen=True)
class GraphStats:
    """Sizes of a graph, and the thesis' n·a·p bound on its edge count (4.4.4)."""

    objects: int
    step_nodes: int
    actions: int
    edges: int
    enabled: int
    disabled: int
    geometric: int
    max_actions_per_object: int
    max_preconditions: int

    @property
    def bound(self) -> int:
        """n·a·p: objects × most actions any object starts × most preconditions of an action."""
        return self.objects * self.max_actions_per_object * self.max_preconditions

    def as_dict(self) -> dict[str, int]:
        return {
            "objects": self.objects,
            "step_nodes": self.step_nodes,
            "actions": self.actions,
            "edges": self.edges,
            "enabled": self.enabled,
            "disabled": self.disabled,
            "geometric": self.geometric,
            "a": self.max_actions_per_object,
            "p": self.max_preconditions,
            "n_a_p": self.bound,
        }


class IntentionGraph:
    """Objects, action paths and the enabled / disabled edge tables.

    ``facts`` is the symbolic state the tables reflect (the KB's facts; geometric predicates
    are never facts). The graph itself knows nothing of the KB: :mod:`care_kb.inference.sync`
    feeds it the KB's changes, :mod:`care_kb.inference.query` searches it.
    """

    def __init__(
        self,
        roles: Mapping[str, ActionRoles],
        geometric: Iterable[str] = (),
        facts: Iterable[Fact] = (),
    ) -> None:
        self.g: nx.MultiDiGraph = nx.MultiDiGraph()
        self.roles: dict[str, ActionRoles] = dict(roles)
        self.geometric: frozenset[str] = frozenset(geometric)
        self.facts: set[Fact] = set(facts)
        self.enabled: dict[Condition, dict[int, Edge]] = {}
        self.disabled: dict[Condition, dict[int, Edge]] = {}
        self.always: dict[int, Edge] = {}
        self.paths: dict[GroundAction, tuple[Edge, ...]] = {}
        self.objects: set[str] = set()
        #: enabled out-edges per node (the query's index; same edges as the enabled tables).
        self.enabled_out: dict[Hashable, dict[int, Edge]] = {}
        #: object -> ids of the actions naming it; id -> action
        self._by_object: dict[str, set[int]] = {}
        self._actions: dict[int, GroundAction] = {}
        self._next_aid = 0
        self._next_key = 0
        self._next_step = 0

    # ------------------------------------------------------------------ creation
    @classmethod
    def build(
        cls,
        objects: Iterable[str],
        actions: Iterable[GroundAction],
        facts: Iterable[Fact],
        roles: Mapping[str, ActionRoles],
        geometric: Iterable[str] = (),
    ) -> IntentionGraph:
        """A node per object, a path per action, each edge in the table its truth says."""
        graph = cls(roles, geometric, facts)
        for name in sorted(objects):
            graph.add_object(name)
        for action in actions:  # in the given order (the grounder's is sorted); duplicates skip
            graph.add_action(action)
        return graph

    def add_object(self, name: str) -> None:
        if name in self.objects:
            return
        self.objects.add(name)
        self.g.add_node(name, kind="object")
        self.enabled_out.setdefault(name, {})
        self._by_object.setdefault(name, set())

    def roles_of(self, action: GroundAction) -> ActionRoles:
        roles = self.roles.get(action.name)
        if roles is None:
            roles = self.roles[action.name] = fallback_roles(
                action.name, [f"p{i}" for i in range(len(action.args))]
            )
        return roles

    def ordered_conditions(self, action: GroundAction) -> list[Condition]:
        """The action's distinct preconditions, symbolic ones first, geometric ones last."""
        seen: dict[Condition, None] = dict.fromkeys(action.preconditions)
        symbolic = [c for c in seen if c.fact.predicate not in self.geometric]
        geometric = [c for c in seen if c.fact.predicate in self.geometric]
        return symbolic + geometric

    def add_action(self, action: GroundAction) -> tuple[Edge, ...]:
        """Add the action's path (objects it names become nodes); a no-op if present."""
        existing = self.paths.get(action)
        if existing is not None:
            return existing
        for name in action.args:
            self.add_object(name)
        roles = self.roles_of(action)
        source, target = roles.subject_of(action), roles.target_of(action)
        conds: list[Condition | None] = list(self.ordered_conditions(action)) or [None]
        nodes: list[str] = [source]
        for _ in range(len(conds) - 1):
            step = f"{STEP_PREFIX}{self._next_step}"
            self._next_step += 1
            self.g.add_node(step, kind="step", action=action)
            self.enabled_out[step] = {}
            nodes.append(step)
        nodes.append(target)
        aid = self._next_aid
        self._next_aid += 1
        edges = []
        for i, cond in enumerate(conds):
            key = self._next_key
            self._next_key += 1
            geometric = cond is not None and cond.fact.predicate in self.geometric
            edge = Edge(key, nodes[i], nodes[i + 1], action, cond, geometric, True, aid)
            self.g.add_edge(edge.u, edge.v, key=key, **{"for": action, "cond": cond})
            if cond is None:
                self.always[key] = edge
            else:
                edge.enabled = geometric or cond.holds(self.facts)
                table = self.enabled if edge.enabled else self.disabled
                table.setdefault(cond, {})[key] = edge
            if edge.enabled:
                self.enabled_out[edge.u][key] = edge
            edges.append(edge)
        path = self.paths[action] = tuple(edges)
        self._actions[aid] = action
        for name in action.args:
            self._by_object[name].add(aid)
        return path

    # ------------------------------------------------------------------ removal
    def remove_action(self, action: GroundAction) -> None:
        path = self.paths.pop(action, None)
        if path is None:
            return
        self._remove_path(path)

    def _remove_path(self, path: tuple[Edge, ...]) -> None:
        action = path[0].action
        aid = path[0].aid
        del self._actions[aid]
        for edge in path:
            if edge.cond is None:
                del self.always[edge.key]
            else:
                table = self.enabled if edge.enabled else self.disabled
                bucket = table[edge.cond]
                del bucket[edge.key]
                if not bucket:
                    del table[edge.cond]
            if edge.enabled:
                del self.enabled_out[edge.u][edge.key]
            self.g.remove_edge(edge.u, edge.v, key=edge.key)
        for edge in path[1:]:  # the step nodes: every hop's source but the first
            self.g.remove_node(edge.u)
            del self.enabled_out[edge.u]
        for name in action.args:
            ids = self._by_object.get(name)
            if ids is not None:
                ids.discard(aid)

    def remove_object(self, name: str) -> None:
        """Remove the object's node and every path of an action that names it."""
        if name not in self.objects:
            return
        for aid in sorted(self._by_object.pop(name, set())):
            action = self._actions[aid]
            self._remove_path(self.paths.pop(action))
        self.objects.discard(name)
        self.g.remove_node(name)
        del self.enabled_out[name]

    def action_of(self, aid: int) -> GroundAction:
        """The action with id ``aid`` (an edge's ``aid``)."""
        return self._actions[aid]

    def actions_of(self, name: str) -> frozenset[GroundAction]:
        """The actions whose paths name ``name`` among their arguments."""
        return frozenset(self._actions[aid] for aid in self._by_object.get(name, ()))

    # ------------------------------------------------------------------- updates
    def apply(self, added: Iterable[Fact] = (), removed: Iterable[Fact] = ()) -> int:
        """Take a net fact change: move the edges of exactly those facts' conditions.

        Costs O(edges keyed by those conditions). Returns the number of edges moved.
        """
        moved = 0
        facts = self.facts
        geometric = self.geometric
        for fact in removed:
            if fact in facts:
                facts.discard(fact)
                if fact.predicate not in geometric:
                    moved += self._move(Condition(fact, True), False)
                    moved += self._move(Condition(fact, False), True)
        for fact in added:
            if fact not in facts:
                facts.add(fact)
                if fact.predicate not in geometric:
                    moved += self._move(Condition(fact, True), True)
                    moved += self._move(Condition(fact, False), False)
        return moved

    def _move(self, cond: Condition, enable: bool) -> int:
        source, dest = (self.disabled, self.enabled) if enable else (self.enabled, self.disabled)
        bucket = source.pop(cond, None)
        if bucket is None:
            return 0
        into = dest.get(cond)
        if into is None:
            dest[cond] = bucket
        else:  # not expected: a condition's edges share one truth value
            into.update(bucket)
        out = self.enabled_out
        for key, edge in bucket.items():
            edge.enabled = enable
            if enable:
                out[edge.u][key] = edge
            else:
                del out[edge.u][key]
        return len(bucket)

    # ------------------------------------------------------------------- reading
    def edges(self) -> Iterator[Edge]:
        for path in self.paths.values():
            yield from path

    def table_of(self, edge: Edge) -> str:
        if edge.cond is None:
            return ALWAYS
        return ENABLED if edge.enabled else DISABLED

    def stats(self) -> GraphStats:
        starts: dict[str, int] = {}
        max_p = 0
        geometric = 0
        for path in self.paths.values():
            starts[path[0].u] = starts.get(path[0].u, 0) + 1
            max_p = max(max_p, len(path))
            geometric += sum(e.geometric for e in path)
        return GraphStats(
            objects=len(self.objects),
            step_nodes=self.g.number_of_nodes() - len(self.objects),
            actions=len(self.paths),
            edges=self.g.number_of_edges(),
            enabled=sum(len(b) for b in self.enabled.values()) + len(self.always),
            disabled=sum(len(b) for b in self.disabled.values()),
            geometric=geometric,
            max_actions_per_object=max(starts.values(), default=0),
            max_preconditions=max_p,
        )

    def tables(self) -> dict[str, Any]:
        """The edge tables keyed by condition, as thesis Snippet 4 prints them."""
        def table(source: Mapping[Condition, dict[int, Edge]]) -> dict[str, list[dict[str, str]]]:
            return {
                str(cond): [e.as_dict() for e in sorted(bucket.values(), key=lambda e: e.key)]
                for cond, bucket in sorted(source.items())
            }

        return {
            ENABLED: table(self.enabled),
            DISABLED: table(self.disabled),
            ALWAYS: [e.as_dict() for e in sorted(self.always.values(), key=lambda e: e.key)],
        }

    def check_invariants(self) -> None:
        """Assert the tables, the index and the networkx graph agree (tests use it)."""
        seen = 0
        for table, enabled in ((self.enabled, True), (self.disabled, False)):
            for cond, bucket in table.items():
                assert bucket, f"empty bucket for {cond}"
                for key, edge in bucket.items():
                    assert edge.key == key and edge.cond == cond and edge.enabled is enabled
                    if not edge.geometric:
                        assert cond.holds(self.facts) is enabled, f"{edge} vs facts"
                    seen += 1
        seen += len(self.always)
        assert seen == self.g.number_of_edges() == sum(len(p) for p in self.paths.values())
        for node, out in self.enabled_out.items():
            for edge in out.values():
                assert edge.enabled and edge.u == node
        n_enabled = sum(len(b) for b in self.enabled.values()) + len(self.always)
        assert n_enabled == sum(len(o) for o in self.enabled_out.values())
