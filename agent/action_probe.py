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


def predicted_after(agent: Dreamer, deter: torch.Tensor, stoch: torch.Tensor, actions) -> np.ndarray:
    """Predicted reward [E, K] one imagined step after each of the K ``actions``, from E states."""
    e, k = deter.shape[0], len(actions)
    with torch.no_grad():
        d = deter.repeat_interleave(k, 0)
        s = stoch.repeat_interleave(k, 0)
        d, s, _ = agent.rssm.img_step(d, s, agent.onehot(torch.as_tensor(actions).repeat(e)))
        return agent.value(agent.reward, agent.feat(d, s)).pred().reshape(e, k).numpy()


def predicted_spread(agent: Dreamer, deter: torch.Tensor, stoch: torch.Tensor) -> np.ndarray:
    """Predicted reward [E, A] one imagined step after each of the A actions, from E states."""
    return predicted_after(agent, deter, stoch, list(range(agent.num_actions)))


def replay_means(replay_path: Path, groups: dict[str, np.ndarray]) -> dict[str, list[float]]:
    """Per group: the mean reward of the step that followed an action of that group (replay [E, T])."""
    z = np.load(replay_path)
    reward, action, first = z["data/reward"], z["data/action"], z["data/is_first"]
    n = int(np.asarray(z["filled"]).max()) if "filled" in z.files else reward.shape[1]
    nxt, act = reward[:, 1:n].ravel(), action[:, : n - 1].ravel()
    keep = ~first[:, 1:n].ravel()  # a reset step's reward does not follow the action before it
    nxt, act = nxt[keep], act[keep].astype(int)
    return {name: [float(nxt[g[act] == k].mean()) for k in np.unique(g)] for name, g in groups.items()}


def stored_replay(
    replay_path: Path, keys: tuple[str, ...] | None = None
) -> tuple[dict[str, np.ndarray], int, int, int]:
    """A saved replay's arrays [E, filled, ...] by key (only ``keys`` of them when given, and those
    it holds), and its ``filled``, ``slots`` and ``pos``, without the full-capacity buffer a
    :class:`~.replay.Replay` would allocate."""
    with np.load(replay_path) as z:
        names = [k for k in z.files if k.startswith("data/") and (keys is None or k[len("data/") :] in keys)]
        data = {k[len("data/") :]: z[k] for k in names}
        return data, int(z["filled"]), int(z["slots"]), int(z["pos"])


def replay_windows(replay_path: Path, count: int, length: int, rng: np.random.Generator) -> dict:
    """``count`` windows [B, T] of every stored key, in time order (a wrapped ring starts at ``pos``);
    ``T`` is ``length``, or the stored steps per stream when fewer."""
    data, filled, slots, pos = stored_replay(replay_path)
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


def posterior(agent: Dreamer, batch: dict[str, np.ndarray]):
    """The observation keys flattened to [B*T, ...] and the posterior states [B*T, ...] of
    replayed sequences [B, T]."""
    b, t = batch["is_first"].shape
    tb = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in batch.items()}
    flat = {k: tb[k].reshape(b * t, *tb[k].shape[2:]) for k in agent.spec}
    actions = tb["action"].long()
    prevact = agent.onehot(torch.cat([torch.zeros_like(actions[:, :1]), actions[:, :-1]], 1))
    with torch.no_grad():
        tokens = agent.encoder(flat).reshape(b, t, -1)
        deter, stoch, _ = agent.rssm.observe(tokens, prevact, tb["is_first"].bool())
    return flat, deter.reshape(b * t, -1), stoch.reshape(b * t, *stoch.shape[2:])


