"""Contact sheets of attention samples, to check by eye that masks and targets sit on the people.

``python -m avsn.perception.attention.preview DATASET_DIR --split val --count 6 --out DIR`` writes
one PNG per sample: top row the T = 5 past frames (oldest first) with the box mask tinted red;
bottom row frame t with its heatmap (the current-position baseline), frame t+20 with the target
heatmap (both in jet), the target alone, and the constant-velocity baseline.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from .baselines import constant_velocity
from .dataset import AttentionDataset


def _tint(rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    out = rgb.astype(np.float32)
    out[mask > 0] = 0.5 * out[mask > 0] + 0.5 * np.array([255, 0, 0], np.float32)
    return out.astype(np.uint8)


def _heat_rgb(heat: np.ndarray) -> np.ndarray:
    jet = cv2.applyColorMap((np.clip(heat, 0, 1) * 255).astype(np.uint8), cv2.COLORMAP_JET)
    return cv2.cvtColor(jet, cv2.COLOR_BGR2RGB)


def _blend(rgb: np.ndarray, heat: np.ndarray) -> np.ndarray:
    a = np.clip(heat, 0, 1)[..., None] * 0.6
    return (rgb * (1 - a) + _heat_rgb(heat) * a).astype(np.uint8)


def _label(img: np.ndarray, text: str) -> np.ndarray:
    img = np.ascontiguousarray(img)
    cv2.putText(img, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 0), 1, cv2.LINE_AA)
    return img


def sample_sheet(ds: AttentionDataset, i: int) -> np.ndarray:
    """uint8 [640,1600,3] RGB sheet of sample ``i``."""
    s = ds.sample(i)
    f = s["frames"]
    top = [
        _label(_tint(s["rgb"][k], s["mask"][k]), f"frame {f[k]} ({(f[k] - f[4]) / 10:+.1f} s)")
        for k in range(5)
    ]
    future = np.asarray(ds.arrays["rgb"][f[5]])
    bottom = [
        _label(_blend(s["rgb"][4], s["current"]), "t + current heat"),
        _label(_blend(future, s["target"]), f"frame {f[5]} (+2.0 s) + target"),
        _label(_heat_rgb(s["target"]), "target"),
        _label(_heat_rgb(constant_velocity(ds, i)), "const. velocity"),
        np.zeros_like(future),
    ]
    return np.vstack([np.hstack(top), np.hstack(bottom)])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root")
    ap.add_argument("--split", default="val")
    ap.add_argument("--count", type=int, default=6)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--with-person", action="store_true", help="only samples with a person at t")
    args = ap.parse_args(argv)
    ds = AttentionDataset(args.root, args.split)
    idx = np.arange(len(ds))
    if args.with_person:
        idx = np.array([i for i in idx if len(ds.frame_boxes(int(ds.samples[i][4])))], np.int64)
    pick = np.random.default_rng(args.seed).choice(idx, size=min(args.count, len(idx)), replace=False)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for i in sorted(pick.tolist()):
        path = out / f"{args.split}_{i:06d}.png"
        cv2.imwrite(str(path), cv2.cvtColor(sample_sheet(ds, int(i)), cv2.COLOR_RGB2BGR))
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
