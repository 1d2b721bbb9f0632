"""``avsn-dataset detector``: render the learned detector's dataset in the simulator (issue 7 item 5).

The generation half of :mod:`avsn.perception.persondet.data` (which holds the on-disk format,
the config and the loader): it drives the simulator, so it lives in the environments layer.
Each placement puts the rover at a random free pose of a world and the world's pedestrians at
random distances and bearings in front of it, picks a lighting and renders all five windows at
every size of the config; boxes come from the renderer's person mask
(:func:`avsn.perception.persondet.boxes.person_boxes`). A finished shard is never rewritten: a
rerun with the same config resumes where it stopped.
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

from avsn.atomic import write_json_atomic
from avsn.cli_help import HelpParser
from avsn.config import from_dict, load_yaml, override, to_dict
from avsn.perception.lut_bank import LutBank
from avsn.perception.persondet.boxes import person_boxes
from avsn.perception.persondet.data import (
    BOX_COLUMNS,
    MANIFEST_VERSION,
    DataConfig,
    DatasetError,
    ShardSpec,
    shard_specs,
)
from avsn.perception.pipeline import rectified_view
from avsn.sim import geometry2d as g2
from avsn.sim.layout import sample_free
from avsn.sim.sensors import Light
from avsn.sim.simulator import Simulator

log = logging.getLogger("avsn.persondet.data")


def _random_light(rng: np.random.Generator):
    elev = rng.uniform(math.radians(15), math.radians(85))
    azim = rng.uniform(-math.pi, math.pi)
    direction = (math.cos(elev) * math.cos(azim), math.cos(elev) * math.sin(azim), math.sin(elev))
    return Light(direction, rng.uniform(0.3, 0.8), rng.uniform(0.2, 0.7), rng.uniform(0.0, 0.15))


def _place_pedestrians(sim, cfg: DataConfig, rng: np.random.Generator, eye_xy: np.ndarray, yaw: float):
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
    fish = sim.render_fisheye(light)
    return [rectified_view(bank, fish.rgb, None, fish.person_id, k) for k in range(5)]


def render_shard(spec: ShardSpec, cfg: DataConfig, progress=None) -> dict[str, np.ndarray]:
    """All arrays of one shard (deterministic in cfg.seed and the spec)."""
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
    write_json_atomic(root / "manifest.json", manifest)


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


if __name__ == "__main__":
    sys.exit(main())
