"""A training run's logs: ``metrics.jsonl`` (one line per log point) and ``episodes.jsonl`` (one line
per finished episode), optionally mirrored to TensorBoard. Every line carries ``env_steps`` and the
run's tags (a curriculum's stage); a resumed run first drops the lines written after its checkpoint.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

log = logging.getLogger("avsn.agent")

METRICS = "metrics.jsonl"
EPISODES = "episodes.jsonl"


class RunLog:
    def __init__(self, logdir: Path, tensorboard: bool = False):
        self.logdir = logdir
        self.episodes: list[dict] = []  # finished since the last log point
        self.train: list[dict[str, float]] = []  # update metrics since the last log point
        self.last_return: float | None = None
        self.tb = None
        self.want_tensorboard = tensorboard

    def truncate(self, env_steps: int) -> None:
        """Drop lines written after ``env_steps`` (a resumed run writes them again)."""
        for name in (METRICS, EPISODES):
            path = self.logdir / name
            if path.exists():
                lines = path.read_text().splitlines()
                keep = [ln for ln in lines if ln and json.loads(ln)["env_steps"] <= env_steps]
                path.write_text("".join(ln + "\n" for ln in keep))

    def write(self, head: dict, tags: dict, fps: float, gps: float) -> dict:
        """One metrics line: ``head`` (counters), the episodes and updates since the last line, rates."""
        if self.want_tensorboard and self.tb is None:
            self._open_tensorboard()
        rec: dict = {**tags, **head}
        eps = self.episodes
        if eps:
            with open(self.logdir / EPISODES, "a") as f:
                for ep in eps:
                    f.write(json.dumps({**tags, "env_steps": head["env_steps"], **ep}) + "\n")
            rec["episode/return"] = float(np.mean([e["return"] for e in eps]))
            rec["episode/return_max"] = float(np.max([e["return"] for e in eps]))
            rec["episode/length"] = float(np.mean([e["length"] for e in eps]))
            rec["episode/count"] = len(eps)
            self.last_return = rec["episode/return"]
        if self.train:
            keys = self.train[0].keys()
            rec.update({f"train/{k}": float(np.mean([m[k] for m in self.train])) for k in keys})
        rec["fps/env"] = round(fps, 2)
        rec["fps/grad_steps"] = round(gps, 4)
        with open(self.logdir / METRICS, "a") as f:
            f.write(json.dumps(rec) + "\n")
        if self.tb is not None:
            for k, v in rec.items():
                if isinstance(v, (int, float)) and k != "env_steps":
                    self.tb.add_scalar(k, v, head["env_steps"])
        self.episodes.clear()
        self.train.clear()
        return rec

    def _open_tensorboard(self) -> None:
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(self.logdir / "tb"))
        except ImportError:
            log.warning("tensorboard is not installed (pip install 'avsn[tensorboard]'); logging JSONL only")
            self.want_tensorboard = False

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()
