"""The attention network of paper 3.2: geometry of both presets, output shape and range."""

import pytest
import torch

from avsn.config import ConfigError
from avsn.perception.attention.net import AttentionNet, make_config, normalize
from avsn.perception.attention.train import lr_factor


def _inputs(batch, seed=0):
    g = torch.Generator().manual_seed(seed)
    rgb = torch.randint(0, 256, (batch, 5, 320, 320, 3), dtype=torch.uint8, generator=g)
    mask = (torch.rand(batch, 5, 320, 320, generator=g) > 0.95).to(torch.uint8)
    return normalize(rgb, mask)


@pytest.mark.parametrize(
    ("preset", "batch", "bottleneck", "skip_hi"), [("cpu", 2, 20, 40), ("paper", 1, 40, 80)]
)
def test_presets_have_the_paper_geometry_and_a_heatmap_output(preset, batch, bottleneck, skip_hi):
    cfg = make_config(preset)
    assert cfg.bottleneck_px == bottleneck and cfg.tokens == 5 * bottleneck**2 and cfg.heads == 8
    torch.manual_seed(0)
    model = AttentionNet(cfg).eval()
    rgb, mask = _inputs(batch)
    feats = model.rgb_enc(rgb[:, 0])
    assert feats[-1].shape[-2:] == (bottleneck, bottleneck)  # bottleneck and low skip
    assert feats[-2].shape[-2:] == (skip_hi, skip_hi)  # high skip
    with torch.no_grad():
        heat = model(rgb, mask)
    assert heat.shape == (batch, 320, 320) and heat.dtype == torch.float32
    assert torch.isfinite(heat).all() and heat.min() >= 0 and heat.max() <= 1


def test_normalize_is_rgb_over_255_and_mask_zero_one():
    rgb = torch.tensor([0, 51, 255], dtype=torch.uint8).view(1, 1, 1, 1, 3)
    mask = torch.tensor([[[[0, 1]]]], dtype=torch.uint8)
    r, m = normalize(rgb, mask)
    assert r.shape == (1, 1, 3, 1, 1) and m.shape == (1, 1, 1, 1, 2)
    torch.testing.assert_close(r.flatten(), torch.tensor([0.0, 0.2, 1.0]))
    torch.testing.assert_close(m.flatten(), torch.tensor([0.0, 1.0]))


def test_the_output_depends_on_past_frames_through_attention():
    torch.manual_seed(0)
    model = AttentionNet(make_config("tiny")).eval()
    rgb, mask = _inputs(1)
    rgb.requires_grad_(True)
    model.logits(rgb, mask).sum().backward()
    # the oldest frame reaches the heatmap only through the tokens (the skips are the newest's)
    per_frame = rgb.grad.abs().flatten(2).sum(2)[0]
    assert (per_frame > 0).all(), per_frame


def test_bad_presets_and_overrides_are_config_errors():
    with pytest.raises(ConfigError, match="unknown preset"):
        make_config("huge")
    with pytest.raises(ConfigError, match="dec_channels needs 5 entries"):
        make_config("cpu", ["dec_channels=[8, 8]"])
    with pytest.raises(ConfigError, match="divisible by heads"):
        make_config("cpu", ["dim=60"])


def test_learning_rate_warms_up_linearly_then_decays_by_cosine():
    warm, total = 10, 110
    assert [lr_factor(s, warm, total) for s in (0, 4, 9)] == pytest.approx([0.1, 0.5, 1.0])
    assert lr_factor(10, warm, total) == pytest.approx(1.0)
    assert lr_factor(60, warm, total) == pytest.approx(0.5, abs=0.02)  # half way through the cosine
    assert lr_factor(109, warm, total) == pytest.approx(0.0, abs=1e-9)
    assert lr_factor(109, warm, total, min_ratio=0.1) == pytest.approx(0.1)
