"""``avsn-dataset attention``: record the attention dataset in the simulator (issue 7, item 1).

Resumable: rerun the same command to continue after the last finished episode; other arguments
into the same directory are refused. Ends with a summary of what the dataset holds.
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
import time

import numpy as np
from tqdm import tqdm

from avsn.cli_help import HelpParser
from avsn.envs.attention_generate import WORLDS, GenerationSettings, generate, open_writer
from avsn.perception.attention.dataset import SPLITS, AttentionDataset, DatasetError

log = logging.getLogger("avsn.perception.attention")

PERSON_IN_TARGET = 0.5  # a target "has a person" when its heatmap reaches this value somewhere


def build_parser() -> argparse.ArgumentParser:
    ap = HelpParser(prog="avsn-dataset attention", description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="dataset directory (created, or continued)")
    ap.add_argument("--worlds", default=",".join(WORLDS), help="comma-separated world names")
    ap.add_argument("--episodes-per-world", type=int, default=4)
    ap.add_argument("--seconds-per-episode", type=float, default=100.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--target", choices=("ellipse", "isotropic"), default="ellipse")
    ap.add_argument("--sigma-px", type=float, default=16.0, help="sigma of the isotropic target (eq. 1)")
    ap.add_argument("--val-episodes-per-world", type=int, default=1)
    ap.add_argument("--no-progress", action="store_true", help="no progress bar (logs only)")
    return ap


def summarize(root) -> dict:
    """What a finished dataset holds, per split."""
    out = {}
    for split in SPLITS:
        ds = AttentionDataset(root, split)
        heat = ds.arrays["heat"]
        frames = sum(e["num_frames"] for e in ds.episodes if e["split"] == split)
        with_person = 0
        for row in ds.samples:
            with_person += int(np.asarray(heat[row[-1]]).max() >= PERSON_IN_TARGET)
        out[split] = {
            "episodes": sum(e["split"] == split for e in ds.episodes),
            "frames": frames,
            "samples": len(ds),
            "samples_with_person_in_target": with_person / max(len(ds), 1),
        }
    boxes = ds.boxes
    out["boxes"] = len(boxes)
    out["tracks"] = len(np.unique(boxes[:, 1])) if len(boxes) else 0
    out["frames_with_person"] = len(np.unique(boxes[:, 0])) / max(ds.manifest["num_frames"], 1)
    return out


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [attention-data] %(levelname)s %(message)s")
    command = "avsn-dataset attention " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv)
    )
    try:
        settings = GenerationSettings(
            worlds=tuple(w.strip() for w in args.worlds.split(",") if w.strip()),
            episodes_per_world=args.episodes_per_world,
            seconds_per_episode=args.seconds_per_episode,
            seed=args.seed,
            target=args.target,
            sigma_px=args.sigma_px,
            val_episodes_per_world=args.val_episodes_per_world,
        )
        writer = open_writer(args.out, settings, command)
    except DatasetError as e:
        print(f"avsn-dataset attention: {e}", file=sys.stderr)
        return 2
    total = writer.manifest["num_frames"]
    done = writer.next_first_frame
    t0 = time.perf_counter()
    bar = tqdm(total=total, initial=done, unit="frame", disable=args.no_progress, desc="attention dataset")
    try:
        manifest = generate(writer, settings, on_frame=lambda: bar.update(1))
    except KeyboardInterrupt:
        bar.close()
        done = writer.episodes_done
        print(
            f"avsn-dataset attention: interrupted; {done} of {len(writer.plan)} episodes are stored. "
            "Rerun the same command to continue.",
            file=sys.stderr,
        )
        return 130
    bar.close()
    elapsed = time.perf_counter() - t0
    new = total - done
    summary = summarize(args.out)
    log.info("dataset %s complete: %d frames, %d episodes", args.out, total, len(manifest["episodes"]))
    if new:
        log.info(
            "this run recorded %d frames in %.0f s (%.1f frames/s)", new, elapsed, new / max(elapsed, 1e-9)
        )
    for split in SPLITS:
        s = summary[split]
        log.info(
            "%s: %d episodes, %d frames, %d samples, %.1f%% with a person in the target",
            split,
            s["episodes"],
            s["frames"],
            s["samples"],
            100 * s["samples_with_person_in_target"],
        )
    log.info(
        "%d boxes in %d tracks; %.1f%% of frames show a person",
        summary["boxes"],
        summary["tracks"],
        100 * summary["frames_with_person"],
    )
    return 0
