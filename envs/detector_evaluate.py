"""``python -m avsn.envs.detector_evaluate``: the learned detector against the ``sim``
oracle (exact, and with its miss / jitter noise) and ``hog`` on held-out renders (issue 7 item 5).

Precision and recall at IoU 0.5 for persons within 8 m (the care / ignore rule of metrics.py),
on the ``val`` split (world seeds the training never saw), for 160 px (rectified) and 96 px
(fast-path) windows rendered directly, and for 160 px windows rectified from the 640 px fisheye
with the LUT bank (the runtime's camera path: fresh placements in the same held-out layouts);
the learned detector's precision-recall curve with its operating point at
the shipped score threshold; per-window latency of each detector on one thread. Writes
``docs/results/detector/detector_eval.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from avsn.envs.detector_data import random_placement
from avsn.perception.detectors import Detector, make_detector
from avsn.perception.lut_bank import LutBank
from avsn.perception.persondet import metrics
from avsn.perception.persondet.boxes import person_boxes
from avsn.perception.persondet.data import DataConfig, load_split, read_manifest
from avsn.perception.persondet.detector import LearnedDetector
from avsn.perception.persondet.metrics import run_detector
from avsn.perception.pipeline import rectified_view
from avsn.perception.view import WindowView
from avsn.sim.simulator import Simulator

log = logging.getLogger("avsn.persondet.evaluate")

SIM_NOISE = {"miss_prob": 0.1, "jitter_frac": 0.1}


def rectified_split(data: str, placements: int, seed: int = 0) -> dict:
    """Windows rectified from fisheye renders (``perception.pipeline.rectified_view``, the
    runtime's camera path) of ``placements`` new scenes per held-out (world, seed) of ``data``;
    boxes from the rectified person mask by the same rule."""
    from avsn.config import from_dict

    manifest = read_manifest(data)
    cfg = from_dict(DataConfig, manifest["config"])
    bank = LutBank()
    rgb, pid, boxes = [], [], []
    shards = [s for s in manifest["shards"] if s["split"] == "val"]
    with tqdm(total=placements * len(shards), desc="rectified renders", leave=False) as bar:
        for shard in shards:
            world_idx = list(cfg.worlds).index(shard["world"])
            rng = np.random.default_rng(np.random.SeedSequence([seed, 2, world_idx, shard["world_seed"]]))
            with Simulator(shard["world"], world_seed=shard["world_seed"], windows=()) as sim:
                sim.reset(shard["world_seed"])
                for _ in range(placements):
                    ped_dist, _ = random_placement(sim, cfg, rng)  # the fisheye keeps the default light
                    fish = sim.render_fisheye()
                    for k in range(5):
                        view = rectified_view(bank, fish.rgb, None, fish.person_id, k)
                        b, ids, n = person_boxes(view.person_id)
                        rows = [(0, *box, ped_dist[i - 1], c, i) for box, i, c in zip(b, ids, n, strict=True)]
                        boxes.append(np.asarray(rows, np.float32).reshape(-1, 8))
                        rgb.append(view.rgb)
                        pid.append(view.person_id)
                    bar.update(1)
    return {"rgb": np.stack(rgb), "pid": np.stack(pid), "boxes": boxes, "size_px": rgb[0].shape[0]}


def latency_ms(det: Detector, split: dict, n: int = 100) -> float:
    views = [
        WindowView(split["rgb"][i % len(split["rgb"])], None, split["pid"][i % len(split["rgb"])])
        for i in range(n)
    ]
    det.detect(views[0])
    t = []
    for v in views:
        t0 = time.perf_counter()
        det.detect(v)
        t.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(t))


def operating_point(curve: list[dict], threshold: float) -> dict | None:
    above = [p for p in curve if p["threshold"] >= threshold]
    return above[-1] if above else None


def evaluate(
    data: str, weights: str | None, sizes: list[int], hog_limit: int | None, rectified_placements: int = 0
) -> dict:
    learned = LearnedDetector(weights)
    shipped = learned.score_threshold
    low = LearnedDetector(weights, score_threshold=0.05)
    detectors = {
        f"learned (threshold {shipped:g})": learned,
        "sim (oracle)": make_detector("sim"),
        "sim (miss 0.1, jitter 0.1)": make_detector("sim", **SIM_NOISE),
        "hog": make_detector("hog"),
    }
    result = {
        "data": str(data),
        "weights": str(weights or "shipped"),
        "rule": vars(metrics.GroundTruthRule()),
        "score_threshold": shipped,
        "sizes": {},
    }
    for size in sizes:
        split = load_split(data, "val", size, with_mask=True)
        n_windows = len(split["rgb"])
        entry = {"windows": n_windows, "detectors": {}, "latency_ms": {}}
        counts = {}
        for name, det in detectors.items():
            limit = hog_limit if name == "hog" else None
            counts[name] = run_detector(det, split, limit, desc=f"{name} {size}px")
            entry["detectors"][name] = counts[name].summary() | {
                "windows": min(limit or n_windows, n_windows)
            }
            entry["latency_ms"][name] = round(latency_ms(det, split, 50 if name == "hog" else 200), 2)
            log.info("%d px %s: %s", size, name, entry["detectors"][name])
        low_counts = run_detector(low, split, desc=f"learned curve {size}px")
        curve = metrics.pr_curve(low_counts)
        entry["recall_by_distance"] = {name: metrics.recall_by_distance(c) for name, c in counts.items()}
        entry["pr_curve"] = curve[:: max(1, len(curve) // 200)]
        entry["operating_point"] = operating_point(curve, shipped)
        ok = [p for p in curve if p["precision"] >= 0.9]
        entry["best_recall_at_precision_0.9"] = max(ok, key=lambda p: p["recall"]) if ok else None
        result["sizes"][str(size)] = entry
    if rectified_placements > 0:
        split = rectified_split(data, rectified_placements)
        entry = {"windows": len(split["rgb"]), "placements_per_layout": rectified_placements, "detectors": {}}
        for name, det in detectors.items():
            if name == "hog":
                continue
            entry["detectors"][name] = run_detector(det, split, desc=f"{name} rectified").summary()
            entry["detectors"][name]["windows"] = len(split["rgb"])
            log.info("rectified 160 px %s: %s", name, entry["detectors"][name])
        result["rectified"] = entry
    return result


def markdown(result: dict, command: str) -> str:
    rule = result["rule"]
    lines = [
        "# Learned person detector: held-out evaluation",
        "",
        f"Command: `{command}`",
        "",
        f"Held-out renders: the `val` split of `{result['data']}` (world seeds never used in training). "
        f"Precision / recall at IoU 0.5 for persons within {rule['max_dist_m']:g} m (camera-to-person "
        f"horizontal distance) with at least {rule['min_pixels']} visible pixels and a box at least "
        f"{rule['min_height_px']:g} x {rule['min_width_px']:g} px (height x width, 160 px window units). "
        "Every other visible person is an ignore region: a detection on it is neither a hit nor a "
        "false positive, and it is never a miss. Latency: median per window, one thread.",
        "",
    ]
    for size, entry in result["sizes"].items():
        lines += [f"## {size} px windows ({entry['windows']} windows)", ""]
        lines += ["| detector | precision | recall | TP | FP | FN | ignored | windows | ms / window |"]
        lines += ["|---|---|---|---|---|---|---|---|---|"]
        for name, c in entry["detectors"].items():
            lines.append(
                f"| {name} | {c['precision']:.3f} | {c['recall']:.3f} | {c['tp']} | {c['fp']} | {c['fn']} "
                f"| {c['ignored']} | {c['windows']} | {entry['latency_ms'][name]:.2f} |"
            )
        bins = next(iter(entry["recall_by_distance"].values()))
        lines += ["", "Recall by distance (care persons; hog on its windows only):", ""]
        lines.append("| detector | " + " | ".join(f"{b['from_m']:g}-{b['to_m']:g} m" for b in bins) + " |")
        lines.append("|---|" + "---|" * len(bins))
        for name, rows in entry["recall_by_distance"].items():
            cells = [("-" if b["recall"] is None else f"{b['recall']:.3f} ({b['persons']})") for b in rows]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        op, best = entry["operating_point"], entry["best_recall_at_precision_0.9"]
        lines.append("")
        if op:
            lines.append(
                "Learned detector's precision-recall curve at the shipped threshold "
                f"{result['score_threshold']:g}: "
                f"precision {op['precision']:.3f}, recall {op['recall']:.3f}."
            )
        if best:
            lines.append(
                f"Highest recall at precision >= 0.9 on the curve: {best['recall']:.3f} "
                f"(precision {best['precision']:.3f}, threshold {best['threshold']:.3f})."
            )
        lines.append("")
    if "rectified" in result:
        entry = result["rectified"]
        lines += [
            f"## 160 px windows rectified from the fisheye ({entry['windows']} windows)",
            "",
            "The runtime's camera path: the 640 px fisheye rendered and rectified with the LUT bank "
            f"(bilinear rgb, nearest person mask), {entry['placements_per_layout']} new placements per "
            "held-out layout, the renderer's default light.",
            "",
            "| detector | precision | recall | TP | FP | FN | ignored |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, c in entry["detectors"].items():
            lines.append(
                f"| {name} | {c['precision']:.3f} | {c['recall']:.3f} | {c['tp']} | {c['fp']} | {c['fn']} "
                f"| {c['ignored']} |"
            )
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m avsn.envs.detector_evaluate", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--data", required=True, help="directory made by `avsn-dataset detector`")
    ap.add_argument("--checkpoint", default=None, help="weights file (default: the shipped weights)")
    ap.add_argument("--sizes", default="160,96", help="window sizes to evaluate (comma separated)")
    ap.add_argument("--hog-limit", type=int, default=None, help="evaluate hog on the first N windows only")
    ap.add_argument(
        "--rectified-placements",
        type=int,
        default=40,
        help="new scenes per held-out layout rendered as fisheye and rectified (0: skip)",
    )
    ap.add_argument("--out", default="docs/results/detector", help="folder for detector_eval.{md,json}")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [persondet-eval] %(levelname)s %(message)s")
    command = " ".join(["python -m avsn.envs.detector_evaluate", *(sys.argv[1:] if argv is None else argv)])
    sizes = [int(s) for s in args.sizes.split(",")]
    torch.set_num_threads(1)  # the latencies are per window on one thread
    result = evaluate(args.data, args.checkpoint, sizes, args.hog_limit, args.rectified_placements)
    result["command"] = command
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "detector_eval.json").write_text(json.dumps(result, indent=1))
    (out / "detector_eval.md").write_text(markdown(result, command))
    print(markdown(result, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
