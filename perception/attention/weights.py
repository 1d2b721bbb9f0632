"""The attention model's weight files: what they hold, how they are written and checked on load.

A weights file (``torch.save`` of a plain dict) holds ``format`` ("avsn.attention"), ``version``,
``preset``, ``net_config`` (the full NetConfig as data, so a file builds its own network even if
presets.yaml changes later), ``model`` (the state dict) and ``meta`` (step, validation figures, the
training config and the dataset command). Training checkpoints hold the same keys plus the
optimizer, scheduler and RNG state, so either kind loads for inference.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from avsn.config import ConfigError, from_dict, to_dict

from .net import AttentionNet, NetConfig

FORMAT = "avsn.attention"
VERSION = 1
SHIPPED_PRESET = "cpu"
SHIPPED_PATH = Path(__file__).resolve().parent.parent / "weights" / "attention_cpu.pt"


class WeightsError(RuntimeError):
    """A weights file is missing, unreadable, or not an attention model of the expected kind."""


class WeightsNotFoundError(WeightsError, FileNotFoundError):
    """No weights file at the given path."""


def record(model: AttentionNet, preset: str, meta: dict | None = None) -> dict:
    """The dict a weights file holds."""
    return {
        "format": FORMAT,
        "version": VERSION,
        "preset": preset,
        "net_config": to_dict(model.cfg),
        "model": {k: v.detach().clone() for k, v in model.state_dict().items()},
        "meta": dict(meta or {}),
    }


def save_atomic(obj: dict, path: str | Path) -> Path:
    """torch.save to ``path`` through a temporary file, so a crash never leaves half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)
    return path


def load(path: str | Path, preset: str | None = None) -> tuple[AttentionNet, dict]:
    """Build the network a weights file describes and load its parameters (eval mode).

    ``preset``: refuse a file trained with another preset. Returns (model, the file's dict)."""
    path = Path(path)
    if not path.is_file():
        raise WeightsNotFoundError(
            f"{path}: no attention weights file; train one with `avsn-train attention` "
            f"(docs/attention.md) or pass the path of a checkpoint.pt / weights.pt"
        )
    try:
        data = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # torch raises many types for a corrupt or foreign file
        raise WeightsError(f"{path}: not a readable torch file ({type(e).__name__}: {e})") from e
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise WeightsError(f"{path}: format {got!r}, expected an attention weights file ({FORMAT!r})")
    if data.get("version") != VERSION:
        raise WeightsError(f"{path}: weights version {data.get('version')!r}, this code reads {VERSION}")
    if preset is not None and data.get("preset") != preset:
        raise WeightsError(f"{path}: weights of preset {data.get('preset')!r}, expected preset {preset!r}")
    try:
        cfg = from_dict(NetConfig, data["net_config"], source=str(path))
    except ConfigError as e:
        raise WeightsError(f"{path}: stored net_config does not fit this code: {e}") from e
    model = AttentionNet(cfg)
    try:
        model.load_state_dict(data["model"])
    except RuntimeError as e:
        raise WeightsError(f"{path}: parameters do not match the stored net_config: {e}") from e
    return model.eval(), data
