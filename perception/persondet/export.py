"""``python -m avsn.perception.persondet.export CHECKPOINT WEIGHTS``: a training checkpoint
(RUNDIR/checkpoint.pt, with optimizer state) to the shipped weights form (weights.py), e.g. to
ship ``perception/weights/person_detector.pt`` from a run.

``--calibrate-on DATA`` sets the stored score threshold from a calibration set (the ``val`` split
of a dataset whose layouts neither training nor evaluation uses, see data.py): the threshold with
the largest min(precision, recall) over all its windows together (repeatable: several sets pool).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from avsn.checkpoint import load_resume
from avsn.config import from_dict

from .net import PersonNet
from .train import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, TrainConfig
from .weights import save_weights


def export(checkpoint: str | Path, weights: str | Path, score_threshold: float | None = None) -> None:
    """``checkpoint``: a training run's own RUNDIR/checkpoint.pt (read with unpickling: only
    export checkpoints your own runs wrote)."""
    ckpt = load_resume(checkpoint, CHECKPOINT_FORMAT, (CHECKPOINT_VERSION,))
    cfg = from_dict(TrainConfig, ckpt["config"])
    model = PersonNet(cfg.net)
    model.load_state_dict(ckpt["model"])
    threshold = cfg.score_threshold if score_threshold is None else score_threshold
    info = {"steps": int(ckpt["step"]), "checkpoint": str(checkpoint), "config": ckpt["config"]}
    save_weights(weights, model, threshold, info)


def calibrate(weights: str | Path, data: list[str | Path]) -> dict:
    """The balanced operating point of ``weights`` on the ``val`` split of every window kind of
    every dataset in ``data`` together."""
    from . import metrics
    from .data import load_split, window_keys
    from .detector import LearnedDetector

    det = LearnedDetector(weights, score_threshold=0.05)
    counts = metrics.Counts()
    for root in data:
        for key in window_keys(root):
            split = load_split(root, "val", key, with_mask=True)
            counts += metrics.run_detector(det, split, desc=f"calibrate {key}")
    return metrics.balanced_threshold(metrics.pr_curve(counts))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m avsn.perception.persondet.export", description=__doc__)
    ap.add_argument("checkpoint")
    ap.add_argument("weights")
    ap.add_argument("--score-threshold", type=float, default=None, help="default: the run's")
    ap.add_argument(
        "--calibrate-on",
        action="append",
        default=[],
        metavar="DATA",
        help="choose the threshold on DATA's val split (repeatable)",
    )
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    export(args.checkpoint, args.weights, args.score_threshold)
    if args.calibrate_on:
        point = calibrate(args.weights, args.calibrate_on)
        threshold = round(point["threshold"], 3)
        export(args.checkpoint, args.weights, threshold)
        print(
            f"calibrated on {args.calibrate_on}: threshold {threshold} (precision "
            f"{point['precision']:.3f}, recall {point['recall']:.3f})"
        )
    print(f"wrote {args.weights}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
