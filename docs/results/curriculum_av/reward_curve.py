"""The reward per env step of a curriculum run's current stage, from its whole start: the learning
curve inside 6000-step episodes, for runs whose metric lines predate ``reward_per_step``.

    python docs/results/curriculum_av/reward_curve.py ../data/runs/av3 --window 2000 \
        --out docs/results/curriculum_av/reward_per_step_attempt3.png --json reward_per_step_attempt3.jsonl

Reads the curriculum state saved in the run's own ``checkpoint.pt`` (its ``reward_log``: the
stage's cumulative reward against its env steps, sampled every iteration) and differences it over
windows of ``--window`` env steps. Only for a run folder this program wrote: the training
checkpoint unpickles.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from avsn.agent.trainer import CHECKPOINT, TRAIN_FORMAT, TRAIN_VERSION
from avsn.checkpoint import load_resume


def windows(log: list[tuple[int, float]], width: int, start_steps: int) -> list[dict]:
    """(env steps at the window's end, reward per step in it) for consecutive windows."""
    steps = np.array([s for s, _ in log], float)
    total = np.array([r for _, r in log], float)
    edges = np.arange(width, steps[-1] + 1, width)
    at = np.interp(edges, steps, total)
    prev = np.concatenate([[0.0], at[:-1]])
    return [{"env_steps": int(start_steps + e), "reward_per_step": round(float((a - p) / width), 4)}
            for e, a, p in zip(edges, at, prev, strict=True)]  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", help="a curriculum run folder")
    p.add_argument("--window", type=int, default=2000, help="env steps per point")
    p.add_argument("--out", help="PNG to draw")
    p.add_argument("--json", help="JSON lines to write")
    args = p.parse_args()
    ckpt = load_resume(Path(args.run) / CHECKPOINT, TRAIN_FORMAT, (TRAIN_VERSION,))
    state = ckpt["extra"]["curriculum"]
    rows = windows(state["reward_log"], args.window, state["stage_start_steps"])
    if args.json:
        Path(args.json).write_text("".join(json.dumps(r) + "\n" for r in rows))
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 3.6))
        ax.plot([r["env_steps"] for r in rows], [r["reward_per_step"] for r in rows], "-o", ms=2)
        for y, name in ((0.3805, "goal_seek_scan"), (-0.9269, "random")):  # yardstick.jsonl
            ax.axhline(y, color="gray", ls=":", lw=0.8)
            ax.text(0, y, f" {name}", va="bottom", fontsize=7, color="gray")
        ax.set_xlabel("env steps")
        ax.set_ylabel(f"reward per env step ({args.window}-step windows)")
        ax.set_title(
            f"{args.run}: stage {state['stage_index'] + 1}, {ckpt['counters']['grad_steps']} updates"
        )
        fig.tight_layout()
        fig.savefig(args.out, dpi=110)
    for r in rows[-5:]:
        print(json.dumps(r))


if __name__ == "__main__":
    main()
