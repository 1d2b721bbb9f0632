"""The attention dataset on disk: memory-mapped arrays and a manifest (paper 3.1; docs/attention.md).

One directory holds

- ``rgb.npy`` uint8 [N,320,320,3], ``mask.npy`` uint8 [N,320,320], ``heat.npy`` float16 [N,320,320]:
  one row per center-view frame at 10 Hz, episodes laid end to end;
- ``boxes.npy`` float32 [M,7]: (frame, track_id, x0, y0, x1, y1, score), 320 px coordinates;
- ``samples_train.npy`` / ``samples_val.npy`` int64 [S,6]: frame indices (t-20, t-15, t-10, t-5, t,
  t+20), the T = 5 past frames oldest first, then the target frame; never across an episode;
- ``manifest.json``: what the arrays mean, the planned and the finished episodes, ``complete``.

The writer (:mod:`.dataset_writer`) is resumable: an episode counts only once its frames, its
boxes and the manifest naming it are on disk, and a rerun continues after the last finished one.

"Half-precision memory maps": uint8 holds the renders and the masks exactly (half the bytes of
float16); the heatmaps are float16.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from .frames import MODEL_FRAME_PX

VERSION = 1
RATE_HZ = 10
OFFSETS_S = (-2.0, -1.5, -1.0, -0.5, 0.0)
HORIZON_S = 2.0
OFFSETS_FRAMES = tuple(round(s * RATE_HZ) for s in OFFSETS_S)  # (-20, -15, -10, -5, 0)
HORIZON_FRAMES = round(HORIZON_S * RATE_HZ)  # 20
SPLITS = ("train", "val")
BOX_COLUMNS = ("frame", "track_id", "x0", "y0", "x1", "y1", "score")

PX = MODEL_FRAME_PX
FRAME_ARRAYS = {  # name -> (dtype, per-frame shape)
    "rgb": (np.uint8, (PX, PX, 3)),
    "mask": (np.uint8, (PX, PX)),
    "heat": (np.float16, (PX, PX)),
}
MANIFEST = "manifest.json"
BOX_PARTS = "boxes_parts"


class DatasetError(ValueError):
    """A dataset directory, its manifest or data handed to the writer is not what was expected."""


@dataclasses.dataclass(frozen=True)
class EpisodePlan:
    id: int
    world: str
    seed: int
    split: str
    num_frames: int


def sample_rows(first_frame: int, num_frames: int) -> np.ndarray:
    """int64 [S,6] sample table of one episode: every t whose past and future frames lie inside it."""
    lo = first_frame - OFFSETS_FRAMES[0]
    hi = first_frame + num_frames - 1 - HORIZON_FRAMES
    t = np.arange(lo, hi + 1, dtype=np.int64)
    offsets = np.array([*OFFSETS_FRAMES, HORIZON_FRAMES], np.int64)
    return (t[:, None] + offsets[None, :]).reshape(-1, len(offsets))


def read_manifest(root: str | Path) -> dict:
    path = Path(root) / MANIFEST
    if not path.is_file():
        raise DatasetError(
            f"{path}: no manifest; expected an attention dataset made by avsn-dataset attention"
        )
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise DatasetError(f"{path}: not valid JSON ({e})") from e
    if manifest.get("version") != VERSION:
        raise DatasetError(f"{path}: manifest version {manifest.get('version')!r}, expected {VERSION}")
    for key in ("num_frames", "episodes", "plan", "target", "complete"):
        if key not in manifest:
            raise DatasetError(f"{path}: manifest lacks {key!r}")
    return manifest


def _open_array(root: Path, name: str, dtype, shape: tuple, mode: str = "r") -> np.ndarray:
    path = root / f"{name}.npy"
    if not path.is_file():
        raise DatasetError(f"{path}: missing; expected {np.dtype(dtype).name} {list(shape)}")
    try:
        arr = np.lib.format.open_memmap(path, mode=mode)
    except ValueError as e:
        raise DatasetError(f"{path}: not a readable .npy file ({e})") from e
    if arr.dtype != np.dtype(dtype) or tuple(arr.shape) != tuple(shape):
        raise DatasetError(
            f"{path}: holds {arr.dtype} {list(arr.shape)}, expected {np.dtype(dtype).name} {list(shape)}"
        )
    return arr


# ---------------------------------------------------------------------------------------- writer
class AttentionDataset:
    """One split of a finished dataset, read through memory maps.

    ``sample(i)`` gives rgb uint8 [T,320,320,3], mask uint8 [T,320,320], target float32 [320,320]
    (heat of frame t+20), current float32 [320,320] (heat of frame t) and frames int64 [6];
    ``batches`` streams fixed-size batches of them. ``require_complete=False`` opens a dataset
    still being written (its finished episodes; tools only, never for training).
    """

    def __init__(self, root: str | Path, split: str = "train", *, require_complete: bool = True):
        self.root = Path(root)
        if not self.root.is_dir():
            raise DatasetError(f"{self.root}: no such directory; expected an attention dataset")
        if split not in SPLITS:
            raise DatasetError(f"split {split!r}: expected one of {SPLITS}")
        self.split = split
        self.manifest = read_manifest(self.root)
        if require_complete and not self.manifest["complete"]:
            done, planned = len(self.manifest["episodes"]), len(self.manifest["plan"])
            raise DatasetError(
                f"{self.root}: incomplete dataset ({done} of {planned} episodes, 'complete': false); "
                "finish it by rerunning the same avsn-dataset attention command"
            )
        n = self.manifest["num_frames"]
        self.arrays = {
            name: _open_array(self.root, name, dtype, (n, *shape))
            for name, (dtype, shape) in FRAME_ARRAYS.items()
        }
        self.episodes = list(self.manifest["episodes"])
        if self.manifest["complete"]:
            self.samples = self._load_table(f"samples_{split}", np.int64, 6)
            self.boxes = self._load_table("boxes", np.float32, len(BOX_COLUMNS))
        else:
            eps = [e for e in self.episodes if e["split"] == split]
            self.samples = np.concatenate(
                [sample_rows(e["first_frame"], e["num_frames"]) for e in eps] or [np.zeros((0, 6), np.int64)]
            )
            parts = [np.load(self.root / BOX_PARTS / f"episode_{e['id']:04d}.npy") for e in self.episodes]
            self.boxes = np.concatenate(parts or [np.zeros((0, len(BOX_COLUMNS)), np.float32)])
        if len(self.samples) and (self.samples.min() < 0 or self.samples.max() >= n):
            raise DatasetError(f"{self.root}: samples_{split} indexes frames outside 0..{n - 1}")
        self._box_frame = self.boxes[:, 0].astype(np.int64)
        if len(self._box_frame) and (np.diff(self._box_frame) < 0).any():
            raise DatasetError(f"{self.root}/boxes.npy: rows must be in frame order")

    def _load_table(self, name: str, dtype, cols: int) -> np.ndarray:
        path = self.root / f"{name}.npy"
        if not path.is_file():
            raise DatasetError(f"{path}: missing; expected {np.dtype(dtype).name} [*, {cols}]")
        arr = np.load(path, mmap_mode="r")
        if arr.dtype != np.dtype(dtype) or arr.ndim != 2 or arr.shape[1] != cols:
            raise DatasetError(
                f"{path}: holds {arr.dtype} {list(arr.shape)}, expected {np.dtype(dtype).name} [*, {cols}]"
            )
        return np.asarray(arr)

    @property
    def target_form(self) -> str:
        return self.manifest["target"]

    @property
    def sigma_px(self) -> float:
        return float(self.manifest["sigma_px"])

    def __len__(self) -> int:
        return len(self.samples)

    def frame_boxes(self, frame: int) -> np.ndarray:
        """float32 [K,7] box rows of one frame."""
        lo, hi = np.searchsorted(self._box_frame, [frame, frame + 1])
        return self.boxes[lo:hi]

    def _gather(self, frames: np.ndarray) -> dict:
        """frames int64 [B,6] -> stacked sample dict with leading axis B."""
        past, fut = frames[:, :-1], frames[:, -1]
        flat = past.reshape(-1)
        # memory maps read fastest in ascending order; read each distinct frame once
        uniq, inv = np.unique(flat, return_inverse=True)
        rgb = self.arrays["rgb"][uniq][inv].reshape(*past.shape, PX, PX, 3)
        mask = self.arrays["mask"][uniq][inv].reshape(*past.shape, PX, PX)
        heat = self.arrays["heat"]
        return {
            "rgb": rgb,
            "mask": mask,
            "target": heat[fut].astype(np.float32),
            "current": heat[past[:, -1]].astype(np.float32),
            "frames": frames.astype(np.int64),
        }

    def sample(self, i: int) -> dict:
        if not -len(self) <= i < len(self):
            raise IndexError(f"sample {i} out of range for {len(self)} {self.split} samples")
        out = self._gather(self.samples[i][None])
        return {k: v[0] for k, v in out.items()}

    def batches(
        self, batch_size: int, *, shuffle: bool, seed: int = 0, drop_last: bool = True
    ) -> Iterator[dict]:
        """Batches of ``batch_size`` samples (every sample once; the last partial batch only when
        ``drop_last`` is False), in a seeded random order when ``shuffle``."""
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        order = np.random.default_rng(seed).permutation(len(self)) if shuffle else np.arange(len(self))
        stop = len(order) - len(order) % batch_size if drop_last else len(order)
        for start in range(0, stop, batch_size):
            yield self._gather(self.samples[order[start : start + batch_size]])
