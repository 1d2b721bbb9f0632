"""Environments for the learner: building the vector env, and what the learner keeps of its steps.

- :func:`make_vector_env`: ``gymnasium.vector.SyncVectorEnv`` (in this process) or
  ``AsyncVectorEnv`` (one worker process per environment, observations through shared memory),
  both with NEXT_STEP autoreset: the step after ``terminated``/``truncated`` returns the next
  episode's first observation, which is the reference's ``is_last`` -> ``is_first`` format. With
  ``async`` the learner updates while the workers step (see :class:`~.trainer.Trainer`).
- Workers are entry points of their own: :func:`_worker_env` sets their torch thread count and
  imports the modules that register the environment ids (``env_modules``: the agent layer does not
  import the environments; the command layer names them), and ignores SIGINT and SIGTERM so that a stop
  reaches only the learner, which saves and then closes them.
"""

from __future__ import annotations

import functools
import importlib
import multiprocessing
import signal
from typing import Any

import gymnasium as gym

VECTOR_MODES = ("sync", "async")


def _worker_env(
    env_id: str, kwargs: dict[str, Any], env_modules: tuple[str, ...], threads: int, worker: bool
):
    # AsyncVectorEnv also calls this in the learner's own process, once, for the spaces: only a
    # worker process (one with a parent) may change its signals and threads, else a learner that
    # switched environments mid-run (a curriculum stage) would ignore SIGTERM from then on
    if worker and multiprocessing.parent_process() is not None:
        import torch

        # the learner alone handles Ctrl-C and SIGTERM (it saves, then closes the workers)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        torch.set_num_threads(threads)  # this worker process's entry point
    for name in env_modules:
        importlib.import_module(name)
    return gym.make(env_id, **kwargs)


def make_vector_env(
    env_id: str,
    num_envs: int,
    *,
    kwargs: dict[str, Any] | None = None,
    env_modules: tuple[str, ...] = (),
    vector: str = "sync",
    worker_threads: int = 1,
) -> gym.vector.VectorEnv:
    """``num_envs`` copies of ``env_id`` (made with ``kwargs``) as one vector environment."""
    if vector not in VECTOR_MODES:
        raise ValueError(f"vector={vector!r}: expected one of {', '.join(VECTOR_MODES)}")
    if num_envs < 1:
        raise ValueError(f"envs={num_envs}: expected at least 1")
    for name in env_modules:  # registers the ids here too (and fails early, in this process)
        importlib.import_module(name)
    worker = vector == "async"
    fns = [
        functools.partial(_worker_env, env_id, dict(kwargs or {}), tuple(env_modules), worker_threads, worker)
        for _ in range(num_envs)
    ]  # partials pickle (lambdas do not): needed by 'spawn' workers and by checkpoints
    mode = gym.vector.AutoresetMode.NEXT_STEP
    if worker:
        # 'spawn': a forked child would inherit the learner's torch thread pools mid-use
        return gym.vector.AsyncVectorEnv(fns, shared_memory=True, context="spawn", autoreset_mode=mode)
    return gym.vector.SyncVectorEnv(fns, autoreset_mode=mode)


class SplitStep:
    """A vector step in two halves, :meth:`send` then :meth:`receive`, so the learner can update in
    between. An ``AsyncVectorEnv`` steps in its workers meanwhile; a ``SyncVectorEnv`` steps in
    :meth:`receive`, so both kinds give the same results in the same order."""

    def __init__(self, envs: gym.vector.VectorEnv):
        self.envs = envs
        self._pending = None

    def send(self, action) -> None:
        if self._pending is not None:
            raise RuntimeError("SplitStep.send: the previous step was not received")
        self._pending = action
        if isinstance(self.envs, gym.vector.AsyncVectorEnv):
            self.envs.step_async(action)

    def receive(self):
        action, self._pending = self._pending, None
        if action is None:
            raise RuntimeError("SplitStep.receive: no step was sent")
        if isinstance(self.envs, gym.vector.AsyncVectorEnv):
            return self.envs.step_wait()
        return self.envs.step(action)


def env_slice(info: dict, i: int) -> dict:
    """Environment ``i``'s entries of a vector env's ``info`` (nested dicts of arrays with ``_key``
    masks), as a plain dict; keys the environment did not report are left out."""
    out = {}
    for k, v in info.items():
        if k.startswith("_"):
            continue
        mask = info.get(f"_{k}")
        if mask is not None and not mask[i]:
            continue
        out[k] = env_slice(v, i) if isinstance(v, dict) else v[i]
    return out
