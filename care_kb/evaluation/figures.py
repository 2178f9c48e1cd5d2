"""The study's figures, built as matplotlib figures (``*_plot``) and written as PNG (``*_figure``).

* completion times (thesis Fig. 34): per task a box per mode — median line, interquartile box,
  whiskers — one panel per operator family on one shared time scale; a box of at most
  :data:`FEW_POINTS` trials also shows each trial as a point (jittered sideways, seeded), since
  a box of one or two is only a median line; then the outliers are among the points and not
  drawn again. The legend names exactly what is drawn (modes, median, points, outliers).
* paths (thesis Figs. 35–38): per mode the executed hand path (green), the operator's commands
  along it (red arrows: where each would take the hand as given) and the objects (black
  triangles, labelled); both panels on the same axes limits, a cube (equal aspect) holding
  every path point, arrow tip and object.

The plots are returned for tests to read their artists and limits (tests/test_evaluation_figures.py).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .trial import TrialResult, path_arrays

TASK_TITLES = {
    "pour": "Pouring",
    "wipe": "Wiping",
    "drawer": "Drawer opening",
    "pick-place": "Pick and place",
}
COMMAND_ARROW_SECONDS = 0.5
"""A command arrow shows where the command would take the hand in this long, as given."""
MODE_COLOURS = {"shared": "#4c72b0", "direct": "#dd8452"}
FEW_POINTS = 10
"""A box of at most this many trials shows each of them as a point."""
JITTER = 0.25
"""The points' sideways spread, as a fraction of a box's width (uniform, seeded)."""
MARGIN = 0.03
"""Metres of room around what a path panel draws."""


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    """Written to a temporary name and renamed: a reader never sees half a PNG."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    fig.savefig(tmp, format="png")
    os.replace(tmp, path)


def plotted_trial(results: Sequence[TrialResult], task: str, mode: str) -> TrialResult | None:
    """The trial whose paths are drawn: the first successful one, else the first."""
    group = [r for r in results if r.task == task and r.mode == mode]
    return next((r for r in group if r.success), group[0] if group else None)


# ------------------------------------------------------------------------- completion times
def times_plot(results: Sequence[TrialResult], tasks: Sequence[str], modes: Sequence[str]) -> Any:
    """Completion times of the successful trials: a panel per operator family, shared y, and
    one legend below them of what the panels drew."""
    plt = _pyplot()
    families = list(dict.fromkeys(r.operator for r in results)) or [""]
    panel = max(3.4, 1.0 + 0.8 * len(tasks) * len(modes))
    fig, axes = plt.subplots(1, len(families), figsize=(0.8 + panel * len(families), 4.6), dpi=110,
                             sharey=True, squeeze=False)
    rng = np.random.default_rng(0)  # the jitter: the same figure for the same results
    drawn: set[str] = set()
    for ax, family in zip(axes[0], families, strict=True):
        drawn |= _times_panel(ax, [r for r in results if r.operator == family], tasks, modes, rng)
        ax.set_xticks(range(len(tasks)))
        ax.set_xticklabels([TASK_TITLES.get(t, t) for t in tasks])
        ax.set_xlim(-0.5, len(tasks) - 0.5)
        if len(families) > 1:
            ax.set_title(family)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("completion time (simulated s)")
    fig.suptitle("Completion times of successful trials" + (", per operator family" if len(families) > 1
                                                             else ""), fontsize=10)
    handles = _times_legend(modes, drawn)
    rows = 0
    if handles:
        ncol = max(1, min(len(handles), int(fig.get_figwidth() / 1.9)))
        rows = -(-len(handles) // ncol)
        fig.legend(handles=handles, loc="lower center", ncol=ncol, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.045 * rows, 1, 1))
    return fig


def _times_panel(ax: Any, results: Sequence[TrialResult], tasks: Sequence[str], modes: Sequence[str],
                 rng: np.random.Generator) -> set[str]:
    """One family's boxes (and points where few); what it drew: modes, ``points``, ``outliers``."""
    drawn: set[str] = set()
    width = 0.8 / max(1, len(modes))
    for j, mode in enumerate(modes):
        colour = MODE_COLOURS.get(mode, "#999999")
        for i, task in enumerate(tasks):
            data = [r.seconds for r in results if r.task == task and r.mode == mode and r.success]
            if not data:
                continue
            x = i + (j - (len(modes) - 1) / 2) * width
            few = len(data) <= FEW_POINTS
            box = ax.boxplot([data], positions=[x], widths=width * 0.8, patch_artist=True,
                             showfliers=not few, sym="r+", medianprops={"color": "red"})
            for patch in box["boxes"]:
                patch.set_facecolor(colour)
                patch.set_alpha(0.6)
            drawn.add(mode)
            if any(len(f.get_xdata()) for f in box["fliers"]):
                drawn.add("outliers")
            if few:
                xs = x + rng.uniform(-0.5, 0.5, len(data)) * JITTER * width
                ax.scatter(xs, data, s=14, color="black", zorder=3, gid="trials")
                drawn.add("points")
    return drawn


