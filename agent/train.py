"""``avsn-train agent ...``: train DreamerV3 on a gymnasium task, benchmark it, or plot learning curves.

    avsn-train agent --env CartPole-v1 --steps 50000 --logdir runs/cartpole
    avsn-train agent --env CartPole-v1 --policy random --steps 20000 --logdir runs/cartpole_random
    avsn-train agent --plot runs/cartpole runs/cartpole_random --out docs/agent/cartpole.png
    avsn-train agent --bench
    avsn-train agent --eval runs/cartpole/checkpoint.pt --env CartPole-v1 --episodes 20

Rerunning a training command with the same ``--logdir`` resumes from its checkpoint. DreamerV3
settings: ``--preset`` (size1m, size12m, ...) and ``--set key=value`` (e.g. ``--set opt.lr=1e-4``).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

from avsn.cli_help import HelpParser
from avsn.config import ConfigError, to_dict

from .trainer import TrainConfig, Trainer

log = logging.getLogger("avsn.agent")


def build_parser() -> argparse.ArgumentParser:
    d = TrainConfig()
    p = HelpParser(prog="avsn-train agent", description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default=d.env, help="gymnasium id (or avsn-agent/PixelGoalGrid[Dense]-v1)")
    p.add_argument("--steps", type=int, default=d.steps, help="total environment steps")
    p.add_argument("--envs", type=int, default=d.envs, help="parallel environments (gymnasium.vector)")
    p.add_argument("--train-ratio", type=float, default=d.train_ratio, help="replayed steps per env step")
    p.add_argument("--preset", default=d.preset, help="DreamerV3 size preset (presets.yaml)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--logdir", default=d.logdir)
    p.add_argument("--replay-size", type=int, default=d.replay_size)
    p.add_argument("--prefill", type=int, default=d.prefill)
    p.add_argument("--log-every", type=int, default=d.log_every)
    p.add_argument("--save-every", type=float, default=d.save_every_s, help="seconds between checkpoints")
    p.add_argument("--policy", choices=["dreamer", "random"], default=d.policy)
    p.add_argument("--threads", type=int, default=d.threads, help="torch intra-op threads")
    p.add_argument("--tensorboard", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--bench", action="store_true", help="run the speed benchmark (avsn.agent.bench) instead")
    p.add_argument("--plot", nargs="+", metavar="LOGDIR", help="plot learning curves of these runs instead")
    p.add_argument("--out", default="learning_curve.png", help="figure path for --plot")
    p.add_argument("--threshold", type=float, default=None, help="success threshold line for --plot")
    p.add_argument("--title", default=None)
    p.add_argument("--eval", metavar="CHECKPOINT", help="evaluate this checkpoint on --env instead")
    p.add_argument("--episodes", type=int, default=20, help="episodes for --eval")
    p.add_argument("--greedy", action="store_true", help="--eval with the most probable action")
    return p


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [agent] %(levelname)s %(message)s")
    args = build_parser().parse_args(argv)
    if args.bench:
        from . import bench

        return bench.main([])
    if args.plot:
        from .plot import plot_runs

        plot_runs(args.plot, args.out, threshold=args.threshold, title=args.title)
        print(args.out)
        return 0
    if args.eval:
        import torch

        from .evaluate import evaluate, summary

        counters = torch.load(args.eval, map_location="cpu", weights_only=False)["counters"]
        returns = evaluate(
            args.eval, args.env, args.episodes, greedy=args.greedy, progress=not args.no_progress
        )
        rec = {"checkpoint": args.eval, "env": args.env, "greedy": args.greedy, **summary(returns)}
        rec.update(env_steps=counters["env_steps"], grad_steps=counters["grad_steps"])
        print(json.dumps(rec))
        return 0
    tcfg = TrainConfig(
        env=args.env,
        steps=args.steps,
        envs=args.envs,
        train_ratio=args.train_ratio,
        preset=args.preset,
        overrides=args.overrides,
        seed=args.seed,
        logdir=args.logdir,
        replay_size=args.replay_size,
        prefill=args.prefill,
        log_every=args.log_every,
        save_every_s=args.save_every,
        policy=args.policy,
        threads=args.threads,
        tensorboard=args.tensorboard,
        progress=not args.no_progress,
    )
    try:
        trainer = Trainer(tcfg)
    except ConfigError as e:
        print(f"avsn-train agent: {e}", file=sys.stderr)
        return 2
    log.info(
        "env %s, %d actions, obs %s",
        tcfg.env,
        trainer.num_actions,
        {k: v.kind for k, v in trainer.spec.items()},
    )
    log.info("train config %s", json.dumps(to_dict(tcfg)))
    params = sum(p.numel() for n, p in trainer.agent.named_parameters() if not n.startswith("slow_critic."))
    log.info("DreamerV3 preset %s: %d trainable parameters", tcfg.preset, params)
    summary = trainer.run()
    log.info("done: %s", json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
