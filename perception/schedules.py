"""The learning-rate schedule both perception trainers use: linear warmup, then a half cosine."""

from __future__ import annotations

import math


def warmup_cosine(step: int, warmup: int, total: int, min_ratio: float = 0.0) -> float:
    """Multiplier of the base learning rate for update ``step`` (0-based): linear warmup from
    1/warmup to 1 over ``warmup`` updates, then a half cosine to ``min_ratio`` at ``total - 1``."""
    if step < warmup:
        return (step + 1) / warmup
    span = max(total - 1 - warmup, 1)
    progress = min((step - warmup) / span, 1.0)
    return min_ratio + (1 - min_ratio) * 0.5 * (1 + math.cos(math.pi * progress))
