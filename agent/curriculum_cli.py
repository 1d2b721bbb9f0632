"""``avsn-train curriculum``: train through a curriculum file, resume it, or draw its Figure 4.

    avsn-train curriculum --config configs/curriculum_active_vision.yaml --logdir runs/av
    avsn-train curriculum --config configs/curriculum_yolo_depth.yaml \
        --start-from runs/av/branches/2_obstacles --logdir runs/yolo_depth   # an ablation, from a branch
    avsn-train curriculum --plot runs/av --out fig4.png      # return over the curriculum + success per stage

Rerunning the same command continues the run in ``--logdir`` from its last checkpoint (stage,
weights, optimizer, replay). Ctrl-C or SIGTERM saves and exits 0.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
from pathlib import Path

import numpy as np

from avsn.checkpoint import CheckpointFormatError, seed_everything
from avsn.cli_help import HelpParser
from avsn.config import ConfigError

from .curriculum import CurriculumError, check_curriculum, load_curriculum
from .curriculum_run import STATE, CurriculumRunner
from .weights import check_reset


def build_parser() -> argparse.ArgumentParser:
    p = HelpParser(prog="avsn-train curriculum", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", help="curriculum YAML file")
    p.add_argument("--logdir", help="run folder (resumed when it holds a checkpoint)")
    p.add_argument(
        "--start-from",
        metavar="DIR",
        help="another run's branch folder (RUN/branches/<k>_<stage>) to start from (overrides start_from)",
    )
    p.add_argument(
        "--init-weights",
        metavar="POLICY",
        help="a policy file (e.g. a milestone under policies/) whose weights a new run starts from; "
        "empty replay, fresh optimizer (a resumed run ignores it)",
    )
    p.add_argument(
        "--start-stage",
        metavar="NAME",
        help="with --init-weights: the stage a fresh run begins in (e.g. the stage after the "
        "milestone's, when a run folder was lost); a resumed run ignores it",
    )
    p.add_argument(
        "--init-reset",
        metavar="NETS",
        default="",
        help="comma-separated networks of --init-weights to leave freshly initialized (e.g. actor)",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="DreamerV3 setting over the preset's (repeatable; a resumed run may change only the schedule "
        "settings, such as opt.ac_lr or loss_scales.bc, and must repeat the ones it keeps)",
    )
    p.add_argument(
        "--threads",
        type=int,
        metavar="N",
        help="the learner's torch threads in every stage, over the stages' learner_threads (e.g. 1 "
        "while another job uses a core)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--device", choices=["auto", "cpu", "cuda"], default="auto", help="auto: CUDA when present"
    )
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--plot", metavar="LOGDIR", help="draw Figure 4 of this run instead of training")
    p.add_argument("--out", default="curriculum_return.png", help="figure path for --plot")
    return p


def _jsonl(path: Path) -> list[dict]:
    """The rows of a JSON-lines log; none while the run has not written it (a run finishes its
    first 6000-step episodes only after about 24k env steps)."""
    if not path.exists():
        return []
    return [json.loads(ln) for ln in path.read_text().splitlines() if ln]


def run_logs(logdir: Path) -> tuple[list[dict], list[dict], list[dict]]:
    """A curriculum run's episodes, stage records and metric lines; ``FileNotFoundError`` naming
    the folder when it holds no curriculum run."""
    if not (logdir / STATE).is_file():
        raise FileNotFoundError(f"{logdir}: no {STATE} here (not a curriculum run folder)")
    stages = json.loads((logdir / STATE).read_text())["stages"]
    return _jsonl(logdir / "episodes.jsonl"), stages, _jsonl(logdir / "metrics.jsonl")


def _goal_counters(lines: list[dict], at_steps: int) -> tuple[int, int]:
    """(goals reached, goal attempts) of the agent's own environments up to env step ``at_steps``:
    the run's counters on its last metric line at or before it."""
    before = [ln for ln in lines if "goal_attempts" in ln and ln["env_steps"] <= at_steps]
    return (before[-1]["goals_reached"], before[-1]["goal_attempts"]) if before else (0, 0)


def stage_summary(logdir: Path) -> list[dict]:
    """Per stage: env steps, episodes and their mean return, and the goal success over every goal
    attempt in the stage (from the metric lines' counters: a 6000-step episode holds many attempts,
    and a stage may end before its environments finish one)."""
    eps, stages, lines = run_logs(logdir)
    last_steps = lines[-1]["env_steps"] if lines else 0
    out = []
    for st in stages:
        mine = [e for e in eps if e.get("stage") == st["name"]]
        end = st["end_steps"] if st["end_steps"] is not None else max(last_steps, st["start_steps"])
        goals0, attempts0 = _goal_counters(lines, st["start_steps"])
        goals1, attempts1 = _goal_counters(lines, end)
        attempts = attempts1 - attempts0
        out.append(
            {
                "stage": st["name"],
                "env_steps": end - st["start_steps"],
                "episodes": len(mine),
                "mean_return": float(np.mean([e["return"] for e in mine])) if mine else float("nan"),
                "goal_attempts": attempts,
                "success": (goals1 - goals0) / attempts if attempts else float("nan"),
                "reason": st["reason"],
            }
        )
    return out


