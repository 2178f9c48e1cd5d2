"""care_kb.kb.editing: footprints, collisions, resting, the free-spot search, add and remove."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rdflib.compare import isomorphic

from care_kb.errors import UserError, ValidationError
from care_kb.kb import CARE, Change, KnowledgeBase, editing, loading
from care_kb.kb.editing import Footprint, pose_at


def circle(x: float, y: float, r: float, z: tuple[float, float] = (0.0, 0.1), name: str = "c") -> Footprint:
    return Footprint(name, "circle", (x, y), 0.0, (r, r), z)


def box(
    x: float, y: float, hx: float, hy: float, yaw: float = 0.0, z: tuple[float, float] = (0.0, 0.1)
) -> Footprint:
    return Footprint("b", "box", (x, y), yaw, (hx, hy), z)


# -------------------------------------------------------------------------- footprints
def test_circles_overlap_when_closer_than_their_radii() -> None:
    assert circle(0, 0, 0.05).overlaps(circle(0.09, 0, 0.05))
    assert not circle(0, 0, 0.05).overlaps(circle(0.11, 0, 0.05))
    assert not circle(0, 0, 0.05).overlaps(circle(0.1, 0, 0.05))  # touching is fine
    assert circle(0, 0, 0.05).overlaps(circle(0.11, 0, 0.05), margin=0.02)


def test_height_intervals_must_overlap_too() -> None:
    assert not circle(0, 0, 0.05, z=(0.0, 0.72)).overlaps(circle(0, 0, 0.05, z=(0.72, 0.9)))
    assert circle(0, 0, 0.05, z=(0.0, 0.72)).overlaps(circle(0, 0, 0.05, z=(0.70, 0.9)))


def test_box_and_circle() -> None:
    b = box(0, 0, 0.1, 0.05)
    assert b.overlaps(circle(0.12, 0, 0.03))
    assert not b.overlaps(circle(0.14, 0, 0.03))
    assert not b.overlaps(circle(0.125, 0.075, 0.03))  # off the corner, though the boxes around both overlap
    rotated = box(0, 0, 0.1, 0.05, yaw=math.pi / 2)
    assert rotated.overlaps(circle(0, 0.12, 0.03)) and not rotated.overlaps(circle(0.12, 0, 0.03))


def test_rotated_boxes_use_separating_axes() -> None:
    a = box(0, 0, 0.1, 0.1)
    diamond = box(0.23, 0.0, 0.1, 0.1, yaw=math.pi / 4)  # its corner reaches x = 0.23 - 0.1414
    assert a.overlaps(diamond)
    far = box(0.26, 0.0, 0.1, 0.1, yaw=math.pi / 4)
    assert not a.overlaps(far)
    corner = box(0.2, 0.2, 0.1, 0.1, yaw=math.pi / 4)  # bounding circles overlap, shapes do not
    assert not a.overlaps(corner)


def test_class_footprints_from_the_odb() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    cup = editing.class_footprint(kb, CARE.Cup, pose_at(0.5, 0.1, 0.72))
    assert cup is not None and cup.kind == "circle" and cup.half == (0.04, 0.04)
    assert cup.z == pytest.approx((0.72, 0.82))
    desk = editing.footprint(kb, "desk")  # frame at a corner: the box centre is offset
    x, y = kb.pose("desk")[:2, 3]
    assert desk is not None and desk.centre == pytest.approx((x + 0.35, y + 0.6))
    turned = editing.class_footprint(kb, CARE.Desk, pose_at(0, 0, 0, math.pi / 2))
    assert turned is not None and turned.centre == pytest.approx((-0.6, 0.35))
    assert editing.footprint(kb, "robot_arm") is None  # no dimensions: never an obstacle
    assert editing.footprint(kb, "water") is None


# --------------------------------------------------------------------- resting, spots
def test_rest_error_names_how_far_and_where() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    plane = editing.roi_plane(kb, "desk")

    def at(dz: float, a: float = 0.3) -> np.ndarray:
        p = plane.point(a, 0.5)
        return pose_at(p[0], p[1], p[2] + dz)

    assert editing.rest_error(kb, "desk", at(0.0)) is None
    assert editing.rest_error(kb, "desk", at(0.009)) is None
    high = editing.rest_error(kb, "desk", at(0.03))
    assert high is not None and "floats 0.030 m above" in high and "desk" in high
    low = editing.rest_error(kb, "desk", at(-0.02))
    assert low is not None and "below" in low
    out = editing.rest_error(kb, "desk", at(0.0, a=-0.2))
    assert out is not None and "outside the region of interest" in out
    assert editing.support_under(kb, at(0.0)) == "desk"
    assert editing.support_under(kb, at(0.2)) is None


def test_free_spot_is_deterministic_inside_the_roi_and_clear() -> None:
    kb = KnowledgeBase.from_scene("two_cups")
    spot = editing.free_spot(kb, CARE.Cup, "desk")
    assert spot == pytest.approx(editing.free_spot(kb, CARE.Cup, "desk"))
    assert editing.rest_error(kb, "desk", spot) is None
    fp = editing.class_footprint(kb, CARE.Cup, spot)
    assert fp is not None
    assert editing.collisions(kb, fp, exclude=["desk"], margin=editing.CLEARANCE) == []
    assert spot[:3, :3] == pytest.approx(np.eye(3))


def test_free_spot_on_a_rotated_support_follows_its_heading() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    editing.add_object(kb, "tray", CARE.Tray, at=pose_at(2.0, 1.0, 0.0, math.pi / 2))
    spot = editing.free_spot(kb, CARE.Sponge, "tray")
    assert editing.rest_error(kb, "tray", spot) is None
    assert math.atan2(spot[1, 0], spot[0, 0]) == pytest.approx(math.pi / 2)
    sponge = editing.class_footprint(kb, CARE.Sponge, spot)
    assert sponge is not None
    plane = editing.roi_plane(kb, "tray")
    for corner in sponge.corners():  # the whole footprint is on the tray
        a, b, _ = plane.coordinates(np.array([corner[0], corner[1], spot[2, 3]]))
        assert -1e-9 <= a <= 1 + 1e-9 and -1e-9 <= b <= 1 + 1e-9


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.floats(0.06, 0.94), st.floats(0.04, 0.96)), min_size=1, max_size=6))
def test_free_spots_never_collide(points: list[tuple[float, float]]) -> None:
    kb = KnowledgeBase.from_scene("pouring")
    plane = editing.roi_plane(kb, "desk")
    for i, (a, b) in enumerate(points):
        x, y, z = plane.point(a, b)
        fp = editing.class_footprint(kb, CARE.Cup, pose_at(x, y, z))
        assert fp is not None
        if not editing.collisions(kb, fp, exclude=["desk"]):
            editing.add_object(kb, f"cup{i}", CARE.Cup, at=pose_at(x, y, z))
    spot = editing.free_spot(kb, CARE.Bowl, "desk")
    fp = editing.class_footprint(kb, CARE.Bowl, spot)
    assert fp is not None and editing.collisions(kb, fp, exclude=["desk"]) == []
    assert editing.rest_error(kb, "desk", spot) is None
    assert editing.geometry_problems(kb) == []


# -------------------------------------------------------------------- add and remove
def test_add_then_remove_restores_the_world_and_the_changes_mirror() -> None:
    kb = KnowledgeBase.from_scene("two_cups")
    before = kb.world_graph()
    seen: list[Change] = []
    kb.subscribe(seen.append)
    added = editing.add_object(kb, "mug", CARE.Cup, on="desk", filled_with="coffee")
    removed = editing.remove_object(kb, "mug")
    assert isomorphic(kb.world_graph(), before)
    assert seen == [added.change, removed.change]
    assert set(added.change.added) == set(removed.change.removed)
    assert not added.change.removed and not removed.change.added


def test_a_refused_add_changes_nothing_and_announces_nothing() -> None:
    kb = KnowledgeBase.from_scene("two_cups")
    before = set(kb.graph)
    seen: list[Change] = []
    kb.subscribe(seen.append)
    bad = [
        dict(name="bottle", cls=CARE.Cup, on="desk"),
        dict(name="x y", cls=CARE.Cup, on="desk"),
        dict(name="x", cls=CARE.Cup, on="cup_full"),
        dict(name="x", cls=CARE.Cup, at=kb.pose("bottle")),  # collides
        dict(name="x", cls=CARE.Cup, at=kb.pose("bottle") @ pose_at(0.3, 0.3, 0.2)),  # floats
        dict(name="x", cls=CARE.Cup, on="desk", filled_with="tea"),
        dict(name="x", cls=CARE.Desk, on="desk"),
        dict(name="x", cls=CARE.Bottle),
        dict(name="x", cls=CARE.Portable, on="desk"),
        dict(name="x", cls=CARE.Water, on="desk"),
    ]
    for case in bad:
        name, cls = case.pop("name"), case.pop("cls")
        with pytest.raises(UserError):
            editing.add_object(kb, name, cls, **case)  # type: ignore[arg-type]
    assert set(kb.graph) == before and seen == []


def test_add_a_content_and_a_manipulator() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    editing.add_object(kb, "tea", CARE.Water)
    with pytest.raises(ValidationError, match="a world has exactly one manipulator"):
        editing.add_object(kb, "arm2", CARE.Manipulator, at=pose_at(1.5, 0.0, 0.6))
    assert not kb.has_instance("arm2")
    empty = KnowledgeBase()  # no world yet: its first manipulator is welcome
    editing.add_object(empty, "arm", CARE.Manipulator, at=pose_at(1.5, 0.0, 0.6))
    assert kb.is_a("tea", CARE.Content) and empty.value("arm", CARE.free) is True
    editing.add_object(kb, "c", CARE.Cup, on="desk", filled_with="tea")
    assert kb.value("c", CARE.filled) == kb.iri("tea")


def test_resolve_class_accepts_prefixed_full_and_case_insensitive_names() -> None:
    kb = KnowledgeBase()
    for text in ("Cup", "care:Cup", "cup", str(CARE.Cup), f"<{CARE.Cup}>"):
        assert editing.resolve_class(kb, text) == CARE.Cup
    with pytest.raises(UserError, match=r"unknown class 'Teapot'; expected one of: .*Cup"):
        editing.resolve_class(kb, "Teapot")


def test_parse_at() -> None:
    T = editing.parse_at("0.5, 0.1,0.72,1.5707963")
    assert T[:3, 3] == pytest.approx([0.5, 0.1, 0.72])
    assert T[:3, 0] == pytest.approx([0.0, 1.0, 0.0], abs=1e-6)
    for bad in ("1,2", "a,b,c", "1,2,3,4,5", "1,2,nan"):
        with pytest.raises(UserError, match="X,Y,Z"):
            editing.parse_at(bad)


@pytest.mark.parametrize("scene", loading.scene_names())
def test_builtin_scenes_are_geometrically_consistent(scene: str) -> None:
    assert editing.geometry_problems(KnowledgeBase.from_scene(scene)) == []


def test_geometry_problems_find_floating_and_colliding_objects() -> None:
    kb = KnowledgeBase.from_scene("two_cups")
    T = kb.pose("bottle")
    kb.set_pose("cup_full", pose_at(T[0, 3] + 0.01, T[1, 3] + 0.01, T[2, 3]))
    T = kb.pose("cup_empty")
    kb.set_pose("cup_empty", pose_at(T[0, 3], T[1, 3], T[2, 3] + 0.08))
    problems = editing.geometry_problems(kb)
    assert "bottle and cup_full collide (their footprints overlap)" in problems
    assert any(p.startswith("cup_empty (on desk) floats 0.080 m above") for p in problems)


def test_a_changes_focus_resolves_blank_nodes_to_their_owner() -> None:
    kb = KnowledgeBase.from_scene("pouring")
    change = kb.update(
        "DELETE { ?p care:x ?x } INSERT { ?p care:x 0.6 } WHERE { world:bowl care:pose ?p . ?p care:x ?x }"
    )
    assert kb._focus_nodes(change) == [kb.iri("bowl")]
