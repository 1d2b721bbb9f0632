"""The DreamerV3 training loop: collect from vector environments, replay, train, log, save.

Follows the reference's ``embodied/run/train.py``:

- every collection step adds one step per environment to the replay (the reference step format);
- ``train_ratio`` = replayed steps per environment step: the number of updates due after ``n`` env
  steps is kept by :class:`Ratio` (the reference's ``when.Ratio``) at ``train_ratio / (B * T)`` updates
  per env step;
- one iteration: act on the current observations, store the step, send the actions to the
  environments, run the updates that are due *while the environments step* (in worker processes
  with ``vector="async"``), then receive the next observations. A synchronous vector env steps at
  the receive, so both kinds give the same run;
- per-episode summaries (:mod:`.episode_stats`), train losses, both rates go to ``metrics.jsonl``
  (and TensorBoard when installed and asked for); the progress bar refreshes every few seconds;
- a checkpoint is written every ``save_every_s`` seconds, at the end, and on SIGINT/SIGTERM (then the
  run exits 0 saying where it is): ``checkpoint.pt`` (model, optimizer, RNG states, counters, loop
  state, the pickled environments when they can be pickled) with ``replay.npz`` beside it, and the
  weights-only ``policy.pt``. A run restarted with the same ``logdir`` resumes from it exactly (with
  picklable environments the continuation is bit-for-bit the uninterrupted run; otherwise the
  episodes in flight restart).
"""

from __future__ import annotations

import contextlib
import logging
import pickle
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from avsn.checkpoint import load_resume, restore_rng, rng_state, save_atomic, stamp
from avsn.config import from_dict, to_dict

from .collect import SplitStep, env_slice, make_vector_env
from .dreamer import Dreamer
from .dreamer_config import DreamerConfig, make_config, resumable_changes
from .episode_stats import EpisodeStats
from .guide import Guide, GuideConfig
from .progress import RateMeter, StopRequest, progress_text
from .replay import Replay
from .run_log import RunLog
from .spaces import action_size, obs_spec
from .train_config import Ratio, TrainConfig, resolve_device
from .weights import export_policy

log = logging.getLogger("avsn.agent")

CHECKPOINT = "checkpoint.pt"
POLICY = "policy.pt"
REPLAY = "replay.npz"
TRAIN_FORMAT = "avsn-dreamer-train"
TRAIN_VERSION = 2


def as_dict_obs(obs) -> dict[str, np.ndarray]:
    return dict(obs) if isinstance(obs, dict) else {"obs": obs}


def to_torch(batch: dict[str, np.ndarray], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(np.ascontiguousarray(v)).to(device) for k, v in batch.items()}


def _lidar(info_i: dict) -> np.ndarray | None:
    return info_i.get("sensors", {}).get("lidar_m")  # an AVSN environment's scan; None elsewhere


