"""``avsn-train attention``: train the spatiotemporal attention network (paper 3.2) on an attention
dataset (``avsn-dataset attention``).

    avsn-train attention --data /work/data/attention --preset cpu --out runs/attention --steps 1000
    avsn-train attention --out runs/attention --resume          # continue exactly where it stopped

Objective eq. (4), focal + Dice; Adam with global-norm gradient clipping 1.0; learning rate with a
linear warmup then cosine decay; batches of 8 samples of T = 5 frames. Every ``val_every`` steps
the model is scored on a fixed, evenly spaced subset of the val split (RMSE, focal, Dice, peak
distance: :mod:`.metrics`). ``RUNDIR`` receives ``metrics.jsonl``, ``checkpoint.pt`` (parameters,
optimizer, scheduler, step, RNG states, configs; written every ``save_every_s`` seconds, at each
validation and at the end) and ``weights.pt`` (parameters and config only, what inference loads).

Resuming is exact: the batch of step k is a pure function of (seed, k) (an epoch-seeded
permutation), flips come from a generator seeded by (seed, k), and dropout draws from the torch
RNG restored from the checkpoint, so a resumed run makes the same updates as an uninterrupted one.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import torch

from avsn.checkpoint import (
    CheckpointFormatError,
    load_resume,
    restore_rng,
    rng_state,
    save_atomic,
    seed_everything,
)
from avsn.cli_help import HelpParser
from avsn.config import ConfigError, from_dict, load_yaml, override, to_dict

from ..schedules import warmup_cosine
from . import weights
from .batches import TrainError, batch_indices, flip_lr, gather, open_split, predict_batches, to_tensors
from .losses import attention_loss
from .metrics import MetricSums
from .net import AttentionNet, NetConfig, count_parameters, make_config

log = logging.getLogger("avsn.perception.attention")

CHECKPOINT = "checkpoint.pt"
WEIGHTS = "weights.pt"
METRICS = "metrics.jsonl"


@dataclass
class TrainConfig:
    data: str = "/work/data/attention"
    out: str = "runs/attention"
    preset: str = "cpu"
    net_overrides: list[str] = field(default_factory=list)  # NetConfig key=value
    steps: int = 1000
    batch_size: int = 8
    lr: float = 1e-3
    warmup_steps: int = 50
    min_lr_ratio: float = 0.0  # cosine decays to lr * min_lr_ratio at the last step
    clip_norm: float = 1.0
    alpha: float = 0.25  # focal
    gamma: float = 2.0
    flip: bool = True  # mirror rgb, mask and target left-right with probability 1/2
    seed: int = 0
    val_every: int = 100
    val_samples: int = 256  # evenly spaced over the val split; 0 = all of it
    log_every: int = 10
    save_every_s: float = 180.0
    threads: int = 1
    tensorboard: bool = False
    progress: bool = True

    def __post_init__(self):
        for name in ("steps", "batch_size", "val_every", "log_every", "threads"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0 <= self.warmup_steps < self.steps:
            raise ValueError(f"warmup_steps must be in [0, steps={self.steps}), got {self.warmup_steps}")


# Settings that change neither the updates nor the model: a resumed run may change them.
RUN_CONTROL = {"out", "log_every", "save_every_s", "threads", "tensorboard", "progress"}


def lr_factor(step: int, warmup: int, total: int, min_ratio: float = 0.0) -> float:
    """Warmup then cosine to ``min_ratio`` at update ``total - 1`` (:mod:`avsn.perception.schedules`)."""
    return warmup_cosine(step, warmup, total, min_ratio)


class Trainer:
    def __init__(self, cfg: TrainConfig):
        self.cfg = cfg
        self.out = Path(cfg.out)
        # global torch/numpy state (seed, threads) is the entry point's: main() sets it once
        self.net_cfg: NetConfig = make_config(cfg.preset, cfg.net_overrides)
        self.train_ds = open_split(cfg.data, "train")
        self.val_ds = open_split(cfg.data, "val")
        if self.net_cfg.frames != self.train_ds.samples.shape[1] - 1:
            raise TrainError(
                f"preset {cfg.preset} takes T={self.net_cfg.frames} frames, the dataset has "
                f"{self.train_ds.samples.shape[1] - 1}"
            )
        self.model = AttentionNet(self.net_cfg)
        self.model.train()
        self.opt = torch.optim.Adam(self.model.parameters(), lr=cfg.lr)
        self.sched = torch.optim.lr_scheduler.LambdaLR(
            self.opt, lambda s: lr_factor(s, cfg.warmup_steps, cfg.steps, cfg.min_lr_ratio)
        )
        self.step = 0
        self.wall_s = 0.0
        n_val = len(self.val_ds)
        k = n_val if cfg.val_samples == 0 else min(cfg.val_samples, n_val)
        self.val_indices = np.unique(np.linspace(0, n_val - 1, k).round().astype(np.int64)) if k else None
        self.last_val: dict = {}
        self.tb = None

    # ---- one update --------------------------------------------------------------------------
    def train_step(self) -> dict[str, float]:
        cfg = self.cfg
        idx = batch_indices(len(self.train_ds), cfg.batch_size, cfg.seed, self.step)
        rgb, mask, target = to_tensors(gather(self.train_ds, idx))
        if cfg.flip:
            which = np.random.default_rng([cfg.seed, self.step, 1]).random(len(idx)) < 0.5
            rgb, mask, target = flip_lr(rgb, mask, target, which)
        losses = attention_loss(self.model.logits(rgb, mask), target, cfg.alpha, cfg.gamma)
        self.opt.zero_grad(set_to_none=True)
        losses["loss"].backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(self.model.parameters(), cfg.clip_norm)
        lr = self.opt.param_groups[0]["lr"]
        self.opt.step()
        self.sched.step()
        self.step += 1
        out = {k: float(v.detach()) for k, v in losses.items()}
        out.update(grad_norm=float(grad_norm), lr=lr)
        return out

    def validate(self) -> dict[str, float]:
        if self.val_indices is None:
            return {}
        sums = MetricSums(self.cfg.alpha, self.cfg.gamma)
        for pred, target, _ in predict_batches(
            self.model, self.val_ds, self.val_indices, self.cfg.batch_size
        ):
            sums.add(pred, target)
        self.last_val = sums.summary()
        return self.last_val

    # ---- checkpoints -------------------------------------------------------------------------
    def meta(self) -> dict:
        return {
            "step": self.step,
            "val": self.last_val,
            "train_config": to_dict(self.cfg),
            "dataset": {"root": str(self.cfg.data), "command": self.train_ds.manifest.get("command", "")},
        }

    def state_dict(self) -> dict:
        state = weights.record(self.model, self.cfg.preset, self.meta())
        state.update(
            optimizer=self.opt.state_dict(),
            scheduler=self.sched.state_dict(),
            step=self.step,
            wall_s=self.wall_s,
            train_config=to_dict(self.cfg),
            rng=rng_state(),
        )
        return state

    def save(self) -> Path:
        path = save_atomic(self.state_dict(), self.out / CHECKPOINT)
        save_atomic(weights.record(self.model, self.cfg.preset, self.meta()), self.out / WEIGHTS)
        return path

    def load(self, path: str | Path) -> None:
        """Continue from this run's own checkpoint (it may unpickle: only ever RUNDIR/checkpoint.pt)."""
        ckpt = load_resume(path, weights.FORMAT, (weights.VERSION,))
        if from_dict(NetConfig, ckpt["net_config"]) != self.net_cfg:
            raise TrainError(f"{path}: checkpoint holds another network configuration")
        self.model.load_state_dict(ckpt["model"])
        self.opt.load_state_dict(ckpt["optimizer"])
        self.sched.load_state_dict(ckpt["scheduler"])
        self.step, self.wall_s = int(ckpt["step"]), float(ckpt["wall_s"])
        self.last_val = ckpt["meta"].get("val", {})
        restore_rng(ckpt["rng"])
        self._truncate_metrics()

    def _truncate_metrics(self) -> None:
        """Drop metric lines written after the checkpoint (the resumed run writes them again)."""
        path = self.out / METRICS
        if path.exists():
            lines = [ln for ln in path.read_text().splitlines() if ln and json.loads(ln)["step"] <= self.step]
            path.write_text("".join(ln + "\n" for ln in lines))

    # ---- logging and the loop ----------------------------------------------------------------
    def write_metrics(self, rec: dict) -> None:
        with open(self.out / METRICS, "a") as f:
            f.write(json.dumps(rec) + "\n")
        if self.tb is not None:
            for k, v in rec.items():
                if k != "step" and isinstance(v, (int, float)):
                    self.tb.add_scalar(k, v, rec["step"])

    def open_tensorboard(self) -> None:
        if not self.cfg.tensorboard:
            return
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            log.warning("tensorboard is not installed (pip install 'avsn[tensorboard]'); logging JSONL only")
            return
        self.tb = SummaryWriter(str(self.out / "tb"))

    def run(self, until: int | None = None) -> dict:
        """Train to ``cfg.steps`` (or to ``until``, for tests that stop a run midway); returns the
        last validation figures."""
        from tqdm import tqdm

        cfg = self.cfg
        stop = cfg.steps if until is None else min(until, cfg.steps)
        self.out.mkdir(parents=True, exist_ok=True)
        self.open_tensorboard()
        bar = tqdm(
            total=cfg.steps, initial=self.step, unit="step", disable=not cfg.progress, dynamic_ncols=True
        )
        t0, wall0, last_save = time.perf_counter(), self.wall_s, time.perf_counter()
        pending: list[dict] = []
        while self.step < stop:
            t_step = time.perf_counter()
            rec = self.train_step()
            rec["step_s"] = time.perf_counter() - t_step
            pending.append(rec)
            self.wall_s = wall0 + time.perf_counter() - t0
            bar.update(1)
            if self.step % cfg.log_every == 0 or self.step == stop:
                mean = {f"train/{k}": float(np.mean([p[k] for p in pending])) for k in pending[0]}
                self.write_metrics({"step": self.step, "wall_s": round(self.wall_s, 1), **mean})
                bar.set_postfix(loss=round(mean["train/loss"], 4), dice=round(mean["train/dice"], 3))
                pending.clear()
            if self.step % cfg.val_every == 0 or self.step == cfg.steps:
                val = self.validate()
                self.write_metrics({"step": self.step, **{f"val/{k}": v for k, v in val.items()}})
                log.info("step %d val %s", self.step, json.dumps({k: round(v, 4) for k, v in val.items()}))
                self.save()
                last_save = time.perf_counter()
            elif time.perf_counter() - last_save >= cfg.save_every_s:
                self.save()
                last_save = time.perf_counter()
        bar.close()
        self.save()
        if self.tb is not None:
            self.tb.close()
        return self.last_val


