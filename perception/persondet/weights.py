"""The shipped weights file: format tag, version, net config, parameters, decoding threshold.

A training checkpoint (with optimizer state) is exported to this smaller form for shipping;
:func:`load_weights` refuses files of another format or version with :class:`WeightsError`.
"""

from __future__ import annotations

from pathlib import Path

import torch

from avsn.config import from_dict, to_dict

from ..detectors import DetectorError
from .net import NetConfig, PersonNet

FORMAT = "avsn-persondet"
VERSION = 1
DEFAULT_WEIGHTS = Path(__file__).resolve().parent.parent / "weights" / "person_detector.pt"


class WeightsError(DetectorError):
    """The detector's weights file is missing, unreadable, or from another format / version."""


def save_weights(path: str | Path, model: PersonNet, score_threshold: float, info: dict) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().clone() for k, v in model.state_dict().items()}
    blob = {
        "format": FORMAT,
        "version": VERSION,
        "net": to_dict(model.cfg),
        "state_dict": state,
        "score_threshold": float(score_threshold),
        "info": info,
    }
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)


def load_weights(path: str | Path | None = None) -> tuple[PersonNet, dict]:
    """The model (eval mode) and the file's metadata; ``None`` = the shipped weights."""
    path = Path(DEFAULT_WEIGHTS if path is None else path)
    if not path.is_file():
        raise WeightsError(
            f"learned detector: weights file {path} not found (train with `avsn-train detector` "
            "or pass weights=PATH)"
        )
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise WeightsError(f"learned detector: cannot read weights file {path}: {e}") from e
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        got = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
        raise WeightsError(f"learned detector: {path} is not a {FORMAT} weights file (format {got!r})")
    if blob.get("version") != VERSION:
        raise WeightsError(
            f"learned detector: {path} has weights version {blob.get('version')}, this code reads "
            f"version {VERSION} (retrain or export with this version)"
        )
    model = PersonNet(from_dict(NetConfig, blob["net"]))
    model.load_state_dict(blob["state_dict"])
    model.eval()
    return model, {k: v for k, v in blob.items() if k != "state_dict"}