def _times_legend(modes: Sequence[str], drawn: set[str]) -> list[Any]:
    """The legend's entries: exactly what the panels drew."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Any] = [Patch(facecolor=MODE_COLOURS.get(m, "#999999"), alpha=0.6,
                                label=f"{m} (box: quartiles)") for m in modes if m in drawn]
    if handles:
        handles.append(Line2D([], [], color="red", label="median"))
    if "points" in drawn:
        handles.append(Line2D([], [], color="black", marker="o", ls="", markersize=4,
                              label=f"a trial (≤ {FEW_POINTS} a box)"))
    if "outliers" in drawn:
        handles.append(Line2D([], [], color="red", marker="+", ls="", label="outlier (> 1.5 IQR)"))
    return handles


def times_figure(results: Sequence[TrialResult], tasks: Sequence[str], modes: Sequence[str],
                 path: Path) -> None:
    """Thesis Fig. 34, as ``path`` (PNG)."""
    fig = times_plot(results, tasks, modes)
    _save(fig, path)
    _pyplot().close(fig)


# ------------------------------------------------------------------------------------ paths
def _arrows(executed: np.ndarray, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The commands drawn: about 60 along the path, those that move, scaled to their reach."""
    step = max(1, len(executed) // 60)
    p, u = executed[::step], command[::step] * COMMAND_ARROW_SECONDS
    moving = np.linalg.norm(u, axis=1) > 1e-4
    return p[moving], u[moving]


def _objects(trial: TrialResult) -> dict[str, np.ndarray]:
    return {name: np.asarray(pose[:3], dtype=float)
            for name, pose in trial.placement.get("poses", {}).items()}


def path_limits(trials: Sequence[TrialResult]) -> tuple[np.ndarray, float]:
    """The centre and half-side of the cube holding every trial's path, arrow tips and objects."""
    points = []
    for trial in trials:
        executed, command = path_arrays(trial)
        p, u = _arrows(executed, command)
        points += [executed, p + u, *[x[None, :] for x in _objects(trial).values()]]
    every = np.vstack(points)
    low, high = every.min(axis=0), every.max(axis=0)
    return (low + high) / 2, float((high - low).max()) / 2 + MARGIN


def paths_plot(results: Sequence[TrialResult], task: str, modes: Sequence[str]) -> Any | None:
    """Thesis Figs. 35–38: per mode one trial's executed path and commands (None: no path)."""
    chosen = [(mode, plotted_trial(results, task, mode)) for mode in modes]
    shown = [(m, r) for m, r in chosen if r is not None and r.path]
    if not shown:
        return None
    plt = _pyplot()
    centre, half = path_limits([r for _, r in shown])
    fig = plt.figure(figsize=(5.2 * len(shown), 4.8), dpi=110)
    for k, (mode, trial) in enumerate(shown, start=1):
        ax = fig.add_subplot(1, len(shown), k, projection="3d")
        executed, command = path_arrays(trial)
        ax.plot(executed[:, 0], executed[:, 1], executed[:, 2], color="green", lw=1.6, label="executed")
        p, u = _arrows(executed, command)
        ax.quiver(p[:, 0], p[:, 1], p[:, 2], u[:, 0], u[:, 1], u[:, 2], color="red", lw=0.8,
                  arrow_length_ratio=0.25, label=f"command (× {COMMAND_ARROW_SECONDS:g} s)")
        objects = _objects(trial)
        if objects:
            xyz = np.array(list(objects.values()))
            ax.scatter(xyz[:, 0], xyz[:, 1], xyz[:, 2], color="black", marker="^", s=18, label="object")
            for name, at in objects.items():
                ax.text(at[0], at[1], at[2], f" {name}", fontsize=7, clip_on=True)
        verdict = "success" if trial.success else "failed"
        ax.set_title(f"{TASK_TITLES.get(task, task)}, {mode} — seed {trial.seed}, {trial.variant}, "
                     f"{verdict} ({trial.seconds:.0f} s)", fontsize=8)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    return fig


def paths_figure(results: Sequence[TrialResult], task: str, modes: Sequence[str], path: Path) -> bool:
    """Thesis Figs. 35–38 as ``path`` (PNG); False (nothing written) if no trial has a path."""
    fig = paths_plot(results, task, modes)
    if fig is None:
        return False
    _save(fig, path)
    _pyplot().close(fig)
    return True
