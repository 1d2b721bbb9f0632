"""The held-out comparison: every method scored by the same metrics, files written."""

import json

import pytest
from attention_model_data import write_tiny_dataset, write_tiny_weights

from avsn.perception.attention.evaluate import main


def test_evaluate_writes_the_table_and_scores_the_baselines(tmp_path, capsys):
    write_tiny_dataset(tmp_path / "ds", train_episodes=1, val_episodes=1)
    ckpt = write_tiny_weights(tmp_path / "w.pt")
    out = tmp_path / "results"
    args = ["--data", str(tmp_path / "ds"), "--checkpoint", str(ckpt), "--out", str(out), "--no-progress"]
    assert main(args) == 0
    res = json.loads((out / "val.json").read_text())
    f = res["figures"]["all"]
    assert res["samples"] == 6 and f["model"]["peak_samples"] == 6
    # the synthetic walker moves at constant velocity: that baseline is exact, standing still is not
    assert f["constant_velocity"]["dice"] == pytest.approx(1.0, abs=1e-3)
    assert f["constant_velocity"]["peak_px_mean"] == pytest.approx(0.0, abs=1.5)
    assert f["current_position"]["peak_px_mean"] > 10
    m = res["margins"]["current_position"]
    assert m["dice"] == pytest.approx(f["model"]["dice"] - f["current_position"]["dice"])
    assert m["beats_on_dice"] == (m["dice"] > 0)
    text = (out / "val.md").read_text()
    assert "| constant_velocity | 1.0000 |" in text and "Verdict" in text
    assert main([*args[:2], "--checkpoint", str(tmp_path / "none.pt"), "--out", str(out)]) == 2
    assert "no attention weights file" in capsys.readouterr().err
