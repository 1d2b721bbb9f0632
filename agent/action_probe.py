"""Does the world model know what the action does? ``python -m avsn.agent.action_probe RUN_DIR``

From the posterior states of the run's environments at its last checkpoint, imagine one step under
every action and report how much the predicted reward varies across actions; beside it, what the
replay says: the mean reward that followed each group of actions (AVSN's 180 actions by speed,
heading offset and pan; other action spaces by action). A world model whose predicted reward
ignores the action gives the actor nothing to learn from (every imagined advantage is the same),
which is where the first AVSN curriculum attempt stood after 1.2k updates
(docs/results/curriculum_av).

Second, what the posterior state carries (:func:`posterior_reads`): on sequences from the replay,
how much of each non-image observation key the decoder recovers from the posterior state (R^2 in
the decoder's symlog space for vectors, accuracy against always guessing the commonest class for
discrete keys), how much of the reward the reward head recovers, and, as the ceiling, how much a
least-squares fit recovers from the step's own observation vectors. A reward that the step's
observation explains but the reward head does not is a world model that has not yet learned to
read its inputs.

The checkpoint is the run's own resume checkpoint (it unpickles): point this only at a run folder
this machine's training wrote.
"""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from avsn import action_codec
from avsn.checkpoint import load_resume
from avsn.cli_help import HelpParser
from avsn.config import from_dict

from .dreamer import Dreamer
from .dreamer_config import DreamerConfig
from .nets import symlog
from .spaces import action_size, obs_spec
from .trainer import CHECKPOINT, REPLAY, TRAIN_FORMAT, TRAIN_VERSION


def action_groups(num_actions: int) -> dict[str, np.ndarray]:
    """Group name -> the group of each action index (AVSN's codec fields, else the index itself)."""
    if num_actions != action_codec.NUM_ACTIONS:
        return {"action": np.arange(num_actions)}
    acts = [action_codec.decode(i) for i in range(num_actions)]
    return {f: np.array([getattr(a, f) for a in acts]) for f in ("speed_i", "heading_i", "pan_i")}


def predicted_spread(agent: Dreamer, deter: torch.Tensor, stoch: torch.Tensor) -> np.ndarray:
    """Predicted reward [E, A] one imagined step after each of the A actions, from E states."""
    e, a = deter.shape[0], agent.num_actions
    with torch.no_grad():
        d = deter.repeat_interleave(a, 0)
        s = stoch.repeat_interleave(a, 0)
        d, s, _ = agent.rssm.img_step(d, s, agent.onehot(torch.arange(a).repeat(e)))
        return agent.value(agent.reward, agent.feat(d, s)).pred().reshape(e, a).numpy()


def replay_means(replay_path: Path, groups: dict[str, np.ndarray]) -> dict[str, list[float]]:
    """Per group: the mean reward of the step that followed an action of that group (replay [E, T])."""
    z = np.load(replay_path)
    reward, action, first = z["data/reward"], z["data/action"], z["data/is_first"]
    n = int(np.asarray(z["filled"]).max()) if "filled" in z.files else reward.shape[1]
    nxt, act = reward[:, 1:n].ravel(), action[:, : n - 1].ravel()
    keep = ~first[:, 1:n].ravel()  # a reset step's reward does not follow the action before it
    nxt, act = nxt[keep], act[keep].astype(int)
    return {name: [float(nxt[g[act] == k].mean()) for k in np.unique(g)] for name, g in groups.items()}


def replay_windows(replay_path: Path, count: int, length: int, rng: np.random.Generator) -> dict:
    """``count`` windows [B, T] of every stored key, in time order (a wrapped ring starts at ``pos``);
    ``T`` is ``length``, or the stored steps per stream when fewer."""
    with np.load(replay_path) as z:
        data = {k[len("data/") :]: z[k] for k in z.files if k.startswith("data/")}
        filled, slots, pos = int(z["filled"]), int(z["slots"]), int(z["pos"])
    length = min(length, filled)
    oldest = pos if filled == slots else 0
    env = rng.integers(0, next(iter(data.values())).shape[0], count)
    start = rng.integers(0, filled - length + 1, count)
    idx = (oldest + start[:, None] + np.arange(length)[None]) % filled
    return {k: v[env[:, None], idx] for k, v in data.items()}


def r2_score(pred: np.ndarray, target: np.ndarray) -> float | None:
    """1 - SSE / total variance, pooled over the trailing dimensions of [N, D]."""
    var = ((target - target.mean(0)) ** 2).sum()
    return float(1.0 - ((pred - target) ** 2).sum() / var) if var > 0 else None  # None: constant


