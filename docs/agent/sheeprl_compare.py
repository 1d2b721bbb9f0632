"""Side-by-side speed of sheeprl's PyTorch DreamerV3 (2024 revision, ``dreamer_v3_5``, its ``size1m``
model ``algo=dreamer_v3_5_1M``) on the same CartPole-shaped batch 16 x 64 as ``avsn.agent.bench``.

Not part of the package (sheeprl needs lightning and hydra). Run in a separate venv:

    python3 -m venv /tmp/sheeprl_venv && . /tmp/sheeprl_venv/bin/activate
    pip install torch==2.13.0 && pip install --no-deps sheeprl==0.8.4
    pip install "gymnasium[classic-control]>=1.1,<2" "lightning>=2.6.1" "hydra-core>=1.3.2,<1.4" \
        torchmetrics rich python-dotenv tensorboard "opencv-python-headless<5" moviepy
    pip install --no-deps -e .      # avsn itself, to interleave both in one process
    python docs/agent/sheeprl_compare.py

Alternates one full update (world model + imagination + actor-critic, one optimizer step) of each
implementation, so that both see the same machine load, and prints the medians and their ratio, with
one torch thread.
"""

import statistics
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
from sheeprl.algos.dreamer_v3_5.dreamer_v3_5 import train
from sheeprl.algos.dreamer_v3_5.utils import Moments
from sheeprl.utils.utils import dotdict

from avsn.agent.bench import cartpole_space, random_batch
from avsn.agent.dreamer import Dreamer
from avsn.agent.dreamer_config import make_config
from avsn.agent.spaces import obs_spec

torch.set_num_threads(1)
overrides = [
    "exp=dreamer_v3_5",
    "algo=dreamer_v3_5_1M",
    "env=gym",
    "env.id=CartPole-v1",
    "algo.cnn_keys.encoder=[]",
    "algo.mlp_keys.encoder=[state]",
    "algo.replay_context=0",
    "fabric.accelerator=cpu",
    "metric.log_level=0",
]
with initialize_config_dir(config_dir=str(Path(sheeprl.__file__).parent / "configs"), version_base="1.3"):
    cfg = dotdict(OmegaConf.to_container(compose(config_name="config", overrides=overrides), resolve=True))
fabric = Fabric(accelerator="cpu", devices=1, precision="32-true")
obs_space = gym.spaces.Dict({"state": gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)})
world_model, actor, critic, target_critic, _ = build_agent(fabric, (2,), False, cfg, obs_space)
params = [*world_model.parameters(), *actor.parameters(), *critic.parameters()]
print("sheeprl dreamer_v3_5_1M trainable parameters:", sum(p.numel() for p in params))
optimizer = hydra.utils.instantiate(cfg.algo.optimizer, params=params, _convert_="all")
optimizer = fabric.setup_optimizers(optimizer)
m = cfg.algo.actor.moments
moments = Moments(m.decay, m.max, m.percentile.low, m.percentile.high)
T, B = 64, 16
g = torch.Generator().manual_seed(0)
data = {
    "state": torch.randn(T, B, 4, generator=g),
    "actions": torch.nn.functional.one_hot(torch.randint(0, 2, (T, B), generator=g), 2).float(),
    "rewards": torch.randn(T, B, 1, generator=g),
    "terminated": torch.zeros(T, B, 1),
    "truncated": torch.zeros(T, B, 1),
    "is_first": torch.zeros(T, B, 1),
}
ours = Dreamer(obs_spec(cartpole_space()), 2, make_config("size1m"))
batch = random_batch(ours.spec, 2, B, T)
ours_params = sum(p.numel() for n, p in ours.named_parameters() if "slow" not in n)
print("avsn.agent size1m trainable parameters:", ours_params)
times = {"sheeprl": [], "avsn": []}
for i in range(12):
    t0 = time.perf_counter()
    train(fabric, cfg, world_model, actor, critic, target_critic, optimizer, moments, data, None, (2,))
    t1 = time.perf_counter()
    ours.train_step(batch)
    t2 = time.perf_counter()
    if i >= 2:
        times["sheeprl"].append(t1 - t0)
        times["avsn"].append(t2 - t1)
med = {k: statistics.median(v) for k, v in times.items()}
for k, v in med.items():
    print(f"{k} full update: median {v * 1e3:.0f} ms over {len(times[k])}")
print(f"ratio avsn / sheeprl: {med['avsn'] / med['sheeprl']:.2f}")
