"""Writing the attention dataset (format: :mod:`.dataset`): resumable, episode by episode.

The frame arrays are allocated at their final size up front (sparse files) and filled episode by
episode; an episode counts only once its frames are flushed, its boxes are saved
(``boxes_parts/``) and the manifest naming it has been replaced atomically. A rerun starts after
the last finished episode and never touches a finished one; bad input raises before anything is
written. ``finalize`` joins the box parts and writes the sample tables.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from avsn.atomic import write_json_atomic

from .dataset import (
    BOX_COLUMNS,
    BOX_PARTS,
    FRAME_ARRAYS,
    HORIZON_S,
    MANIFEST,
    OFFSETS_S,
    PX,
    RATE_HZ,
    SPLITS,
    VERSION,
    DatasetError,
    EpisodePlan,
    _open_array,
    read_manifest,
    sample_rows,
)


def _save_npy_atomic(path: Path, array: np.ndarray) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.save(f, array)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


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
        write_json_atomic(root / MANIFEST, manifest, durable=True)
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
        write_json_atomic(self.root / MANIFEST, self.manifest, durable=True)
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
        write_json_atomic(w.root / MANIFEST, w.manifest, durable=True)


# ---------------------------------------------------------------------------------------- reader
