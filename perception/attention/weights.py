"""The attention model's weight files: what they hold, how they are written and checked on load.

A weights file (``torch.save`` of a plain dict: tensors and plain data only) holds ``format``
("avsn.attention"), ``version``, ``preset``, ``net_config`` (the full NetConfig as data, so a file
builds its own network even if presets.yaml changes later), ``model`` (the state dict) and
``meta`` (step, validation figures, the training config and the dataset command). It is read with
:func:`avsn.checkpoint.load_weights` (``weights_only=True``): a file that would run code is
refused. A training run's ``checkpoint.pt`` holds the same keys plus the optimizer, scheduler and
RNG state; only the trainer's resume reads it (:func:`avsn.checkpoint.load_resume`), inference
reads the ``weights.pt`` written beside it at every save.
"""

from __future__ import annotations

import pickle
from pathlib import Path

from avsn.checkpoint import CheckpointFormatError, load_weights, stamp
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
    return stamp(
        FORMAT,
        VERSION,
        {
            "preset": preset,
            "net_config": to_dict(model.cfg),
            "model": {k: v.detach().clone() for k, v in model.state_dict().items()},
            "meta": dict(meta or {}),
        },
    )


def load(path: str | Path, preset: str | None = None) -> tuple[AttentionNet, dict]:
    """Build the network a weights file describes and load its parameters (eval mode).

    ``preset``: refuse a file trained with another preset. Returns (model, the file's dict)."""
    path = Path(path)
    if not path.is_file():
        raise WeightsNotFoundError(
            f"{path}: no attention weights file; train one with `avsn-train attention` "
            f"(docs/attention.md) or pass the path of a run's weights.pt"
        )
    try:
        data = load_weights(path, FORMAT, (VERSION,))
    except CheckpointFormatError as e:  # not torch, another format or version, or a file holding code
        refused = "refused" in str(e)
        hint = " (a run's checkpoint.pt is for --resume; pass the weights.pt beside it)" if refused else ""
        raise WeightsError(f"{e}{hint}") from e
    except (pickle.UnpicklingError, RuntimeError, EOFError) as e:  # a damaged torch archive
        raise WeightsError(f"{path}: not a readable torch file ({type(e).__name__}: {e})") from e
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