def steering(agent: Dreamer, batch: dict[str, np.ndarray], deter, stoch, min_bearing_rad=0.5) -> dict:
    """Does the world model know that turning toward the goal pays? For replayed states whose goal
    is at least ``min_bearing_rad`` off the nose: the predicted one-step reward after each turn
    toward it minus that after the mirrored turn away (the same |turn|, so the same spin penalty),
    at the fastest speed with the window held. Beside it, the replay's own answer: the reward over
    the two steps after the turns it took toward and away (the rover's turn spreads over two).
    The turn itself earns little at once (the progress comes while driving after it), so also the
    critic's value of states facing the goal (within the bound) against the others."""
    bearing = batch["target"][..., 1]  # [B, T], radians, counter-clockwise positive like the offsets
    offsets = np.asarray(action_codec.HEADING_OFFSETS_RAD)
    straight = int(np.argmin(np.abs(offsets)))
    turns = [(straight + k, straight - k) for k in range(1, straight)]  # (left, right) mirrored
    speed = len(action_codec.SPEEDS_MPS) - 1
    acts = [action_codec.encode(speed, h, action_codec.PAN_HOLD) for pair in turns for h in pair]
    flat_bearing = bearing.reshape(-1)
    sel = np.abs(flat_bearing) >= min_bearing_rad  # the goal off the nose; ~sel: facing it
    out: dict = {"min_bearing_rad": min_bearing_rad, "states": int(sel.sum())}
    if sel.any():
        keep = torch.from_numpy(sel)
        r = predicted_after(agent, deter[keep], stoch[keep], acts).reshape(-1, len(turns), 2)
        left = flat_bearing[sel][:, None] > 0
        delta = np.where(left, r[..., 0] - r[..., 1], r[..., 1] - r[..., 0])  # [N, turns]
        out["model_toward_minus_away"] = float(delta.mean())
        out["model_share_of_states_preferring_toward"] = float((delta.mean(1) > 0).mean())
        out["model_by_turn_deg"] = {
            f"{np.degrees(offsets[lt]):.0f}": float(delta[:, i].mean()) for i, (lt, _) in enumerate(turns)
        }
    # the signal a turn toward the goal earns later: does the critic value facing the goal?
    with torch.no_grad():
        value = agent.value(agent.critic, agent.feat(deter, stoch)).pred().numpy()  # [B*T]
    for name, m in (("facing", ~sel), ("off", sel)):
        out[f"critic_value_goal_{name}"] = float(value[m].mean()) if m.any() else None
    heading = action_groups(agent.num_actions)["heading_i"][batch["action"].astype(int)][:, :-2]
    turn = np.sign(offsets[heading]) * (np.abs(offsets[heading]) < np.pi)  # the 180 deg one is neither
    side = np.sign(bearing[:, :-2]) * (np.abs(bearing[:, :-2]) >= min_bearing_rad)
    after = batch["reward"][:, 1:-1] + batch["reward"][:, 2:]
    fresh = ~(batch["is_first"][:, 1:-1] | batch["is_first"][:, 2:])
    for name, mask in (("toward", turn * side > 0), ("away", turn * side < 0)):
        m = mask & fresh
        out[f"replay_reward_2_steps_after_{name}"] = float(after[m].mean()) if m.any() else None
        out[f"replay_turns_{name}"] = int(m.sum())
    return out


def posterior_reads(agent: Dreamer, batch: dict[str, np.ndarray], flat, deter, stoch) -> dict:
    """What the decoder and the reward head recover from the posterior state of replayed sequences."""
    b, t = batch["is_first"].shape
    with torch.no_grad():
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


def load_run_agent(run_dir: Path) -> tuple[Dreamer, dict]:
    """The agent of a run's own resume checkpoint (it unpickles: only a run folder this machine
    wrote), in eval mode, and the checkpoint."""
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
    return agent, ckpt


def probe(run_dir: Path) -> dict:
    agent, ckpt = load_run_agent(run_dir)
    num_actions = agent.num_actions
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
        flat, deter, stoch = posterior(agent, batch)
        out["posterior_reads"] = posterior_reads(agent, batch, flat, deter, stoch)
        if num_actions == action_codec.NUM_ACTIONS and "target" in batch:
            out["steering"] = steering(agent, batch, deter, stoch)
    return out


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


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
    if st := res.get("steering"):
        lines.append(
            f"steering, {st['states']} replayed states with the goal >= {st['min_bearing_rad']} rad off "
            "the nose: predicted reward after a turn toward it minus the mirrored turn away"
        )
        if "model_toward_minus_away" in st:
            by = ", ".join(f"{deg} deg {v:+.3f}" for deg, v in st["model_by_turn_deg"].items())
            share = st["model_share_of_states_preferring_toward"]
            mean = st["model_toward_minus_away"]
            lines.append(f"  model: {mean:+.3f} ({by}); toward preferred in {share:.0%} of them")
        vf, vo = (_fmt(st[f"critic_value_goal_{w}"]) for w in ("facing", "off"))
        lines.append(f"  critic value of the posterior states: goal within the bound {vf}, off it {vo}")
        rt, ra = (_fmt(st[f"replay_reward_2_steps_after_{w}"]) for w in ("toward", "away"))
        lines.append(
            f"  replay: reward over the 2 steps after a turn toward {rt} ({st['replay_turns_toward']} "
            f"turns), away {ra} ({st['replay_turns_away']})"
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