# ---- command line --------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = HelpParser(prog="avsn-train attention", description=__doc__.split("\n\n")[0])
    a = p.add_argument
    a("--config", help="YAML file of TrainConfig keys (flags given here override it)")
    a("--data", help="attention dataset directory (avsn-dataset attention)")
    a("--out", help="run directory: metrics.jsonl, checkpoint.pt, weights.pt")
    a("--preset", help="network preset in perception/attention/presets.yaml (cpu, paper, tiny)")
    a("--steps", type=int, help="total updates")
    a("--batch-size", dest="batch_size", type=int)
    a("--lr", type=float, help="peak learning rate")
    a("--warmup-steps", dest="warmup_steps", type=int)
    a("--seed", type=int)
    a("--val-every", dest="val_every", type=int, help="updates between validations")
    a("--val-samples", dest="val_samples", type=int, help="val samples scored each time (0 = all)")
    a("--log-every", dest="log_every", type=int)
    a("--save-every", dest="save_every_s", type=float, help="seconds between checkpoints")
    a("--threads", type=int, help="torch intra-op threads (default 1)")
    a("--tensorboard", action="store_true", default=None, help="also log to RUNDIR/tb")
    a("--no-progress", dest="progress", action="store_false", default=None)
    a("--net", dest="net_overrides", action="append", metavar="KEY=VALUE", help="NetConfig override")
    a(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="TrainConfig override",
    )
    a("--resume", action="store_true", help="continue the run in --out from its checkpoint.pt")
    return p


