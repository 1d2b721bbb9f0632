"""Does a pixel-grid world model keep the goal? (used in README.md here)

    python docs/agent/probe_goal_latent.py runs/griddense_v3_s0

From the run's ``policy.pt`` and ``replay.npz``: 128 replayed sequences of 16 steps through the
encoder and the posterior (:func:`latent_report`, which probe_wm_only.py calls as it trains).
Prints the held-out accuracy of a linear read-out of the goal's cell and of the agent's cell (25
classes, chance 0.04) from the encoder's output and from the posterior feature (deter ++ stoch)
that the actor, reward and continue heads see; and the posterior reconstruction's squared error on
the goal's and the agent's pixels, with the colour it draws on the goal's pixels.
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from avsn.agent import gridworld
from avsn.agent.replay import Replay
from avsn.agent.weights import load_policy_file

GOAL_RGB, AGENT_RGB = gridworld.GOAL_RGB, gridworld.AGENT_RGB  # GOAL_RGB: a probe may repaint it
_GRID = gridworld.PixelGoalGrid()  # the drawing of the runs probed: 5 x 5 cells of 6 px, 1 px offset


def cells(mask: np.ndarray) -> np.ndarray:
    """The grid cell (0..24) of each frame's masked square [N,H,W], -1 where it is absent."""
    out = np.full(len(mask), -1)
    for i, m in enumerate(mask):
        ys, xs = np.nonzero(m)
        if len(ys):
            row, col = ((v.mean() - _GRID.offset) // _GRID.cell for v in (ys, xs))
            out[i] = int(row) * _GRID.size + int(col)
    return out


def fit_readout(x: torch.Tensor, y: np.ndarray):
    """A linear classifier of the cell (25 classes) fitted on features ``x`` [N,F]; returns a function
    from features to predicted cells, standardising them as the fitted ones were."""
    mean, std = x.mean(0), x.std(0) + 1e-6
    target = torch.from_numpy(y).long()
    lin = torch.nn.Linear(x.shape[1], 25)
    opt = torch.optim.Adam(lin.parameters(), 1e-2)
    with torch.enable_grad():
        for _ in range(400):
            loss = torch.nn.functional.cross_entropy(lin((x - mean) / std), target)
            opt.zero_grad()
            loss.backward()
            opt.step()

    @torch.no_grad()
    def predict(feat: torch.Tensor) -> torch.Tensor:
        return lin((feat - mean) / std).argmax(-1)

    return predict


def readout_accuracy(x: torch.Tensor, y: np.ndarray) -> float:
    """Held-out accuracy of a linear classifier fitted on the first half of the frames."""
    x = (x - x.mean(0)) / (x.std(0) + 1e-6)
    n = len(y) // 2
    predict = fit_readout(x[:n], y[:n])
    return float((predict(x[n:]) == torch.from_numpy(y[n:])).float().mean())


def probe_batch(replay: Replay) -> dict[str, torch.Tensor]:
    """The fixed probe batch: 128 replayed sequences of 16 steps."""
    return {k: torch.from_numpy(v) for k, v in replay.sample(128, 16, np.random.default_rng(1)).items()}


@torch.no_grad()
def observe(model, batch: dict[str, torch.Tensor], encode=None):
    """The posterior over a replayed batch: the flattened observations (each [B*T, ...]), the
    tokens [B, T, E] and deter, stoch [B, T, ...]. ``encode`` replaces ``model.encoder``."""
    b, t = batch["is_first"].shape
    flat = {k: batch[k].reshape(b * t, *batch[k].shape[2:]) for k in model.spec}
    tokens = (encode or model.encoder)(flat).reshape(b, t, -1)
    acts = batch["action"]  # action[t] was taken after observation t
    prev = model.onehot(torch.cat([torch.zeros_like(acts[:, :1]), acts[:, :-1]], 1))
    deter, stoch, _ = model.rssm.observe(tokens, prev, batch["is_first"].bool())
    return flat, tokens, deter, stoch


@torch.no_grad()
def latent_report(model, batch: dict[str, torch.Tensor], encode=None) -> dict[str, float | list[int]]:
    """Read-out accuracies of the goal's and the agent's cell from the encoder's output and the
    posterior feature, and the posterior reconstruction's error on the goal's and agent's pixels.
    ``encode`` replaces ``model.encoder`` (a probe that changes the encoder's input)."""
    was_training = model.training
    model.eval()
    b, t = batch["is_first"].shape
    flat, tokens, deter, stoch = observe(model, batch, encode)
    feat = model.feat(deter, stoch).reshape(b * t, -1)  # [B*T, F]
    rec = model.decoder(deter.reshape(b * t, -1), stoch.reshape(b * t, -1))["image"]  # [N,H,W,3]
    model.train(was_training)
    # the two halves of the feature apart too: is the goal carried by the GRU (deter), or only
    # coded afresh at each step in the stochastic state?
    # (with a static context, rssm.context > 0, "deter" is the GRU's part and "context" the rest)
    h, ctx = model.rssm.split_deter(deter)
    parts = {"deter": h.reshape(b * t, -1), "stoch": stoch.reshape(b * t, -1)}
    if model.rssm.cfg.context:
        parts["context"] = ctx.reshape(b * t, -1)
    return goal_scores(flat["image"].numpy(), tokens.reshape(b * t, -1), feat, rec, parts)


def goal_scores(
    img: np.ndarray, tokens: torch.Tensor, feat: torch.Tensor, rec: torch.Tensor, parts: dict | None = None
) -> dict:
    """:func:`latent_report` from any world model's outputs on the frames ``img`` [N,H,W,3] uint8:
    the encoder's output ``tokens`` [N,E], the posterior feature ``feat`` [N,F] and the
    reconstruction ``rec`` [N,H,W,3] in [0, 1] (probe_wm_sheeprl.py scores sheeprl's with it);
    ``parts`` (name -> [N, F']) are further features the goal alone is read from (``NAME_goal_acc``)."""
    goal_px, agent_px = (img == GOAL_RGB).all(-1), (img == AGENT_RGB).all(-1)
    goal, agent = cells(goal_px), cells(agent_px)
    ok = (goal >= 0) & (agent >= 0)  # the agent is yellow on the goal at the end of an episode
    out: dict[str, float | list[int]] = {"frames": int(ok.sum())}
    with torch.enable_grad():
        for name, x in (("encoder", tokens), ("posterior", feat)):
            for what, y in (("goal", goal), ("agent", agent)):
                out[f"{name}_{what}_acc"] = round(readout_accuracy(x[ok], y[ok]), 2)
        with torch.random.fork_rng():  # the runs logged before these read-outs draw as they did
            for name, x in (parts or {}).items():
                out[f"{name}_goal_acc"] = round(readout_accuracy(x[ok], goal[ok]), 2)
    err = ((rec - torch.from_numpy(img).float() / 255.0) ** 2).sum(-1)  # [N,H,W]
    out["rec_err"] = round(float(err.sum((1, 2)).mean()), 2)
    out["rec_err_goal"] = round(float(err[torch.from_numpy(goal_px)].sum() / len(err)), 2)
    out["rec_err_agent"] = round(float(err[torch.from_numpy(agent_px)].sum() / len(err)), 2)
    out["goal_colour_drawn"] = (rec[torch.from_numpy(goal_px)].mean(0) * 255).round().int().tolist()
    return out


def load_run(run: str):
    """A pixel-grid run's model (from ``policy.pt``, in eval mode) and replay (4 streams)."""
    model, _ = load_policy_file(f"{run}/policy.pt")
    model.eval()
    replay = Replay(model.spec, 4, 200_000)
    replay.load(f"{run}/replay.npz")
    return model, replay


def main() -> None:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    model, replay = load_run(sys.argv[1])
    r = latent_report(model, probe_batch(replay))
    print(f"{r['frames']} frames with both squares")
    for name in ("encoder", "posterior"):
        for what in ("goal", "agent"):
            print(f"{name} -> {what} cell: held-out accuracy {r[f'{name}_{what}_acc']:.2f}")
    print(f"reconstruction error per frame: {r['rec_err']:.2f}, of which on the goal's pixels "
          f"{r['rec_err_goal']:.2f}, on the agent's {r['rec_err_agent']:.2f}")  # fmt: skip
    drawn, floor = r["goal_colour_drawn"], list(gridworld.FLOOR_RGB)
    print(f"colour drawn on the goal's pixels: {drawn} (goal {list(GOAL_RGB)}, floor {floor})")
    for name in ("deter", "stoch", "context"):
        if f"{name}_goal_acc" in r:
            print(f"{name} part of the posterior -> goal cell: held-out accuracy {r[f'{name}_goal_acc']:.2f}")


if __name__ == "__main__":
    main()
