"""The study's figures read at any n (issue 21, item 5), checked on the real matplotlib objects
of the figures built for 1, 2 and 30 trials a cell: each trial drawn where a box has few, a
legend of exactly what is drawn, one time scale across the family panels, and path panels
whose axes hold every path point, command arrow and object, on one equal-aspect cube."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from care_kb.evaluation.figures import JITTER, path_limits, paths_plot, plotted_trial, times_plot
from care_kb.evaluation.placements import placement_for
from care_kb.evaluation.trial import TrialResult

matplotlib.use("Agg")
MODES = ("shared", "direct")


def trial(task: str, mode: str, index: int, seconds: float, success: bool = True,
          operator: str = "careful", path: dict | None = None) -> TrialResult:
    """A result as a study records it, with the task's real placement for its seed."""
    placement = placement_for(task, index).to_dict()
    return TrialResult(task=task, mode=mode, index=index, seed=index, variant=placement["variant"],
                       placement=placement, success=success, kb_success=success, seconds=seconds,
                       time_limit=90.0, path_length=1.0, effort=1.0, corrections=0, ik_failures=0,
                       safety_holds=0, completed=[], subgoals=[], judge={}, events={}, wall_seconds=1.0,
                       path=path, operator=operator)


def study(n: int, families: Sequence[str] = ("careful",)) -> list[TrialResult]:
    """``n`` trials a cell (pour and drawer × both modes × families), times spread and seeded."""
    rng = np.random.default_rng(n)
    return [trial(task, mode, i, float(base + rng.normal(0, 3)) * scale, operator=family)
            for family, scale in zip(families, (1.0, 1.6, 2.0), strict=False)
            for task, base in (("pour", 30.0), ("drawer", 15.0)) for mode in MODES for i in range(n)]


def points_drawn(ax: object) -> list[np.ndarray]:
    return [c.get_offsets() for c in ax.collections if c.get_gid() == "trials"]  # type: ignore[attr-defined]


def legend_labels(fig: object) -> list[str]:
    return [t.get_text() for legend in fig.legends for t in legend.get_texts()]  # type: ignore[attr-defined]


@pytest.mark.parametrize("n", [1, 2, 30])
def test_boxes_show_their_trials_when_few_and_the_legend_names_what_is_drawn(n: int) -> None:
    results = study(n)
    fig = times_plot(results, ["pour", "drawer"], MODES)
    (ax,) = fig.axes
    drawn = points_drawn(ax)
    labels = legend_labels(fig)
    if n <= 10:  # the "few"
        assert len(drawn) == 4  # one set of points per box: 2 tasks × 2 modes
        # box centres by hand: task i ± 0.2 (two modes in 0.8); drawn mode by mode
        centres = [-0.2, 0.8, 0.2, 1.2]
        cells = [("pour", "shared"), ("drawer", "shared"), ("pour", "direct"), ("drawer", "direct")]
        for offsets, centre, (task, mode) in zip(drawn, centres, cells, strict=True):
            assert np.all(np.abs(offsets[:, 0] - centre) <= JITTER * 0.4 / 2 + 1e-12)  # jittered, in the box
            assert sorted(offsets[:, 1]) == pytest.approx(
                sorted(r.seconds for r in results if r.task == task and r.mode == mode))
        assert any(label.startswith("a trial") for label in labels)
    else:
        assert drawn == [] and not any(label.startswith("a trial") for label in labels)
    assert labels[:3] == ["shared (box: quartiles)", "direct (box: quartiles)", "median"]
    fliers = [line for line in ax.lines if line.get_marker() == "+" and len(line.get_xdata())]
    assert ("outlier (> 1.5 IQR)" in labels) == bool(fliers)  # named only if drawn, drawn only if named
    ymin, ymax = ax.get_ylim()
    assert all(ymin <= r.seconds <= ymax for r in results)


def test_a_lone_trial_is_a_point_on_its_median_line() -> None:
    fig = times_plot([trial("pour", "shared", 0, 27.5)], ["pour"], ("shared",))
    (ax,) = fig.axes
    (offsets,) = points_drawn(ax)
    assert offsets[:, 1].tolist() == [27.5]
    medians = [line for line in ax.lines if line.get_color() == "red" and line.get_marker() in ("None", "")]
    assert [float(np.mean(line.get_ydata())) for line in medians] == [27.5]
    assert legend_labels(fig) == ["shared (box: quartiles)", "median", "a trial (≤ 10 a box)"]


def test_only_successful_trials_are_drawn_and_a_mode_without_any_is_not_in_the_legend() -> None:
    results = [trial("pour", "shared", 0, 20.0), trial("pour", "direct", 0, 90.0, success=False)]
    fig = times_plot(results, ["pour"], MODES)
    (offsets,) = points_drawn(fig.axes[0])
    assert offsets[:, 1].tolist() == [20.0]
    assert "direct (box: quartiles)" not in legend_labels(fig)


