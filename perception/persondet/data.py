"""The learned detector's dataset: its config, its on-disk format and its loader (issue 7 item 5).

The renders are made by ``avsn-dataset detector`` (:mod:`avsn.envs.detector_data`, which drives
the simulator). Each placement puts the rover at a random free pose of a world and the world's pedestrians at
random distances (``dist_m``) and bearings in front of it (some elsewhere, facing random ways),
picks a lighting (the renderer's default or a random light direction and ambient / diffuse mix),
and renders all five windows at every size in ``sizes_px`` (160 = the rectified window, 96 = the
agent's fast path). Boxes come from the renderer's person mask by the ``sim`` detector's rule
(:func:`.boxes.person_boxes`); each box carries the horizontal distance from the camera to the
person and its visible pixel count, so the evaluation can restrict itself to "within 8 m".

On disk (``DIR``): ``manifest.json`` and one compressed shard per (split, world, world seed),
``shards/<split>_<world>_<seed>.npz`` with, for each size S:
``rgb<S>`` uint8 [n,S,S,3], ``pid<S>`` uint8 [n,S,S] (the person mask: for the ``sim`` oracle
in the evaluation only; the detector is trained on rgb alone), ``boxes<S>`` float32 [M,8] rows
(image, x0, y0, x1, y1, dist_m, pixels, person), and ``window`` int8 [n].
Splits are by world seed: ``train`` uses seeds 0.., ``val`` seeds 10000.. (``val_seed_base``) of
every world, so held-out renders never show a training layout; a second dataset with
``train_seeds=0`` and another ``val_seed_base`` (e.g. 20000) is a calibration set for the score
threshold that shares no layout with either. A finished shard is never rewritten: a rerun
with the same config resumes where it stopped.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

MANIFEST_VERSION = 1
VAL_SEED_BASE = 10_000
BOX_COLUMNS = ("image", "x0", "y0", "x1", "y1", "dist_m", "pixels", "person")


class DatasetError(RuntimeError):
    """A dataset directory is missing, incomplete or was made with another config."""


@dataclasses.dataclass(frozen=True)
class DataConfig:
    worlds: tuple[str, ...] = ("inspection", "construction", "island")
    train_seeds: int = 10  # world seeds 0 .. train_seeds-1 of every world
    val_seeds: int = 3  # world seeds val_seed_base .. of every world
    val_seed_base: int = VAL_SEED_BASE  # another base gives a second held-out set (threshold calibration)
    train_placements: int = 80  # per (world, seed); 5 windows per size each
    val_placements: int = 60
    sizes_px: tuple[int, ...] = (160, 96)  # directly rendered windows
    rectified: bool = False  # also the fisheye, rectified into the five 160 px windows ("fish160")
    dist_m: tuple[float, float] = (1.0, 12.0)  # camera-to-person horizontal distance, uniform
    bearing_deg: float = 75.0  # in-view pedestrians within +-bearing of the rover heading
    in_view_prob: float = 0.85  # per pedestrian; the others stand anywhere free
    light_prob: float = 0.75  # share of placements with a random light instead of the default
    seed: int = 0

    def __post_init__(self):
        if not self.worlds or self.train_seeds < 0 or self.val_seeds < 0:
            raise ValueError("DataConfig: need worlds and non-negative seed counts")
        if not 0 < self.dist_m[0] < self.dist_m[1]:
            raise ValueError(f"DataConfig.dist_m must be 0 < near < far, got {self.dist_m}")


@dataclasses.dataclass(frozen=True)
class ShardSpec:
    split: str
    world: str
    world_seed: int
    placements: int

    @property
    def name(self) -> str:
        return f"{self.split}_{self.world}_{self.world_seed:05d}"


def shard_specs(cfg: DataConfig) -> list[ShardSpec]:
    specs = []
    for world in cfg.worlds:
        specs += [ShardSpec("train", world, s, cfg.train_placements) for s in range(cfg.train_seeds)]
        specs += [
            ShardSpec("val", world, cfg.val_seed_base + s, cfg.val_placements) for s in range(cfg.val_seeds)
        ]
    return specs


def read_manifest(root: str | Path) -> dict:
    path = Path(root) / "manifest.json"
    if not path.exists():
        raise DatasetError(f"{root}: no manifest.json (make one with `avsn-dataset detector --out {root}`)")
    manifest = json.loads(path.read_text())
    if manifest.get("version") != MANIFEST_VERSION:
        raise DatasetError(f"{path}: manifest version {manifest.get('version')}, expected {MANIFEST_VERSION}")
    return manifest


def window_keys(root: str | Path) -> list[str]:
    """The kinds of windows a dataset holds: "160", "96" (rendered), "fish160" (rectified)."""
    cfg = read_manifest(root)["config"]
    return [str(s) for s in cfg["sizes_px"]] + (["fish160"] if cfg.get("rectified") else [])


def load_split(root: str | Path, split: str, size_px: int | str, with_mask: bool = False) -> dict:
    """Every finished shard of ``split`` at ``size_px`` (160 or 96, or "fish160" for the
    rectified fisheye windows): ``rgb`` uint8 [N,S,S,3], ``boxes``
    (a list of float32 [n_i,8] rows per image), ``world`` and ``world_seed`` [N], ``window`` [N],
    and ``pid`` uint8 [N,S,S] when ``with_mask``."""
    root = Path(root)
    manifest = read_manifest(root)
    rgb, pid, boxes, world, seed, window = [], [], [], [], [], []
    for shard in manifest["shards"]:
        path = root / "shards" / f"{shard['name']}.npz"
        if shard["split"] != split or not path.exists():
            continue
        with np.load(path) as z:
            if f"rgb{size_px}" not in z:
                raise DatasetError(
                    f"{path}: no {size_px} px renders (sizes: {manifest['config']['sizes_px']})"
                )
            images = z[f"rgb{size_px}"]
            rows = z[f"boxes{size_px}"]
            rgb.append(images)
            if with_mask:
                pid.append(z[f"pid{size_px}"])
            window.append(z["window"])
        index = rows[:, 0].astype(np.int64)
        boxes += [rows[index == i] for i in range(len(images))]
        world += [shard["world"]] * len(images)
        seed += [shard["world_seed"]] * len(images)
    if not rgb:
        raise DatasetError(f"{root}: no finished {split!r} shards")
    out = {
        "rgb": np.concatenate(rgb),
        "boxes": boxes,
        "world": np.asarray(world),
        "world_seed": np.asarray(seed),
        "window": np.concatenate(window),
        "size_px": int(str(size_px).removeprefix("fish")),
    }
    if with_mask:
        out["pid"] = np.concatenate(pid)
    return out
