"""Checkpoint files: one atomic write, one checked format, one RNG capture for every trainer.

Two kinds of file, kept apart on purpose:

- **shared weights** (shipped models, exported policies): tensors plus plain data (numbers,
  strings, lists, dicts), written with :func:`save_atomic` and read with :func:`load_weights`,
  which uses ``torch.load(weights_only=True)``: a crafted file cannot run code.
- **a run's own resume checkpoint** (optimizer, replay pointers, numpy RNG state, loop state):
  :func:`load_resume` may unpickle, so it is only ever called on the checkpoint inside the run
  directory that the same program wrote; never on a file a user was given.

Both carry ``{"format": KIND, "version": N}``; a load checks both and raises
:class:`CheckpointFormatError` naming the file, what it holds and what was expected.
Global RNG state (torch, numpy's legacy global, python) is seeded once at an entry point with
:func:`seed_everything`, never in constructors.
"""

from __future__ import annotations

import os
import random
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from avsn.errors import CheckpointFormatError  # defined with the shared errors: catchable without torch

__all__ = [
    "CheckpointFormatError",
    "load_resume",
    "load_weights",
    "restore_rng",
    "rng_state",
    "save_atomic",
    "seed_everything",
    "stamp",
]


def save_atomic(obj: dict, path: str | Path) -> Path:
    """``torch.save`` to a temporary file beside ``path``, then rename: readers never see half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)
    return path


def stamp(kind: str, version: int, body: dict) -> dict:
    """``body`` with the format header a later load checks."""
    return {"format": kind, "version": int(version), **body}


def _check(data: Any, path: Path, kind: str, versions: tuple[int, ...]) -> dict:
    if not isinstance(data, dict):
        raise CheckpointFormatError(f"{path}: holds a {type(data).__name__}, expected a {kind!r} checkpoint")
    got_kind, got_version = data.get("format"), data.get("version")
    if got_kind != kind or got_version not in versions:
        raise CheckpointFormatError(
            f"{path}: format {got_kind!r} version {got_version!r}, expected {kind!r} version "
            f"{' or '.join(map(str, versions))}"
        )
    return data


def load_weights(path: str | Path, kind: str, versions: tuple[int, ...] = (1,)) -> dict:
    """A shared weights file, loaded without unpickling (``weights_only=True``)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such weights file")
    if not zipfile.is_zipfile(path):  # torch.save writes a zip archive; anything else is not ours
        raise CheckpointFormatError(f"{path}: not a readable torch file; expected a {kind!r} weights file")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises UnpicklingError (or RuntimeError) for a file holding code
        if "weights_only" in str(e) or "Unpickl" in type(e).__name__:
            raise CheckpointFormatError(
                f"{path}: refused: the file holds Python objects beyond tensors and plain data "
                f"(loading it would run code); expected a {kind!r} weights file"
            ) from e
        raise
    return _check(data, path, kind, versions)


def load_resume(path: str | Path, kind: str, versions: tuple[int, ...] = (1,)) -> dict:
    """A run's own resume checkpoint. It may unpickle (numpy RNG state, loop state): call it only on
    the checkpoint in the run directory this program wrote, never on a file from elsewhere."""
    path = Path(path)
    data = torch.load(path, map_location="cpu", weights_only=False)
    return _check(data, path, kind, versions)


def seed_everything(seed: int) -> None:
    """Seed torch, numpy's global RNG and python's ``random``: called once, at an entry point."""
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    random.seed(seed)


def rng_state() -> dict:
    """The global RNG states (torch CPU, numpy global, python), for a resume checkpoint."""
    return {
        "torch": torch.get_rng_state(),
        "numpy_global": np.random.get_state(),
        "python": random.getstate(),
    }


def restore_rng(state: dict) -> None:
    """Inverse of :func:`rng_state`."""
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy_global"])
    random.setstate(state["python"])