@pytest.mark.parametrize("n", [1, 2, 30])
def test_family_panels_share_one_time_scale(n: int) -> None:
    results = study(n, ("careful", "bci", "tremor"))
    fig = times_plot(results, ["pour", "drawer"], MODES)
    axes = fig.axes
    assert [ax.get_title() for ax in axes] == ["careful", "bci", "tremor"]
    assert len({ax.get_ylim() for ax in axes}) == 1  # sharey: the same limits on every panel
    ymin, ymax = axes[0].get_ylim()
    assert all(ymin <= r.seconds <= ymax for r in results)  # the slowest family's too


def straight_path(start: Sequence[float], end: Sequence[float], steps: int = 40) -> dict:
    executed = np.linspace(start, end, steps)
    command = np.tile((np.asarray(end) - np.asarray(start)) / 5.0, (steps, 1))
    return {"executed": executed.tolist(), "command": command.tolist()}


def inside(ax: object, xyz: np.ndarray) -> bool:
    lows = [ax.get_xlim()[0], ax.get_ylim()[0], ax.get_zlim()[0]]  # type: ignore[attr-defined]
    highs = [ax.get_xlim()[1], ax.get_ylim()[1], ax.get_zlim()[1]]  # type: ignore[attr-defined]
    return bool(np.all(xyz >= np.asarray(lows) - 1e-9) and np.all(xyz <= np.asarray(highs) + 1e-9))


def test_the_path_axes_hold_every_object_far_from_the_paths() -> None:
    # a hand-checked case: the paths stay high near the arm; the night stand stands on the floor
    shared = trial("drawer", "shared", 0, 16.0, path=straight_path((0.40, 0.0, 1.0), (0.55, 0.1, 0.8)))
    direct = trial("drawer", "direct", 0, 14.0, path=straight_path((0.40, 0.0, 1.0), (0.50, -0.1, 0.9)))
    poses = shared.placement["poses"]
    assert min(p[2] for p in poses.values()) < 0.5  # an object well below every path point
    fig = paths_plot([shared, direct], "drawer", MODES)
    assert fig is not None and len(fig.axes) == 2
    for ax, chosen in zip(fig.axes, (shared, direct), strict=True):
        objects = np.array([p[:3] for p in poses.values()])
        (marks,) = [c for c in ax.collections if c.get_label() == "object"]
        drawn = np.column_stack(marks._offsets3d)
        assert np.allclose(drawn, objects)
        assert inside(ax, drawn) and inside(ax, np.asarray(chosen.path["executed"]))
        tips = np.asarray(chosen.path["executed"]) + np.asarray(chosen.path["command"]) * 0.5
        assert inside(ax, tips)
        spans = [np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())]
        assert spans == pytest.approx([spans[0]] * 3)  # a cube: equal aspect
        aspect = ax.get_box_aspect().tolist()
        assert aspect == pytest.approx([aspect[0]] * 3)  # drawn as a cube too
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert labels == ["executed", "command (× 0.5 s)", "object"]
    first, second = fig.axes
    assert (first.get_xlim(), first.get_ylim(), first.get_zlim()) == (
        second.get_xlim(), second.get_ylim(), second.get_zlim())  # side by side, one scale


def test_the_plotted_trial_is_the_first_success() -> None:
    results = [trial("pour", "shared", 0, 90.0, success=False), trial("pour", "shared", 1, 30.0)]
    assert plotted_trial(results, "pour", "shared") is results[1]
    assert paths_plot(results, "pour", MODES) is None  # no path recorded: no figure


coordinates = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(path=st.lists(st.tuples(coordinates, coordinates, coordinates), min_size=1, max_size=30),
       objects=st.lists(st.tuples(coordinates, coordinates, coordinates), max_size=6))
def test_the_cube_holds_every_point_drawn(path: list, objects: list) -> None:
    executed = np.asarray(path, dtype=float)
    command = np.full_like(executed, 0.2)
    placement = {"poses": {f"o{i}": [*xyz, 0.0] for i, xyz in enumerate(objects)}}
    result = trial("pour", "shared", 0, 1.0,
                   path={"executed": executed.tolist(), "command": command.tolist()})
    result.placement = placement
    centre, half = path_limits([result])
    every = np.vstack([executed, executed + command * 0.5, *(np.asarray([o]) for o in objects)])
    assert half > 0
    assert np.all(every >= centre - half - 1e-9) and np.all(every <= centre + half + 1e-9)
    assert half <= float(np.ptp(every, axis=0).max()) / 2 + 0.03 + 1e-9  # no wider than it must be