def config_from_args(args: argparse.Namespace) -> tuple[TrainConfig, set[str]]:
    """Defaults <- --config <- flags <- --set; also the names of the settings given on this call."""
    cfg = load_yaml(TrainConfig, args.config) if args.config else TrainConfig()
    given = {
        f.name: getattr(args, f.name) for f in fields(TrainConfig) if getattr(args, f.name, None) is not None
    }
    cfg = from_dict(TrainConfig, {**to_dict(cfg), **given}, source="<command line>")
    if args.overrides:
        cfg = override(cfg, args.overrides)
        given.update({o.split("=", 1)[0].split(".")[0]: None for o in args.overrides})
    return cfg, set(given) | ({f.name for f in fields(TrainConfig)} if args.config else set())


def resume_config(saved: TrainConfig, cfg: TrainConfig, given: set[str]) -> TrainConfig:
    """The saved config with this call's run-control settings; any other change is refused."""
    changed = sorted(k for k in given - RUN_CONTROL if getattr(cfg, k) != getattr(saved, k))
    if changed:
        diffs = ", ".join(f"{k}: saved {getattr(saved, k)!r}, given {getattr(cfg, k)!r}" for k in changed)
        raise TrainError(f"--resume continues the saved run exactly; these settings differ: {diffs}")
    return replace(saved, **{k: getattr(cfg, k) for k in given & RUN_CONTROL})


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [attention] %(levelname)s %(message)s")
    args = build_parser().parse_args(argv)
    try:
        cfg, given = config_from_args(args)
        ckpt = Path(cfg.out) / CHECKPOINT
        if args.resume:
            if not ckpt.is_file():
                raise TrainError(f"--resume: no {ckpt}")
            saved = from_dict(
                TrainConfig, load_resume(ckpt, weights.FORMAT, (weights.VERSION,))["train_config"]
            )
            cfg = resume_config(saved, cfg, given)
        elif ckpt.exists():
            raise TrainError(f"{ckpt} exists; pass --resume to continue that run, or choose another --out")
        torch.set_num_threads(cfg.threads)
        seed_everything(cfg.seed)  # a resumed run then restores the saved RNG states
        trainer = Trainer(cfg)
        if args.resume:
            trainer.load(ckpt)
            log.info("resumed %s at step %d", ckpt, trainer.step)
    except (ConfigError, TrainError, CheckpointFormatError) as e:
        print(f"avsn-train attention: {e}", file=sys.stderr)
        return 2
    log.info("train config %s", json.dumps(to_dict(cfg)))
    log.info(
        "preset %s: %d parameters, %d tokens (bottleneck %d px); %d train / %d val samples",
        cfg.preset,
        count_parameters(trainer.model),
        trainer.net_cfg.tokens,
        trainer.net_cfg.bottleneck_px,
        len(trainer.train_ds),
        len(trainer.val_ds),
    )
    val = trainer.run()
    log.info("done at step %d (%.0f s): val %s", trainer.step, trainer.wall_s, json.dumps(val))
    return 0


if __name__ == "__main__":
    sys.exit(main())
