"""Figures of the evaluation (matplotlib, Agg): window usage, goal alignment, distance distributions,
risk windows. One panel per (world, condition) that has data."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from avsn.camera_model import WINDOW_YAWS_DEG

from .conditions import CONDITIONS, WORLDS
from .metrics import BANDS_M


def _grid(cells):
    conds = [c for c in CONDITIONS if any((c, w) in cells and cells[(c, w)].units_done for w in WORLDS)]
    worlds = [w for w in WORLDS if any((c, w) in cells and cells[(c, w)].units_done for c in conds)]
    return conds, worlds


def _panels(cells, title, draw, path: Path, legend: bool = False) -> Path | None:
    conds, worlds = _grid(cells)
    if not conds:
        return None
    fig, axes = plt.subplots(len(worlds), len(conds), figsize=(3.6 * len(conds), 2.8 * len(worlds)),
                             squeeze=False, constrained_layout=True)  # fmt: skip
    for i, w in enumerate(worlds):
        for j, c in enumerate(conds):
            ax = axes[i][j]
            r = cells.get((c, w))
            if r is None or not r.units_done:
                ax.set_axis_off()
                continue
            draw(ax, r)
            ax.set_title(f"{w}: {c}", fontsize=9)
            if legend:
                ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10, wrap=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def draw_window_usage(ax, counts) -> None:
    """Figure 5/6's top row: the fraction of steps each window was selected (``counts`` [5])."""
    h = np.asarray(counts, float)
    ax.bar(range(len(h)), h / max(h.sum(), 1), color="tab:blue")
    ax.set_xticks(range(len(h)), [f"{int(y):+d}" for y in WINDOW_YAWS_DEG], fontsize=8)
    ax.set_xlabel("window yaw (deg)", fontsize=8)


def draw_alignment(ax, counts) -> None:
    """Figure 5/6's bottom row: the goal-alignment error over 0-180 deg (``counts`` [36]), with
    the 30 and 60 deg lines."""
    h = np.asarray(counts, float)
    edges = np.linspace(0, 180, len(h) + 1)
    ax.bar(edges[:-1], h / max(h.sum(), 1), width=np.diff(edges), align="edge", color="tab:green")
    for x, ls in ((30, "--"), (60, ":")):
        ax.axvline(x, color="k", ls=ls, lw=1, label=f"{x} deg")
    ax.set_xlabel("goal alignment error (deg)", fontsize=8)


def window_usage(cells, path: Path):
    def draw(ax, r):
        draw_window_usage(ax, r.histograms["window_usage"])
        ax.set_ylabel("fraction of steps", fontsize=8)

    return _panels(cells, "View window usage", draw, path)


def goal_alignment(cells, path: Path):
    def draw(ax, r):
        draw_alignment(ax, r.histograms["alignment"])

    # two short lines: one long line was clipped in a one-panel figure
    return _panels(cells, "Goal alignment\n(goal bearing vs robot yaw + window yaw)", draw, path, legend=True)


def distance_distributions(cells, path: Path):
    conds, worlds = _grid(cells)
    if not conds:
        return None
    fig, axes = plt.subplots(1, len(worlds), figsize=(4.5 * len(worlds), 3.2), squeeze=False,
                             constrained_layout=True)  # fmt: skip
    bins = np.linspace(-0.5, 4, 46)  # below 0: a pedestrian walking into the rover (they do not yield)
    for i, w in enumerate(worlds):
        ax = axes[0][i]
        ax.axvspan(bins[0], 0.0, color="tab:red", alpha=0.12, label="< 0 m: bodies overlap (collision)")
        for c in conds:
            r = cells.get((c, w))
            if r is None or not r.units_done:
                continue
            d = r.dmin_1hz[np.isfinite(r.dmin_1hz)]
            ax.hist(d, bins=bins, histtype="step", density=True, label=c)
        for k, b in enumerate(BANDS_M):
            ax.axvline(
                b, color="k", lw=0.8, ls="--", label="Table 1 bands 0.5 / 0.8 / 1.2 m" if k == 0 else None
            )
        ax.set_title(w)
        ax.set_xlabel("closest pedestrian distance at 1 Hz (m)")
        ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def risk_windows_figure(cells, goals_per_window: int = 10):
    """The risk-window box plots; a condition with fewer than G goals (no window) is named on the
    axes instead of leaving them empty. None when no cell has data."""
    conds, worlds = _grid(cells)
    if not conds:
        return None
    g = goals_per_window
    fig, axes = plt.subplots(1, len(worlds), figsize=(4.5 * len(worlds), 3.2), squeeze=False,
                             constrained_layout=True)  # fmt: skip
    for i, w in enumerate(worlds):
        ax = axes[0][i]
        have = [c for c in conds if (c, w) in cells and cells[(c, w)].units_done]
        data = [(c, cells[(c, w)].windows) for c in have if len(cells[(c, w)].windows)]
        short = [c for c in have if not len(cells[(c, w)].windows)]
        if data:
            ax.boxplot([d for _, d in data])
            ax.set_xticks(range(1, len(data) + 1), [c for c, _ in data], fontsize=7)
        if short:
            lines = [f"fewer than G = {g} goals reached (no window):"]
            lines += [f"{c}: {cells[(c, w)].metrics.get('goals', 0)} goals" for c in short]
            ax.text(0.5, 0.5 if not data else 0.95, "\n".join(lines), transform=ax.transAxes, ha="center",
                    va="center" if not data else "top", fontsize=7, color="tab:red")  # fmt: skip
        ax.set_title(w)
        ax.set_ylabel(f"risk seconds per goal (G = {g})")
    return fig


def risk_windows(cells, path: Path, goals_per_window: int = 10):
    fig = risk_windows_figure(cells, goals_per_window)
    if fig is None:
        return None
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def all_figures(cells, out_dir: Path, goals_per_window: int = 10) -> list[Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    made = [
        window_usage(cells, out_dir / "window_usage.png"),
        goal_alignment(cells, out_dir / "goal_alignment.png"),
        distance_distributions(cells, out_dir / "distance_distributions.png"),
        risk_windows(cells, out_dir / "risk_windows.png", goals_per_window),
    ]
    return [p for p in made if p is not None]
