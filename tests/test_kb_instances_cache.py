"""``KnowledgeBase.instances`` is cached per class; committed type changes refresh it, rolled
back ones leave it as it was, and inside a transaction the live graph is read."""

from __future__ import annotations

import pytest
from rdflib import RDF

from care_kb.kb import CARE, WORLD, KnowledgeBase
from care_kb.kb.editing import add_object, remove_object


def test_instances_follow_committed_changes_only() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    before = kb.instances(CARE.Container)
    assert "bottle" in before and "mug" not in before
    add_object(kb, "mug", CARE.Cup, on="desk")
    assert "mug" in kb.instances(CARE.Container)
    assert "mug" in kb.instances()
    remove_object(kb, "mug")
    assert kb.instances(CARE.Container) == before
    with pytest.raises(RuntimeError), kb.transaction(validate=False) as graph:
        graph.add((WORLD.jar, RDF.type, CARE.Bottle))
        assert "jar" in kb.instances(CARE.Container)  # the transaction sees its own change
        raise RuntimeError("roll back")
    assert kb.instances(CARE.Container) == before
    returned = kb.instances(CARE.Container)
    returned.append("not an object")  # callers get a copy
    assert kb.instances(CARE.Container) == before