def plot(logdir: str | Path, out: str | Path) -> Path:
    """Figure 4 of a curriculum run: episodic returns and the reward per env step, with the stage
    starts marked, and the goal success per stage; written to ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    logdir = Path(logdir)
    eps, stages, lines = run_logs(logdir)
    rates = [(ln["env_steps"], ln["reward_per_step"]) for ln in lines if "reward_per_step" in ln]
    fig, (ax, rx, bx) = plt.subplots(1, 3, figsize=(15, 4.2), gridspec_kw={"width_ratios": [3, 2, 1]})
    if eps:
        x = np.array([e["env_steps"] for e in eps])
        y = np.array([e["return"] for e in eps])
        ax.plot(x, y, ".", alpha=0.35, label="episode")
        k = max(1, min(10, len(y) // 5))
        ax.plot(x[k - 1 :], np.convolve(y, np.ones(k) / k, "valid"), "-", label=f"mean of {k}")
    if rates:
        rx.plot(*zip(*rates, strict=True), "-", lw=0.8)
    rx.set_xlabel("env steps")
    rx.set_ylabel("reward per env step")
    rx.set_title("between metric lines (every log_every steps)", fontsize=9)
    for st in stages:
        ax.axvline(st["start_steps"], color="gray", ls="--", lw=0.8)
        rx.axvline(st["start_steps"], color="gray", ls="--", lw=0.8)
        ax.text(
            st["start_steps"],
            1.0,
            f" {st['name']}",
            rotation=90,
            va="top",
            fontsize=7,
            transform=ax.get_xaxis_transform(),
        )
    end_steps = max([ln["env_steps"] for ln in lines] + [st["end_steps"] or 0 for st in stages])
    if end_steps > 0:  # both curves over the whole run, also where no episode has finished
        ax.set_xlim(0, end_steps)
        rx.set_xlim(0, end_steps)
    ax.set_xlabel("env steps")
    ax.set_ylabel("episodic return")
    ax.set_title("Figure 4: return over the curriculum (dashed: stage starts)")
    if eps:
        ax.legend(loc="lower right", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no episode finished yet", ha="center", transform=ax.transAxes)
    summ = stage_summary(logdir)
    bx.bar(range(len(summ)), [0 if np.isnan(s["success"]) else s["success"] for s in summ])
    bx.set_xticks(range(len(summ)), [s["stage"] for s in summ], rotation=60, ha="right", fontsize=7)
    bx.set_ylim(0, 1)
    bx.set_title("goal success per stage")
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [curriculum] %(levelname)s %(message)s")
    args = build_parser().parse_args(argv)
    if args.plot:
        try:
            print(plot(args.plot, args.out))
        except FileNotFoundError as e:
            print(f"avsn-train curriculum: --plot: {e}", file=sys.stderr)
            return 2
        for row in stage_summary(Path(args.plot)):
            print(json.dumps(row))
        return 0
    if not args.config or not args.logdir:
        print("avsn-train curriculum: --config and --logdir are required (or --plot LOGDIR)", file=sys.stderr)
        return 2
    try:
        cur = load_curriculum(args.config)
        if args.overrides:
            cur = dataclasses.replace(cur, overrides=[*cur.overrides, *args.overrides])
        if args.threads is not None:
            stages = [dataclasses.replace(st, learner_threads=args.threads) for st in cur.stages]
            cur = dataclasses.replace(cur, stages=stages)
        if args.start_from:
            cur = dataclasses.replace(cur, start_from=args.start_from)
        if args.threads is not None or args.start_from:
            check_curriculum(cur, f"{args.config} (with --threads / --start-from)")
        reset = tuple(n for n in args.init_reset.split(",") if n)
        if reset and not args.init_weights:
            raise CurriculumError("--init-reset: give --init-weights too (the networks are the file's)")
        if args.init_weights:
            if args.start_from:
                raise CurriculumError("--init-weights: a run starts from a branch or from weights, not both")
            check_reset(args.init_weights, list(reset))
        start_stage = 0
        if args.start_stage is not None:
            names = [st.name for st in cur.stages]
            if args.start_stage not in names:
                raise CurriculumError(
                    f"--start-stage: {args.start_stage!r} is not a stage of {args.config} {names}"
                )
            if not args.init_weights:
                raise CurriculumError(
                    "--start-stage: give --init-weights too (a later stage starts from trained weights)"
                )
            start_stage = names.index(args.start_stage)
    except (CurriculumError, ConfigError, ValueError, OSError, CheckpointFormatError) as e:
        print(f"avsn-train curriculum: {e}", file=sys.stderr)
        return 2
    seed_everything(args.seed)  # the entry point owns global state
    try:
        runner = CurriculumRunner(
            cur,
            args.logdir,
            args.seed,
            args.device,
            progress=not args.no_progress,
            init_weights=args.init_weights,
            init_reset=reset,
            start_stage=start_stage,
        )
    except (ConfigError, ValueError) as e:
        print(f"avsn-train curriculum: {e}", file=sys.stderr)
        return 2
    summary = runner.run()
    logging.getLogger("avsn.agent").info("curriculum: %s", json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
