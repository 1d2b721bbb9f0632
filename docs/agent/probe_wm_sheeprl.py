"""The goal probe of probe_wm_only.py with another implementation's world model: sheeprl's PyTorch
DreamerV3 (``dreamer_v3_5``, its ``size1m`` model ``algo=dreamer_v3_5_1M``), trained alone on the
same replay (used in README.md here, "An independent world model drops the goal too").

Not part of the package; run in the sheeprl venv of sheeprl_compare.py (avsn installed there with
``--no-deps``):

    python docs/agent/probe_wm_sheeprl.py runs/griddense_onehot_s0 1500 [HYDRA_OVERRIDE ...]

Our probe_wm_only.py settings where sheeprl has them (batch 16 x 32, lr 1e-4 with a 200-step
warm-up, a 3-stage CNN for 32 x 32 frames); everything else is sheeprl's, e.g. its encoder reads
the images as /255 - 0.5 and its decoder draws them in [0, 1], the loss summed over pixels, as
ours. Every 250 updates it prints one JSON line in the form of :func:`probe_goal_latent.latent_report`
on the same fixed probe batch: the goal's and the agent's cell read linearly from the encoder's
output and from the posterior feature (sheeprl's ``latent_states``, stoch ++ deter), and the
reconstruction's squared error on the goal's pixels.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import hydra
import numpy as np
import sheeprl
import torch
from hydra import compose, initialize_config_dir
from lightning import Fabric
from omegaconf import OmegaConf
from sheeprl.algos.dreamer_v3_5.agent import build_agent
from sheeprl.algos.dreamer_v3_5.dreamer_v3_5 import world_model_loss, world_model_loss_kwargs
from sheeprl.utils.fabric import update
from sheeprl.utils.utils import dotdict

sys.path.insert(0, str(Path(__file__).parent))
from probe_goal_latent import goal_scores, probe_batch

from avsn.agent.replay import Replay
from avsn.agent.weights import load_policy_file

NUM_ACTIONS = 4
OVERRIDES = [
    "exp=dreamer_v3_5",
    "algo=dreamer_v3_5_1M",
    "env=gym",
    "algo.cnn_keys.encoder=[rgb]",
    "algo.mlp_keys.encoder=[]",
    "algo.cnn_stages=[2,3,4]",  # 32 -> 16 -> 8 -> 4, as our enc.mults=[2,3,4]
    "algo.replay_context=0",
    "algo.optimizer.lr=1e-4",
    "algo.optimizer.warmup=200",
    "fabric.accelerator=cpu",
    "metric.log_level=0",
]


def time_first(batch: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    """Our replayed batch [B, T, ...] as sheeprl's time-first tensors [T, B, ...] (images CHW)."""
    t = lambda x: torch.from_numpy(np.ascontiguousarray(np.swapaxes(x, 0, 1)))  # noqa: E731
    actions = torch.nn.functional.one_hot(t(batch["action"]).long(), NUM_ACTIONS).float()  # [T, B, A]
    prev = torch.cat([torch.zeros_like(actions[:1]), actions[:-1]], 0)  # action[t] follows obs t
    is_first = t(batch["is_first"]).float()[..., None].clone()
    is_first[0] = 1  # every sequence starts from zero states, as in our world-model pass
    return {
        "rgb": t(batch["image"]).permute(0, 1, 4, 2, 3),  # [T, B, 3, H, W] uint8
        "prev_actions": prev,
        "is_first": is_first,
        "rewards": t(batch["reward"]).float()[..., None],
        "terminated": t(batch["is_terminal"]).float()[..., None],
    }


def loss_and_latents(world_model, cfg, data: dict[str, torch.Tensor]):
    _, b = data["is_first"].shape[:2]
    rnn = cfg.algo.world_model.recurrent_model.recurrent_state_size
    stoch = cfg.algo.world_model.stochastic_size * cfg.algo.world_model.discrete_size
    loss, latents, *_ = world_model_loss(
        world_model,
        {"rgb": data["rgb"]},
        data["prev_actions"],
        data["is_first"],
        data["rewards"],
        data["terminated"],
        torch.zeros(1, b, rnn),
        torch.zeros(1, b, stoch),
        **world_model_loss_kwargs(cfg),
        entropies=False,
    )
    return loss, latents  # latents [T, B, stoch + deter]


@torch.no_grad()
def report(world_model, cfg, probe: dict[str, np.ndarray]) -> dict:
    data = time_first(probe)
    _, latents = loss_and_latents(world_model, cfg, data)
    t, b = latents.shape[:2]
    flat = lambda x: x.transpose(0, 1).reshape(b * t, *x.shape[2:])  # noqa: E731  [B*T, ...], b-major
    tokens = world_model.encoder({"rgb": data["rgb"].float() / 255.0 - 0.5})
    rec = world_model.observation_model(latents)["rgb"]  # [T, B, 3, H, W] in [0, 1]
    img = probe["image"].reshape(b * t, *probe["image"].shape[2:])  # [N, H, W, 3]
    return goal_scores(img, flat(tokens), flat(latents), flat(rec).permute(0, 2, 3, 1))


def main() -> None:
    run, updates, extra = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
    torch.set_num_threads(1)
    torch.manual_seed(0)
    config_dir = str(Path(sheeprl.__file__).parent / "configs")
    with initialize_config_dir(config_dir=config_dir, version_base="1.3"):
        cfg = dotdict(OmegaConf.to_container(compose("config", overrides=OVERRIDES + extra), resolve=True))
    fabric = Fabric(accelerator="cpu", devices=1, precision="32-true")
    spec = load_policy_file(f"{run}/policy.pt")[0].spec
    replay = Replay(spec, 4, 200_000)
    replay.load(f"{run}/replay.npz")
    h, w, c = spec["image"].shape
    obs_space = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (c, h, w), np.uint8)})
    world_model, *_ = build_agent(fabric, (NUM_ACTIONS,), False, cfg, obs_space)
    optimizer = hydra.utils.instantiate(cfg.algo.optimizer, params=world_model.parameters(), _convert_="all")
    optimizer = fabric.setup_optimizers(optimizer)
    probe = {k: v.numpy() for k, v in probe_batch(replay).items()}
    rng, t0 = np.random.default_rng(0), time.time()
    for step in range(1, updates + 1):
        loss, _ = loss_and_latents(world_model, cfg, time_first(replay.sample(16, 32, rng)))
        update(fabric, loss, optimizer, params=list(world_model.parameters()))
        if step % 250 == 0 or step == updates:
            line = {"impl": "sheeprl dreamer_v3_5_1M", "overrides": extra, "updates": step}
            line.update({"wall_s": round(time.time() - t0), "loss": round(loss.item(), 2)})
            line.update(report(world_model, cfg, probe))
            print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main()
