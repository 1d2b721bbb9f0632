"""Does a pixel-grid world model keep the goal when it imagines? (used in README.md here)

    python docs/agent/probe_imagination.py runs/griddense_probs_s0

The actor learns only from imagined states. From the run's ``policy.pt`` and ``replay.npz``: 128
replayed sequences of 24 steps; the posterior over the first 8, then the prior alone over the next
16 with the replayed actions (what imagination does, with the actions that were really taken).
For imagined steps 1, 2, 4, 8 and 16 it prints, next to the posterior at the same step:

- the squared error of the decoded frame on the goal's and on the agent's pixels;
- the reward head's mean absolute error against the reward that came (progress +-0.1, step
  -0.02, goal 1);
- the accuracy of linear read-outs of the goal's and the agent's cell, from the whole feature
  and from its deterministic part alone, fitted on the posterior features of the first 64
  sequences (as ``probe_goal_latent.py`` does) and applied to the posterior and the imagined
  features of the other 64 (all figures are on those): are imagined states the states the heads
  and the actor were trained on?
- the mean absolute difference between the imagined and the posterior stochastic state.
"""

from __future__ import annotations

import sys

import numpy as np
import torch
from probe_goal_latent import AGENT_RGB, GOAL_RGB, cells, fit_readout, load_run, observe

CONTEXT, HORIZON = 8, 16
REPORT_STEPS = (1, 2, 4, 8, 16)


@torch.no_grad()
def rollouts(model, batch):
    """Posterior features [B, T, F] and stoch over all steps; imagined ones over the last HORIZON."""
    _, _, deter, stoch = observe(model, batch)
    acts = model.onehot(batch["action"])  # [B, T, A]
    d, s = deter[:, CONTEXT - 1], stoch[:, CONTEXT - 1]
    img_deter, img_stoch = [], []
    for i in range(HORIZON):
        d, s, _ = model.rssm.img_step(d, s, acts[:, CONTEXT - 1 + i])
        img_deter.append(d)
        img_stoch.append(s)
    return deter, stoch, torch.stack(img_deter, 1), torch.stack(img_stoch, 1)


@torch.no_grad()
def step_report(model, deter, stoch, images, rewards, readouts) -> dict[str, float]:
    """Decoded error on the goal's/agent's pixels, reward error and read-out accuracy for one step."""
    n = len(deter)
    rec = model.decoder(deter, stoch.reshape(n, -1))["image"]  # [N, H, W, 3]
    img = images.numpy()
    goal_px, agent_px = (img == GOAL_RGB).all(-1), (img == AGENT_RGB).all(-1)
    err = ((rec - images.float() / 255.0) ** 2).sum(-1)  # [N, H, W]
    feat = model.feat(deter, stoch)
    out = {
        "err_goal": float(err[torch.from_numpy(goal_px)].sum() / n),
        "err_agent": float(err[torch.from_numpy(agent_px)].sum() / n),
        "rew_mae": float((model.value(model.reward, feat).pred() - rewards).abs().mean()),
    }
    goal, agent = cells(goal_px), cells(agent_px)
    ok = torch.from_numpy((goal >= 0) & (agent >= 0))
    for (what, part), predict in readouts.items():
        x = feat if part == "feat" else deter
        y_ok = torch.from_numpy(goal if what == "goal" else agent)[ok]
        out[f"{what}_{part}_acc"] = float((predict(x[ok]) == y_ok).float().mean())
    return out


def main() -> None:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    run = sys.argv[1]
    model, replay = load_run(run)
    raw = replay.sample(128, CONTEXT + HORIZON, np.random.default_rng(1))
    batch = {k: torch.from_numpy(v) for k, v in raw.items()}
    deter, stoch, img_deter, img_stoch = rollouts(model, batch)
    b, t = batch["is_first"].shape
    # read-outs fitted on the posterior features of the first half of the sequences, every frame
    # that shows the square; the figures below are on the other half
    fit = b // 2
    img_all = batch["image"][:fit].reshape(fit * t, *batch["image"].shape[2:]).numpy()
    parts = {
        "feat": model.feat(deter[:fit], stoch[:fit]).reshape(fit * t, -1),
        "deter": deter[:fit].reshape(fit * t, -1),
    }
    readouts = {}
    for what, rgb in (("goal", GOAL_RGB), ("agent", AGENT_RGB)):
        y = cells((img_all == rgb).all(-1))
        ok = y >= 0
        for part, x in parts.items():
            readouts[what, part] = fit_readout(x[ok], y[ok])
    # an imagined step is only compared where no episode began since the context's last frame
    first = batch["is_first"][:, CONTEXT:].bool()
    first[:fit] = True  # the fitted half is not reported
    print(f"{run}: {b} sequences, context {CONTEXT}, imagined {HORIZON} steps (replayed actions)")
    print("cell read-outs from the whole feature (deter ++ stoch) and from deter alone")
    print("step  source     goal px err  agent px err  reward MAE  goal: feat deter  agent: feat deter"
          "  |z_img - z_post|")  # fmt: skip
    for k in REPORT_STEPS:
        i = CONTEXT + k - 1
        valid = ~first[:, :k].any(1)
        images, rewards = batch["image"][valid, i], batch["reward"][valid, i]
        post = step_report(model, deter[valid, i], stoch[valid, i], images, rewards, readouts)
        imag = step_report(model, img_deter[valid, k - 1], img_stoch[valid, k - 1], images, rewards, readouts)
        gap = float((img_stoch[valid, k - 1] - stoch[valid, i]).abs().mean())
        for name, r in (("posterior", post), ("imagined", imag)):
            print(
                f"{k:>4}  {name:<9}  {r['err_goal']:>11.2f}  {r['err_agent']:>12.2f}  {r['rew_mae']:>10.3f}"
                f"  {r['goal_feat_acc']:>10.2f} {r['goal_deter_acc']:>5.2f}"
                f"  {r['agent_feat_acc']:>11.2f} {r['agent_deter_acc']:>5.2f}"
                + (f"  {gap:.4f} ({int(valid.sum())} seqs)" if name == "imagined" else "")
            )


if __name__ == "__main__":
    main()
