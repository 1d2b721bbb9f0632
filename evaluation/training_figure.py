"""Figures 5 and 6 of the paper: one condition's gaze at several points of its training.

A column per training point: the window usage on top (the fraction of steps each window was
selected), the goal-alignment error below (36 bins over 0-180 deg, the 30 and 60 deg lines), both
as :func:`avsn.evaluation.metrics.histograms` counts them. Each point is an evaluation folder made
from that point's policy, e.g. from a curriculum milestone:

    avsn-eval run --out runs/tp_obstacles --conditions "Active Vision" --worlds inspection \\
        --minutes 10 --checkpoint "Active Vision=runs/av/milestones/2_obstacles.pt"
    avsn-eval training-figure --point "end of obstacles=runs/tp_obstacles" --point ... \\
        --condition "Active Vision" --worlds inspection --out fig6.png

The worlds named are summed: a point's histograms are its counts over all of them.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .plots import draw_alignment, draw_window_usage
from .report import collect


class TrainingPointError(ValueError):
    """A training point that cannot be drawn: its folder, or the condition in it, is missing."""


@dataclasses.dataclass(frozen=True)
class PointHistograms:
    label: str
    window_usage: np.ndarray  # [5] steps per window
    alignment: np.ndarray  # [36] valid steps per 5-degree bin of the alignment error
    units: int  # evaluation units behind the counts


def parse_point(text: str) -> tuple[str, Path]:
    label, sep, folder = text.partition("=")
    if not sep or not label.strip() or not folder.strip():
        raise TrainingPointError(f"training point {text!r}: expected LABEL=FOLDER")
    return label.strip(), Path(folder.strip())


def load_point(label: str, out_dir: Path, condition: str, worlds: tuple[str, ...]) -> PointHistograms:
    """The condition's histograms in ``out_dir``, summed over ``worlds``."""
    if not (Path(out_dir) / "manifest.json").is_file():
        raise TrainingPointError(
            f"training point {label!r}: {out_dir} holds no evaluation (no manifest.json)"
        )
    _, cells = collect(Path(out_dir))
    found = [
        cells[(condition, w)] for w in worlds if (condition, w) in cells and cells[(condition, w)].units_done
    ]
    if not found:
        have = sorted({f"{c} in {w}" for (c, w), r in cells.items() if r.units_done}) or ["no finished unit"]
        raise TrainingPointError(
            f"training point {label!r}: {out_dir} has no finished unit of {condition!r} in "
            f"{', '.join(worlds)}; it has: {'; '.join(have)}"
        )
    return PointHistograms(
        label,
        np.sum([np.asarray(r.histograms["window_usage"], float) for r in found], axis=0),
        np.sum([np.asarray(r.histograms["alignment"], float) for r in found], axis=0),
        sum(r.units_done for r in found),
    )


def training_figure(points: list[PointHistograms], title: str, path: Path) -> Path:
    """Window usage (top) and goal alignment (bottom), a column per point, as fractions of steps."""
    fig, axes = plt.subplots(2, len(points), figsize=(3.4 * len(points), 5.4), squeeze=False,
                             constrained_layout=True, sharey="row")  # fmt: skip
    for j, p in enumerate(points):
        draw_window_usage(axes[0][j], p.window_usage)
        axes[0][j].set_title(f"({chr(ord('a') + j)}) {p.label}", fontsize=9)
        draw_alignment(axes[1][j], p.alignment)
    axes[0][0].set_ylabel("fraction of steps", fontsize=8)
    axes[1][0].set_ylabel("fraction of valid steps", fontsize=8)
    axes[1][0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10, wrap=True)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
