"""The training objective of paper 3.2, eq. (4): L = L_focal(H_hat, H) + L_dice(H_hat, H), pure functions.

Both terms take soft targets H in [0, 1] (the Gaussian occupancy heatmaps).

- Focal (Lin et al. 2017, in the soft-label form of optax ``sigmoid_focal_loss``), per pixel::

      ce    = -(t log p + (1 - t) log(1 - p))          p = sigmoid(logit)
      p_t   = p t + (1 - p)(1 - t)
      a_t   = alpha t + (1 - alpha)(1 - t)
      focal = a_t (1 - p_t)^gamma ce

  averaged over pixels and batch; computed from logits so that saturated pixels stay finite.
- Dice on soft targets, the squared-denominator form (Milletari et al. 2016, V-Net), over the
  whole batch (sums over every pixel of every sample, the "batch Dice" of nnU-Net)::

      dice = (2 sum(p t) + s) / (sum(p^2) + sum(t^2) + s),   loss = 1 - dice,   s = 1

  With p = t it is exactly 0 for any soft target (the plain 2 sum(pt) / (sum p + sum t) form is
  not: it rewards sharpening soft targets to 0/1). Why over the batch and not per sample: about
  half of the targets are empty (nobody in view 2 s later), and a per-sample Dice with smoothing
  s charges such a sample 1 - s / (sum(p^2) + s), i.e. 0.5 already for sum(p^2) = 1; a first run
  with it (1700-step schedule, stopped at step 250) collapsed to predicting nobody everywhere.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def focal_loss(logits: torch.Tensor, target: torch.Tensor, alpha: float = 0.25, gamma: float = 2.0):
    """Mean focal loss of ``logits`` [B,H,W] against soft ``target`` [B,H,W] in [0,1]."""
    p = torch.sigmoid(logits)
    ce = F.binary_cross_entropy_with_logits(logits, target, reduction="none")
    p_t = p * target + (1 - p) * (1 - target)
    a_t = alpha * target + (1 - alpha) * (1 - target)
    return (a_t * (1 - p_t) ** gamma * ce).mean()


def dice_loss(pred: torch.Tensor, target: torch.Tensor, smooth: float = 1.0) -> torch.Tensor:
    """Soft batch-Dice loss of probabilities ``pred`` [B,H,W] against ``target`` [B,H,W]."""
    p, t = pred.flatten(), target.flatten()
    return 1 - (2 * (p * t).sum() + smooth) / ((p * p).sum() + (t * t).sum() + smooth)


def attention_loss(
    logits: torch.Tensor,
    target: torch.Tensor,
    alpha: float = 0.25,
    gamma: float = 2.0,
    focal_weight: float = 1.0,
    dice_weight: float = 1.0,
) -> dict[str, torch.Tensor]:
    """Eq. (4): {"loss", "focal", "dice"} (the weights are 1 and 1 in the paper)."""
    focal = focal_loss(logits, target, alpha, gamma)
    dice = dice_loss(torch.sigmoid(logits), target)
    return {"loss": focal_weight * focal + dice_weight * dice, "focal": focal, "dice": dice}
