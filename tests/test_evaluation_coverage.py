"""The coverage grid behind the wipe judge: hand-checked hulls and areas, and properties
(marking only adds, a rectangle marks exactly the cell centres inside it, a hull holds its
points) checked with hypothesis."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.evaluation.coverage import CoverageGrid, convex_hull, inside_convex


def rectangle(a0: float, b0: float, a1: float, b1: float) -> np.ndarray:
    return np.array([[a0, b0], [a1, b0], [a1, b1], [a0, b1]])


def test_the_hull_of_a_square_and_its_centre_is_the_square_counter_clockwise() -> None:
    hull = convex_hull(np.array([[1.0, 1.0], [0.0, 0.0], [0.5, 0.5], [1.0, 0.0], [0.0, 1.0]]))
    assert hull.tolist() == [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]


def test_points_in_a_line_have_no_area_and_mark_nothing() -> None:
    assert len(convex_hull(np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2]]))) == 2
    grid = CoverageGrid(0.5, 0.5, 0.01)
    assert grid.mark(np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2]])) == 0 and grid.fraction == 0.0


def test_a_rectangle_marks_the_cells_whose_centres_it_holds() -> None:
    grid = CoverageGrid(0.10, 0.05, 0.01)  # 10 × 5 cells, centres at 0.005, 0.015, …
    assert grid.mark(rectangle(0.012, 0.002, 0.048, 0.029)) == 4 * 3  # 0.015–0.045 × 0.005–0.025
    assert grid.fraction == pytest.approx(12 / 50)
    assert grid.mark(rectangle(0.012, 0.002, 0.048, 0.029)) == 0  # already covered


def test_a_sweep_marks_the_area_between_two_positions() -> None:
    grid = CoverageGrid(0.20, 0.20, 0.01)
    face = rectangle(0.012, 0.012, 0.038, 0.018)  # 3 cells × 1 cell (centre row 0.015)
    later = face + [0.0, 0.10]
    grid.mark(np.vstack((face, later)))  # 0.015 … 0.115 up: 11 rows of 3
    assert int(grid.covered.sum()) == 3 * 11


def test_a_triangle_marks_half_its_box() -> None:
    grid = CoverageGrid(1.0, 1.0, 0.01)
    grid.mark(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
    # centres (i + ½, j + ½)/100 with i + j + 1 ≤ 100: i + j ≤ 99, 5050 of 10,000
    assert int(grid.covered.sum()) == 5050


@pytest.mark.parametrize("size", [(0.0, 1.0, 0.01), (1.0, -1.0, 0.01), (1.0, 1.0, 0.0),
                                  (math.nan, 1.0, 0.01)])
def test_a_grid_without_a_positive_finite_size_is_refused(size: tuple[float, float, float]) -> None:
    with pytest.raises(ValueError, match="positive, finite"):
        CoverageGrid(*size)


coord = st.floats(0.0, 0.3, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(coord, coord, coord, coord), min_size=1, max_size=6))
def test_marking_only_adds_and_the_fraction_stays_in_0_1(
        rects: list[tuple[float, float, float, float]]) -> None:
    grid = CoverageGrid(0.3, 0.2, 0.01)
    before = grid.covered.copy()
    for a0, b0, a1, b1 in rects:
        new = grid.mark(rectangle(a0, b0, a1, b1))
        assert not (before & ~grid.covered).any()
        assert int(grid.covered.sum()) - int(before.sum()) == new
        assert 0.0 <= grid.fraction <= 1.0
        before = grid.covered.copy()


@settings(max_examples=60, deadline=None)
@given(coord, coord, coord, coord)
def test_an_axis_aligned_rectangle_marks_exactly_the_centres_inside(a0: float, b0: float, a1: float,
                                                                    b1: float) -> None:
    grid = CoverageGrid(0.3, 0.3, 0.01)
    grid.mark(rectangle(a0, b0, a1, b1))
    centres = (np.arange(30) + 0.5) * 0.01
    margin = 1e-7  # the counting below and the grid may differ on a centre on the boundary

    def count(lo: float, hi: float, strict: bool) -> int:
        lo, hi = min(lo, hi), max(lo, hi)
        m = margin if strict else -margin
        return int(np.count_nonzero((centres >= lo + m) & (centres <= hi - m)))

    if abs(a1 - a0) < 1e-6 or abs(b1 - b0) < 1e-6:
        assert grid.covered.sum() == 0
        return
    inner = count(a0, a1, True) * count(b0, b1, True)
    outer = count(a0, a1, False) * count(b0, b1, False)
    assert inner <= int(grid.covered.sum()) <= outer


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(coord, coord), min_size=3, max_size=10))
def test_a_hull_holds_every_point_it_was_built_from(points: list[tuple[float, float]]) -> None:
    pts = np.array(points)
    hull = convex_hull(pts)
    if len(hull) < 3:
        return  # collinear: no area
    nxt = np.roll(hull, -1, axis=0)
    area = 0.5 * float(np.sum(hull[:, 0] * nxt[:, 1] - nxt[:, 0] * hull[:, 1]))
    if area < 1e-8:
        return  # nearly collinear: the sign tests are at rounding level
    assert area > 0.0  # counter-clockwise
    assert inside_convex(hull, pts[:, 0], pts[:, 1], eps=1e-12).all()
