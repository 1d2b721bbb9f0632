"""Batches of the attention dataset for training and validation: which samples an update reads
(a pure function of seed and step, so a resumed run reads the same ones), the tensors the model
takes, left-right flips, and prediction over a list of samples.
"""

from __future__ import annotations

import numpy as np
import torch

from .net import AttentionNet, normalize


class TrainError(RuntimeError):
    """The run directory or the dataset cannot be used as asked."""


def batch_indices(num_samples: int, batch_size: int, seed: int, step: int) -> np.ndarray:
    """Sample indices [B] of update ``step``: epoch e = step // (N // B) walks a permutation seeded
    by (seed, e), so any step's batch is known without replaying the ones before it."""
    per_epoch = num_samples // batch_size
    if per_epoch < 1:
        raise TrainError(f"{num_samples} training samples cannot fill one batch of {batch_size}")
    epoch, j = divmod(step, per_epoch)
    perm = np.random.default_rng([seed, epoch]).permutation(num_samples)
    return np.sort(perm[j * batch_size : (j + 1) * batch_size])


def to_tensors(batch: dict) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Dataset batch (uint8 rgb [B,T,H,W,3], mask [B,T,H,W], float target [B,H,W]) -> model inputs."""
    rgb, mask = normalize(
        torch.from_numpy(np.ascontiguousarray(batch["rgb"])), torch.from_numpy(batch["mask"])
    )
    return rgb, mask, torch.from_numpy(np.ascontiguousarray(batch["target"], np.float32))


def flip_lr(rgb, mask, target, which: np.ndarray):
    """Mirror the samples selected by bool ``which`` [B] along the image width."""
    if not which.any():
        return rgb, mask, target
    sel = torch.from_numpy(which)
    rgb, mask, target = rgb.clone(), mask.clone(), target.clone()
    rgb[sel] = rgb[sel].flip(-1)
    mask[sel] = mask[sel].flip(-1)
    target[sel] = target[sel].flip(-1)
    return rgb, mask, target


def gather(ds, indices: np.ndarray) -> dict:
    """Stack ``ds.sample(i)`` over ``indices`` (the dataset's public per-sample API)."""
    samples = [ds.sample(int(i)) for i in indices]
    return {k: np.stack([s[k] for s in samples]) for k in samples[0]}


def open_split(root: str, split: str):
    from .dataset import AttentionDataset, DatasetError

    try:
        return AttentionDataset(root, split)
    except DatasetError as e:
        raise TrainError(str(e)) from e


@torch.no_grad()
def predict_batches(model: AttentionNet, ds, indices: np.ndarray, batch_size: int):
    """Yield (prediction, target, batch) as float32 numpy [b,H,W] over ``indices`` of ``ds``."""
    was_training = model.training
    model.eval()
    try:
        for start in range(0, len(indices), batch_size):
            batch = gather(ds, indices[start : start + batch_size])
            rgb, mask, target = to_tensors(batch)
            yield model(rgb, mask).numpy(), target.numpy(), batch
    finally:
        model.train(was_training)
