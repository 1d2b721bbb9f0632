"""The CenterNet-style person detector (Zhou et al. 2019, "Objects as Points"), small enough for
one CPU core: a strided conv backbone (/2 .. /16), a two-step top-down path back to stride 4 with
lateral skips, and three heads at stride 4: center heatmap logits (1), log box size in output
cells (2) and sub-cell center offset (2).

Input: float [B,3,P,P], the window resized to ``input_px`` (P) and scaled by :func:`normalize`.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn
from torch.nn import functional as F

STRIDE = 4


@dataclasses.dataclass(frozen=True)
class NetConfig:
    input_px: int = 128  # every window (96 px fast path, 160 px rectified) is resized to this
    widths: tuple[int, int, int, int] = (16, 32, 64, 96)  # channels at stride 2, 4, 8, 16
    head_width: int = 48
    prior_prob: float = 0.01  # initial heatmap probability (focal-loss bias init)

    def __post_init__(self):
        if self.input_px % 16:
            raise ValueError(f"NetConfig.input_px must be a multiple of 16, got {self.input_px}")


def conv_bn(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True)
    )


class Residual(nn.Module):
    def __init__(self, c: int):
        super().__init__()
        self.body = nn.Sequential(conv_bn(c, c), nn.Conv2d(c, c, 3, 1, 1, bias=False), nn.BatchNorm2d(c))

    def forward(self, x):
        return F.relu(x + self.body(x))


class PersonNet(nn.Module):
    def __init__(self, cfg: NetConfig | None = None):
        super().__init__()
        self.cfg = cfg or NetConfig()
        w1, w2, w3, w4 = self.cfg.widths
        hw = self.cfg.head_width
        self.s2 = nn.Sequential(conv_bn(3, w1, 2), conv_bn(w1, w1))
        self.s4 = nn.Sequential(conv_bn(w1, w2, 2), Residual(w2))
        self.s8 = nn.Sequential(conv_bn(w2, w3, 2), Residual(w3))
        self.s16 = nn.Sequential(conv_bn(w3, w4, 2), Residual(w4), Residual(w4))
        self.lat8 = nn.Conv2d(w3, w4, 1)
        self.up8 = conv_bn(w4, w3)
        self.lat4 = nn.Conv2d(w2, w3, 1)
        self.up4 = conv_bn(w3, hw)
        self.heat = self._head(hw, 1)
        self.size = self._head(hw, 2)
        self.offset = self._head(hw, 2)
        p = self.cfg.prior_prob
        nn.init.constant_(self.heat[-1].bias, -float(torch.log(torch.tensor((1 - p) / p))))

    @staticmethod
    def _head(c: int, out: int) -> nn.Sequential:
        return nn.Sequential(nn.Conv2d(c, c, 3, 1, 1), nn.ReLU(inplace=True), nn.Conv2d(c, out, 1))

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """x [B,3,P,P] -> heat logits [B,1,P/4,P/4], log_size [B,2,..] (w, h in cells), offset [B,2,..]."""
        f4 = self.s4(self.s2(x))
        f8 = self.s8(f4)
        f16 = self.s16(f8)
        u8 = self.up8(F.interpolate(f16, scale_factor=2.0, mode="nearest") + self.lat8(f8))
        u4 = self.up4(F.interpolate(u8, scale_factor=2.0, mode="nearest") + self.lat4(f4))
        return {"heat": self.heat(u4), "log_size": self.size(u4), "offset": self.offset(u4)}


def normalize(rgb_u8: torch.Tensor) -> torch.Tensor:
    """uint8 [B,P,P,3] (or float in [0,255]) -> float [B,3,P,P] roughly zero-mean, unit-scale."""
    x = rgb_u8.permute(0, 3, 1, 2).float()
    return (x - 127.5) / 64.0
