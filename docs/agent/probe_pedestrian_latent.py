"""Does the AVSN world model keep the pedestrians? The pixel grid's probe (probe_goal_latent.py,
probe_wm_only.py) on the AVSN observation (used in README.md here, "Pedestrians in the AVSN
posterior").

    python docs/agent/probe_pedestrian_latent.py collect DATA.npz --steps 6000 [--world inspection]
        [--heat none|attention]
    python docs/agent/probe_pedestrian_latent.py train DATA.npz 1500 [KEY=VALUE ...]

``collect`` drives ``goal_seek_scan`` (it sweeps the five windows, so pedestrians pass through
the view from every side) in ``AVSNEnv`` with the world's own pedestrians, no heat source (the
first curriculum stages) unless ``--heat attention`` (the full condition's heat vector and heat
channel), and stores the observations, actions and rewards with one label per
frame from the detections drawn into the fused image: whether a person box is in view, and the
horizontal third of the largest box's centre (left, middle, right).

``train`` fits a fresh world model of the ``avsn`` preset (``KEY=VALUE`` overrides it) on
batches of 16 x 32 steps sampled from those frames, alone (``Dreamer.train_step(imagine=False)``:
no actor, no imagination). Before training and every 250 updates it prints one JSON line on a
fixed probe batch of later frames: the held-out accuracy of linear read-outs of the two labels
from the encoder's output, from the posterior feature (deter ++ stoch) and from the raw heat
vector, on frames drawn so that every class is equally frequent (chance 0.5 and 0.33: most frames
have no person in view), and the reconstruction's squared error of channel 0 (grayscale, -1
inside person boxes) on person-box pixels and elsewhere.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).parent))
from probe_goal_latent import observe, readout_accuracy

from avsn.agent.dreamer import Dreamer
from avsn.agent.dreamer_config import make_config
from avsn.agent.policy import load_policy
from avsn.agent.spaces import obs_spec
from avsn.command import policy_inputs
from avsn.envs.env import AVSNEnv, observation_space
from avsn.limits import FUSED_SIZE_PX

OBS_KEYS = ("fused_image", "heat_vector", "imu", "target", "velocities", "vis_window")
MIN_BOX_PX = 4.0  # a box narrower than this in the 96 px image is not counted as in view


def frame_labels(boxes: np.ndarray) -> tuple[int, int, np.ndarray]:
    """(person in view 0/1, third of the largest box's centre 0..2 or -1, box mask [96,96] bool)
    from the detections [N,4] (x0, y0, x1, y1) in the 96 px window."""
    mask = np.zeros((FUSED_SIZE_PX, FUSED_SIZE_PX), bool)
    wide = [b for b in boxes if b[2] - b[0] >= MIN_BOX_PX]
    for x0, y0, x1, y1 in wide:
        mask[int(max(y0, 0)) : int(np.ceil(y1)), int(max(x0, 0)) : int(np.ceil(x1))] = True
    if not wide:
        return 0, -1, mask
    x0, _, x1, _ = max(wide, key=lambda b: (b[2] - b[0]) * (b[3] - b[1]))
    return 1, int(min(2, (x0 + x1) / 2 // (FUSED_SIZE_PX / 3))), mask


def collect(args) -> None:
    torch.set_num_threads(1)  # the attention heat's model runs here; one core, as in training
    env = AVSNEnv(args.world, heat=args.heat)
    policy = load_policy("goal_seek_scan")
    store = {k: [] for k in (*OBS_KEYS, "action", "reward", "is_first", "visible", "third", "box_mask")}
    obs, info = env.reset(seed=args.seed)
    policy.reset()
    first = True
    for _ in tqdm(range(args.steps), desc="collect", unit="step"):
        cmd = policy.act(policy_inputs(obs, info))
        for k in OBS_KEYS:
            store[k].append(obs[k])
        visible, third, mask = frame_labels(env.last_percept.detections.boxes)
        store["visible"].append(visible)
        store["third"].append(third)
        store["box_mask"].append(np.packbits(mask))
        store["is_first"].append(first)
        store["action"].append(int(cmd.action_index))
        obs, reward, _, truncated, info = env.step_command(cmd)
        store["reward"].append(reward)  # stored with the frame it followed: shifted below
        first = bool(truncated)
        if truncated:
            obs, info = env.reset()
            policy.reset()
    env.close()
    arrays = {k: np.asarray(v) for k, v in store.items()}
    # reward[t] is the reward on arriving at frame t (the replay's convention)
    arrays["reward"] = np.concatenate([[0.0], arrays["reward"][:-1]]).astype(np.float32)
    np.savez_compressed(args.data, **arrays)
    print(f"{args.steps} frames, person in view in {arrays['visible'].mean():.1%}, saved to {args.data}")


def balanced(y: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``y`` with every class equally often (the rarest class's count), shuffled."""
    classes = np.unique(y)
    count = min(int((y == c).sum()) for c in classes)
    idx = np.concatenate([rng.choice(np.flatnonzero(y == c), count, replace=False) for c in classes])
    return rng.permutation(idx)


def batch_at(data: dict[str, np.ndarray], starts: np.ndarray, length: int) -> dict[str, torch.Tensor]:
    idx = starts[:, None] + np.arange(length)[None]  # [B, T]
    out = {k: torch.from_numpy(data[k][idx]) for k in (*OBS_KEYS, "action", "reward", "is_first")}
    out["is_first"][:, 0] = True
    flags = torch.zeros_like(out["is_first"])
    return {**out, "is_last": flags, "is_terminal": flags, "is_guided": flags}


@torch.no_grad()
def report(model, batch, visible, third, box_mask) -> dict:
    model.eval()
    b, t = batch["is_first"].shape
    flat, tokens, deter, stoch = observe(model, batch)
    feat = model.feat(deter, stoch).reshape(b * t, -1)
    rec = model.decoder(deter.reshape(b * t, -1), stoch.reshape(b * t, -1))["fused_image"]  # [N,H,W,3]
    model.train()
    target = flat["fused_image"].float() / 255.0
    err0 = (rec[..., 0] - target[..., 0]) ** 2  # [N, H, W]
    out: dict = {"frames": int(b * t), "in_view": round(float(visible.mean()), 3)}
    rng = np.random.default_rng(2)
    pick_visible = balanced(visible, rng)
    seen = np.flatnonzero(third >= 0)
    pick_third = seen[balanced(third[seen], rng)]
    out["balanced_frames"] = [len(pick_visible), len(pick_third)]
    # the raw heat vector, the input that carries the attention model's view of the pedestrians
    # (all zeros without heat: chance)
    heat = flat["heat_vector"].float()
    with torch.enable_grad():
        for name, x in (("encoder", tokens.reshape(b * t, -1)), ("posterior", feat), ("heat_vector", heat)):
            out[f"{name}_visible_acc"] = round(readout_accuracy(x[pick_visible], visible[pick_visible]), 2)
            out[f"{name}_third_acc"] = round(readout_accuracy(x[pick_third], third[pick_third]), 2)
    box = torch.from_numpy(box_mask)
    out["ch0_err_per_box_px"] = round(float(err0[box].mean()), 4)
    out["ch0_err_per_other_px"] = round(float(err0[~box].mean()), 4)
    drawn = (target[..., 0][box].mean(), rec[..., 0][box].mean())  # the box's value, true and drawn
    out["ch0_box_value"] = [round(float(v), 3) for v in drawn]
    return out


def train(args) -> None:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    with np.load(args.data) as f:
        data = {k: f[k] for k in f.files}
    n = len(data["action"])
    spec = obs_spec(observation_space())  # every world's and heat source's
    model = Dreamer(spec, 180, make_config("avsn", args.overrides))
    # the last fifth of the frames is the probe's; training samples the rest
    split, length, rng = int(n * 0.8), 32, np.random.default_rng(0)
    probe_starts = np.arange(split, n - 16, 16)  # [B]: every frame of the last fifth
    probe = batch_at(data, probe_starts, 16)
    idx = (probe_starts[:, None] + np.arange(16)[None]).reshape(-1)
    visible, third = data["visible"][idx], data["third"][idx]
    box_mask = np.unpackbits(data["box_mask"][idx], axis=-1)[:, : FUSED_SIZE_PX**2]
    box_mask = box_mask.reshape(-1, FUSED_SIZE_PX, FUSED_SIZE_PX).astype(bool)
    t0 = time.time()
    for update in range(args.updates + 1):  # update 0: the untrained model's read-outs
        if update:
            batch = batch_at(data, rng.integers(0, split - length, 16), length)
            metrics = model.train_step(batch, imagine=False)
        if update % 250 == 0 or update == args.updates:
            line = {"overrides": args.overrides, "updates": update, "wall_s": round(time.time() - t0)}
            if update:
                line["loss/rec/fused_image"] = round(metrics["loss/rec/fused_image"], 2)
            # the line before any update leaves the training's random draws as they were, so that
            # the later lines are those of the runs logged before it was added
            with torch.random.fork_rng(enabled=update == 0):
                line.update(report(model, probe, visible, third, box_mask))
            print(json.dumps(line), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("collect")
    c.add_argument("data")
    c.add_argument("--steps", type=int, default=6000)
    c.add_argument("--world", default="inspection")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--heat", default="none", help="the heat source (none, attention)")
    t = sub.add_parser("train")
    t.add_argument("data")
    t.add_argument("updates", type=int)
    t.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    args = ap.parse_args()
    collect(args) if args.cmd == "collect" else train(args)


if __name__ == "__main__":
    main()
