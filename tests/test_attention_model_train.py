"""Training the attention model: a tiny model overfits a tiny batch; a resumed run makes exactly the
updates of an uninterrupted one; the command refuses to overwrite a run."""

import json

import numpy as np
import pytest
import torch
from attention_model_data import write_tiny_dataset

from avsn.checkpoint import seed_everything
from avsn.perception.attention import metrics
from avsn.perception.attention.batches import batch_indices, gather, open_split, to_tensors
from avsn.perception.attention.losses import attention_loss
from avsn.perception.attention.net import AttentionNet, make_config
from avsn.perception.attention.train import CHECKPOINT, TrainConfig, Trainer, main


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("attention") / "ds"
    write_tiny_dataset(root)
    return root


def test_a_tiny_model_overfits_a_tiny_batch(data):
    torch.manual_seed(0)
    ds = open_split(str(data), "train")
    rgb, mask, target = to_tensors(gather(ds, np.array([0, 9])))
    model = AttentionNet(make_config("tiny"))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = None
    for _ in range(120):
        loss = attention_loss(model.logits(rgb, mask), target)["loss"]
        first = float(loss.detach()) if first is None else first
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        pred = model(rgb, mask).numpy()
    assert float(loss.detach()) < 0.3 * first
    assert metrics.dice(pred, target.numpy()).min() > 0.7
    assert metrics.peak_distance(pred, target.numpy()).max() < 8.0


def test_batches_are_a_pure_function_of_seed_and_step():
    a = [batch_indices(10, 3, 7, s) for s in range(6)]
    assert [batch_indices(10, 3, 7, s).tolist() for s in range(6)] == [x.tolist() for x in a]
    # an epoch of 3 batches covers 9 distinct samples; the next epoch is another order
    assert len(set(np.concatenate(a[:3]).tolist())) == 9
    assert not all((x == y).all() for x, y in zip(a[:3], a[3:], strict=True))


def _cfg(data, out, **kw):
    base = dict(
        data=str(data),
        out=str(out),
        preset="tiny",
        net_overrides=["dropout=0.3"],
        steps=6,
        batch_size=2,
        warmup_steps=2,
        val_every=100,
        val_samples=3,
        progress=False,
    )
    return TrainConfig(**{**base, **kw})


def test_resume_reproduces_the_next_step_exactly(data, tmp_path):
    seed_everything(_cfg(data, tmp_path).seed)  # as main() does, once per process
    straight = Trainer(_cfg(data, tmp_path / "straight"))
    straight.run(until=4)

    seed_everything(_cfg(data, tmp_path).seed)  # a second process
    first = Trainer(_cfg(data, tmp_path / "split"))
    first.run(until=3)  # stops and saves at step 3
    del first
    torch.manual_seed(123)  # a resumed process starts with other RNG states
    np.random.seed(123)
    resumed = Trainer(_cfg(data, tmp_path / "split"))
    resumed.load(tmp_path / "split" / CHECKPOINT)
    assert resumed.step == 3
    resumed.run(until=4)

    a, b = straight.model.state_dict(), resumed.model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert straight.opt.param_groups[0]["lr"] == resumed.opt.param_groups[0]["lr"]
    # and the step did change the parameters (dropout and flips were in play)
    ckpt = torch.load(tmp_path / "split" / CHECKPOINT, weights_only=False)
    assert ckpt["step"] == 4 and set(ckpt) >= {"model", "optimizer", "scheduler", "rng", "net_config"}


def test_the_command_trains_validates_and_refuses_to_overwrite(data, tmp_path, capsys):
    out = tmp_path / "run"
    args = ["--data", str(data), "--out", str(out), "--preset", "tiny", "--steps", "4", "--warmup-steps", "1"]
    args += ["--batch-size", "2", "--val-every", "2", "--val-samples", "4", "--no-progress"]
    assert main(args) == 0
    lines = [json.loads(ln) for ln in (out / "metrics.jsonl").read_text().splitlines()]
    vals = [ln for ln in lines if "val/dice" in ln]
    assert [v["step"] for v in vals] == [2, 4] and all(v["val/samples"] == 4 for v in vals)
    assert (out / "weights.pt").is_file()
    assert main(args) == 2
    assert "pass --resume" in capsys.readouterr().err
    assert main([*args, "--resume", "--lr", "0.5"]) == 2
    assert "lr: saved 0.001, given 0.5" in capsys.readouterr().err
    assert main(["--data", str(tmp_path / "nothing"), "--out", str(tmp_path / "r2")]) == 2
    assert "no such directory" in capsys.readouterr().err
