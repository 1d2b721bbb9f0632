"""Both CNN designs of the world model: the same feature-map sizes, and each learns images."""

import pytest
import torch

from avsn.agent.cnn import ConvDecoder, ConvEncoder
from avsn.agent.dreamer import Dreamer
from avsn.agent.dreamer_config import DecoderConfig, EncoderConfig, make_config
from avsn.agent.spaces import ObsKey

DESIGNS = [("pool", False), ("stride", False), ("stride", True)]


@pytest.mark.parametrize(("design", "channels_last"), DESIGNS)
def test_encoder_and_decoder_shapes(design, channels_last):
    enc = ConvEncoder(
        96, 96, 3, EncoderConfig(depth=4, mults=(2, 3, 4, 4), cnn=design, channels_last=channels_last)
    )
    assert enc.out_features == 16 * 6 * 6  # 4 stages halve 96 -> 6; last depth 4 x 4
    img = torch.randint(0, 256, (5, 96, 96, 3), dtype=torch.uint8)
    assert enc(img).shape == (5, 576)
    dec = ConvDecoder(
        64, 16, 96, 96, 3, DecoderConfig(depth=4, units=16, cnn=design, channels_last=channels_last)
    )
    out = dec(torch.randn(5, 64), torch.randn(5, 16))
    assert out.shape == (5, 96, 96, 3) and (out >= 0).all() and (out <= 1).all()


def test_channels_last_changes_memory_not_values():
    torch.manual_seed(0)
    a = ConvEncoder(32, 32, 3, EncoderConfig(depth=2, mults=(2, 3), cnn="stride"))
    b = ConvEncoder(32, 32, 3, EncoderConfig(depth=2, mults=(2, 3), cnn="stride", channels_last=True))
    b.load_state_dict(a.state_dict())
    img = torch.randint(0, 256, (3, 32, 32, 3), dtype=torch.uint8)
    torch.testing.assert_close(a(img), b(img), rtol=1e-5, atol=1e-5)


def test_unknown_design_is_refused_by_name():
    with pytest.raises(ValueError, match=r"enc\.cnn='dense'"):
        ConvEncoder(32, 32, 3, EncoderConfig(cnn="dense"))


def image_batch(b=3, t=5, size=16):
    """A bright square that walks one pixel per step: predictable from the previous frame."""
    x = torch.zeros(b, t, size, size, 3, dtype=torch.uint8)
    for i in range(b):
        for j in range(t):
            p = (i * 3 + j) % (size - 4)
            x[i, j, p : p + 4, p : p + 4] = 255
    return {
        "image": x,
        "action": torch.zeros(b, t, dtype=torch.int64),
        "reward": torch.zeros(b, t),
        "is_first": torch.zeros(b, t, dtype=torch.bool).index_fill_(1, torch.tensor([0]), True),
        "is_last": torch.zeros(b, t, dtype=torch.bool),
        "is_terminal": torch.zeros(b, t, dtype=torch.bool),
    }


@pytest.mark.parametrize(
    ("design", "precision"), [("pool", "float32"), ("stride", "float32"), ("stride", "bfloat16")]
)
def test_tiny_world_model_overfits_tiny_image_replay(design, precision):
    torch.manual_seed(0)
    cfg = make_config(
        "tiny",
        [
            f"precision={precision}",
            f"enc.cnn={design}",
            f"dec.cnn={design}",
            "enc.mults=[2,2]",
            "dec.mults=[2,2]",
            "dec.bspace=2",
            "opt.lr=3.0e-3",
            "opt.warmup=0",
        ],
    )
    agent = Dreamer({"image": ObsKey("image", (16, 16, 3))}, 2, cfg)
    batch = image_batch()
    first = agent.train_step(batch, imagine=False)["loss/rec/image"]
    for _ in range(100):
        last = agent.train_step(batch, imagine=False)["loss/rec/image"]
    # an all-grey prediction scores the pixel variance; the square's pixels must be learned
    assert last < 0.3 * first, (first, last)


def test_a_bf16_update_computes_the_float32_loss_closely_and_keeps_float32_state():
    torch.manual_seed(0)
    over = ["enc.mults=[2,2]", "dec.mults=[2,2]", "dec.bspace=2"]
    agent = Dreamer({"image": ObsKey("image", (16, 16, 3))}, 2, make_config("tiny", over))
    batch = image_batch()
    torch.manual_seed(1)
    full, _ = agent.loss(batch, imagine=True)
    agent.cfg.precision = "bfloat16"
    torch.manual_seed(1)
    half, metrics = agent.loss(batch, imagine=True)
    assert half.dtype == torch.float32  # the losses are summed in float32
    torch.testing.assert_close(half, full, rtol=0.05, atol=0.05)  # bf16 keeps ~3 significant digits
    agent.train_step(batch)
    assert all(p.dtype == torch.float32 for p in agent.parameters())  # the weights stay float32
    assert all(torch.isfinite(torch.tensor(v)) for v in metrics.values())


def test_an_unknown_precision_is_refused_by_name():
    with pytest.raises(ValueError, match=r"precision: expected one of float32, bfloat16, got 'half'"):
        make_config("tiny", ["precision=half"])
