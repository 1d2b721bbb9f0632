"""Diagnose a pixel-grid run's world model from its checkpoint and replay (used in README.md here).

    python docs/agent/probe_world_model.py runs/griddense_v1_s0

Prints: posterior reconstruction error; open-loop prediction error over 8 imagined steps with the
replayed actions against shuffled actions (is the model action-conditioned?); the reward and continue
heads on goal-reaching (terminal) steps against the rest; the actor's mean action probabilities; and
whether the frozen features separate terminal steps (a copy of the reward head fitted for 200 steps).
"""

import copy
import sys

import numpy as np
import torch

from avsn.agent.dreamer import Dreamer
from avsn.agent.dreamer_config import DreamerConfig
from avsn.agent.optim import LaProp
from avsn.agent.replay import Replay
from avsn.agent.spaces import ObsKey
from avsn.config import from_dict

torch.set_num_threads(1)
run = sys.argv[1]
ck = torch.load(f"{run}/checkpoint.pt", weights_only=False)
spec = {k: ObsKey(v["kind"], tuple(v["shape"]), v["classes"]) for k, v in ck["spec"].items()}
m = Dreamer(spec, ck["num_actions"], from_dict(DreamerConfig, ck["dreamer_config"]))
m.load_state_dict(ck["model"])
m.eval()
tc = ck["train_config"]
rp = Replay(spec, tc["envs"], tc["replay_size"])
rp.load(f"{run}/replay.npz")
print("counters", ck["counters"])
b = {k: torch.from_numpy(v) for k, v in rp.sample(64, 16, np.random.default_rng(0)).items()}
B, T = 64, 16
with torch.no_grad():
    flat = {k: b[k].reshape(B * T, *b[k].shape[2:]) for k in spec}
    tok = m.encoder(flat).reshape(B, T, -1)
    prev = m.onehot(torch.cat([torch.zeros_like(b["action"][:, :1]), b["action"][:, :-1]], 1))
    deter, stoch, _ = m.rssm.observe(tok[:, :8], prev[:, :8], b["is_first"][:, :8].bool())
    rec = m.decoder(deter.reshape(B * 8, -1), stoch.reshape(B * 8, -1))["image"]
    tgt = b["image"][:, :8].reshape(B * 8, *b["image"].shape[2:]).float() / 255
    print("posterior reconstruction error", ((rec - tgt) ** 2).sum((1, 2, 3)).mean().item())
    for name, acts in (
        ("replayed", b["action"][:, 7:15]),
        ("shuffled", b["action"][torch.randperm(B), 7:15]),
    ):
        torch.manual_seed(0)
        dd, ss, errs = deter[:, -1], stoch[:, -1], []
        for i in range(8):
            dd, ss, _ = m.rssm.img_step(dd, ss, m.onehot(acts[:, i]))
            img = m.decoder(dd, ss.reshape(B, -1))["image"]
            valid = ~b["is_first"][:, 8 : 9 + i].any(1)
            errs.append(((img - b["image"][:, 8 + i].float() / 255) ** 2).sum((1, 2, 3))[valid].mean().item())
        print(f"open-loop error by imagined step, {name} actions", np.round(errs, 1))
    deter, stoch, _ = m.rssm.observe(tok, prev, b["is_first"].bool())
    feat = m.feat(deter, stoch)
    rew = m.value(m.reward, feat).pred()
    con = torch.sigmoid(m.cont(feat).squeeze(-1))
    term = b["is_terminal"].bool()
    true_rew = b["reward"][term].mean()
    print(f"{int(term.sum())} terminal steps: reward head {rew[term].mean():.3f} (true {true_rew:.3f})")
    print(f"  elsewhere {rew[~term].mean():.3f}")
    print(f"  continue head {con[term].mean():.3f} on terminal steps, {con[~term].mean():.3f} elsewhere")
    print("actor mean action probabilities", m.policy_dist(feat).probs.mean((0, 1)).numpy().round(3))
head = copy.deepcopy(m.reward)
opt = LaProp(head.parameters(), lr=1e-3, warmup=0)
x, y = feat.reshape(-1, feat.shape[-1]), b["reward"].reshape(-1).float()
for _ in range(200):
    loss = m.value(head, x).loss(y).mean()
    opt.zero_grad()
    loss.backward()
    opt.step()
with torch.no_grad():
    p = m.value(head, x).pred().reshape(B, T)
print(
    f"reward-head copy fitted 200 steps on frozen features: {p[term].mean():.3f} on terminal steps,"
    f" {p[~term].mean():.3f} elsewhere"
)
