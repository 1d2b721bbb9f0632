"""Train a fresh world model alone on a pixel-grid run's replay and watch whether it comes to keep
the goal (used in README.md here).

    python docs/agent/probe_wm_only.py runs/griddense_v3_s0 1500 [KEY=VALUE ...] [--goal-rgb R,G,B
        [--repaint both|input|target]] [--hide-agent | --hide-agent-for N] [--preset size12m]

The world model of the v2/v3 command (size1m unless ``--preset``; batch 16 x 32, lr 1e-4, 3-stage
CNN), changed by the ``KEY=VALUE`` overrides, trains on batches sampled from the run's
``replay.npz`` (no actor, no critic, no imagination: ``Dreamer.train_step(imagine=False)``).
Before the first update and every 250 updates it prints one JSON line with
:func:`probe_goal_latent.latent_report` on a fixed batch: can the goal's cell be read from the
posterior (and from its deter and stoch halves apart: ``deter_goal_acc``, ``stoch_goal_acc``),
and how much of the reconstruction error is on the goal's pixels. The batch is the config's
(16 x 32 unless ``batch_size=`` / ``batch_length=`` say otherwise).
``--goal-rgb`` first repaints the goal in every replayed frame: a diagnostic of the goal's contrast
against the floor (the environment is not changed). ``--repaint input`` shows the new colour to the
encoder only (the decoder's target keeps the green goal), ``--repaint target`` the other way round.
``--hide-agent`` paints the floor over the agent in the decoder's target only (nothing but the
goal is left to draw); ``--hide-agent-for N`` does so for the first N updates, then shows the agent
again (does a goal learned first stay?). ``--save PATH`` keeps the world model and its optimizer
after the last update, ``--load PATH`` continues from it, and ``--freeze enc|rssm|dec`` keeps those
parts fixed from this run's first update (which part gives the goal up once the agent is drawn?);
``--freeze-for N`` frees them again after N updates (a decoder that first learns to read the
untrained code, as the probabilities latent's decoder does).
``--imagine`` adds to each line what ``probe_imagination.py`` measures, on its own fixed batch: the
squared error on the agent's and the goal's pixels of the frames decoded from the prior alone,
1, 4 and 8 steps after the posterior's last (``imag_err_agent_k``, ``imag_err_goal_k``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
import probe_goal_latent
import probe_imagination
from probe_goal_latent import latent_report, probe_batch

from avsn.agent import gridworld
from avsn.agent.dreamer import Dreamer
from avsn.agent.dreamer_config import make_config
from avsn.agent.replay import Replay
from avsn.agent.weights import load_policy_file

V3 = ["batch_length=32", "opt.lr=1.0e-4", "opt.warmup=200", "enc.mults=[2,3,4]", "dec.mults=[2,3,4]",
      "opt.reward_lr=1.0e-3"]  # fmt: skip


FREEZABLE = {"enc": "encoder", "rssm": "rssm", "dec": "decoder"}


def parse_rgb(text: str) -> tuple[int, int, int]:
    parts = text.split(",")
    if len(parts) != 3 or not all(p.strip().isdigit() and int(p) <= 255 for p in parts):
        raise argparse.ArgumentTypeError(f"expected three values 0..255 like 240,40,240, got {text!r}")
    r, g, b = (int(p) for p in parts)
    return r, g, b


def repainting(fn, seen: tuple[int, int, int], shown: tuple[int, int, int]):
    """``fn`` of an observation dict, with the pixels of colour ``seen`` painted ``shown`` in its
    image first."""

    def painted(obs: dict[str, torch.Tensor]):
        image = obs["image"].clone()  # [N, H, W, 3] uint8
        seen_px, shown_px = (torch.tensor(c, dtype=image.dtype) for c in (seen, shown))
        image[(image == seen_px).all(-1)] = shown_px
        return fn({**obs, "image": image})

    return painted


def imagined_errors(model, batch: dict[str, torch.Tensor]) -> dict[str, float]:
    """Squared error on the agent's and the goal's pixels of frames decoded from the prior, 1, 4
    and 8 steps after the posterior's last; sequences where an episode began meanwhile are left out."""
    was_training = model.training
    model.eval()
    _, _, img_deter, img_stoch = probe_imagination.rollouts(model, batch)
    model.train(was_training)
    context, out = probe_imagination.CONTEXT, {}
    first = batch["is_first"][:, context:].bool()
    for k in (1, 4, 8):
        valid = ~first[:, :k].any(1)
        i = context + k - 1
        r = probe_imagination.step_report(
            model, img_deter[valid, k - 1], img_stoch[valid, k - 1], batch["image"][valid, i],
            batch["reward"][valid, i], {},
        )  # fmt: skip
        out[f"imag_err_agent_{k}"] = round(r["err_agent"], 2)
        out[f"imag_err_goal_{k}"] = round(r["err_goal"], 2)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="a PixelGoalGridDense-v1 run folder (policy.pt, replay.npz)")
    ap.add_argument("updates", type=int)
    ap.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help="world-model settings")
    ap.add_argument("--preset", default="size1m", help="the size preset the overrides apply to")
    ap.add_argument(
        "--hide-agent",
        action="store_true",
        help="the decoder's target shows floor where the agent is (the encoder still sees it)",
    )
    ap.add_argument(
        "--hide-agent-for",
        type=int,
        metavar="N",
        help="as --hide-agent, for the first N updates only (then the agent is drawn again)",
    )
    ap.add_argument("--save", metavar="PATH", help="save the world model and optimizer after the last update")
    ap.add_argument("--load", metavar="PATH", help="start from a --save file (update count continues)")
    ap.add_argument(
        "--freeze",
        nargs="+",
        default=[],
        choices=FREEZABLE,
        help="parts of the world model that are not updated (from the first update of this run)",
    )
    ap.add_argument("--freeze-for", type=int, metavar="N", help="--freeze for the first N updates only")
    ap.add_argument("--goal-rgb", type=parse_rgb, help="repaint the goal in the replay, e.g. 240,40,240")
    ap.add_argument(
        "--repaint",
        choices=("both", "input", "target"),
        default="both",
        help="where --goal-rgb applies: the encoder's input and the decoder's target (both), or one",
    )
    ap.add_argument("--imagine", action="store_true", help="also score frames decoded from the prior")
    args = ap.parse_args()
    if args.freeze_for and not args.freeze:
        ap.error("--freeze-for N: says when --freeze ends, and no --freeze was given")
    if args.repaint != "both" and not args.goal_rgb:
        ap.error(f"--repaint {args.repaint}: says where --goal-rgb applies, and no --goal-rgb was given")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    spec = load_policy_file(f"{args.run}/policy.pt")[0].spec
    replay = Replay(spec, 4, 200_000)
    replay.load(f"{args.run}/replay.npz")
    green = gridworld.GOAL_RGB
    if args.goal_rgb and args.repaint != "input":  # the replay is the decoder's target
        images = replay.data["image"]  # [E, slots, H, W, 3]
        images[(images == green).all(-1)] = args.goal_rgb
        probe_goal_latent.GOAL_RGB = args.goal_rgb  # the read-out finds the goal by its colour
    cfg = make_config(args.preset, V3 + args.overrides)  # batch 16 x 32 unless overridden
    model = Dreamer(spec, 4, cfg)
    start = 0
    if args.load:  # our own --save file (optimizer state included): a full unpickle
        saved = torch.load(args.load, weights_only=False)
        model.load_state_dict(saved["model"])
        model.opt.load_state_dict(saved["opt"])
        start = saved["update"]
    for part in args.freeze:
        getattr(model, FREEZABLE[part]).requires_grad_(False)
    if args.goal_rgb and args.repaint != "both":  # the encoder sees the other colour than the replay
        seen, shown = (green, args.goal_rgb) if args.repaint == "input" else (args.goal_rgb, green)
        model.train_fns["encode"] = repainting(model.encoder, seen, shown)
    decode = model.train_fns["decode"]
    paint = repainting(lambda obs: obs, gridworld.AGENT_RGB, gridworld.FLOOR_RGB)
    if args.hide_agent or args.hide_agent_for:
        model.train_fns["decode"] = lambda deter, stoch, obs: decode(deter, stoch, paint(obs))
    probe, rng, t0 = probe_batch(replay), np.random.default_rng(0), time.time()
    if args.imagine:
        steps = probe_imagination.CONTEXT + probe_imagination.HORIZON
        imag_raw = replay.sample(128, steps, np.random.default_rng(1))
        imag_probe = {k: torch.from_numpy(v) for k, v in imag_raw.items()}
    for update in range(start, start + args.updates + 1):  # the first line: before this run's updates
        if update > start:
            raw = replay.sample(cfg.batch_size, cfg.batch_length, rng)
            batch = {k: torch.from_numpy(v) for k, v in raw.items()}
            metrics = model.train_step(batch, imagine=False)
        if update == args.hide_agent_for:
            model.train_fns["decode"] = decode
        if update == args.freeze_for:
            for part in args.freeze:
                getattr(model, FREEZABLE[part]).requires_grad_(True)
        if update == start or update % 250 == 0 or update == start + args.updates:
            line = {"preset": args.preset, "overrides": args.overrides, "goal_rgb": args.goal_rgb}
            line.update({"patch": os.environ["PATCH"]} if "PATCH" in os.environ else {})  # probe_wm_patched
            line["repaint"] = args.repaint
            line["hide_agent"] = args.hide_agent
            line["hide_agent_for"] = args.hide_agent_for
            line.update({"load": args.load, "freeze": args.freeze} if args.load or args.freeze else {})
            line.update({"freeze_for": args.freeze_for} if args.freeze_for else {})
            line["updates"] = update
            line["wall_s"] = round(time.time() - t0)
            if update > start:
                line["loss/rec/image"] = round(metrics["loss/rec/image"], 2)
                for key in ("loss/retgo", "loss/deterdec"):  # the losses probe_wm_patched adds
                    line.update({key: round(metrics[key], 3)} if key in metrics else {})
            # the line before any update leaves the training's random draws as they were, so that
            # the later lines are those of the runs logged before it was added
            with torch.random.fork_rng(enabled=update == start):
                line.update(latent_report(model, probe, model.train_fns["encode"]))
                if args.imagine:
                    line.update(imagined_errors(model, imag_probe))
            print(json.dumps(line), flush=True)
    if args.save:
        torch.save({"model": model.state_dict(), "opt": model.opt.state_dict(), "update": update}, args.save)


if __name__ == "__main__":
    main()
