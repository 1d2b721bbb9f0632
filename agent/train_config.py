"""What a training run is configured with (:class:`TrainConfig`, the fields of a train preset),
which device it runs on, and when its updates are due (:class:`Ratio`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch


@dataclass
class TrainConfig:
    env: str = "CartPole-v1"
    env_kwargs: dict[str, Any] = field(default_factory=dict)  # gym.make(env, **env_kwargs)
    # modules that register the env ids (imported here and in every worker process)
    env_modules: list[str] = field(default_factory=lambda: ["avsn.agent.gridworld"])
    steps: int = 100_000
    envs: int = 4
    vector: str = "sync"  # "async": environments step in worker processes while the learner updates
    worker_threads: int = 1  # torch threads in each environment worker
    train_ratio: float = 512.0
    preset: str = "size1m"
    overrides: list[str] = field(default_factory=list)
    seed: int = 0
    logdir: str = "runs/agent"
    replay_size: int = 1_000_000
    prefill: int = 1024  # env steps collected before the first update
    log_every: int = 1000  # env steps between metric lines
    save_every_s: float = 300.0
    policy: str = "dreamer"  # or "random": collect only, the baseline curve
    threads: int = 1  # the learner's torch threads (set by the entry point)
    device: str = "auto"  # auto: CUDA when present
    tensorboard: bool = False
    progress: bool = True


def resolve_device(name: str) -> torch.device:
    """``auto`` -> CUDA when present, else CPU; ``cuda`` without a GPU is refused by name."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name not in ("cpu", "cuda"):
        raise ValueError(f"device={name!r}: expected auto, cpu or cuda")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device='cuda': no CUDA device is available (torch.cuda.is_available() is False)")
    return torch.device(name)


class Ratio:
    """Reference ``when.Ratio``: how many events are due so that events / steps -> ``ratio``."""

    def __init__(self, ratio: float):
        self.ratio = ratio
        self.prev: float | None = None

    def __call__(self, step: int) -> int:
        if self.ratio == 0:
            return 0
        if self.prev is None:
            self.prev = step
            return 1
        repeats = int((step - self.prev) * self.ratio)
        self.prev += repeats / self.ratio
        return repeats
