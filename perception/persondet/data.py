"""``avsn-dataset detector``: rendered windows with person boxes for the learned detector
(issue 7 item 5).

Each placement puts the rover at a random free pose of a world and the world's pedestrians at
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
import logging
import math
import os
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from avsn.cli_help import HelpParser
from avsn.config import from_dict, load_yaml, override, to_dict

from .boxes import person_boxes

log = logging.getLogger("avsn.persondet.data")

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


def _random_light(rng: np.random.Generator):
    from avsn.sim.sensors import Light

    elev = rng.uniform(math.radians(15), math.radians(85))
    azim = rng.uniform(-math.pi, math.pi)
    direction = (math.cos(elev) * math.cos(azim), math.cos(elev) * math.sin(azim), math.sin(elev))
    return Light(direction, rng.uniform(0.3, 0.8), rng.uniform(0.2, 0.7), rng.uniform(0.0, 0.15))


def _place_pedestrians(sim, cfg: DataConfig, rng: np.random.Generator, eye_xy: np.ndarray, yaw: float):
    from avsn.sim import geometry2d as g2
    from avsn.sim.layout import sample_free

    layout, n = sim.layout, sim.peds.count
    radius = sim.world_cfg.pedestrians.radius_m
    half = np.asarray(sim.world_cfg.size_m) / 2 - 0.5
    placed: list[np.ndarray] = []
    for _ in range(n):
        xy = None
        if rng.random() < cfg.in_view_prob:
            for _ in range(30):
                d = rng.uniform(*cfg.dist_m)
                b = yaw + math.radians(rng.uniform(-cfg.bearing_deg, cfg.bearing_deg))
                cand = eye_xy + d * np.array([math.cos(b), math.sin(b)])
                if np.any(np.abs(cand) > half):
                    continue
                dist, _ = g2.point_distances(cand[None], layout.circles, layout.rects)
                clear = dist.size == 0 or dist.min() > radius + 0.05
                apart = all(np.linalg.norm(cand - q) > 2.2 * radius for q in placed)
                if clear and apart:
                    xy = cand
                    break
        if xy is None:
            xy = sample_free(layout, rng)[0]
        placed.append(xy)
    heading = rng.uniform(-math.pi, math.pi, n)
    vel = 0.5 * np.stack([np.cos(heading), np.sin(heading)], axis=1)  # sets the facing direction
    sim.place_pedestrians(np.stack(placed), vel)


def random_placement(sim, cfg: DataConfig, rng: np.random.Generator):
    """Rover and pedestrians to a random scene; returns the camera-to-person distances [N] (m)
    and the lighting to render it with (None = the renderer's default)."""
    from avsn.sim.layout import sample_free

    for _ in range(200):
        x, y = sample_free(sim.layout, rng)[0]
        yaw = float(rng.uniform(-math.pi, math.pi))
        if not sim.rover.collides(x, y, yaw):
            break
    sim.place_robot(x, y, yaw)
    eye, _ = sim.camera_pose()
    _place_pedestrians(sim, cfg, rng, eye[:2], yaw)
    ped_dist = np.linalg.norm(sim.peds.pos - eye[None, :2], axis=1)
    light = _random_light(rng) if rng.random() < cfg.light_prob else None
    return ped_dist, light


def _render(sim, key: str, light, bank) -> list:
    """The five windows of ``key``: "160" / "96" rendered directly, "fish160" rectified from the
    fisheye with the LUT bank (perception.pipeline.rectified_view, the runtime's camera path)."""
    if key != "fish160":
        images = sim.render_windows(range(5), size_px=int(key), light=light)
        return [images[k] for k in range(5)]
    from avsn.perception.pipeline import rectified_view

    fish = sim.render_fisheye(light)
    return [rectified_view(bank, fish.rgb, None, fish.person_id, k) for k in range(5)]


def render_shard(spec: ShardSpec, cfg: DataConfig, progress=None) -> dict[str, np.ndarray]:
    """All arrays of one shard (deterministic in cfg.seed and the spec)."""
    from avsn.sim.simulator import Simulator

    world_idx = list(cfg.worlds).index(spec.world)
    rng = np.random.default_rng(
        np.random.SeedSequence([cfg.seed, 0 if spec.split == "train" else 1, world_idx, spec.world_seed])
    )
    keys = [str(s) for s in cfg.sizes_px] + (["fish160"] if cfg.rectified else [])
    rgb = {s: [] for s in keys}
    pid = {s: [] for s in keys}
    rows = {s: [] for s in keys}
    windows = []
    bank = None
    if cfg.rectified:
        from avsn.perception.lut_bank import LutBank

        bank = LutBank()
    with Simulator(spec.world, world_seed=spec.world_seed, windows=()) as sim:
        sim.reset(spec.world_seed)
        for _ in range(spec.placements):
            ped_dist, light = random_placement(sim, cfg, rng)
            for size in keys:
                images = _render(sim, size, light, bank)
                for k in range(5):
                    img = images[k]
                    index = len(rgb[size])
                    boxes, ids, pixels = person_boxes(img.person_id)
                    for box, person, n in zip(boxes, ids, pixels, strict=True):
                        rows[size].append((index, *box, ped_dist[person - 1], n, person))
                    rgb[size].append(img.rgb)
                    pid[size].append(img.person_id)
            windows += list(range(5))
            if progress is not None:
                progress.update(1)
    out = {"window": np.asarray(windows, np.int8)}
    for size in keys:
        out[f"rgb{size}"] = np.stack(rgb[size])
        out[f"pid{size}"] = np.stack(pid[size])
        out[f"boxes{size}"] = np.asarray(rows[size], np.float32).reshape(-1, len(BOX_COLUMNS))
    return out


def _config_or_none(data) -> DataConfig | None:
    """The config a manifest was made with (fields added since then take their defaults)."""
    if not isinstance(data, dict):
        return None
    try:
        return from_dict(DataConfig, data)
    except (ValueError, TypeError):
        return None


def _write_manifest(root: Path, manifest: dict) -> None:
    tmp = root / "manifest.json.tmp"
    tmp.write_text(json.dumps(manifest, indent=1))
    os.replace(tmp, root / "manifest.json")


def generate(root: str | Path, cfg: DataConfig, command: str = "") -> dict:
    """Render every missing shard of ``cfg`` into ``root``; returns the manifest."""
    root = Path(root)
    (root / "shards").mkdir(parents=True, exist_ok=True)
    path = root / "manifest.json"
    if path.exists():
        old = json.loads(path.read_text())
        if _config_or_none(old.get("config")) != cfg:
            raise DatasetError(
                f"{root} holds a detector dataset made with another config ({old.get('config')}); "
                "use another --out or the same settings to resume"
            )
    specs = shard_specs(cfg)
    manifest = {
        "version": MANIFEST_VERSION,
        "config": to_dict(cfg),
        "box_columns": list(BOX_COLUMNS),
        "shards": [dataclasses.asdict(s) | {"name": s.name} for s in specs],
        "complete": False,
        "command": command,
    }
    _write_manifest(root, manifest)
    todo = [s for s in specs if not (root / "shards" / f"{s.name}.npz").exists()]
    log.info("%d of %d shards to render into %s", len(todo), len(specs), root)
    with tqdm(total=sum(s.placements for s in todo), desc="detector data", unit="placement") as bar:
        for spec in todo:
            arrays = render_shard(spec, cfg, bar)
            tmp = root / "shards" / f"{spec.name}.tmp.npz"
            np.savez_compressed(tmp, **arrays)
            os.replace(tmp, root / "shards" / f"{spec.name}.npz")
    manifest["complete"] = True
    _write_manifest(root, manifest)
    return manifest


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


def main(argv: list[str] | None = None) -> int:
    ap = HelpParser(prog="avsn-dataset detector", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="dataset directory (resumed if it exists)")
    ap.add_argument("--config", help="YAML file with DataConfig fields")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [persondet-data] %(levelname)s %(message)s")
    cfg = load_yaml(DataConfig, args.config) if args.config else from_dict(DataConfig, {})
    cfg = override(cfg, args.set)
    try:
        manifest = generate(args.out, cfg, command=" ".join(["avsn-dataset", "detector", *sys.argv[2:]]))
    except DatasetError as e:
        log.error("%s", e)
        return 2
    log.info("done: %d shards in %s", len(manifest["shards"]), args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
