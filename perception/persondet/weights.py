"""The shipped weights file: format tag, version, net config, parameters, decoding threshold.

A training checkpoint (with optimizer state) is exported to this smaller form for shipping;
:func:`load_weights` reads it with :func:`avsn.checkpoint.load_weights` (``weights_only=True``: a
file that would run code is refused) and refuses files of another format or version with
:class:`WeightsError`.
"""

from __future__ import annotations

import pickle
from pathlib import Path

from avsn.checkpoint import CheckpointFormatError, save_atomic, stamp
from avsn.checkpoint import load_weights as load_checked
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
    body = {
        "net": to_dict(model.cfg),
        "state_dict": state,
        "score_threshold": float(score_threshold),
        "info": info,
    }
    save_atomic(stamp(FORMAT, VERSION, body), path)


def load_weights(path: str | Path | None = None) -> tuple[PersonNet, dict]:
    """The model (eval mode) and the file's metadata; ``None`` = the shipped weights."""
    path = Path(DEFAULT_WEIGHTS if path is None else path)
    if not path.is_file():
        raise WeightsError(
            f"learned detector: weights file {path} not found (train with `avsn-train detector` "
            "or pass weights=PATH)"
        )
    try:
        blob = load_checked(path, FORMAT, (VERSION,))
    except CheckpointFormatError as e:
        if "not a readable torch file" in str(e) or "refused" in str(e):
            raise WeightsError(f"learned detector: cannot read weights file {path}: {e}") from e
        raise WeightsError(
            f"learned detector: {path} is not a {FORMAT} weights file of version {VERSION} ({e}; retrain "
            "or export with this version)"
        ) from e
    except (pickle.UnpicklingError, RuntimeError, EOFError) as e:  # a damaged torch archive
        raise WeightsError(f"learned detector: cannot read weights file {path}: {e}") from e
    model = PersonNet(from_dict(NetConfig, blob["net"]))
    model.load_state_dict(blob["state_dict"])
    model.eval()
    return model, {k: v for k, v in blob.items() if k != "state_dict"}
