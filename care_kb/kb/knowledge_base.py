"""The knowledge base: ontology + object database + one world in a single rdflib graph.

It is the single source of truth for the world state. Every change goes through a
transaction: the store records what it adds and removes, the SHACL shapes check the touched
nodes, a violation rolls the change back and nothing is announced; a committed change is
announced to subscribers (the intention graph, the simulator) as one :class:`Change`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from rdflib import RDF, BNode, Graph, URIRef
from rdflib.plugins.sparql import prepareQuery, prepareUpdate
from rdflib.plugins.sparql.sparql import Update
from rdflib.query import Result

from care_kb.errors import UserError, ValidationError
from care_kb.kb import fastshacl, loading, world_rules, worldlock
from care_kb.kb.events import Change, Subscriber
from care_kb.kb.namespaces import PREFIXES, WORLD
from care_kb.kb.objects import ObjectAccess
from care_kb.kb.store import RecordingMemory
from care_kb.kb.validation import Validator

#: The first lines of every saved world: a save rewrites the file from its triples.
SAVED_HEADER = (
    "# A care-kb world file. care-kb rewrites it from its triples on every change\n"
    "# (objects add|remove, update): comments and layout are not kept.\n"
)


class KnowledgeBase(ObjectAccess):
    """Ontology, ODB and world facts in one graph, with transactions and change events."""

    def __init__(self, world: Graph | None = None, source: Path | None = None) -> None:
        self._store = RecordingMemory()
        self.graph = Graph(store=self._store)
        for prefix, ns in PREFIXES.items():
            self.graph.bind(prefix, ns)
        static = loading.static_graph()
        for triple in static:
            self.graph.add(triple)
        self._static: frozenset[Any] = loading.static_triples()
        if world is not None:
            for triple in world:
                self.graph.add(triple)
        self.source = source
        self._subscribers: list[Subscriber] = []
        self._barrier: Callable[[], None] | None = None
        self._depth = 0
        self._prechecked: frozenset[URIRef] = frozenset()
        self._validator = Validator()
        self._prepared: dict[str, Any] = {}
        self._prepared_updates: dict[str, Any] = {}
        super().__init__(self.graph)

    # ----------------------------------------------------------------- loading and saving
    @classmethod
    def from_scene(cls, name: str) -> KnowledgeBase:
        """A built-in scene (``care-kb scenes`` lists them)."""
        return cls.from_file(loading.scene_path(name))

    @classmethod
    def from_file(cls, path: str | Path) -> KnowledgeBase:
        """A world file: Turtle with instances, poses and facts.

        Refused (one line per problem) when it is too big (``loading.MAX_FILE_BYTES``), says
        anything but instances and their facts (:mod:`care_kb.kb.world_rules`: no class,
        property or shape changes, known classes only), or violates the shapes (exactly one
        manipulator among them).
        """
        path = Path(path)
        world = loading.parse_turtle(path, limit=True)
        kb = cls(world, source=path)
        problems = kb.world_problems(world)
        if problems:
            raise ValidationError(f"{path} is not a world file care-kb accepts:", problems)
        kb.check_world()
        return kb

    def world_problems(self, world: Graph) -> list[str]:
        """What a world file's triples say that a world may not (:mod:`~care_kb.kb.world_rules`)."""
        own = [t for t in world if t not in self._static]
        names = self.graph.namespace_manager
        return world_rules.triple_problems(own, names) + world_rules.class_problems(
            world_rules.instance_types(own), set(self.known_classes()), self.static_terms(), names
        )

    def static_terms(self) -> set[Any]:
        """Every IRI the static graph names (to tell an undefined class from a non-class)."""
        return {t for triple in self._static for t in (triple[0], triple[2]) if isinstance(t, URIRef)}

    def world_graph(self) -> Graph:
        """The world's own triples: everything not in the ontology or the ODB."""
        world = Graph()
        for prefix, ns in PREFIXES.items():
            world.bind(prefix, ns)
        for triple in self.graph:
            if triple not in self._static:
                world.add(triple)
        return world

    def save(self, path: str | Path) -> None:
        """Write the world as Turtle atomically (temp file + rename): never half-written.

        The file is written from the triples, under :data:`SAVED_HEADER`: comments and layout
        of the file it was read from are not kept. The writer lock (:mod:`care_kb.kb.worldlock`)
        is held for the write (a command that changes a world holds it from reading on).
        """
        with worldlock.locked(Path(path)):
            text = SAVED_HEADER + self.world_graph().serialize(format="turtle")
            loading.write_atomically(Path(path), text)

    # ----------------------------------------------------------------------- events
    def subscribe(self, subscriber: Subscriber) -> None:
        """Receive every committed change, after it is committed."""
        self._subscribers.append(subscriber)

    def unsubscribe(self, subscriber: Subscriber) -> None:
        self._subscribers.remove(subscriber)

    def set_barrier(self, barrier: Callable[[], None] | None) -> None:
        """Call ``barrier`` before every outermost transaction starts: a writer beside the
        loop (:mod:`care_kb.kb.commits`) lets what it has in flight commit first."""
        self._barrier = barrier

    # ------------------------------------------------------------------ transactions
    @contextlib.contextmanager
    def transaction(
        self,
        validate: bool = True,
        rules: Callable[[Change], None] | None = None,
        check: Callable[[Change], None] | None = None,
    ) -> Iterator[Graph]:
        """Group changes: validated and announced together, or rolled back together.

        Nested transactions join the outermost one. User-facing entry points (``care-kb
        update``) add their own checks of the pending change, the graph changed and the read
        caches dropped: ``rules`` before the shapes, ``check`` after them (it may read poses);
        what either raises rolls the change back.
        """
        if self._depth:
            self._depth += 1
            try:
                yield self.graph
            finally:
                self._depth -= 1
            return
        if self._barrier is not None:
            self._barrier()
        self._store.log = []
        self._depth = 1
        self._prechecked = frozenset()
        try:
            yield self.graph
            change = Change.from_log(self._store.log)
            if change and (rules is not None or check is not None):
                self._invalidate_caches(None)
            if rules is not None and change:
                rules(change)
            self._check_change(change, validate)
            if check is not None and change:
                check(change)
        except BaseException:
            self._rollback(self._store.log)
            raise
        finally:
            self._store.log = None
            self._depth = 0
            self._prechecked = frozenset()
        if change:
            self._invalidate_caches(change)
            for subscriber in list(self._subscribers):
                subscriber(change)

    def _rollback(self, log: list[tuple[bool, Any]]) -> None:
        self._store.log = None
        for added, triple in reversed(log):
            if added:
                self.graph.remove(triple)
            else:
                self.graph.add(triple)
        self._invalidate_caches(None)

    def _check_change(self, change: Change, validate: bool) -> None:
        touched_static = [t for t in change.removed if t in self._static]
        if touched_static:
            s, p, o = touched_static[0]
            raise UserError(
                f"the change removes {len(touched_static)} ontology/ODB triple(s), e.g. "
                f"({s.n3()} {p.n3()} {o.n3()}); the ontology and the object database are read-only "
                "to worlds and updates: edit the class file instead"
            )
        if validate and change:
            # the graph conformed before: only what reads a changed predicate can fail now
            # (and of those, not what the writer has checked itself: :meth:`prechecked`)
            changed = {p for _, p, _ in change.added | change.removed} - self._prechecked
            if not changed:
                return
            violations = self._validator.validate(self.graph, self._focus_nodes(change), changed)
            if violations:
                raise ValidationError("the change violates the shapes; nothing was changed:", violations)

    def prechecked(self, predicates: frozenset[URIRef]) -> None:
        """Inside a transaction: its writer has checked the values of ``predicates`` itself
        (the simulator's read-back its poses' numbers: :mod:`care_kb.kb.observed`), so the
        shapes' constraints that read only those are not run for it; the rest are. Forgotten
        when the transaction ends."""
        if not self._depth:
            raise RuntimeError("prechecked() outside a transaction")
        self._prechecked = self._prechecked | predicates

    def _focus_nodes(self, change: Change) -> list[URIRef]:
        """The named nodes a change touches (blank nodes resolved to the IRIs that own them)."""
        focus: set[URIRef] = set()
        for node in change.subjects | {t[2] for t in change.added | change.removed}:
            focus.update(self._owners(node, change))
        if any(p == RDF.type for _, p, _ in change.added | change.removed):
            focus.update(fastshacl.target_nodes())  # e.g. "exactly one manipulator"
        return sorted(focus)

    def _owners(self, node: Any, change: Change, depth: int = 0) -> set[URIRef]:
        if isinstance(node, URIRef):
            return {node}
        if not isinstance(node, BNode) or depth > 4:
            return set()
        parents = {s for s, _, _ in self.graph.triples((None, None, node))}
        parents |= {t[0] for t in change.removed if t[2] == node}
        owners: set[URIRef] = set()
        for parent in parents:
            owners |= self._owners(parent, change, depth + 1)
        return owners

    def prepare_validation(self) -> None:
        """Pay at start-up what validating a transaction needs on first use (what each shape's
        SPARQL constraints read): a control loop that completes an activity mid-run calls it."""
        self._validator.prepare()

    def check_world(self) -> None:
        """Validate every world instance (on load). The shipped ODB is checked by its tests."""
        focus = [WORLD[name] for name in self.instances()] + sorted(fastshacl.target_nodes())
        violations = self._validator.validate(self.graph, focus)
        if violations:
            where = f" in {self.source}" if self.source else ""
            raise ValidationError(f"the world{where} violates the shapes:", violations)

    def check_all(self) -> None:
        """Validate the whole graph, ODB included (``care-kb validate``; takes seconds)."""
        violations = self._validator.validate(self.graph, None)
        if violations:
            where = f" in {self.source}" if self.source else ""
            raise ValidationError(f"the world{where} violates the shapes:", violations)

    # ------------------------------------------------------------------------ SPARQL
    def query(self, sparql: str, bindings: Mapping[str, Any] | None = None) -> Result:
        """Run a SPARQL SELECT / ASK / CONSTRUCT; common prefixes are pre-bound.

        Queries are prepared once and cached by text; values go in through ``bindings``
        (``initBindings``), never by string formatting.
        """
        prepared = self._prepared.get(sparql)
        if prepared is None:
            try:
                prepared = prepareQuery(sparql, initNs=dict(PREFIXES))
            except Exception as exc:  # pyparsing's ParseException and friends
                raise UserError(f"SPARQL syntax error: {_one_line(exc)}") from exc
            self._prepared[sparql] = prepared
        return self.graph.query(prepared, initBindings=dict(bindings or {}))

    def update(
        self,
        sparql: str | Update,
        bindings: Mapping[str, Any] | None = None,
        rules: Callable[[Change], None] | None = None,
        check: Callable[[Change], None] | None = None,
    ) -> Change:
        """Run a SPARQL UPDATE as one validated transaction; return what it changed.

        This is the trusted, program-facing update (any triple, e.g. a class's prior in a
        test); user text goes through :func:`care_kb.kb.user_update.run_update`, which refuses
        what could harm the KB and passes ``rules`` and ``check`` (see :meth:`transaction`). ``sparql`` may be
        an update prepared already."""
        if isinstance(sparql, str):
            prepared = self._prepared_updates.get(sparql)
            if prepared is None:
                try:
                    prepared = prepareUpdate(sparql, initNs=dict(PREFIXES))
                except Exception as exc:
                    raise UserError(f"SPARQL syntax error: {_one_line(exc)}") from exc
                self._prepared_updates[sparql] = prepared
        else:
            prepared = sparql
        captured: list[Change] = []

        def capture(change: Change) -> None:
            captured.append(change)

        self._subscribers.insert(0, capture)
        try:
            with self.transaction(rules=rules, check=check):
                self.graph.update(prepared, initBindings=dict(bindings or {}))
        finally:
            self._subscribers.remove(capture)
        return captured[0] if captured else Change()

    # ------------------------------------------------------------------- instances
    def has_instance(self, name: str) -> bool:
        return (WORLD[name], RDF.type, None) in self.graph


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())