def posterior_reads(agent: Dreamer, batch: dict[str, np.ndarray]) -> dict:
    """What the decoder and the reward head recover from the posterior state of replayed sequences."""
    b, t = batch["is_first"].shape
    tb = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in batch.items()}
    flat = {k: tb[k].reshape(b * t, *tb[k].shape[2:]) for k in agent.spec}
    actions = tb["action"].long()
    prevact = agent.onehot(torch.cat([torch.zeros_like(actions[:, :1]), actions[:, :-1]], 1))
    with torch.no_grad():
        tokens = agent.encoder(flat).reshape(b, t, -1)
        deter, stoch, _ = agent.rssm.observe(tokens, prevact, tb["is_first"].bool())
        deter, stoch = deter.reshape(b * t, -1), stoch.reshape(b * t, *stoch.shape[2:])
        pred = agent.decoder(deter, stoch.flatten(1))
        reward = agent.value(agent.reward, agent.feat(deter, stoch)).pred().numpy()
    keys, inputs = {}, []
    for k, key in agent.spec.items():
        if key.kind == "image":
            continue
        if key.kind == "discrete":
            target = flat[k].long().numpy()
            majority = np.bincount(target, minlength=key.classes).max() / target.size
            accuracy = float((pred[k].argmax(-1).numpy() == target).mean())
            keys[k] = {"accuracy": accuracy, "majority": float(majority)}
            inputs.append(np.eye(key.classes)[target])
        else:
            target = symlog(flat[k].float().reshape(b * t, -1)).numpy()
            keys[k] = {"r2": r2_score(pred[k].numpy(), target)}
            inputs += [target, np.abs(target)]  # |x| too: a penalty on |omega| is not linear in omega
    y = batch["reward"].reshape(-1).astype(np.float64)
    x = np.concatenate([*inputs, np.ones((b * t, 1))], 1)
    half = b * t // 2  # fitted on one half, scored on the other
    coef, *_ = np.linalg.lstsq(x[:half], y[:half], rcond=None)
    return {
        "sequences": [b, t],
        "keys": keys,
        "reward_head_r2": r2_score(reward, y),
        "reward_linear_in_observation_r2": r2_score(x[half:] @ coef, y[half:]),
    }


def probe(run_dir: Path) -> dict:
    ckpt = load_resume(run_dir / CHECKPOINT, TRAIN_FORMAT, (TRAIN_VERSION,))
    tcfg = ckpt["train_config"]
    for module in tcfg.get("env_modules", []):
        importlib.import_module(module)  # registers the run's environments
    env = gym.make(tcfg["env"], **tcfg.get("env_kwargs", {}))
    try:
        spec, num_actions = obs_spec(env.observation_space), action_size(env.action_space)
    finally:
        env.close()
    agent = Dreamer(spec, num_actions, from_dict(DreamerConfig, ckpt["dreamer_config"]))
    agent.load_state_dict(ckpt["model"])
    agent.eval()
    deter, stoch, _ = ckpt["loop"]["pstate"]
    pred = predicted_spread(agent, deter, stoch)
    groups = action_groups(num_actions)
    out = {
        "run": str(run_dir),
        "env_steps": ckpt["counters"]["env_steps"],
        "updates": ckpt["counters"]["grad_steps"],
        "predicted_reward_std_across_actions": [float(x) for x in pred.std(1)],
        "predicted_reward_range": [[float(x.min()), float(x.max())] for x in pred],
        "predicted_by_group": {
            n: [float(pred[:, g == k].mean()) for k in np.unique(g)] for n, g in groups.items()
        },
    }
    if (run_dir / REPLAY).exists():
        out["replay_by_group"] = replay_means(run_dir / REPLAY, groups)
        batch = replay_windows(run_dir / REPLAY, 32, agent.cfg.batch_length, np.random.default_rng(0))
        out["posterior_reads"] = posterior_reads(agent, batch)
    return out


def _fmt_r2(r2: float | None) -> str:
    return "- (constant in the sample)" if r2 is None else f"{r2:.3f}"


def render(res: dict) -> str:
    lines = [f"{res['run']}: {res['env_steps']:,} env steps, {res['updates']:,} updates"]
    stds = ", ".join(f"{s:.3f}" for s in res["predicted_reward_std_across_actions"])
    lines.append(f"predicted reward one step ahead, std across actions per environment: {stds}")
    for name, values in res["predicted_by_group"].items():
        lines.append(f"  predicted, mean by {name}: {' '.join(f'{v:.3f}' for v in values)}")
        if "replay_by_group" in res:
            data = res["replay_by_group"][name]
            lines.append(f"  replay,    mean by {name}: {' '.join(f'{v:.3f}' for v in data)}")
    if reads := res.get("posterior_reads"):
        b, t = reads["sequences"]
        lines.append(f"what the posterior state carries ({b} x {t} replayed steps):")
        for k, r in reads["keys"].items():
            if "r2" in r:
                lines.append(f"  {k}: decoder R2 {_fmt_r2(r['r2'])}")
            else:
                lines.append(
                    f"  {k}: decoder accuracy {r['accuracy']:.3f} (commonest class {r['majority']:.3f})"
                )
        lines.append(
            f"  reward: reward head R2 {_fmt_r2(reads['reward_head_r2'])}; a linear fit on the step's "
            f"own observation vectors, held out: R2 {_fmt_r2(reads['reward_linear_in_observation_r2'])}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = HelpParser(prog="python -m avsn.agent.action_probe", description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", help="a training run's folder (its checkpoint.pt and replay.npz)")
    p.add_argument("--json", help="also write the figures to this file")
    args = p.parse_args(argv)
    run_dir = Path(args.run_dir)
    if not (run_dir / CHECKPOINT).is_file():
        print(
            f"action_probe: error: {run_dir}: no {CHECKPOINT} (expected a training run's folder)",
            file=sys.stderr,
        )
        return 2
    torch.set_num_threads(1)
    torch.manual_seed(0)  # the posterior samples its latents: the same figures on every run
    res = probe(run_dir)
    print(render(res))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
