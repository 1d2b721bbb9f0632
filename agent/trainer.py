"""The DreamerV3 training loop: collect from ``gymnasium.vector`` environments, replay, train, log, save.

Follows the reference's ``embodied/run/train.py``:

- every collection step adds one step per environment to the replay (the reference step format);
- ``train_ratio`` = replayed steps per environment step: the number of updates due after ``n`` env
  steps is kept by :class:`Ratio` (the reference's ``when.Ratio``) at ``train_ratio / (B * T)`` updates
  per env step;
- episodes' scores and lengths, train losses, FPS and gradient steps per second go to
  ``metrics.jsonl`` (and TensorBoard when ``tensorboard`` is installed and asked for);
- a checkpoint (``checkpoint.pt`` with model, optimizer, RNG states, counters, loop state and the
  pickled environments when they can be pickled; ``replay.npz`` beside it) is written every
  ``save_every_s`` seconds and at the end; a run restarted with the same ``--logdir`` resumes from it
  exactly (with picklable environments the continuation is bit-for-bit the uninterrupted run).

Environments run with gymnasium's NEXT_STEP autoreset: the step after ``terminated``/``truncated``
returns the first observation of the next episode (its action is ignored), which is exactly the
reference's ``is_last`` -> ``is_first`` sequence.
"""

from __future__ import annotations

import functools
import json
import logging
import os
import pickle
import random
import time
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from avsn.config import from_dict, to_dict

from . import gridworld
from .dreamer import Dreamer
from .dreamer_config import DreamerConfig, make_config
from .replay import Replay
from .spaces import action_size, obs_spec

log = logging.getLogger("avsn.agent")

CHECKPOINT = "checkpoint.pt"
REPLAY = "replay.npz"
METRICS = "metrics.jsonl"


@dataclass
class TrainConfig:
    env: str = "CartPole-v1"
    steps: int = 100_000
    envs: int = 4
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
    threads: int = 1
    tensorboard: bool = False
    progress: bool = True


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


def register_envs() -> None:
    """Make every id the agent may be given known to gymnasium: the pixel grids and avsn/*-v0."""
    gridworld.register()


def make_vector_env(env_id: str, num_envs: int) -> gym.vector.VectorEnv:
    register_envs()
    fns = [functools.partial(gym.make, env_id) for _ in range(num_envs)]  # picklable, unlike lambdas
    return gym.vector.SyncVectorEnv(fns, autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP)


def as_dict_obs(obs) -> dict[str, np.ndarray]:
    return dict(obs) if isinstance(obs, dict) else {"obs": obs}


def to_torch(batch: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in batch.items()}


