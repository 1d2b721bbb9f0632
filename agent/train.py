"""``avsn-train agent ...``: train DreamerV3 on a gymnasium task, benchmark it, or plot learning curves.

    avsn-train agent --env CartPole-v1 --steps 50000 --logdir runs/cartpole
    avsn-train agent --env CartPole-v1 --policy random --steps 20000 --logdir runs/cartpole_random
    avsn-train agent --plot runs/cartpole runs/cartpole_random --out docs/agent/cartpole.png
    avsn-train agent --bench
    avsn-train agent --eval runs/cartpole/policy.pt --env CartPole-v1 --episodes 20

Rerunning a training command with the same ``--logdir`` resumes from its checkpoint. DreamerV3
settings: ``--preset`` (size1m, size12m, ...) and ``--set key=value`` (e.g. ``--set opt.lr=1e-4``).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

import torch

from avsn.checkpoint import seed_everything
from avsn.cli_help import HelpParser
from avsn.config import ConfigError, to_dict

from .curriculum import train_presets
from .train_config import TrainConfig
from .trainer import Trainer

log = logging.getLogger("avsn.agent")


def build_parser() -> argparse.ArgumentParser:
    d = TrainConfig()
    p = HelpParser(prog="avsn-train agent", description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default=d.env, help="gymnasium id (or avsn-agent/PixelGoalGrid[Dense]-v1)")
    p.add_argument("--steps", type=int, default=d.steps, help="total environment steps")
    p.add_argument("--envs", type=int, default=d.envs, help="parallel environments (gymnasium.vector)")
    p.add_argument(
        "--vector",
        choices=["sync", "async"],
        default=d.vector,
        help="async: environments step in worker processes while the learner updates",
    )
    p.add_argument(
        "--worker-threads", type=int, default=d.worker_threads, help="torch threads per env worker"
    )
    p.add_argument(
        "--env-module",
        dest="env_modules",
        action="append",
        default=None,
        metavar="MODULE",
        help="module that registers --env (repeatable; avsn-train adds the AVSN environments)",
    )
    p.add_argument(
        "--device", choices=["auto", "cpu", "cuda"], default=d.device, help="auto: CUDA when present"
    )
    p.add_argument("--train-ratio", type=float, default=d.train_ratio, help="replayed steps per env step")
    p.add_argument("--preset", default=d.preset, help="DreamerV3 size preset (presets.yaml)")
    p.add_argument(
        "--train-preset",
        default=None,
        help="training preset (train_presets.yaml, e.g. avsn): its settings become these options' defaults",
    )
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--logdir", default=d.logdir)
    p.add_argument("--replay-size", type=int, default=d.replay_size)
    p.add_argument("--prefill", type=int, default=d.prefill)
    p.add_argument("--log-every", type=int, default=d.log_every)
    p.add_argument("--save-every", type=float, default=d.save_every_s, help="seconds between checkpoints")
    p.add_argument("--policy", choices=["dreamer", "random"], default=d.policy)
    p.add_argument("--threads", type=int, default=d.threads, help="the learner's torch intra-op threads")
    p.add_argument("--tensorboard", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--bench", action="store_true", help="run the speed benchmark (avsn.agent.bench) instead")
    p.add_argument("--plot", nargs="+", metavar="LOGDIR", help="plot learning curves of these runs instead")
    p.add_argument("--out", default="learning_curve.png", help="figure path for --plot")
    p.add_argument("--threshold", type=float, default=None, help="success threshold line for --plot")
    p.add_argument("--title", default=None)
    p.add_argument(
        "--eval", metavar="POLICY", help="evaluate this policy file (a run's policy.pt) on --env instead"
    )
    p.add_argument("--episodes", type=int, default=20, help="episodes for --eval")
    p.add_argument("--greedy", action="store_true", help="--eval with the most probable action")
    return p


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [agent] %(levelname)s %(message)s")
    parser = build_parser()
    known, _ = parser.parse_known_args(argv)
    if known.train_preset:
        presets = train_presets()
        if known.train_preset not in presets:
            parser.error(
                f"--train-preset: unknown preset {known.train_preset!r} (known: {', '.join(presets)})"
            )
        # TrainConfig field -> option dest where they differ; options given on the command line win
        dests = {"save_every_s": "save_every"}
        parser.set_defaults(**{dests.get(k, k): v for k, v in presets[known.train_preset].items()})
    args = parser.parse_args(argv)
    if args.bench:
        from . import bench

        return bench.main([])
    if args.plot:
        from .plot import plot_runs

        plot_runs(args.plot, args.out, threshold=args.threshold, title=args.title)
        print(args.out)
        return 0
    env_modules = [*TrainConfig().env_modules, *(args.env_modules or [])]
    if args.eval:
        from .evaluate import evaluate, summary
        from .weights import load_policy_file

        _, meta = load_policy_file(args.eval)
        returns = evaluate(
            args.eval,
            args.env,
            args.episodes,
            greedy=args.greedy,
            progress=not args.no_progress,
            env_modules=env_modules,
        )
        rec = {"policy": args.eval, "env": args.env, "greedy": args.greedy, **summary(returns), **meta}
        print(json.dumps(rec))
        return 0
    tcfg = TrainConfig(
        env=args.env,
        steps=args.steps,
        envs=args.envs,
        vector=args.vector,
        worker_threads=args.worker_threads,
        env_modules=env_modules,
        device=args.device,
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
    seed_everything(tcfg.seed)  # the entry point owns global state
    torch.set_num_threads(tcfg.threads)
    try:
        trainer = Trainer(tcfg)
    except (ConfigError, ValueError) as e:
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
    try:
        summary = trainer.run()
    finally:
        trainer.close()
    log.info("done: %s", json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
