"""The attention dataset on disk: memory-mapped arrays and a manifest (paper 3.1; docs/attention.md).

One directory holds

- ``rgb.npy`` uint8 [N,320,320,3], ``mask.npy`` uint8 [N,320,320], ``heat.npy`` float16 [N,320,320]:
  one row per center-view frame at 10 Hz, episodes laid end to end;
- ``boxes.npy`` float32 [M,7]: (frame, track_id, x0, y0, x1, y1, score), 320 px coordinates;
- ``samples_train.npy`` / ``samples_val.npy`` int64 [S,6]: frame indices (t-20, t-15, t-10, t-5, t,
  t+20), the T = 5 past frames oldest first, then the target frame; never across an episode;
- ``manifest.json``: what the arrays mean, the planned and the finished episodes, ``complete``.

The writer is resumable. The frame arrays are allocated at their final size up front (sparse
files) and filled episode by episode; an episode counts only once its frames are flushed, its
boxes are saved (``boxes_parts/``) and the manifest naming it has been replaced atomically. A
rerun starts after the last finished episode and never touches a finished one; bad input raises
before anything is written. ``finalize`` joins the box parts and writes the sample tables.

"Half-precision memory maps": uint8 holds the renders and the masks exactly (half the bytes of
float16); the heatmaps are float16.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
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


def _write_json_atomic(path: Path, data: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _save_npy_atomic(path: Path, array: np.ndarray) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.save(f, array)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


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
class DatasetWriter:
    """Fills a dataset directory episode by episode, in plan order.

    ``DatasetWriter.open(root, plan, settings, command)`` creates the directory or continues the one
    there; ``settings`` (the generation arguments, JSON-able) must equal the stored ones. Then
    ``with writer.episode() as ep: ep.add_frame(...)`` for each frame of the next planned episode,
    and ``finalize()`` once every episode is done.
    """

    def __init__(self, root: Path, manifest: dict):
        self.root = root
        self.manifest = manifest
        self.plan = [EpisodePlan(**e) for e in manifest["plan"]]
        n = manifest["num_frames"]
        self.arrays = {
            name: _open_array(root, name, dtype, (n, *shape), mode="r+")
            for name, (dtype, shape) in FRAME_ARRAYS.items()
        }

    @classmethod
    def open(
        cls,
        root: str | Path,
        plan: list[EpisodePlan],
        settings: dict,
        *,
        target: str,
        sigma_px: float,
        command: str = "",
    ) -> DatasetWriter:
        root = Path(root)
        settings = json.loads(json.dumps(settings))  # as it will read back from the manifest
        if (root / MANIFEST).exists():
            manifest = read_manifest(root)
            if manifest.get("settings") != settings:
                raise DatasetError(
                    f"{root}: holds a dataset generated with {manifest.get('settings')}; this run asks for "
                    f"{settings}. Use the same arguments to continue it, or another --out directory."
                )
            for name, (dtype, shape) in FRAME_ARRAYS.items():
                if not manifest["episodes"] and not (root / f"{name}.npy").is_file():
                    # interrupted before the arrays existed: nothing stored yet, so make them now
                    np.lib.format.open_memmap(
                        root / f"{name}.npy", "w+", dtype, (manifest["num_frames"], *shape)
                    ).flush()
            return cls(root, manifest)
        if root.exists() and any(root.iterdir()):
            raise DatasetError(
                f"{root}: exists, is not empty and has no {MANIFEST}; refusing to write into it"
            )
        if not plan:
            raise DatasetError("an attention dataset needs at least one planned episode")
        for e in plan:
            if e.split not in SPLITS:
                raise DatasetError(f"episode {e.id}: split {e.split!r}, expected one of {SPLITS}")
            if e.num_frames < 1:
                raise DatasetError(f"episode {e.id}: num_frames must be >= 1, got {e.num_frames}")
        root.mkdir(parents=True, exist_ok=True)
        num_frames = int(sum(e.num_frames for e in plan))
        manifest = {
            "version": VERSION,
            "frame_px": PX,
            "rate_hz": RATE_HZ,
            "offsets_s": list(OFFSETS_S),
            "horizon_s": HORIZON_S,
            "target": target,
            "sigma_px": float(sigma_px),
            "num_frames": num_frames,
            "box_columns": list(BOX_COLUMNS),
            "plan": [dataclasses.asdict(e) for e in plan],
            "episodes": [],
            "splits": {s: 0 for s in SPLITS},
            "next_track_id": 0,
            "complete": False,
            "settings": settings,
            "command": command,
        }
        _write_json_atomic(root / MANIFEST, manifest)
        for name, (dtype, shape) in FRAME_ARRAYS.items():
            np.lib.format.open_memmap(root / f"{name}.npy", "w+", dtype, (num_frames, *shape)).flush()
        return cls(root, manifest)

    @property
    def episodes_done(self) -> int:
        return len(self.manifest["episodes"])

    @property
    def next_episode(self) -> EpisodePlan | None:
        return self.plan[self.episodes_done] if self.episodes_done < len(self.plan) else None

    @property
    def next_track_id(self) -> int:
        return int(self.manifest["next_track_id"])

    @property
    def next_first_frame(self) -> int:
        return sum(e["num_frames"] for e in self.manifest["episodes"])

    @contextlib.contextmanager
    def episode(self) -> Iterator[EpisodeRecorder]:
        """Record the next planned episode; it is stored only if the block ends without an error and
        every planned frame was added."""
        plan = self.next_episode
        if plan is None:
            raise DatasetError(f"{self.root}: every planned episode is already stored")
        rec = EpisodeRecorder(self, plan, self.next_first_frame, self.next_track_id)
        yield rec
        rec.commit()

    def finalize(self) -> dict:
        """Join the box parts, write the sample tables, mark the manifest complete; returns it."""
        if self.next_episode is not None:
            raise DatasetError(
                f"{self.root}: {self.episodes_done} of {len(self.plan)} episodes stored; cannot finalize yet"
            )
        parts = [
            np.load(self.root / BOX_PARTS / f"episode_{e['id']:04d}.npy") for e in self.manifest["episodes"]
        ]
        boxes = np.concatenate(parts, 0) if parts else np.zeros((0, len(BOX_COLUMNS)), np.float32)
        _save_npy_atomic(self.root / "boxes.npy", boxes.astype(np.float32))
        for split in SPLITS:
            rows = [sample_rows(e["first_frame"], e["num_frames"]) for e in self.manifest["episodes"]]
            rows = [r for r, e in zip(rows, self.manifest["episodes"], strict=True) if e["split"] == split]
            table = np.concatenate(rows, 0) if rows else np.zeros((0, 6), np.int64)
            _save_npy_atomic(self.root / f"samples_{split}.npy", table)
            self.manifest["splits"][split] = len(table)
        self.manifest["complete"] = True
        _write_json_atomic(self.root / MANIFEST, self.manifest)
        return self.manifest


class EpisodeRecorder:
    """Frames of one episode, written straight into the memory maps (not counted until commit)."""

    def __init__(self, writer: DatasetWriter, plan: EpisodePlan, first_frame: int, first_track_id: int):
        self.writer, self.plan = writer, plan
        self.first_frame = first_frame
        self.num_added = 0
        self.boxes: list[np.ndarray] = []
        self.max_track_id = first_track_id - 1
        self.first_track_id = first_track_id

    def add_frame(
        self,
        rgb: np.ndarray,
        mask: np.ndarray,
        heat: np.ndarray,
        boxes_px: np.ndarray,
        track_ids: np.ndarray,
        scores: np.ndarray,
    ) -> int:
        """Store one frame (boxes [K,4] in 320 px, their track ids [K] and scores [K]); returns its
        dataset frame index. Everything is checked before anything is written."""
        if self.num_added >= self.plan.num_frames:
            raise DatasetError(f"episode {self.plan.id}: planned {self.plan.num_frames} frames, got more")
        for name, arr in (("rgb", rgb), ("mask", mask), ("heat", heat)):
            dtype, shape = FRAME_ARRAYS[name]
            if arr.shape != shape:
                raise DatasetError(f"frame {name}: shape {list(arr.shape)}, expected {list(shape)}")
            if name != "heat" and arr.dtype != dtype:
                raise DatasetError(f"frame {name}: dtype {arr.dtype}, expected {np.dtype(dtype).name}")
        if mask.max(initial=0) > 1:
            raise DatasetError(f"frame mask: values must be 0/1, got max {mask.max()}")
        heat = np.asarray(heat)
        if not np.isfinite(heat).all() or heat.min() < 0 or heat.max() > 1:
            raise DatasetError("frame heat: values must be finite and in [0, 1]")
        boxes_px = np.asarray(boxes_px, np.float32).reshape(-1, 4)
        track_ids = np.asarray(track_ids, np.int64).reshape(-1)
        scores = np.asarray(scores, np.float32).reshape(-1)
        if not len(boxes_px) == len(track_ids) == len(scores):
            raise DatasetError(
                f"frame boxes: {len(boxes_px)} boxes, {len(track_ids)} track ids, {len(scores)} scores"
            )
        if len(track_ids) and track_ids.min() < self.first_track_id:
            raise DatasetError(
                f"frame boxes: track id {track_ids.min()} is below this episode's first id "
                f"{self.first_track_id} (ids must be unique over the dataset)"
            )
        frame = self.first_frame + self.num_added
        arrays = self.writer.arrays
        arrays["rgb"][frame] = rgb
        arrays["mask"][frame] = mask
        arrays["heat"][frame] = heat.astype(np.float16)
        if len(boxes_px):
            rows = np.concatenate(
                [np.full((len(boxes_px), 1), frame), track_ids[:, None], boxes_px, scores[:, None]], 1
            )
            self.boxes.append(rows.astype(np.float32))
            self.max_track_id = max(self.max_track_id, int(track_ids.max()))
        self.num_added += 1
        return frame

    def commit(self) -> None:
        w, plan = self.writer, self.plan
        if self.num_added != plan.num_frames:
            raise DatasetError(
                f"episode {plan.id}: {self.num_added} frames added, planned {plan.num_frames}; not stored"
            )
        for arr in w.arrays.values():
            arr.flush()
        boxes = np.concatenate(self.boxes, 0) if self.boxes else np.zeros((0, len(BOX_COLUMNS)), np.float32)
        (w.root / BOX_PARTS).mkdir(exist_ok=True)
        _save_npy_atomic(w.root / BOX_PARTS / f"episode_{plan.id:04d}.npy", boxes)
        entry = {**dataclasses.asdict(plan), "first_frame": self.first_frame}
        w.manifest["episodes"].append(entry)
        w.manifest["next_track_id"] = max(w.next_track_id, self.max_track_id + 1)
        _write_json_atomic(w.root / MANIFEST, w.manifest)


# ---------------------------------------------------------------------------------------- reader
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
