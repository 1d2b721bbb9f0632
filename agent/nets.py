"""Network building blocks of DreamerV3 (reference code, 2024 revision: ``embodied/jax/nets.py``).

- :class:`Linear` with the reference's truncated-normal fan-in initializer, zero bias and an
  ``outscale`` factor (``outscale=0`` gives the zero-initialized output layers of the reward and
  critic heads, paper section "Critic learning").
- :class:`BlockLinear`: a block-diagonal linear layer (``g`` independent groups), the building block
  of the block GRU of the RSSM.
- :class:`RMSNorm` (eps 1e-4 as in the reference) and :class:`MLP` = (Linear -> RMSNorm -> SiLU) x L.
- :func:`symlog` / :func:`symexp` (paper eq. 1).
"""

from __future__ import annotations

import math

import torch
from torch import nn


def symlog(x: torch.Tensor) -> torch.Tensor:
    """sign(x) * log(1 + |x|), paper eq. (1): compresses large magnitudes, identity near zero."""
    return torch.sign(x) * torch.log1p(torch.abs(x))


def symexp(x: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`symlog`: sign(x) * (exp(|x|) - 1)."""
    return torch.sign(x) * torch.expm1(torch.abs(x))


def trunc_normal_fan_in_(weight: torch.Tensor, fan_in: int, scale: float = 1.0) -> torch.Tensor:
    """The reference's ``trunc_normal_in``: N(0, 1) truncated at +-2, times 1.1368 / sqrt(fan_in).

    1.1368 restores unit variance after truncation at two standard deviations.
    """
    with torch.no_grad():
        nn.init.trunc_normal_(weight, 0.0, 1.0, -2.0, 2.0)
        weight.mul_(1.1368 * scale / math.sqrt(fan_in))
    return weight


class Linear(nn.Module):
    """Dense layer ``x @ W + b`` with fan-in truncated-normal init scaled by ``outscale``."""

    def __init__(self, in_features: int, out_features: int, outscale: float = 1.0, bias: bool = True):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(out_features, in_features))
        self.bias = nn.Parameter(torch.zeros(out_features)) if bias else None
        trunc_normal_fan_in_(self.weight, in_features, outscale)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return nn.functional.linear(x, self.weight, self.bias)


class BlockLinear(nn.Module):
    """Block-diagonal dense layer: input and output split into ``blocks`` groups, one matrix each.

    Follows ``nets.BlockLinear`` of the reference: kernel [g, in/g, out/g], einsum over groups.
    The reference computes fans from the kernel shape [g, i, o] as fan_in = g * i = in_features.
    """

    def __init__(self, in_features: int, out_features: int, blocks: int, outscale: float = 1.0):
        super().__init__()
        if in_features % blocks or out_features % blocks:
            raise ValueError(
                f"BlockLinear: in_features={in_features} and out_features={out_features} "
                f"must both be divisible by blocks={blocks}"
            )
        self.blocks = blocks
        self.weight = nn.Parameter(torch.empty(blocks, in_features // blocks, out_features // blocks))
        self.bias = nn.Parameter(torch.zeros(out_features))
        trunc_normal_fan_in_(self.weight, in_features, outscale)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead = x.shape[:-1]
        x = x.reshape(*lead, self.blocks, -1)  # [..., g, i]
        x = torch.einsum("...gi,gio->...go", x, self.weight)
        return x.reshape(*lead, -1) + self.bias


class RMSNorm(nn.Module):
    """RMS normalization over the last axis with a learned scale (reference ``Norm('rms')``, eps 1e-4)."""

    def __init__(self, features: int, eps: float = 1e-4):
        super().__init__()
        self.scale = nn.Parameter(torch.ones(features))
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * torch.rsqrt(x.square().mean(-1, keepdim=True) + self.eps) * self.scale


class DenseNormAct(nn.Sequential):
    """Linear -> RMSNorm -> SiLU, the unit layer of every MLP in DreamerV3."""

    def __init__(self, in_features: int, out_features: int):
        super().__init__(Linear(in_features, out_features), RMSNorm(out_features), nn.SiLU())


class MLP(nn.Sequential):
    """``layers`` x :class:`DenseNormAct` of width ``units`` (identity when ``layers == 0``)."""

    def __init__(self, in_features: int, layers: int, units: int):
        mods = []
        for i in range(layers):
            mods.append(DenseNormAct(in_features if i == 0 else units, units))
        super().__init__(*mods)
        self.out_features = units if layers else in_features
