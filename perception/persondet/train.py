"""``avsn-train detector``: trains the CenterNet-style person detector on ``avsn-dataset
detector`` renders (issue 7 item 5).

Adam with linear warmup and cosine decay; every window (160 px and 96 px renders) resized to the
net input; horizontal flips and photometric augmentation; a quick held-out check (losses,
precision / recall at IoU 0.5 within 8 m) every ``val_every`` steps. ``RUNDIR/checkpoint.pt``
holds parameters, optimizer state, random states and config, and a rerun resumes from it;
``RUNDIR/person_detector.pt`` is the exported weights file (the shipped form, see weights.py).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from avsn.checkpoint import CheckpointFormatError, load_resume, save_atomic, stamp
from avsn.cli_help import HelpParser
from avsn.config import from_dict, load_yaml, override, to_dict

from ..schedules import warmup_cosine
from . import metrics
from .augment import PhotometricConfig, flip_boxes, photometric
from .data import load_split, window_keys
from .decode import decode
from .losses import detection_loss
from .net import STRIDE, NetConfig, PersonNet, normalize
from .preprocess import resize_window
from .targets import make_targets
from .weights import WeightsError, load_weights, save_weights

log = logging.getLogger("avsn.persondet.train")

CHECKPOINT_FORMAT = "avsn-persondet-checkpoint"  # RUNDIR/checkpoint.pt (resume only)
CHECKPOINT_VERSION = 1


class TrainError(RuntimeError):
    """A run directory holds a checkpoint of another config, or the data is unusable."""


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    net: NetConfig = dataclasses.field(default_factory=NetConfig)
    photometric: PhotometricConfig = dataclasses.field(default_factory=PhotometricConfig)
    sizes_px: tuple[int, ...] = (160, 96)  # which rendered windows of the data to train on
    rectified: bool = True  # and the rectified fisheye windows ("fish160") where the data has them
    init_from: str | None = None  # start from these weights (a person_detector.pt; export a checkpoint first)
    min_pixels: int = 12  # persons with fewer visible pixels are no positives (the sim rule)
    batch_size: int = 32
    steps: int = 3000
    lr: float = 2e-3
    warmup_steps: int = 100
    final_lr_frac: float = 0.02
    size_weight: float = 1.0
    offset_weight: float = 1.0
    flip: bool = True
    score_threshold: float = 0.3  # exported with the weights: the shipped operating point
    log_every: int = 50
    checkpoint_every: int = 200
    val_every: int = 500
    val_images: int = 600
    seed: int = 0
    threads: int = 1


def lr_at(step: int, cfg: TrainConfig) -> float:
    # the cosine reaches final_lr_frac after cfg.steps updates (one past the last one)
    return cfg.lr * warmup_cosine(step, cfg.warmup_steps, cfg.steps + 1, cfg.final_lr_frac)


@dataclasses.dataclass
class Images:
    """Windows resized to the net input, with positive boxes in net-input px."""

    rgb: np.ndarray  # uint8 [N,P,P,3]
    boxes: list[np.ndarray]  # float32 [n_i,4]


def prepare(split: dict, input_px: int, min_pixels: int) -> Images:
    scale = input_px / split["size_px"]
    rgb = np.stack([resize_window(im, input_px) for im in split["rgb"]])
    boxes = [(rows[rows[:, 6] >= min_pixels, 1:5] * scale).astype(np.float32) for rows in split["boxes"]]
    return Images(rgb, boxes)


def make_batch(
    images: Images, index: np.ndarray, cfg: TrainConfig, rng: np.random.Generator, gen: torch.Generator
) -> dict[str, torch.Tensor]:
    p = cfg.net.input_px
    grid = p // STRIDE
    rgb = images.rgb[index].copy()
    targets = []
    for j, i in enumerate(index):
        boxes = images.boxes[i]
        if cfg.flip and rng.random() < 0.5:
            rgb[j] = rgb[j, :, ::-1]
            boxes = flip_boxes(boxes, p)
        targets.append(make_targets(boxes, grid))
    x = photometric(torch.from_numpy(rgb), cfg.photometric, gen)
    batch = {k: torch.from_numpy(np.stack([t[k] for t in targets])) for k in targets[0]}
    batch["x"] = normalize(x)
    return batch


@torch.no_grad()
def quick_validation(model: PersonNet, split: dict, cfg: TrainConfig) -> dict:
    """Precision / recall at IoU 0.5 within 8 m on up to ``val_images`` held-out windows."""
    model.eval()
    n = min(cfg.val_images, len(split["rgb"]))
    counts = metrics.Counts()
    scale = split["size_px"] / cfg.net.input_px
    for i0 in range(0, n, 64):
        ims = np.stack([resize_window(im, cfg.net.input_px) for im in split["rgb"][i0 : i0 + 64]])
        out = model(normalize(torch.from_numpy(ims)))
        for j, (boxes, scores) in enumerate(decode(out, cfg.score_threshold)):
            gt = metrics.ground_truth(split["boxes"][i0 + j], split["size_px"])
            counts += metrics.match(boxes * scale, scores, gt)
    model.train()
    return counts.summary()


def _rng_state(rng: np.random.Generator, gen: torch.Generator) -> dict:
    return {"numpy": rng.bit_generator.state, "torch": gen.get_state()}


def train(
    data: str | Path | list, out: str | Path, cfg: TrainConfig, command: str = "", stop_at: int | None = None
) -> Path | None:
    """Train (or resume) in ``out``; returns the exported weights file, or None when ``stop_at``
    (a step count, for splitting a run into sessions) ended this call before ``cfg.steps``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / "checkpoint.pt"
    with torch.random.fork_rng(devices=[]):  # the initial weights follow cfg.seed; global state is untouched
        torch.manual_seed(cfg.seed)
        model = PersonNet(cfg.net)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    rng = np.random.default_rng(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    step = 0
    if cfg.init_from and not ckpt_path.exists():  # a weights file someone may have been given
        init, _ = load_weights(cfg.init_from)
        model.load_state_dict(init.state_dict())
        log.info("initialized from %s", cfg.init_from)
    if ckpt_path.exists():  # this run's own checkpoint: the only file read with unpickling
        ckpt = load_resume(ckpt_path, CHECKPOINT_FORMAT, (CHECKPOINT_VERSION,))
        if ckpt["config"] != to_dict(cfg):
            raise TrainError(f"{ckpt_path} was made with another config; use another --out to start afresh")
        model.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optimizer"])
        rng.bit_generator.state = ckpt["rng"]["numpy"]
        gen.set_state(ckpt["rng"]["torch"])
        step = int(ckpt["step"])
        log.info("resumed from %s at step %d", ckpt_path, step)

    data_dirs = [data] if isinstance(data, (str, Path)) else list(data)
    parts = []
    for root in data_dirs:
        have = window_keys(root)
        wanted = [str(k) for k in cfg.sizes_px] + (["fish160"] if cfg.rectified else [])
        for key in [k for k in wanted if k in have]:
            log.info("loading %s windows %s", root, key)
            parts.append(prepare(load_split(root, "train", key), cfg.net.input_px, cfg.min_pixels))
    if not parts:
        raise TrainError(
            f"{data_dirs}: no training windows of kinds {list(cfg.sizes_px)} (rectified {cfg.rectified})"
        )
    images = Images(np.concatenate([p.rgb for p in parts]), [b for p in parts for b in p.boxes])
    val = load_split(data_dirs[0], "val", window_keys(data_dirs[0])[0])
    n_pos = sum(len(b) for b in images.boxes)
    log.info(
        "%d training windows (%d person boxes), %d held-out windows", len(images.rgb), n_pos, len(val["rgb"])
    )
    if len(images.rgb) < cfg.batch_size:
        raise TrainError(f"{data}: {len(images.rgb)} training windows, fewer than one batch")

    def save(step: int) -> None:
        body = {"model": model.state_dict(), "optimizer": opt.state_dict(), "rng": _rng_state(rng, gen)}
        body.update(step=step, config=to_dict(cfg))
        save_atomic(stamp(CHECKPOINT_FORMAT, CHECKPOINT_VERSION, body), ckpt_path)

    metrics_log = (out / "metrics.jsonl").open("a")
    model.train()
    t0, seen = time.perf_counter(), 0
    with tqdm(total=cfg.steps, initial=step, desc="detector", unit="step") as bar:
        while step < min(cfg.steps, stop_at or cfg.steps):
            for group in opt.param_groups:
                group["lr"] = lr_at(step, cfg)
            index = rng.integers(len(images.rgb), size=cfg.batch_size)
            batch = make_batch(images, index, cfg, rng, gen)
            loss, parts = detection_loss(model(batch["x"]), batch, cfg.size_weight, cfg.offset_weight)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            step += 1
            seen += 1
            bar.update(1)
            record = {"step": step, "loss": loss.item(), **{k: v.item() for k, v in parts.items()}}
            if step % cfg.log_every == 0:
                record["lr"] = lr_at(step - 1, cfg)
                record["s_per_step"] = (time.perf_counter() - t0) / seen
                log.info(
                    "step %d loss %.3f (heat %.3f size %.3f offset %.3f) %.2f s/step",
                    *(record[k] for k in ("step", "loss", "heat", "size", "offset", "s_per_step")),
                )
                bar.set_postfix(loss=f"{record['loss']:.3f}")
            if step % cfg.val_every == 0 or step == cfg.steps:
                record["val"] = quick_validation(model, val, cfg)
                log.info("step %d held-out: %s", step, record["val"])
            if step % cfg.log_every == 0 or "val" in record:
                metrics_log.write(json.dumps(record) + "\n")
                metrics_log.flush()
            if step % cfg.checkpoint_every == 0 or step == cfg.steps:
                save(step)
    metrics_log.close()
    if step < cfg.steps:
        save(step)
        log.info("stopped at step %d of %d; rerun to resume", step, cfg.steps)
        return None
    weights = out / "person_detector.pt"
    info = {"steps": step, "data": [str(d) for d in data_dirs], "command": command, "config": to_dict(cfg)}
    save_weights(weights, model, cfg.score_threshold, info)
    log.info("exported %s", weights)
    return weights


def main(argv: list[str] | None = None) -> int:
    ap = HelpParser(prog="avsn-train detector", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--data",
        required=True,
        action="append",
        help="directory made by `avsn-dataset detector` (repeatable)",
    )
    ap.add_argument("--out", required=True, help="run directory (resumed if it holds a checkpoint)")
    ap.add_argument("--config", help="YAML file with TrainConfig fields")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field")
    ap.add_argument("--stop-at", type=int, default=None, help="checkpoint and stop at this step")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [persondet-train] %(levelname)s %(message)s")
    cfg = load_yaml(TrainConfig, args.config) if args.config else from_dict(TrainConfig, {})
    cfg = override(cfg, args.set)
    torch.set_num_threads(cfg.threads)
    try:
        command = " ".join(["avsn-train", "detector", *sys.argv[2:]])
        train(args.data, args.out, cfg, command=command, stop_at=args.stop_at)
    except (TrainError, CheckpointFormatError, WeightsError) as e:
        log.error("%s", e)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
