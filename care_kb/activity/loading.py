"""Load activities from the ODB's RDF (done once at start-up: it uses SPARQL-free triple reads).

A class's activities accumulate down the hierarchy: a Bottle can be picked (Portable's
activity) and poured from (its own). Two classes stating activities for the same PDDL action
resolve nearest-first: a subclass may redefine how it is picked.
"""

from __future__ import annotations

from rdflib import RDF, RDFS, URIRef
from rdflib.collection import Collection
from rdflib.term import Node

from care_kb.activity.model import Activity, Constraint, ConstraintType, Phase
from care_kb.errors import UserError
from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.namespaces import local_name

_TYPES = {
    CARE.Geometric: ConstraintType.GEOMETRIC,
    CARE.EndEffector: ConstraintType.END_EFFECTOR,
    CARE.PhaseShift: ConstraintType.PHASE_SHIFT,
}


def _text(kb: KnowledgeBase, node: Node, prop: URIRef, default: str | None = None) -> str:
    value = kb.graph.value(node, prop)
    if value is None:
        if default is None:
            raise UserError(f"{local_name(str(node))} lacks care:{local_name(prop)}")
        return default
    return str(value)


def _list(kb: KnowledgeBase, node: Node | None) -> list[object]:
    if node is None:
        return []
    return [v.toPython() if hasattr(v, "toPython") else v for v in Collection(kb.graph, node)]


def _constraint(kb: KnowledgeBase, node: Node) -> Constraint:
    kind_iri = kb.graph.value(node, CARE.constraintType)
    if not isinstance(kind_iri, URIRef) or kind_iri not in _TYPES:
        raise UserError(f"constraint {node} has no known care:constraintType")
    threshold = kb.graph.value(node, CARE.threshold)
    return Constraint(
        type=_TYPES[kind_iri],
        function=_text(kb, node, CARE.function),
        args=tuple(str(a) for a in _list(kb, kb.graph.value(node, CARE.args))),
        range=tuple(int(str(a)) for a in _list(kb, kb.graph.value(node, CARE.range))),
        threshold=None if threshold is None else float(str(threshold)),
        comparison=_text(kb, node, CARE.comparison, "below"),
    )


def _phase_key(phase: Phase) -> int:
    return phase.order


def load_activity(kb: KnowledgeBase, iri: URIRef, defined_by: URIRef) -> Activity:
    """One activity resource as an :class:`Activity`, its phases ordered by care:order."""
    phases = []
    for node in kb.graph.objects(iri, CARE.phase):  # node: a phase
        constraints = [_constraint(kb, c) for c in kb.graph.objects(node, CARE.constraint)]
        # Within a phase: phase shift first, then geometric, then end effector, then by name,
        # so that loading is deterministic whatever order the triples come in.
        order = {ConstraintType.PHASE_SHIFT: 0, ConstraintType.GEOMETRIC: 1, ConstraintType.END_EFFECTOR: 2}
        constraints.sort(key=lambda c: (order[c.type], c.function, c.args))
        phases.append(
            Phase(
                order=int(str(kb.graph.value(node, CARE.order))),
                label=_text(kb, node, RDFS.label, ""),
                constraints=tuple(constraints),
            )
        )
    phases.sort(key=_phase_key)
    return Activity(
        name=local_name(iri),
        label=_text(kb, iri, RDFS.label, local_name(iri)),
        action=_text(kb, iri, CARE.action),
        subject=_text(kb, iri, CARE.subject),
        target=_text(kb, iri, CARE.target),
        focus=_text(kb, iri, CARE.focus),
        phases=tuple(phases),
        defined_by=local_name(defined_by),
    )


def activities_of_class(kb: KnowledgeBase, cls: URIRef) -> dict[str, Activity]:
    """The activities a class has, by PDDL action: its own and inherited, nearest first
    (loaded once per class until the ODB or a type changes: ``KnowledgeBase.class_memo``)."""
    return dict(kb.class_memo(("activities_of_class", cls), lambda: _load_activities(kb, cls)))


def _load_activities(kb: KnowledgeBase, cls: URIRef) -> dict[str, Activity]:
    out: dict[str, Activity] = {}
    for ancestor in kb.class_chain(cls):
        for iri in kb.graph.objects(ancestor, CARE.activity):
            if isinstance(iri, URIRef):
                activity = load_activity(kb, iri, ancestor)
                out.setdefault(activity.action, activity)
    return out


def all_activities(kb: KnowledgeBase) -> list[Activity]:
    """Every activity the ODB defines, with the class that states it."""
    found = []
    for cls, iri in kb.graph.subject_objects(CARE.activity):
        if isinstance(iri, URIRef) and isinstance(cls, URIRef):
            found.append(load_activity(kb, iri, cls))
    return sorted(found, key=lambda a: (a.defined_by, a.action))


def activity_classes(kb: KnowledgeBase) -> list[URIRef]:
    """Classes that state or inherit at least one activity."""
    return sorted(
        c for c in kb.known_classes() if any(kb.graph.objects(a, CARE.activity) for a in kb.class_chain(c))
    )


def activity_for(kb: KnowledgeBase, action: str, args: tuple[str, ...]) -> Activity | None:
    """The activity implementing a grounded action: stated by the class of one of its arguments.

    The arguments are tried in order (``pick bottle desk robot_arm`` finds the bottle's pick
    activity; ``grasp drawer robot_arm`` the drawer's); None when no class defines one, and
    then the controller passes commands through unchanged (thesis 4.3.1).
    """
    for name in args:
        if not kb.has_instance(name):
            continue
        classes = [o for o in kb.graph.objects(kb.iri(name), RDF.type) if isinstance(o, URIRef)]
        for cls in classes:
            found = activities_of_class(kb, cls).get(action)
            if found is not None:
                return found
    return None
