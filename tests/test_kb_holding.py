"""put_in_hand: a world that starts with an object in the hand (issue 8's sponge_table)."""

from __future__ import annotations

import numpy as np
import pytest

from care_kb.errors import UserError
from care_kb.kb import CARE, KnowledgeBase
from care_kb.kb.holding import put_in_hand


def test_put_in_hand_states_the_facts_in_one_validated_transaction() -> None:
    kb = KnowledgeBase.from_scene("two_cups_symmetric")
    pose = kb.pose("bottle")
    pose[2, 3] += 0.15
    changes = []
    kb.subscribe(changes.append)
    put_in_hand(kb, "bottle", pose)
    assert len(changes) == 1
    assert (kb.iri("bottle"), CARE.bound, kb.iri("robot_arm")) in kb.graph
    assert kb.value("robot_arm", CARE.free) is False
    assert kb.value("bottle", CARE.on) is None
    assert np.allclose(kb.pose("bottle"), pose)
    with pytest.raises(UserError, match="already holds"):
        put_in_hand(kb, "cup_left", kb.pose("cup_left"))
    with pytest.raises(UserError, match="not graspable"):
        put_in_hand(KnowledgeBase.from_scene("two_cups_symmetric"), "desk", np.eye(4))


def test_the_sponge_scene_says_the_hand_holds_the_sponge() -> None:
    kb = KnowledgeBase.from_scene("sponge_table")
    assert (kb.iri("sponge"), CARE.bound, kb.iri("robot_arm")) in kb.graph
    assert kb.value("robot_arm", CARE.free) is False
    kb.check_world()
