"""Output distributions of DreamerV3 (reference 2024 revision: ``embodied/jax/outs.py``, ``heads.py``).

- :class:`Categorical` with unimix (paper: "1% unimix" mixes 1% uniform into the softmax so no
  probability collapses to zero and KL terms stay finite) and straight-through one-hot samples for the
  RSSM latents (paper section 2, "World model learning").
- :class:`TwoHot` over exponentially spaced bins (``symexp_twohot`` of the reference heads): the reward
  and critic heads predict a softmax over 255 bins placed at symexp(linspace(-20, 20)); the loss is the
  cross-entropy to the two-hot encoding of the target, the prediction the probability-weighted bin
  mean (paper section 2, "Robust predictions").
- :class:`Gaussian`, the diagonal Gaussian of the ``rssm.latent: gaussian`` option (PlaNet's and
  DreamerV1's latent, not the reference's): the same ``kl`` and ``entropy`` per group as
  :class:`Categorical`, and a reparameterized sample.
- :func:`binary_logp`, the continue head's Bernoulli.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from .nets import symexp


def symexp_bins(num_bins: int = 255, limit: float = 20.0) -> torch.Tensor:
    """Bin positions symexp(linspace(-limit, limit, num_bins)), exactly symmetric around 0.

    Built as in the reference: one half then its mirror, so bins[k] == -bins[-1-k] bit for bit.
    """
    if num_bins % 2 == 1:
        half = symexp(torch.linspace(-limit, 0.0, (num_bins - 1) // 2 + 1))
        return torch.cat([half, -half[:-1].flip(0)])
    half = symexp(torch.linspace(-limit, 0.0, num_bins // 2))
    return torch.cat([half, -half.flip(0)])


def twohot_encode(target: torch.Tensor, bins: torch.Tensor) -> torch.Tensor:
    """Two-hot encoding [..., K] of scalar targets [...] over sorted ``bins`` [K].

    The weight is split between the two neighbouring bins in inverse proportion to the distance, so
    ``(encoding * bins).sum(-1) == target`` for targets inside the bin range; targets outside are
    clipped to the outermost bin.
    """
    k = bins.numel()
    t = target[..., None]
    below = ((bins <= t).long().sum(-1) - 1).clamp(0, k - 1)
    above = (k - (bins > t).long().sum(-1)).clamp(0, k - 1)
    equal = below == above
    d_below = torch.where(equal, torch.ones_like(target), (bins[below] - target).abs())
    d_above = torch.where(equal, torch.ones_like(target), (bins[above] - target).abs())
    total = d_below + d_above
    w_below = d_above / total
    w_above = d_below / total
    return F.one_hot(below, k) * w_below[..., None] + F.one_hot(above, k) * w_above[..., None]


def symmetric_weighted_mean(probs: torch.Tensor, bins: torch.Tensor) -> torch.Tensor:
    """sum_k probs_k * bins_k, summed from both ends towards the middle.

    The reference does this so that uniform probabilities over symmetric bins give exactly 0 (a
    left-to-right float sum would not), which makes freshly zero-initialized heads predict 0.
    """
    n = bins.numel()
    if n % 2 == 1:
        m = (n - 1) // 2
        left = (probs[..., :m] * bins[:m]).flip(-1)
        right = probs[..., m + 1 :] * bins[m + 1 :]
        return (probs[..., m] * bins[m]) + (left + right).sum(-1)
    h = n // 2
    return ((probs[..., :h] * bins[:h]).flip(-1) + probs[..., h:] * bins[h:]).sum(-1)


class TwoHot:
    """Discrete regression head output: logits [..., K] over fixed ``bins`` [K]."""

    def __init__(self, logits: torch.Tensor, bins: torch.Tensor):
        if logits.shape[-1] != bins.numel():
            raise ValueError(
                f"TwoHot: logits have {logits.shape[-1]} classes but there are {bins.numel()} bins"
            )
        self.logits = at_least_float32(logits)  # a bf16 update's head still predicts in float32
        self.bins = bins

    def pred(self) -> torch.Tensor:
        return symmetric_weighted_mean(torch.softmax(self.logits, -1), self.bins)

    def loss(self, target: torch.Tensor) -> torch.Tensor:
        """Cross-entropy to the two-hot encoding of ``target`` (no gradient into the target)."""
        enc = twohot_encode(target.detach().float(), self.bins)
        return -(enc * torch.log_softmax(self.logits, -1)).sum(-1)


def at_least_float32(x: torch.Tensor) -> torch.Tensor:
    """``x`` in float32 when it is in a lower precision (a bf16 update's outputs), else as it is."""
    return x.float() if x.dtype in (torch.bfloat16, torch.float16) else x


def unimix_logits(logits: torch.Tensor, unimix: float) -> torch.Tensor:
    """log((1 - unimix) * softmax(logits) + unimix / K): the unimix categorical as logits."""
    if not unimix:
        return logits
    probs = torch.softmax(logits, -1)
    probs = (1.0 - unimix) * probs + unimix / logits.shape[-1]
    return torch.log(probs)


class Categorical:
    """Categorical over the last axis, with optional unimix mixing (applied once, at construction)."""

    def __init__(self, logits: torch.Tensor, unimix: float = 0.0):
        self.logits = torch.log_softmax(unimix_logits(at_least_float32(logits), unimix), -1)

    @property
    def probs(self) -> torch.Tensor:
        return self.logits.exp()

    def sample(self, generator: torch.Generator | None = None) -> torch.Tensor:
        """Integer samples [...] by inverse-CDF: one uniform number per draw (``multinomial``
        draws one exponential per class, which dominated the imagination rollout on CPU)."""
        cdf = self.probs.cumsum(-1)
        u = torch.rand(cdf.shape[:-1], generator=generator, device=cdf.device, dtype=cdf.dtype)
        u = u * cdf[..., -1]  # the total is 1 up to rounding; scale so the last class stays reachable
        idx = (cdf <= u[..., None]).sum(-1)
        return idx.clamp_(max=cdf.shape[-1] - 1)

    def mode(self) -> torch.Tensor:
        return self.logits.argmax(-1)

    def log_prob(self, index: torch.Tensor) -> torch.Tensor:
        return self.logits.gather(-1, index.long()[..., None]).squeeze(-1)

    def entropy(self) -> torch.Tensor:
        return -(self.probs * self.logits).sum(-1)

    def kl(self, other: Categorical) -> torch.Tensor:
        """KL(self || other) over the last axis."""
        return (self.probs * (self.logits - other.logits)).sum(-1)

    def onehot_straight_through(self, index: torch.Tensor) -> torch.Tensor:
        """One-hot of ``index`` whose gradient is that of the probabilities (straight-through)."""
        probs = self.probs
        onehot = F.one_hot(index, probs.shape[-1]).to(probs.dtype)
        return onehot + probs - probs.detach()

    def max_entropy(self) -> float:
        return math.log(self.logits.shape[-1])


class Gaussian:
    """Diagonal Gaussian over the last axis of ``params`` [..., 2M]: M means, then M raw
    deviations mapped to ``softplus(raw) + min_std`` (DreamerV1's floor keeps the KL finite and
    the sample noisy enough that the prior must predict what it carries)."""

    def __init__(self, params: torch.Tensor, min_std: float):
        self.mean, raw = at_least_float32(params).chunk(2, -1)
        self.std = F.softplus(raw) + min_std

    def rsample(self, generator: torch.Generator | None = None) -> torch.Tensor:
        """``mean + std * noise`` [..., M], differentiable in the parameters."""
        noise = torch.randn(self.mean.shape, generator=generator, device=self.mean.device)
        return self.mean + self.std * noise

    def entropy(self) -> torch.Tensor:
        return (0.5 * math.log(2 * math.pi * math.e) + torch.log(self.std)).sum(-1)

    def kl(self, other: Gaussian) -> torch.Tensor:
        """KL(self || other), summed over the last axis."""
        ratio = (self.std / other.std).square()
        gap = ((self.mean - other.mean) / other.std).square()
        return 0.5 * (ratio + gap - 1.0 - torch.log(ratio)).sum(-1)


def sample_unimix(
    logits: torch.Tensor, unimix: float, generator: torch.Generator | None = None
) -> torch.Tensor:
    """Integer samples [...] of the unimix categorical, without building log-probabilities.

    The same inverse-CDF draw as :meth:`Categorical.sample` (one uniform number per draw), for
    rollouts without gradients, where the log-space round trip of :class:`Categorical` is wasted work.
    """
    probs = torch.softmax(at_least_float32(logits), -1)
    if unimix:
        probs = (1.0 - unimix) * probs + unimix / logits.shape[-1]
    cdf = probs.cumsum(-1)
    u = torch.rand(cdf.shape[:-1], generator=generator, device=cdf.device, dtype=cdf.dtype) * cdf[..., -1]
    return (cdf <= u[..., None]).sum(-1).clamp_(max=cdf.shape[-1] - 1)


def binary_logp(logit: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """log p(target) for a Bernoulli with ``logit``; target may be soft (the continue discount)."""
    logit = at_least_float32(logit)
    return target * F.logsigmoid(logit) + (1.0 - target) * F.logsigmoid(-logit)
