"""``python -m avsn.perception.persondet.export CHECKPOINT WEIGHTS``: a training checkpoint
(RUNDIR/checkpoint.pt, with optimizer state) to the shipped weights form (weights.py), e.g. to
ship ``perception/weights/person_detector.pt`` from a run."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from avsn.config import from_dict

from .net import PersonNet
from .train import TrainConfig
from .weights import save_weights


def export(checkpoint: str | Path, weights: str | Path, score_threshold: float | None = None) -> None:
    ckpt = torch.load(checkpoint, map_location="cpu", weights_only=False)
    cfg = from_dict(TrainConfig, ckpt["config"])
    model = PersonNet(cfg.net)
    model.load_state_dict(ckpt["model"])
    threshold = cfg.score_threshold if score_threshold is None else score_threshold
    info = {"steps": int(ckpt["step"]), "checkpoint": str(checkpoint), "config": ckpt["config"]}
    save_weights(weights, model, threshold, info)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m avsn.perception.persondet.export", description=__doc__)
    ap.add_argument("checkpoint")
    ap.add_argument("weights")
    ap.add_argument("--score-threshold", type=float, default=None, help="default: the run's")
    args = ap.parse_args(argv)
    export(args.checkpoint, args.weights, args.score_threshold)
    print(f"wrote {args.weights}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
