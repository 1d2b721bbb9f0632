"""Held-out metrics of the attention heatmap (paper 3.2: RMSE for monitoring; the issue adds focal,
Dice and a peak distance), on NumPy probability maps so that the model and the baselines are scored
by the same code. Every function takes a batch: pred, target float [N,H,W] in [0,1].

Definitions (per sample, then averaged over samples by :class:`MetricSums`):

- ``rmse``: sqrt(mean over pixels of (p - t)^2); the summary is sqrt(mean over samples of the
  per-sample mean squared error), i.e. the RMSE over every pixel of the split.
- ``focal``: the focal loss of :mod:`.losses` (alpha, gamma) on probabilities clipped to
  [1e-6, 1 - 1e-6] (the baselines' maps are exactly 0 or 1 in places).
- ``dice``: the soft Dice coefficient (2 sum(pt) + 1) / (sum p^2 + sum t^2 + 1) per sample,
  higher is better. The summary's ``dice`` averages it over the samples whose target has a person
  (below); over the others it would reward predicting nobody (an all-zero map scores ~1 on an
  empty target), so an all-zero predictor would "win" on a split where half the targets are
  empty. ``dice_global`` pools the sums over every pixel of every sample (empty targets
  included, where only false positives count), the batch Dice that the loss uses; and
  ``dice_all_samples`` is the per-sample mean over all samples, kept for reference.
- ``peak_px``: only for samples whose target has a person, i.e. max(t) >= 0.5 (a detected person
  puts a peak of ~1 into the normalized target). The Euclidean distance in pixels between the
  (row, col) of argmax(p) and of argmax(t), each the first maximum in row-major order
  (``np.argmax`` over the flattened map). A prediction that is 0 everywhere has its argmax at
  (0, 0), so predicting nobody where somebody will be counts as a large miss.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

PERSON_THRESHOLD = 0.5
EPS = 1e-6


def _flat(pred: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(pred, np.float64)
    t = np.asarray(target, np.float64)
    if p.shape != t.shape or p.ndim != 3:
        raise ValueError(f"pred and target must both be [N,H,W], got {p.shape} and {t.shape}")
    return p.reshape(p.shape[0], p.shape[1] * p.shape[2]), t.reshape(t.shape[0], t.shape[1] * t.shape[2])


def mse(pred: np.ndarray, target: np.ndarray) -> np.ndarray:
    p, t = _flat(pred, target)
    return ((p - t) ** 2).mean(1)


def rmse(pred: np.ndarray, target: np.ndarray) -> np.ndarray:
    return np.sqrt(mse(pred, target))


def focal(pred: np.ndarray, target: np.ndarray, alpha: float = 0.25, gamma: float = 2.0) -> np.ndarray:
    p, t = _flat(pred, target)
    p = np.clip(p, EPS, 1 - EPS)
    ce = -(t * np.log(p) + (1 - t) * np.log(1 - p))
    p_t = p * t + (1 - p) * (1 - t)
    a_t = alpha * t + (1 - alpha) * (1 - t)
    return (a_t * (1 - p_t) ** gamma * ce).mean(1)


def dice(pred: np.ndarray, target: np.ndarray, smooth: float = 1.0) -> np.ndarray:
    p, t = _flat(pred, target)
    return (2 * (p * t).sum(1) + smooth) / ((p * p).sum(1) + (t * t).sum(1) + smooth)


def has_person(target: np.ndarray) -> np.ndarray:
    """bool [N]: the target frame holds at least one person."""
    t = np.asarray(target)
    return t.reshape(t.shape[0], int(np.prod(t.shape[1:]))).max(1, initial=0.0) >= PERSON_THRESHOLD


def peak_distance(pred: np.ndarray, target: np.ndarray) -> np.ndarray:
    """float [N] distance in px between the argmax of pred and of target; NaN where the target has
    no person (see the module docstring)."""
    p, t = _flat(pred, target)
    width = np.asarray(pred).shape[2]
    rp, cp = np.divmod(p.argmax(1), width)
    rt, ct = np.divmod(t.argmax(1), width)
    dist = np.hypot(rp - rt, cp - ct)
    return np.where(has_person(target), dist, np.nan)


@dataclass
class MetricSums:
    """Per-sample metrics collected over batches; :meth:`summary` gives the split's figures."""

    alpha: float = 0.25
    gamma: float = 2.0
    values: dict[str, list[np.ndarray]] = field(default_factory=dict)

    def add(self, pred: np.ndarray, target: np.ndarray) -> None:
        batch = {
            "mse": mse(pred, target),
            "focal": focal(pred, target, self.alpha, self.gamma),
            "dice": dice(pred, target),
            "peak_px": peak_distance(pred, target),
            "person": has_person(target),
        }
        p, t = _flat(pred, target)
        batch.update(pt=(p * t).sum(1), pp=(p * p).sum(1), tt=(t * t).sum(1))
        for k, v in batch.items():
            self.values.setdefault(k, []).append(v)

    def summary(self) -> dict[str, float]:
        if not self.values:
            raise ValueError("no samples were added")
        v = {k: np.concatenate(a) for k, a in self.values.items()}
        peaks = v["peak_px"][~np.isnan(v["peak_px"])]
        person = v["person"].astype(bool)
        return {
            "samples": len(v["mse"]),
            "rmse": float(np.sqrt(v["mse"].mean())),
            "focal": float(v["focal"].mean()),
            "dice": float(v["dice"][person].mean()) if person.any() else float("nan"),
            "dice_global": float((2 * v["pt"].sum() + 1) / (v["pp"].sum() + v["tt"].sum() + 1)),
            "dice_all_samples": float(v["dice"].mean()),
            "peak_samples": len(peaks),
            "peak_px_mean": float(peaks.mean()) if len(peaks) else float("nan"),
            "peak_px_median": float(np.median(peaks)) if len(peaks) else float("nan"),
        }
