"""Episode sources: where the evaluation runner's steps come from, one interface, two implementations.

They are named in :data:`avsn.registry.EPISODE_SOURCES` (``env``, ``sim``).

A source has ``reset(seed) -> (inputs, info)`` and ``step(cmd) -> (inputs, info)``: ``inputs`` is the
flat policy-input mapping (:func:`avsn.command.policy_inputs`), ``info`` the environment's info
dict of the contract (``sensors``, ``truth``, ``events``, ``command``, ``reward_terms``).

- :class:`EnvSource` steps :class:`avsn.envs.env.AVSNEnv` through ``step_command`` (the default):
  the same observations a learned policy would get.
- :class:`SimulatorSource` steps the simulator directly and renders no camera: for policies that
  read only the sensor keys (Nav2) it gives identical sensors and truth at a lower cost.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from avsn.action_codec import pan_chosen
from avsn.command import Command, policy_inputs


class EpisodeSource(Protocol):
    def reset(self, seed: int) -> tuple[dict[str, Any], dict[str, Any]]: ...

    def step(self, cmd: Command) -> tuple[dict[str, Any], dict[str, Any]]: ...

    def close(self) -> None: ...


def _env_settings(world, num_pedestrians, density_scale, world_seed, env_kwargs):
    return dict(
        mode="eval",
        world_seed=world_seed,
        num_pedestrians=num_pedestrians,
        density_scale=density_scale,
        **(env_kwargs or {}),
    )


class EnvSource:
    def __init__(
        self, world: str, *, num_pedestrians=None, density_scale=None, world_seed=0, env_kwargs=None
    ):
        from avsn.envs.env import AVSNEnv

        self.env = AVSNEnv(
            world, **_env_settings(world, num_pedestrians, density_scale, world_seed, env_kwargs)
        )

    def reset(self, seed: int):
        obs, info = self.env.reset(seed=int(seed))
        return policy_inputs(obs, info), info

    def step(self, cmd: Command):
        obs, _, _, _, info = self.env.step_command(cmd)
        return policy_inputs(obs, info), info

    def close(self) -> None:
        self.env.close()


class SimulatorSource:
    """The contract's info dict straight from :class:`~avsn.sim.simulator.Simulator` (no camera)."""

    def __init__(
        self, world: str, *, num_pedestrians=None, density_scale=None, world_seed=0, env_kwargs=None
    ):
        import dataclasses

        from avsn.sim.config import CurriculumConfig, EpisodeConfig, SimConfig
        from avsn.sim.layout import load_world
        from avsn.sim.simulator import Simulator

        if env_kwargs:
            raise ValueError(
                f"the simulator source renders no camera; env settings {env_kwargs} need EnvSource"
            )
        cfg = load_world(world)
        cur = cfg.curriculum
        cur = CurriculumConfig(
            density_scale=cur.density_scale if density_scale is None else float(density_scale),
            pedestrians=cur.pedestrians if num_pedestrians is None else int(num_pedestrians),
        )
        cfg = dataclasses.replace(cfg, curriculum=cur)
        sim_cfg = SimConfig(episode=EpisodeConfig(mode="eval"))
        self.sim = Simulator(cfg, sim_cfg, world_seed=world_seed, windows=())
        self._base = 0

    def reset(self, seed: int):
        r = self.sim.reset(int(seed))
        self._base = r.truth.episode
        info = self._info(r, {"linear_mps": 0.0, "angular_radps": 0.0, "vis_window": 2, "pan": 0,
                              "action_index": -1})  # fmt: skip
        return dict(info["sensors"]), info

    def step(self, cmd: Command):
        linear, angular = float(np.float32(cmd.linear_mps)), float(np.float32(cmd.angular_radps))
        panned = pan_chosen(cmd.action_index, cmd.pan)
        r = self.sim.step(linear, angular, panned=panned, windows=(), fisheye=False)
        index = -1 if cmd.action_index is None else int(cmd.action_index)
        command = {"linear_mps": linear, "angular_radps": angular, "vis_window": int(cmd.vis_window),
                   "pan": int(cmd.pan), "action_index": index}  # fmt: skip
        info = self._info(r, command)
        return dict(info["sensors"]), info

    def _info(self, r, command):
        from avsn.sim.results import step_info

        return step_info(r, command, self._base)

    def close(self) -> None:
        self.sim.close()
