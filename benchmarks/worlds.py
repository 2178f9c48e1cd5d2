"""Generated worlds for benchmarks: tables carrying bottles, cups and bowls of mixed contents.

``make_world(n_objects, seed)`` builds a :class:`~care_kb.kb.KnowledgeBase` through ordinary
KB transactions (validated by the shapes unless ``validate=False``): one for the manipulator
and the contents, then one per table with everything on it. Reusable by any benchmark::

    from worlds import make_world          # benchmarks/ on sys.path (run from benchmarks/ or
    kb = make_world(100, seed=0)           # python benchmarks/NAME.py, which puts it there)

What ``n_objects`` counts: the physical objects — the manipulator ``robot_arm``, the tables
``table_<i>`` and the containers on them (about 12 a table, on a 4 x 4 grid 0.2 m apart). The
five content individuals ``water``, ``juice``, ``coffee``, ``milk``, ``cereal`` come on top.
Containers are bottles (30 %), cups (30 %), bowls (20 %) and cereal bowls (20 %), named
``<kind>_<i>``; bottles are filled (75 %) with water, juice, coffee or milk and opened (70 %);
cups, bowls and cereal bowls are filled (40 %, 30 %, 30 %) with a content their class accepts,
else empty. Tables stand in ``rooms`` rooms 10 m apart along y (round-robin), in rows of four
1.2 m apart in front of the arm. The same ``(n_objects, seed, rooms)`` gives the same world.
"""

from __future__ import annotations

import math
import random
from collections import Counter
from typing import Any

from rdflib import RDF, Literal

from care_kb.geometry import translation
from care_kb.kb import CARE, WORLD, KnowledgeBase
from care_kb.kb.objects import add_pose

CONTENTS = ("water", "juice", "coffee", "milk", "cereal")
KINDS = (  # (name prefix, class, share, fill probability, contents it may hold)
    ("bottle", CARE.Bottle, 0.3, 0.75, ("water", "juice", "coffee", "milk")),
    ("cup", CARE.Cup, 0.3, 0.4, ("water", "juice", "coffee", "milk")),
    ("bowl", CARE.Bowl, 0.2, 0.3, ("water", "milk", "cereal")),
    ("cereal_bowl", CARE.CerealBowl, 0.2, 0.3, ("cereal", "milk")),
)
PER_TABLE = 12  # objects a table carries at most (of 16 places)
PLACES = 4  # a table's top is a PLACES x PLACES grid
TABLE_SIZE = 0.8
TABLE_HEIGHT = 0.72
ROW = 4  # tables in a row
TABLE_SPACING = 1.2
ROOM_SPACING = 10.0


def composition(n_objects: int) -> tuple[int, int]:
    """(tables, containers) for ``n_objects`` physical objects (one is the manipulator)."""
    if n_objects < 3:
        raise ValueError("a world needs at least 3 objects: the manipulator, a table and a container")
    tables = max(1, math.ceil((n_objects - 1) / (PER_TABLE + 1)))
    return tables, n_objects - 1 - tables


def make_world(n_objects: int, seed: int = 0, *, rooms: int = 1, validate: bool = True) -> KnowledgeBase:
    """A world of ``n_objects`` physical objects (see the module doc), built with transactions."""
    rng = random.Random(seed)
    n_tables, n_containers = composition(n_objects)
    kb = KnowledgeBase()
    with kb.transaction(validate=validate) as g:
        arm = WORLD.robot_arm
        g.add((arm, RDF.type, CARE.Manipulator))
        g.add((arm, CARE.free, Literal(True)))
        add_pose(g, arm, translation([0.0, 0.0, 0.6]))
        for content in CONTENTS:
            g.add((WORLD[content], RDF.type, CARE[content.capitalize()]))

    per_table = [
        n_containers // n_tables + (1 if i < n_containers % n_tables else 0) for i in range(n_tables)
    ]
    shares = [k[2] for k in KINDS]
    index = 0
    for t, count in enumerate(per_table):
        room, slot = t % rooms, t // rooms
        tx = 0.4 + (slot % ROW) * TABLE_SPACING
        ty = -0.4 + (slot // ROW) * TABLE_SPACING + room * ROOM_SPACING
        table = WORLD[f"table_{t}"]
        places = rng.sample(range(PLACES * PLACES), count)
        with kb.transaction(validate=validate) as g:
            g.add((table, RDF.type, CARE.Table))
            g.add((table, CARE.clean, Literal(False)))
            add_pose(g, table, translation([tx, ty, 0.0]))
            for place in places:
                prefix, cls, _, fill, holds = rng.choices(KINDS, weights=shares)[0]
                obj = WORLD[f"{prefix}_{index}"]
                index += 1
                px = tx + (place % PLACES + 0.5) * TABLE_SIZE / PLACES
                py = ty + (place // PLACES + 0.5) * TABLE_SIZE / PLACES
                g.add((obj, RDF.type, cls))
                add_pose(g, obj, translation([px, py, TABLE_HEIGHT]))
                g.add((obj, CARE.on, table))
                filled = rng.random() < fill
                if filled:
                    g.add((obj, CARE.filled, WORLD[rng.choice(holds)]))
                g.add((obj, CARE.empty, Literal(not filled)))
                if cls == CARE.Bottle:
                    g.add((obj, CARE.opened, Literal(rng.random() < 0.7)))
    return kb


def describe(kb: KnowledgeBase) -> dict[str, Any]:
    """Counts by class (for benchmark reports)."""
    counts: Counter[str] = Counter()
    for name in kb.instances():
        counts[str(kb.class_of(name)).rsplit("#", 1)[-1]] += 1
    return dict(sorted(counts.items()))




if __name__ == "__main__":
    import sys

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 30
    print(describe(make_world(n, seed=0)))