class Trainer:
    """One training run in ``tcfg.logdir``. Global RNG seeding and the learner's thread count are the
    entry point's job (:func:`avsn.checkpoint.seed_everything`, ``torch.set_num_threads``)."""

    def __init__(self, tcfg: TrainConfig, dcfg: DreamerConfig | None = None):
        self.tcfg = tcfg
        self.cfg = dcfg or make_config(tcfg.preset, tcfg.overrides)
        self.device = resolve_device(tcfg.device)
        self.logdir = Path(tcfg.logdir)
        self.rng = np.random.default_rng(tcfg.seed)  # replay sampling and the random policy
        self.act_gen = torch.Generator(self.device).manual_seed(tcfg.seed)  # the policy's samples
        self.envs = self._make_envs()
        self.spec = obs_spec(self.envs.single_observation_space)
        self.num_actions = action_size(self.envs.single_action_space)
        self.agent = Dreamer(self.spec, self.num_actions, self.cfg).to(self.device)
        self.replay = Replay(self.spec, tcfg.envs, tcfg.replay_size)
        self.batch_steps = self.cfg.batch_size * self.cfg.batch_length
        self.should_train = Ratio(tcfg.train_ratio / self.batch_steps)
        self.env_steps = self.grad_steps = self.episodes = 0
        self.agent_steps = 0  # env steps of the environments the agent drives (not a guide's)
        self.wall_s = 0.0  # accumulated over resumed sessions
        self.guide: Guide | None = None
        self.guide_outcomes = [0, 0]  # a guide's goals reached, goal attempts (kept apart: .guide)
        self.reset_loop()
        self.outcomes: list[int] = []  # the agent's goal attempts in order: 1 reached, 0 timed out
        self.reward_total = 0.0  # summed over every live step of the agent's environments
        self.log_mark = (0, 0.0)  # (agent_steps, reward_total) at the last metric line
        self.tags: dict = {}  # added to every log line (the curriculum's stage)
        self.extra: dict = {}  # a caller's plain-data state, saved and restored with the checkpoint
        self.log = RunLog(self.logdir, tcfg.tensorboard)
        self.logdir.mkdir(parents=True, exist_ok=True)

    def _make_envs(self):
        t = self.tcfg
        return make_vector_env(
            t.env,
            t.envs,
            kwargs=t.env_kwargs,
            env_modules=tuple(t.env_modules),
            vector=t.vector,
            worker_threads=t.worker_threads,
        )

    def reset_loop(self, seed: int | None = None) -> None:
        """Start new episodes in every environment (the loop state of a fresh run)."""
        obs, info = self.envs.reset(seed=self.tcfg.seed if seed is None else seed)
        e = self.tcfg.envs
        self.stepper = SplitStep(self.envs)
        self.obs = as_dict_obs(obs)
        self.lidar_m = [_lidar(env_slice(info, i)) for i in range(e)]  # what a guide steers on
        self.reward = np.zeros(e, np.float32)
        self.is_first = np.ones(e, bool)
        self.is_last = np.zeros(e, bool)
        self.is_terminal = np.zeros(e, bool)
        self.stats = [EpisodeStats() for _ in range(e)]
        self.pstate = self.agent.initial_state(e)

    # ---- one iteration -------------------------------------------------------------------------
    def act(self) -> np.ndarray:
        """Actions [E] for the current observations; stores the step in the replay."""
        if self.tcfg.policy == "random":
            action = self.rng.integers(0, self.num_actions, self.tcfg.envs)
        else:
            first = torch.from_numpy(self.is_first).to(self.device)
            act_t, self.pstate = self.agent.act(
                to_torch(self.obs, self.device), first, self.pstate, generator=self.act_gen
            )
            action = act_t.cpu().numpy()
        if self.guide is not None:
            action = self.guide.steer(action, self.obs, self.lidar_m, self.is_first)
            if self.tcfg.policy != "random":  # the agent's filter goes on from the action taken
                deter, stoch, _ = self.pstate
                self.pstate = (deter, stoch, self.agent.onehot(torch.from_numpy(action).to(self.device)))
        step = dict(self.obs)
        step.update(action=action, reward=self.reward, is_first=self.is_first, is_last=self.is_last)
        step["is_terminal"] = self.is_terminal
        step["is_guided"] = np.arange(self.tcfg.envs) < self.guided_envs
        self.replay.add(step)
        return action

    def receive(self, result) -> None:
        obs, reward, term, trunc, info = result
        self.is_first = self.is_last.copy()  # NEXT_STEP autoreset: this step was the reset
        self.obs = as_dict_obs(obs)
        self.reward = np.asarray(reward, np.float32)
        self.is_terminal = np.asarray(term, bool)
        self.is_last = self.is_terminal | np.asarray(trunc, bool)
        for i in range(self.tcfg.envs):
            info_i = env_slice(info, i)
            self.lidar_m[i] = _lidar(info_i)
            if self.is_first[i]:
                self.stats[i] = EpisodeStats()
                continue
            if self.guide is not None and self.guide.guided(i):
                events = info_i.get("events", {})
                self.guide_outcomes[0] += bool(events.get("goal_reached"))
                self.guide_outcomes[1] += bool(events.get("goal_reached") or events.get("timed_out"))
                continue
            self.stats[i].add(float(self.reward[i]), info_i, {k: v[i] for k, v in self.obs.items()})
            self.reward_total += float(self.reward[i])
            events = info_i.get("events", {})
            if events.get("goal_reached"):
                self.outcomes.append(1)
            elif events.get("timed_out"):
                self.outcomes.append(0)
            if self.is_last[i]:
                self.log.episodes.append(self.stats[i].summary())
                self.episodes += 1

    def train_due(self) -> int:
        if self.tcfg.policy == "random":
            return 0
        if self.env_steps < self.tcfg.prefill or not self.replay.can_sample(self.cfg.batch_length):
            return 0
        return self.should_train(self.env_steps)

    def train_once(self) -> dict[str, float]:
        batch = self.replay.sample(self.cfg.batch_size, self.cfg.batch_length, self.rng)
        metrics = self.agent.train_step(to_torch(batch, self.device))
        self.grad_steps += 1
        return metrics

    def iterate(self) -> None:
        """Act, send the actions, run the due updates while the environments step, receive."""
        self.stepper.send(self.act())
        self.env_steps += self.tcfg.envs
        self.agent_steps += self.tcfg.envs - self.guided_envs
        for _ in range(self.train_due()):
            self.log.train.append(self.train_once())
        self.receive(self.stepper.receive())

    # ---- checkpoints ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        try:
            envs_blob = pickle.dumps(self.envs)
        except Exception as e:  # environments holding OS resources (pybullet, worker processes)
            log.debug("environments cannot be pickled (%s): a resume starts new episodes", e)
            envs_blob = None
        return stamp(
            TRAIN_FORMAT,
            TRAIN_VERSION,
            {
                "train_config": to_dict(self.tcfg),
                "dreamer_config": to_dict(self.cfg),
                "model": self.agent.state_dict(),
                "optimizer": self.agent.opt.state_dict(),
                "rng": {
                    **rng_state(),
                    "numpy": self.rng.bit_generator.state,
                    "act": self.act_gen.get_state(),
                },
                "counters": {
                    "env_steps": self.env_steps,
                    "agent_steps": self.agent_steps,
                    "guide_outcomes": list(self.guide_outcomes),
                    "grad_steps": self.grad_steps,
                    "episodes": self.episodes,
                    "wall_s": self.wall_s,
                    "ratio_prev": self.should_train.prev,
                    "outcomes": list(self.outcomes),
                    "reward_total": self.reward_total,
                    "log_mark": list(self.log_mark),
                },
                "loop": {
                    "obs": self.obs,
                    "reward": self.reward,
                    "is_first": self.is_first,
                    "is_last": self.is_last,
                    "is_terminal": self.is_terminal,
                    "stats": self.stats,
                    "pstate": tuple(t.cpu() for t in self.pstate),
                },
                "envs": envs_blob,
                "replay_path": REPLAY,
                "extra": self.extra,
            },
        )

    def save(self) -> Path:
        """Replay, resume checkpoint and the weights-only policy file, each written atomically."""
        path = self.logdir / CHECKPOINT
        self.replay.save(self.logdir / REPLAY)
        save_atomic(self.state_dict(), path)
        export_policy(self.agent, self.logdir / POLICY, meta={"env_steps": self.env_steps})
        return path

    def load(self, path: str | Path | None = None) -> None:
        """Resume from this run's own checkpoint (it unpickles: never point it at a file from elsewhere)."""
        path = Path(path) if path else self.logdir / CHECKPOINT
        ckpt = load_resume(path, TRAIN_FORMAT, (TRAIN_VERSION,))
        saved_cfg = from_dict(DreamerConfig, ckpt["dreamer_config"])
        changes = resumable_changes(saved_cfg, self.cfg, path)
        for k, (was, now) in changes.items():  # a newer preset's schedule: taken up, and said
            log.warning("resuming %s with %s = %r (the checkpoint was trained with %r)", path, k, now, was)
        self.agent.load_state_dict(ckpt["model"])
        self.agent.load_opt_state(ckpt["optimizer"], saved_cfg.opt)
        self.replay.load(path.parent / ckpt["replay_path"])
        c = ckpt["counters"]
        self.env_steps, self.grad_steps, self.episodes = c["env_steps"], c["grad_steps"], c["episodes"]
        self.agent_steps = c.get("agent_steps", self.env_steps)  # (checkpoints before guides)
        self.guide_outcomes = list(c.get("guide_outcomes", (0, 0)))
        self.wall_s = c["wall_s"]
        self.should_train.prev = c["ratio_prev"]
        self.outcomes, self.reward_total = list(c["outcomes"]), float(c["reward_total"])
        # (checkpoints before the mark existed: count the first interval from the resume)
        steps, total = c.get("log_mark", (self.agent_steps, self.reward_total))
        self.log_mark = (int(steps), float(total))
        self.extra = ckpt["extra"]
        if ckpt["envs"] is not None:
            self.envs.close()
            self.envs = pickle.loads(ckpt["envs"])
            self.stepper = SplitStep(self.envs)
            loop = ckpt["loop"]
            self.obs, self.reward = loop["obs"], loop["reward"]
            self.is_first, self.is_last = loop["is_first"], loop["is_last"]
            self.is_terminal, self.stats = loop["is_terminal"], loop["stats"]
            self.pstate = tuple(t.to(self.device) for t in loop["pstate"])
        else:  # cannot continue the episodes in flight: start new ones
            self.reset_loop(seed=self.tcfg.seed + self.env_steps)
        r = ckpt["rng"]
        restore_rng(r)
        self.rng.bit_generator.state = r["numpy"]
        self.act_gen.set_state(r["act"])
        self.log.truncate(self.env_steps)

    def write_metrics(self, fps: float, gps: float) -> dict:
        head = {"env_steps": self.env_steps, "grad_steps": self.grad_steps, "wall_s": round(self.wall_s, 2)}
        # goal attempts so far (AVSN worlds; 0 elsewhere): visible long before a 6000-step episode ends
        goals = {"goal_attempts": len(self.outcomes), "goals_reached": int(sum(self.outcomes))}
        if self.guide is not None or any(self.guide_outcomes):
            goals.update(guide_goals=self.guide_outcomes[0], guide_attempts=self.guide_outcomes[1])
        # the learning curve between episode ends (an AVSN training episode is 6000 steps long),
        # over the agent's own environments
        steps, total = self.agent_steps - self.log_mark[0], self.reward_total - self.log_mark[1]
        self.log_mark = (self.agent_steps, self.reward_total)
        rate = {"reward_per_step": total / steps} if steps > 0 else {}
        return self.log.write({**head, "episodes": self.episodes, **goals, **rate}, self.tags, fps, gps)

    def resume_if_saved(self) -> bool:
        if not (self.logdir / CHECKPOINT).exists():
            return False
        self.load()
        log.info(
            "resumed from %s at env step %d (%d updates)",
            self.logdir / CHECKPOINT,
            self.env_steps,
            self.grad_steps,
        )
        return True

    @property
    def guided_envs(self) -> int:
        """How many environments (0 .. n-1) the guide drives now."""
        return self.guide.cfg.envs if self.guide is not None else 0

    def set_guide(self, cfg: GuideConfig | None) -> None:
        """Let a scripted guide drive environments 0 .. cfg.envs-1 from the next step on (None: none)."""
        self.guide = None if cfg is None else Guide(cfg, self.tcfg.envs)

    def switch_envs(self, env_id: str, kwargs: dict) -> None:
        """Continue with other environments (a curriculum stage): same agent, optimizer and replay;
        every environment starts a new episode."""
        self.envs.close()
        self.tcfg.env, self.tcfg.env_kwargs = env_id, dict(kwargs)
        self.envs = self._make_envs()
        if obs_spec(self.envs.single_observation_space) != self.spec:
            raise ValueError(f"{env_id}: its observation space differs from the one the agent was built for")
        self.reset_loop(seed=self.tcfg.seed + self.env_steps)

    def run(
        self,
        until_steps: int | None = None,
        stop: StopRequest | None = None,
        done: Callable[[], bool] | None = None,
    ) -> dict:
        """Train until ``until_steps`` env steps (default ``tcfg.steps``), a stop signal, or ``done()``
        (asked after every log line); always saves. A fresh trainer whose logdir holds a checkpoint
        resumes from it first."""
        from tqdm import tqdm

        if self.env_steps == 0:
            self.resume_if_saved()
        t = self.tcfg
        target = t.steps if until_steps is None else until_steps
        bar = tqdm(
            total=target,
            initial=self.env_steps,
            unit="step",
            disable=not t.progress,
            dynamic_ncols=True,
            mininterval=2.0,
        )
        meter = RateMeter()
        meter.add(self.env_steps, self.grad_steps)
        last_log = (self.env_steps, self.grad_steps, time.perf_counter())
        last_save = last_show = time.perf_counter()
        start, wall0 = time.perf_counter(), self.wall_s
        with StopRequest() if stop is None else contextlib.nullcontext(stop) as stop:
            finished = False
            while self.env_steps < target and not stop and not finished:
                before = self.env_steps
                self.iterate()
                now = time.perf_counter()
                self.wall_s = wall0 + now - start
                bar.update(self.env_steps - before)
                if self.env_steps - last_log[0] >= t.log_every:
                    dt = max(now - last_log[2], 1e-9)
                    self.write_metrics(
                        (self.env_steps - last_log[0]) / dt, (self.grad_steps - last_log[1]) / dt
                    )
                    last_log = (self.env_steps, self.grad_steps, now)
                    finished = done is not None and done()
                if now - last_show >= 2.0:
                    rates = meter.add(self.env_steps, self.grad_steps)
                    bar.set_postfix_str(
                        progress_text(self.env_steps, self.grad_steps, *rates, self.log.last_return)
                    )
                    last_show = now
                if now - last_save >= t.save_every_s:
                    self.save()
                    last_save = time.perf_counter()
            bar.close()
            path = self.save()
            stopped = stop.signal_name
        if stopped:
            print(
                f"stopped by {stopped} at env step {self.env_steps:,}; checkpoint saved to {path}; "
                "rerun the same command to resume"
            )
        return {
            "env_steps": self.env_steps,
            "grad_steps": self.grad_steps,
            "wall_s": self.wall_s,
            "stopped": stopped,
        }

    def close(self) -> None:
        self.envs.close()
        self.log.close()
