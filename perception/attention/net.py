"""The spatiotemporal attention network of paper 3.2, with its size presets as data (presets.yaml).

Per frame, two small strided-conv encoders of the same structure (one for RGB, one for the binary
person mask; weights shared over the T frames) downsample 320 px to the bottleneck R x R and keep
skip maps at R and 2R (R = 40 for ``paper``: skips at 80 and 40; R = 20 for ``cpu``). The RGB and
mask bottleneck features are concatenated channel-wise and stacked over T into T*R*R tokens (eq. 2),
projected linearly to D, LayerNorm-ed, plus a learned spatiotemporal positional embedding. One
8-head self-attention block (eq. 3) is added residually and normalized, then passed through a
linear projection and dropout. Temporal mean pooling gives one R x R latent, which the decoder
upsamples with transposed convolutions, concatenating the skip maps on the way (the R skip through
a 1x1 projection), to a 320 x 320 map; a final 3x3 convolution and a sigmoid give the heatmap.

The skip maps come from the newest frame (index T-1; frames are oldest first): they say where the
persons are now, and the attention latent carries how they move.

Input normalization is defined once, here (:func:`normalize`): rgb / 255, mask as 0/1.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from importlib import resources

import numpy as np
import torch
import torch.nn.functional as F
import yaml
from torch import nn

from avsn.config import ConfigError, from_dict, override, to_dict


@dataclass
class NetConfig:
    frames: int = 5  # T, oldest first
    frame_px: int = 320
    stem_stride: int = 2
    stem_kernel: int = 3
    enc_channels: tuple[int, ...] = (32, 64, 128)  # RGB encoder, one per resolution
    mask_channels: tuple[int, ...] = (16, 32, 64)  # mask encoder, same structure
    enc_depth: int = 1  # stride-1 3x3 convs after each strided conv
    dim: int = 128  # D
    heads: int = 8
    dropout: float = 0.1
    skip_channels: int = 64  # 1x1 projection of the R x R skip
    dec_channels: tuple[int, ...] = (128, 64, 32, 16)  # one per decoder resolution R, 2R, ..., frame_px

    def __post_init__(self):
        if len(self.enc_channels) < 2 or len(self.mask_channels) != len(self.enc_channels):
            raise ValueError(
                f"enc_channels {list(self.enc_channels)} and mask_channels {list(self.mask_channels)} "
                "must have the same length, at least 2 (skips at R and 2R)"
            )
        if self.dim % self.heads:
            raise ValueError(f"dim={self.dim} must be divisible by heads={self.heads}")
        down = self.stem_stride * 2 ** (len(self.enc_channels) - 1)
        if self.frame_px % down:
            raise ValueError(f"frame_px={self.frame_px} is not divisible by the total stride {down}")
        ups = int(np.log2(self.frame_px // self.bottleneck_px))
        if 2**ups * self.bottleneck_px != self.frame_px or len(self.dec_channels) != ups + 1:
            raise ValueError(
                f"dec_channels needs {ups + 1} entries (resolutions {self.bottleneck_px} .. "
                f"{self.frame_px} in factors of 2), got {list(self.dec_channels)}"
            )

    @property
    def bottleneck_px(self) -> int:
        return self.frame_px // (self.stem_stride * 2 ** (len(self.enc_channels) - 1))

    @property
    def tokens(self) -> int:
        return self.frames * self.bottleneck_px**2


def presets() -> dict[str, dict]:
    """The presets of ``presets.yaml`` (name -> overrides of NetConfig)."""
    text = resources.files("avsn.perception.attention").joinpath("presets.yaml").read_text()
    return yaml.safe_load(text)


def make_config(preset: str = "cpu", overrides: list[str] | None = None) -> NetConfig:
    """NetConfig defaults, then ``preset`` (a name in presets.yaml), then ``key=value`` overrides."""
    table = presets()
    if preset not in table:
        raise ConfigError("preset", f"unknown preset {preset!r}; known: {', '.join(table)}", "presets.yaml")
    data = copy.deepcopy(to_dict(NetConfig()))
    data.update(table[preset])
    cfg = from_dict(NetConfig, data, source=f"preset {preset}")
    return override(cfg, overrides) if overrides else cfg


def normalize(rgb: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """uint8 rgb [B,T,H,W,3] and mask [B,T,H,W] (0/1) -> float rgb [B,T,3,H,W] in [0,1] and mask
    [B,T,1,H,W] in {0,1}: the one input normalization of training, evaluation and inference."""
    rgb_f = rgb.permute(0, 1, 4, 2, 3).float().div_(255.0)
    mask_f = (mask > 0).float().unsqueeze(2)
    return rgb_f, mask_f


def _conv(cin: int, cout: int, k: int = 3, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, k, stride=stride, padding=(k - stride + 1) // 2)


class FrameEncoder(nn.Module):
    """Strided convs, one frame at a time: [N,C,320,320] -> feature maps at every resolution."""

    def __init__(self, cin: int, channels: tuple[int, ...], cfg: NetConfig):
        super().__init__()
        stages = []
        for i, cout in enumerate(channels):
            k, s = (cfg.stem_kernel, cfg.stem_stride) if i == 0 else (3, 2)
            layers: list[nn.Module] = [_conv(cin, cout, k, s), nn.ReLU(inplace=True)]
            for _ in range(cfg.enc_depth):
                layers += [_conv(cout, cout), nn.ReLU(inplace=True)]
            stages.append(nn.Sequential(*layers))
            cin = cout
        self.stages = nn.ModuleList(stages)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        feats = []
        for stage in self.stages:
            x = stage(x)
            feats.append(x)
        return feats


class SelfAttentionBlock(nn.Module):
    """x <- Dropout(Linear(LayerNorm(x + MHA(x)))), multi-head scaled dot-product attention (eq. 3)."""

    def __init__(self, dim: int, heads: int, dropout: float):
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.out = nn.Linear(dim, dim)
        self.norm = nn.LayerNorm(dim)
        self.proj = nn.Linear(dim, dim)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # [B,N,D]
        b, n, d = x.shape
        q, k, v = self.qkv(x).view(b, n, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        att = F.scaled_dot_product_attention(q, k, v)  # [B,h,N,D/h], softmax(QK^T / sqrt(d_k)) V
        att = self.out(att.transpose(1, 2).reshape(b, n, d))
        return self.drop(self.proj(self.norm(x + att)))


class AttentionNet(nn.Module):
    """rgb [B,T,3,320,320] in [0,1], mask [B,T,1,320,320] in {0,1} -> heatmap [B,320,320] in [0,1]."""

    def __init__(self, cfg: NetConfig):
        super().__init__()
        self.cfg = cfg
        self.rgb_enc = FrameEncoder(3, cfg.enc_channels, cfg)
        self.mask_enc = FrameEncoder(1, cfg.mask_channels, cfg)
        c_lo = cfg.enc_channels[-1] + cfg.mask_channels[-1]  # bottleneck / R skip channels
        c_hi = cfg.enc_channels[-2] + cfg.mask_channels[-2]  # 2R skip channels
        self.embed = nn.Linear(c_lo, cfg.dim)
        self.embed_norm = nn.LayerNorm(cfg.dim)
        self.pos = nn.Parameter(torch.randn(1, cfg.tokens, cfg.dim) * 0.02)
        self.block = SelfAttentionBlock(cfg.dim, cfg.heads, cfg.dropout)
        dec = cfg.dec_channels
        self.skip_lo = nn.Conv2d(c_lo, cfg.skip_channels, 1)
        self.fuse_lo = nn.Sequential(_conv(cfg.dim + cfg.skip_channels, dec[0]), nn.ReLU(inplace=True))
        self.up_hi = nn.Sequential(nn.ConvTranspose2d(dec[0], dec[1], 4, 2, 1), nn.ReLU(inplace=True))
        self.fuse_hi = nn.Sequential(_conv(dec[1] + c_hi, dec[1]), nn.ReLU(inplace=True))
        self.ups = nn.Sequential(
            *[
                nn.Sequential(nn.ConvTranspose2d(dec[i - 1], dec[i], 4, 2, 1), nn.ReLU(inplace=True))
                for i in range(2, len(dec))
            ]
        )
        self.head = _conv(dec[-1], 1)
        # focal-loss prior (Lin et al. 2017): start at p = 0.01 everywhere, not 0.5, so the first
        # updates are not spent learning that almost every pixel is empty
        nn.init.constant_(self.head.bias, -math.log((1 - 0.01) / 0.01))

    def logits(self, rgb: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Pre-sigmoid heatmap [B,320,320] (the focal loss works on logits for stability)."""
        cfg = self.cfg
        b, t = rgb.shape[:2]
        if t != cfg.frames:
            raise ValueError(f"expected T={cfg.frames} frames, got rgb {tuple(rgb.shape)}")
        r = cfg.bottleneck_px
        f_rgb = self.rgb_enc(rgb.flatten(0, 1))  # per resolution [B*T,C,h,w]
        f_mask = self.mask_enc(mask.flatten(0, 1))
        lo = torch.cat([f_rgb[-1], f_mask[-1]], 1)  # [B*T,c_lo,R,R]
        hi = torch.cat([f_rgb[-2], f_mask[-2]], 1)  # [B*T,c_hi,2R,2R]
        z = lo.view(b, t, -1, r * r).permute(0, 1, 3, 2).reshape(b, t * r * r, -1)  # [B,T*R*R,c_lo]
        z = self.embed_norm(self.embed(z)) + self.pos
        z = self.block(z)  # [B,T*R*R,D]
        latent = z.view(b, t, r, r, cfg.dim).mean(1).permute(0, 3, 1, 2)  # [B,D,R,R]
        lo_now = lo.view(b, t, *lo.shape[1:])[:, -1]
        hi_now = hi.view(b, t, *hi.shape[1:])[:, -1]
        x = self.fuse_lo(torch.cat([latent, self.skip_lo(lo_now)], 1))
        x = self.fuse_hi(torch.cat([self.up_hi(x), hi_now], 1))
        x = self.ups(x)
        return self.head(x).squeeze(1)

    def forward(self, rgb: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.logits(rgb, mask))


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def estimate_flops(model: AttentionNet, batch: int = 1) -> int:
    """Forward FLOPs at ``batch`` (torch's FlopCounterMode: convs, matmuls, attention; 1 MAC = 2)."""
    from torch.utils.flop_counter import FlopCounterMode

    cfg = model.cfg
    rgb = torch.zeros(batch, cfg.frames, 3, cfg.frame_px, cfg.frame_px)
    mask = torch.zeros(batch, cfg.frames, 1, cfg.frame_px, cfg.frame_px)
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        model(rgb, mask)
    return int(counter.get_total_flops())
