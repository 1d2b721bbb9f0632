"""Evaluate a trained agent through the :class:`Policy` interface (``avsn-train agent --eval POLICY``).

Runs ``episodes`` fresh episodes of a gymnasium task with ``load_policy("dreamer", checkpoint=POLICY)``
(one environment, batch 1, the same path the ``rl`` role and the evaluation runner use) and returns
their returns. Sampling (the training behaviour) or greedy (``mode``) actions.
"""

from __future__ import annotations

import importlib

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from .policy import load_policy
from .trainer import as_dict_obs


def evaluate(
    checkpoint: str,
    env_id: str,
    episodes: int = 20,
    seed: int = 10_000,
    greedy: bool = False,
    progress: bool = True,
    env_modules: tuple[str, ...] | list[str] = ("avsn.agent.gridworld",),
) -> list[float]:
    for name in env_modules:  # they register env_id
        importlib.import_module(name)
    env = gym.make(env_id)
    policy = load_policy("dreamer", checkpoint=checkpoint, greedy=greedy)
    returns = []
    for ep in tqdm(range(episodes), desc="eval", disable=not progress):
        obs, _ = env.reset(seed=seed + ep)
        policy.reset()
        total, done = 0.0, False
        while not done:
            cmd = policy.act(as_dict_obs(obs))
            obs, reward, term, trunc, _ = env.step(cmd.action_index)
            total += float(reward)
            done = term or trunc
        returns.append(total)
    env.close()
    return returns


def summary(returns: list[float]) -> dict:
    r = np.asarray(returns)
    return {
        "episodes": len(r),
        "mean": float(r.mean()),
        "std": float(r.std()),
        "min": float(r.min()),
        "max": float(r.max()),
    }