class Trainer:
    def __init__(self, tcfg: TrainConfig, dcfg: DreamerConfig | None = None):
        self.tcfg = tcfg
        self.cfg = dcfg or make_config(tcfg.preset, tcfg.overrides)
        self.logdir = Path(tcfg.logdir)
        self.logdir.mkdir(parents=True, exist_ok=True)
        torch.set_num_threads(tcfg.threads)
        random.seed(tcfg.seed)
        np.random.seed(tcfg.seed)
        torch.manual_seed(tcfg.seed)
        self.rng = np.random.default_rng(tcfg.seed)
        self.envs = make_vector_env(tcfg.env, tcfg.envs)
        self.spec = obs_spec(self.envs.single_observation_space)
        self.num_actions = action_size(self.envs.single_action_space)
        self.agent = Dreamer(self.spec, self.num_actions, self.cfg)
        self.replay = Replay(self.spec, tcfg.envs, tcfg.replay_size)
        self.batch_steps = self.cfg.batch_size * self.cfg.batch_length
        self.should_train = Ratio(tcfg.train_ratio / self.batch_steps)
        self.env_steps = 0
        self.grad_steps = 0
        self.wall_s = 0.0  # accumulated over resumed sessions
        self.episodes = 0
        obs, _ = self.envs.reset(seed=tcfg.seed)
        self.obs = as_dict_obs(obs)
        e = tcfg.envs
        self.reward = np.zeros(e, np.float32)
        self.is_first = np.ones(e, bool)
        self.is_last = np.zeros(e, bool)
        self.is_terminal = np.zeros(e, bool)
        self.ep_return = np.zeros(e, np.float64)
        self.ep_length = np.zeros(e, np.int64)
        self.pstate = self.agent.initial_state(e)
        self._pending_episodes: list[tuple[float, int]] = []
        self._pending_train: list[dict[str, float]] = []
        self.tb = None

    # ---- collection ----------------------------------------------------------------------------
    def collect_step(self) -> None:
        for i in np.flatnonzero(self.is_first):
            self.ep_return[i], self.ep_length[i] = 0.0, 0
        live = ~self.is_first
        self.ep_return[live] += self.reward[live]
        self.ep_length[live] += 1
        if self.tcfg.policy == "random":
            action = self.rng.integers(0, self.num_actions, self.tcfg.envs)
        else:
            obs_t = to_torch(self.obs)
            act_t, self.pstate = self.agent.act(obs_t, torch.from_numpy(self.is_first), self.pstate)
            action = act_t.numpy()
        step = dict(self.obs)
        step.update(action=action, reward=self.reward, is_first=self.is_first, is_last=self.is_last)
        step["is_terminal"] = self.is_terminal
        self.replay.add(step)
        for i in np.flatnonzero(self.is_last):
            self._pending_episodes.append((float(self.ep_return[i]), int(self.ep_length[i])))
            self.episodes += 1
        obs, reward, term, trunc, _ = self.envs.step(action)
        self.is_first = self.is_last.copy()  # NEXT_STEP autoreset: this step was the reset
        self.obs = as_dict_obs(obs)
        self.reward = np.asarray(reward, np.float32)
        self.is_terminal = np.asarray(term, bool)
        self.is_last = np.asarray(term, bool) | np.asarray(trunc, bool)
        self.env_steps += self.tcfg.envs

    def train_due(self) -> int:
        if self.tcfg.policy == "random":
            return 0
        if self.env_steps < self.tcfg.prefill or not self.replay.can_sample(self.cfg.batch_length):
            return 0
        return self.should_train(self.env_steps)

    def train_once(self) -> dict[str, float]:
        batch = self.replay.sample(self.cfg.batch_size, self.cfg.batch_length, self.rng)
        metrics = self.agent.train_step(to_torch(batch))
        self.grad_steps += 1
        return metrics

    def iterate(self) -> None:
        """One collection step, then the updates it makes due."""
        self.collect_step()
        for _ in range(self.train_due()):
            self._pending_train.append(self.train_once())

    # ---- checkpoints ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        try:
            envs_blob = pickle.dumps(self.envs)
        except Exception as e:  # environments holding OS resources cannot be pickled
            log.warning("environments cannot be pickled (%s): a resume starts new episodes", e)
            envs_blob = None
        return {
            "format": 1,
            "train_config": to_dict(self.tcfg),
            "dreamer_config": to_dict(self.cfg),
            "spec": {k: to_dict(v) for k, v in self.spec.items()},
            "num_actions": self.num_actions,
            "model": self.agent.state_dict(),
            "optimizer": self.agent.opt.state_dict(),
            "rng": {
                "torch": torch.get_rng_state(),
                "numpy_global": np.random.get_state(),
                "numpy": self.rng.bit_generator.state,
                "python": random.getstate(),
            },
            "counters": {
                "env_steps": self.env_steps,
                "grad_steps": self.grad_steps,
                "episodes": self.episodes,
                "wall_s": self.wall_s,
                "ratio_prev": self.should_train.prev,
            },
            "loop": {
                "obs": self.obs,
                "reward": self.reward,
                "is_first": self.is_first,
                "is_last": self.is_last,
                "is_terminal": self.is_terminal,
                "ep_return": self.ep_return,
                "ep_length": self.ep_length,
                "pstate": self.pstate,
            },
            "envs": envs_blob,
            "replay_path": REPLAY,
        }

    def save(self) -> Path:
        path = self.logdir / CHECKPOINT
        self.replay.save(self.logdir / REPLAY)
        tmp = path.with_name(path.name + ".tmp")
        torch.save(self.state_dict(), tmp)
        os.replace(tmp, path)
        return path

    def load(self, path: str | Path | None = None) -> None:
        path = Path(path) if path else self.logdir / CHECKPOINT
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
        saved_cfg = from_dict(DreamerConfig, ckpt["dreamer_config"])
        if saved_cfg != self.cfg:
            raise ValueError(
                f"{path}: checkpoint was trained with another DreamerConfig; resume with its settings"
            )
        self.agent.load_state_dict(ckpt["model"])
        self.agent.opt.load_state_dict(ckpt["optimizer"])
        self.replay.load(path.parent / ckpt["replay_path"])
        c = ckpt["counters"]
        self.env_steps, self.grad_steps, self.episodes = c["env_steps"], c["grad_steps"], c["episodes"]
        self.wall_s = c["wall_s"]
        self.should_train.prev = c["ratio_prev"]
        loop = ckpt["loop"]
        self.obs, self.reward = loop["obs"], loop["reward"]
        self.is_first, self.is_last, self.is_terminal = loop["is_first"], loop["is_last"], loop["is_terminal"]
        self.ep_return, self.ep_length = loop["ep_return"], loop["ep_length"]
        self.pstate = loop["pstate"]
        if ckpt["envs"] is not None:
            self.envs.close()
            self.envs = pickle.loads(ckpt["envs"])
        else:  # cannot continue the episodes in flight: start new ones
            obs, _ = self.envs.reset(seed=self.tcfg.seed + self.env_steps)
            self.obs = as_dict_obs(obs)
            self.is_first[:] = True
            self.is_last[:] = False
            self.is_terminal[:] = False
            self.reward[:] = 0.0
        r = ckpt["rng"]
        torch.set_rng_state(r["torch"])
        np.random.set_state(r["numpy_global"])
        self.rng.bit_generator.state = r["numpy"]
        random.setstate(r["python"])
        self._truncate_metrics()

    def _truncate_metrics(self) -> None:
        """Drop metric lines written after the checkpoint (they will be written again)."""
        path = self.logdir / METRICS
        if not path.exists():
            return
        keep = [
            ln for ln in path.read_text().splitlines() if ln and json.loads(ln)["env_steps"] <= self.env_steps
        ]
        path.write_text("".join(ln + "\n" for ln in keep))

    # ---- logging -------------------------------------------------------------------------------
    def write_metrics(self, fps: float, gps: float) -> dict:
        rec: dict = {
            "env_steps": self.env_steps,
            "grad_steps": self.grad_steps,
            "wall_s": round(self.wall_s, 2),
        }
        rec["episodes"] = self.episodes
        if self._pending_episodes:
            rets = [r for r, _ in self._pending_episodes]
            rec["episode/return"] = float(np.mean(rets))
            rec["episode/return_max"] = float(np.max(rets))
            rec["episode/length"] = float(np.mean([n for _, n in self._pending_episodes]))
            rec["episode/count"] = len(rets)
        if self._pending_train:
            keys = self._pending_train[0].keys()
            rec.update({f"train/{k}": float(np.mean([m[k] for m in self._pending_train])) for k in keys})
        rec["fps/env"] = round(fps, 2)
        rec["fps/grad_steps"] = round(gps, 4)
        with open(self.logdir / METRICS, "a") as f:
            f.write(json.dumps(rec) + "\n")
        if self.tb is not None:
            for k, v in rec.items():
                if isinstance(v, (int, float)) and k != "env_steps":
                    self.tb.add_scalar(k, v, self.env_steps)
        self._pending_episodes.clear()
        self._pending_train.clear()
        return rec

    def run(self) -> dict:
        t = self.tcfg
        if (self.logdir / CHECKPOINT).exists():
            self.load()
            log.info(
                "resumed from %s at env step %d (%d updates)",
                self.logdir / CHECKPOINT,
                self.env_steps,
                self.grad_steps,
            )
        if t.tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter

                self.tb = SummaryWriter(str(self.logdir / "tb"))
            except ImportError:
                log.warning(
                    "tensorboard is not installed (pip install 'avsn[tensorboard]'); logging JSONL only"
                )
        from tqdm import tqdm

        bar = tqdm(
            total=t.steps, initial=self.env_steps, unit="step", disable=not t.progress, dynamic_ncols=True
        )
        last_log_step, last_log_time, last_grad = self.env_steps, time.perf_counter(), self.grad_steps
        last_save = time.perf_counter()
        last_return = None
        session_start = time.perf_counter()
        wall0 = self.wall_s
        while self.env_steps < t.steps:
            before = self.env_steps
            self.iterate()
            self.wall_s = wall0 + time.perf_counter() - session_start
            bar.update(self.env_steps - before)
            if self.env_steps - last_log_step >= t.log_every:
                now = time.perf_counter()
                dt = max(now - last_log_time, 1e-9)
                rec = self.write_metrics(
                    (self.env_steps - last_log_step) / dt, (self.grad_steps - last_grad) / dt
                )
                last_log_step, last_log_time, last_grad = self.env_steps, now, self.grad_steps
                last_return = rec.get("episode/return", last_return)
                bar.set_postfix(
                    ret=None if last_return is None else round(last_return, 2), upd=self.grad_steps
                )
            if time.perf_counter() - last_save >= t.save_every_s:
                self.save()
                last_save = time.perf_counter()
        bar.close()
        self.save()
        return {"env_steps": self.env_steps, "grad_steps": self.grad_steps, "wall_s": self.wall_s}
