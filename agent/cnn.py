"""The image encoder and decoder of the world model, in two designs chosen by config (``cnn``).

- ``"pool"``: the reference 2024 revision (``dreamerv3/rssm.py``): each stage a stride-1 ``kernel``
  x ``kernel`` convolution at full resolution, then 2x2 max-pooling; the decoder upsamples
  (nearest x2) then convolves. Every convolution runs at the stage's *input* resolution, so the
  first stage of a 96 x 96 image costs 4x what a strided one does.
- ``"stride"``: the 2023 DreamerV3 paper's CNN: 4x4 convolutions of stride 2 (padding 1) in the
  encoder and 4x4 transposed convolutions of stride 2 in the decoder. Same stages, same channels,
  same feature-map sizes; about ten times less compute on CPU (docs/agent.md, "CNN designs").

Both normalize each stage over channels (RMSNorm, eps 1e-4) then apply SiLU, and both may keep
feature maps in ``channels_last`` memory (NHWC), which CPU convolutions prefer.

Images enter as uint8 [N, H, W, C] and leave the decoder as [N, H, W, C] in [0, 1].
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from .dreamer_config import DecoderConfig, EncoderConfig
from .nets import BlockLinear, DenseNormAct, Linear, trunc_normal_fan_in_

CNN_DESIGNS = ("pool", "stride")


class ChannelNormAct(nn.Module):
    """RMSNorm over the channels of an [N, C, H, W] map (any memory format), then SiLU."""

    def __init__(self, channels: int, eps: float = 1e-4):
        super().__init__()
        self.scale = nn.Parameter(torch.ones(channels))
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x * torch.rsqrt(x.square().mean(1, keepdim=True) + self.eps)
        return F.silu(x * self.scale[:, None, None])


def _init(conv: nn.Module, fan_in: int) -> nn.Module:
    trunc_normal_fan_in_(conv.weight, fan_in)
    with torch.no_grad():
        conv.bias.zero_()
    return conv


def conv(cin: int, cout: int, kernel: int) -> nn.Conv2d:
    """'same'-padded stride-1 convolution with the reference's fan-in truncated-normal init."""
    return _init(nn.Conv2d(cin, cout, kernel, padding=kernel // 2), cin * kernel * kernel)


def conv_down(cin: int, cout: int) -> nn.Conv2d:
    """4x4 stride-2 convolution: H x W -> H/2 x W/2."""
    return _init(nn.Conv2d(cin, cout, 4, stride=2, padding=1), cin * 16)


def conv_up(cin: int, cout: int) -> nn.ConvTranspose2d:
    """4x4 stride-2 transposed convolution: H x W -> 2H x 2W. Its fan-in per output pixel is
    ``cin * 4`` (a 4x4 kernel over a stride-2 input touches 2x2 input pixels)."""
    return _init(nn.ConvTranspose2d(cin, cout, 4, stride=2, padding=1), cin * 4)


def _check_design(design: str, where: str) -> None:
    if design not in CNN_DESIGNS:
        raise ValueError(f"{where}.cnn={design!r}: expected one of {', '.join(CNN_DESIGNS)}")


class ConvEncoder(nn.Module):
    """uint8 image [N, H, W, C] -> features [N, C_last * H/2^S * W/2^S]."""

    def __init__(self, height: int, width: int, channels: int, cfg: EncoderConfig):
        super().__init__()
        _check_design(cfg.cnn, "enc")
        self.channels_last = cfg.channels_last
        layers: list[nn.Module] = []
        cin, h, w = channels, height, width
        for mult in cfg.mults:
            cout = cfg.depth * mult
            if cfg.cnn == "pool":
                layers += [conv(cin, cout, cfg.kernel), nn.MaxPool2d(2)]
            else:
                layers += [conv_down(cin, cout)]
            layers.append(ChannelNormAct(cout))
            cin, h, w = cout, h // 2, w // 2
        if not (h >= 1 and w >= 1):
            raise ValueError(f"encoder: image {height}x{width} too small for {len(cfg.mults)} stages")
        self.net = nn.Sequential(*layers)
        self.out_features = cin * h * w
        if self.channels_last:
            self.net.to(memory_format=torch.channels_last)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        x = image.permute(0, 3, 1, 2).float() / 255.0 - 0.5  # [N, C, H, W] view of NHWC data
        # The permuted uint8 input already is channels_last in memory; NCHW needs a copy.
        x = x.contiguous(memory_format=torch.channels_last if self.channels_last else torch.contiguous_format)
        x = self.net(x)
        # Flatten in NCHW order whatever the memory format, so both formats give the same features.
        return x.contiguous().flatten(1)


class ConvDecoder(nn.Module):
    """features -> image [N, H, W, C] in [0, 1] (reference ``Decoder`` with the ``bspace`` stem)."""

    def __init__(
        self,
        deter: int,
        stoch_flat: int,
        height: int,
        width: int,
        channels: int,
        cfg: DecoderConfig,
        context: int = 0,
    ):
        """``context``: how many of ``deter``'s last values are the RSSM's static context, which
        the ``bspace`` stem reads densely beside ``stoch`` rather than in the last block of
        ``deter`` (where it would reach only ``1 / bspace`` of the first map's channels)."""
        super().__init__()
        _check_design(cfg.cnn, "dec")
        self.channels_last = cfg.channels_last
        depths = [cfg.depth * m for m in cfg.mults]
        factor = 2 ** len(depths)
        self.minres = (height // factor, width // factor)
        if self.minres[0] < 1 or self.minres[1] < 1 or height % factor or width % factor:
            raise ValueError(f"decoder: image {height}x{width} must be divisible by {factor}")
        self.c0 = depths[-1]
        units = math.prod(self.minres) * self.c0
        self.bspace = cfg.bspace
        self.context = context if cfg.bspace else 0  # without bspace one dense layer reads it all
        deter, stoch_flat = deter - self.context, stoch_flat + self.context
        if cfg.bspace and (self.c0 % cfg.bspace or deter % cfg.bspace):
            raise ValueError(
                f"decoder: dec.bspace={cfg.bspace} must divide the last depth {self.c0} and deter={deter}"
            )
        if cfg.bspace:
            self.sp0 = BlockLinear(deter, units, cfg.bspace)
            self.sp1 = DenseNormAct(stoch_flat, 2 * cfg.units)
            self.sp2 = Linear(2 * cfg.units, units)
        else:
            self.space = Linear(deter + stoch_flat, units)
        layers: list[nn.Module] = [ChannelNormAct(self.c0)]
        cin = self.c0
        outs = [*reversed(depths[:-1]), channels]
        for i, depth in enumerate(outs):
            if cfg.cnn == "pool":
                layers += [nn.Upsample(scale_factor=2), conv(cin, depth, cfg.kernel)]
            else:
                layers += [conv_up(cin, depth)]
            if i < len(outs) - 1:  # the last convolution gives the image logits
                layers.append(ChannelNormAct(depth))
            cin = depth
        self.net = nn.Sequential(*layers)
        if self.channels_last:
            self.net.to(memory_format=torch.channels_last)

    def forward(self, deter: torch.Tensor, stoch_flat: torch.Tensor) -> torch.Tensor:
        n = deter.shape[0]
        h, w = self.minres
        if self.context:
            deter, ctx = deter[:, : -self.context], deter[:, -self.context :]
            stoch_flat = torch.cat([stoch_flat, ctx], -1)
        if self.bspace:
            g = self.bspace
            x0 = self.sp0(deter).reshape(n, g, h, w, self.c0 // g)
            x0 = x0.permute(0, 2, 3, 1, 4).reshape(n, h, w, self.c0)  # '(g h w c) -> h w (g c)'
            x1 = self.sp2(self.sp1(stoch_flat)).reshape(n, h, w, self.c0)
            x = (x0 + x1).permute(0, 3, 1, 2)  # [N, C, h, w], channels_last in memory
        else:
            x = self.space(torch.cat([stoch_flat, deter], -1)).reshape(n, h, w, self.c0).permute(0, 3, 1, 2)
        if not self.channels_last:
            x = x.contiguous()
        x = torch.sigmoid(self.net(x))
        return x.permute(0, 2, 3, 1)
