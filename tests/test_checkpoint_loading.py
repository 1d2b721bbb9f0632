"""Shared weights files load without unpickling: a crafted file is refused before it runs code,
by avsn.checkpoint.load_weights and by every perception loader built on it; atomic writes."""

from __future__ import annotations

import random

import numpy as np
import pytest
import torch

from avsn.checkpoint import (
    CheckpointFormatError,
    load_resume,
    load_weights,
    restore_rng,
    rng_state,
    save_atomic,
    stamp,
)
from avsn.perception.attention import weights as attention_weights
from avsn.perception.persondet import weights as detector_weights


class _Payload:
    """Unpickling this object creates ``marker``: proof that loading ran code."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _crafted(tmp_path, fmt: str, version: int = 1):
    marker = tmp_path / "code_ran"
    path = tmp_path / "crafted.pt"
    torch.save({"format": fmt, "version": version, "extra": _Payload(marker)}, path)
    return path, marker


def test_a_crafted_pickle_bearing_file_is_refused_without_running_it(tmp_path):
    path, marker = _crafted(tmp_path, "avsn.attention")
    with pytest.raises(CheckpointFormatError, match=r"crafted\.pt: refused.*would run code"):
        load_weights(path, "avsn.attention")
    assert not marker.exists()


def test_the_perception_loaders_refuse_it_too(tmp_path):
    path, marker = _crafted(tmp_path, attention_weights.FORMAT)
    with pytest.raises(attention_weights.WeightsError, match="refused"):
        attention_weights.load(path)
    path, marker = _crafted(tmp_path, detector_weights.FORMAT)
    with pytest.raises(detector_weights.WeightsError, match="cannot read weights file"):
        detector_weights.load_weights(path)
    assert not marker.exists()


def test_format_and_version_are_checked_and_named(tmp_path):
    path = save_atomic(stamp("avsn.attention", 2, {"model": {"w": torch.zeros(2)}}), tmp_path / "w.pt")
    assert not list(tmp_path.glob("*.tmp"))
    assert torch.equal(load_weights(path, "avsn.attention", (1, 2))["model"]["w"], torch.zeros(2))
    with pytest.raises(CheckpointFormatError, match=r"format 'avsn\.attention' version 2, expected 'x'"):
        load_weights(path, "x")
    with pytest.raises(CheckpointFormatError, match=r"version 2, expected 'avsn\.attention' version 1"):
        load_weights(path, "avsn.attention")
    (tmp_path / "text.pt").write_text("not torch")
    with pytest.raises(CheckpointFormatError, match="not a readable torch file"):
        load_weights(tmp_path / "text.pt", "avsn.attention")
    with pytest.raises(FileNotFoundError):
        load_weights(tmp_path / "absent.pt", "avsn.attention")


def test_the_shipped_weights_load_weights_only():
    for path, fmt in (
        (attention_weights.SHIPPED_PATH, attention_weights.FORMAT),
        (detector_weights.DEFAULT_WEIGHTS, detector_weights.FORMAT),
    ):
        data = load_weights(path, fmt)
        assert data["format"] == fmt and data["version"] == 1


def test_a_resume_checkpoint_carries_the_rng_states_back(tmp_path):
    torch.manual_seed(5)
    np.random.seed(5)
    random.seed(5)
    state = rng_state()
    expected = (torch.rand(3), np.random.rand(3), random.random())
    save_atomic(stamp("run", 1, {"rng": state}), tmp_path / "ckpt.pt")
    torch.manual_seed(9)
    np.random.seed(9)
    random.seed(9)
    restore_rng(load_resume(tmp_path / "ckpt.pt", "run")["rng"])
    got = (torch.rand(3), np.random.rand(3), random.random())
    assert torch.equal(got[0], expected[0]) and np.array_equal(got[1], expected[1]) and got[2] == expected[2]
    with pytest.raises(CheckpointFormatError, match="expected 'other'"):
        load_resume(tmp_path / "ckpt.pt", "other")


def test_json_is_written_atomically_and_replaces_the_old_file(tmp_path):
    import json

    from avsn.atomic import write_json_atomic

    path = tmp_path / "manifest.json"
    path.write_text("{half a file")
    write_json_atomic(path, {"episodes": [1, 2]}, durable=True)
    assert json.loads(path.read_text()) == {"episodes": [1, 2]}
    assert [p.name for p in tmp_path.iterdir()] == ["manifest.json"]  # no temporary left behind
