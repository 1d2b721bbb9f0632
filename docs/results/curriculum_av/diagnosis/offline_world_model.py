"""Train a fresh world model offline on a run's replay, with some observation keys left out
(the diagnosis in ../README.md; no environment steps, no actor or critic).

    python docs/results/curriculum_av/diagnosis/offline_world_model.py ../data/runs/av \
        --drop fused_image --updates 3000 --lr 1e-4 > offline_3000.log
    python .../offline_world_model.py RUN --drop fused_image,imu,heat_vector,target --updates 1000
    python .../offline_world_model.py RUN --drop fused_image --standardize --updates 1000
    python .../offline_world_model.py RUN --drop fused_image --set loss_scales.rec=10 ...

Every 50 updates it prints the KL (dyn) and each reconstruction and reward loss. ``--standardize``
feeds every vector key standardized per dimension with the replay's mean and standard deviation.
The checkpoint is the run's own resume checkpoint (it unpickles): point it only at a run of this
machine.
"""

import argparse
import copy
import importlib
import time

import gymnasium as gym
import numpy as np
import torch

from avsn.agent.action_probe import r2_score
from avsn.agent.dreamer import Dreamer
from avsn.agent.dreamer_config import make_config
from avsn.agent.optim import LaProp
from avsn.agent.replay import Replay
from avsn.agent.spaces import obs_spec


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run")
    p.add_argument("--drop", default="", help="observation keys to leave out, comma-separated")
    p.add_argument("--updates", type=int, default=1000)
    p.add_argument("--lr", default="1e-4")
    p.add_argument("--standardize", action="store_true")
    p.add_argument("--set", action="append", default=[], help="a DreamerV3 setting KEY=VALUE")
    p.add_argument("--reward-lr", type=float, help="the reward head's own learning rate")
    p.add_argument(
        "--refit", action="store_true", help="at the end, fit a copy of the reward head on frozen features"
    )
    args = p.parse_args()
    torch.set_num_threads(1)
    ckpt = torch.load(f"{args.run}/checkpoint.pt", weights_only=False)
    tcfg = ckpt["train_config"]
    for module in tcfg.get("env_modules", []):
        importlib.import_module(module)
    env = gym.make(tcfg["env"], **tcfg.get("env_kwargs", {}))
    spec = obs_spec(env.observation_space)
    env.close()
    replay = Replay(spec, tcfg["envs"], tcfg["replay_size"])
    replay.load(f"{args.run}/replay.npz")
    drop = set(filter(None, args.drop.split(",")))
    kept = {k: v for k, v in spec.items() if k not in drop}
    norm = {}
    if args.standardize:
        for k, v in kept.items():
            if v.kind == "vector":
                x = replay.data[k][:, : replay.filled].reshape(-1, *v.shape).astype(np.float64)
                norm[k] = (torch.tensor(x.mean(0)).float(), torch.tensor(np.maximum(x.std(0), 1e-3)).float())
    torch.manual_seed(0)
    cfg = make_config("avsn", ["compile=false", f"opt.lr={args.lr}", *args.set])
    model = Dreamer(kept, 180, cfg)
    if args.reward_lr:
        head = {id(q) for q in model.reward.parameters()}
        rest = [
            q for n, q in model.named_parameters() if not n.startswith("slow_critic.") and id(q) not in head
        ]
        groups = [{"params": rest}, {"params": list(model.reward.parameters()), "lr": args.reward_lr}]
        o = cfg.opt
        model.opt = LaProp(groups, o.lr, o.agc, o.eps, o.beta1, o.beta2, o.warmup)
    rng = np.random.default_rng(0)
    t0 = time.time()
    for i in range(args.updates):
        sample = replay.sample(cfg.batch_size, cfg.batch_length, rng)
        batch = {k: torch.from_numpy(v) for k, v in sample.items() if k not in drop}
        for k, (mean, std) in norm.items():
            batch[k] = (batch[k] - mean) / std
        metrics = model.train_step(batch, imagine=False)
        if i % 50 == 0 or i == args.updates - 1:
            shown = {k.split("/")[-1]: round(v, 3) for k, v in metrics.items()
                     if k.startswith("loss/rec") or k in ("loss/rew", "loss/dyn")}  # fmt: skip
            print(i, shown, f"{time.time() - t0:.0f}s", flush=True)
    if args.refit:
        refit(model, {k: torch.from_numpy(v) for k, v in replay.sample(32, cfg.batch_length, rng).items()})


def refit(model: Dreamer, batch: dict) -> None:
    """R^2 of the reward from frozen posterior features: the trained head, and a copy fitted 300
    steps at lr 1e-3 on one half of the batch (scored on the other half)."""
    b, t = batch["is_first"].shape
    flat = {k: batch[k].reshape(b * t, *batch[k].shape[2:]) for k in model.spec}
    acts = batch["action"].long()
    prev = model.onehot(torch.cat([torch.zeros_like(acts[:, :1]), acts[:, :-1]], 1))
    with torch.no_grad():
        deter, stoch, _ = model.rssm.observe(
            model.encoder(flat).reshape(b, t, -1), prev, batch["is_first"].bool()
        )
        feat = model.feat(deter, stoch).reshape(b * t, -1)
    y = batch["reward"].reshape(-1).float()
    half = b * t // 2

    with torch.no_grad():
        print(
            "trained reward head, R2",
            round(r2_score(model.value(model.reward, feat[half:]).pred().numpy(), y[half:].numpy()), 3),
        )
    head = copy.deepcopy(model.reward)
    opt = LaProp(head.parameters(), lr=1e-3, warmup=0)
    for _ in range(300):
        loss = model.value(head, feat[:half]).loss(y[:half]).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        print(
            "reward head copy refitted 300 steps, held-out R2",
            round(r2_score(model.value(head, feat[half:]).pred().numpy(), y[half:].numpy()), 3),
        )


if __name__ == "__main__":
    main()
