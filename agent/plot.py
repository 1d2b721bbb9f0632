"""Learning-curve figures from ``metrics.jsonl`` files (episode return against environment steps)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def read_curve(logdir: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(env_steps, mean episode return) of every metric line that closed an episode."""
    steps, rets = [], []
    path = Path(logdir) / "metrics.jsonl"
    for line in path.read_text().splitlines():
        if not line:
            continue
        rec = json.loads(line)
        if "episode/return" in rec:
            steps.append(rec["env_steps"])
            rets.append(rec["episode/return"])
    return np.array(steps), np.array(rets)


def smooth(y: np.ndarray, window: int = 5) -> np.ndarray:
    if len(y) < 2 or window <= 1:
        return y
    kernel = np.ones(min(window, len(y)))
    return np.convolve(y, kernel, "same") / np.convolve(np.ones_like(y), kernel, "same")


def plot_runs(logdirs: list[str], out: str, threshold: float | None = None, title: str | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for d in logdirs:
        x, y = read_curve(d)
        if len(x) == 0:
            continue
        label = Path(d).name
        if "random" in label:
            ax.axhline(float(np.mean(y)), color="gray", ls="--", label=f"{label} (mean {np.mean(y):.2f})")
        else:
            (line,) = ax.plot(x, smooth(y), label=f"{label} (smoothed over 5 points)")
            ax.plot(x, y, color=line.get_color(), alpha=0.25, lw=0.8)
            for ev in sorted(Path(d).glob("eval*.json")):  # written by `avsn-train agent --eval`
                rec = json.loads(ev.read_text())
                step = rec.get("env_steps", x[-1])
                name = f"{label}: eval of checkpoint, {rec['episodes']} episodes (mean {rec['mean']:.1f})"
                ax.errorbar(
                    [step],
                    [rec["mean"]],
                    yerr=[rec["std"]],
                    fmt="*",
                    ms=11,
                    color=line.get_color(),
                    label=name,
                )
    if threshold is not None:
        ax.axhline(threshold, color="red", ls=":", label=f"success threshold {threshold:g}")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode return")
    ax.set_title(title or "DreamerV3 (avsn.agent)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
