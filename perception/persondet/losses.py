"""Pure loss functions of the detector (CenterNet: penalty-reduced focal loss on the heatmap,
L1 on size and offset at the object cells)."""

from __future__ import annotations

import torch
from torch.nn import functional as F


def center_focal_loss(logits: torch.Tensor, target: torch.Tensor, alpha: float = 2.0, beta: float = 4.0):
    """CenterNet focal loss (Law & Deng 2018, eq. 1 of Zhou et al. 2019), summed and divided by the
    number of peaks (cells where target == 1; at least 1).

    pos: -(1 - p)^alpha log p;  neg: -(1 - y)^beta p^alpha log(1 - p).
    """
    pos = target.eq(1).float()
    log_p = F.logsigmoid(logits)
    log_not_p = F.logsigmoid(-logits)
    p = torch.sigmoid(logits)
    pos_loss = -((1 - p) ** alpha) * log_p * pos
    neg_loss = -((1 - target) ** beta) * p**alpha * log_not_p * (1 - pos)
    return (pos_loss.sum() + neg_loss.sum()) / pos.sum().clamp(min=1.0)


def masked_l1(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean L1 over the cells with mask 1: pred / target [B,C,H,W], mask [B,H,W]."""
    m = mask.unsqueeze(1).expand_as(pred)
    return (torch.abs(pred - target) * m).sum() / m.sum().clamp(min=1.0)


def detection_loss(out: dict, batch: dict, size_weight: float = 1.0, offset_weight: float = 1.0):
    """Total loss and its parts; ``out`` from PersonNet, ``batch`` tensors from make_targets."""
    heat = center_focal_loss(out["heat"][:, 0], batch["heat"])
    size = masked_l1(out["log_size"], batch["size"], batch["mask"])
    offset = masked_l1(out["offset"], batch["offset"], batch["mask"])
    total = heat + size_weight * size + offset_weight * offset
    return total, {"heat": heat.detach(), "size": size.detach(), "offset": offset.detach()}
