"""Held-out comparison of the attention model with the two baselines (issue 7, item 4).

    python -m avsn.perception.attention.evaluate --data /work/data/attention \\
        --checkpoint perception/weights/attention_cpu.pt --out docs/results/attention

Scores every sample of the split (default ``val``: episodes no training sample comes from) with
the metrics of :mod:`.metrics` for three predictions of heat[t + 2.0 s]:

- ``model``: the attention network (any weights.pt / checkpoint.pt of ``avsn-train attention``);
- ``current_position``: heat[t], no prediction;
- ``constant_velocity``: tracked persons extrapolated 2.0 s ahead (:mod:`.baselines`).

Prints a Markdown table and writes ``<out>/<name>.md`` and ``<out>/<name>.json`` (name: ``val``
by default) with the figures per method, overall and per world, the margins of the model over
each baseline, and the paired share of samples on which the model is better.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np
import torch

from . import baselines, weights
from .batches import open_split, predict_batches
from .metrics import MetricSums, dice, has_person, peak_distance

log = logging.getLogger("avsn.perception.attention")

METHODS = ("model", "constant_velocity", "current_position")
BASELINES = ("constant_velocity", "current_position")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def evaluate(
    data: str, checkpoint: str, split: str = "val", batch_size: int = 8, limit: int = 0, progress: bool = True
) -> dict:
    """All figures of the comparison, as a JSON-able dict."""
    from tqdm import tqdm

    ds = open_split(data, split)
    model, wdata = weights.load(checkpoint)
    n = len(ds) if limit <= 0 else min(limit, len(ds))
    indices = (
        np.arange(n) if limit <= 0 else np.unique(np.linspace(0, len(ds) - 1, n).round().astype(np.int64))
    )
    world_of = _world_of_frame(ds)
    sums = {w: {m: MetricSums() for m in METHODS} for w in ["all", *sorted(set(world_of.values()))]}
    better = {b: {"dice": [], "peak": []} for b in BASELINES}
    seen_now = {m: [] for m in METHODS}  # peak distances where the current frame has a person too
    t0 = time.perf_counter()
    bar = tqdm(total=len(indices), unit="sample", disable=not progress, dynamic_ncols=True)
    done = 0
    for pred, target, batch in predict_batches(model, ds, indices, batch_size):
        idx = indices[done : done + len(pred)]
        done += len(pred)
        preds = {
            "model": pred,
            "current_position": np.stack([baselines.current_position(ds, int(i)) for i in idx]),
            "constant_velocity": np.stack([baselines.constant_velocity(ds, int(i)) for i in idx]),
        }
        worlds = [world_of[int(f)] for f in batch["frames"][:, -2]]
        now = has_person(batch["current"])
        for m, p in preds.items():
            sums["all"][m].add(p, target)
            pk = peak_distance(p[now], target[now])
            seen_now[m].append(pk[~np.isnan(pk)])
            for w in set(worlds):
                sel = np.array([x == w for x in worlds])
                sums[w][m].add(p[sel], target[sel])
        d_model, pk_model = dice(pred, target), peak_distance(pred, target)
        person = has_person(target)
        for b in BASELINES:
            better[b]["dice"].append((d_model > dice(preds[b], target))[person])
            pk_b = peak_distance(preds[b], target)
            ok = ~np.isnan(pk_model)
            better[b]["peak"].append(pk_model[ok] < pk_b[ok])
        bar.update(len(pred))
    bar.close()
    figures = {w: {m: s.summary() for m, s in per.items()} for w, per in sums.items()}
    overall = figures["all"]
    for m in METHODS:
        pk = np.concatenate(seen_now[m])
        overall[m]["peak_seen_now_samples"] = len(pk)
        overall[m]["peak_px_mean_seen_now"] = float(pk.mean()) if len(pk) else float("nan")
    margins = {}
    for b in BASELINES:
        dice_share = float(np.mean(np.concatenate(better[b]["dice"])))
        peak_share = float(np.mean(np.concatenate(better[b]["peak"])))
        margins[b] = {
            "dice": overall["model"]["dice"] - overall[b]["dice"],
            "dice_global": overall["model"]["dice_global"] - overall[b]["dice_global"],
            "dice_all_samples": overall["model"]["dice_all_samples"] - overall[b]["dice_all_samples"],
            "peak_px_mean": overall[b]["peak_px_mean"] - overall["model"]["peak_px_mean"],
            "peak_px_median": overall[b]["peak_px_median"] - overall["model"]["peak_px_median"],
            "peak_px_mean_seen_now": overall[b]["peak_px_mean_seen_now"]
            - overall["model"]["peak_px_mean_seen_now"],
            "rmse": overall[b]["rmse"] - overall["model"]["rmse"],
            "focal": overall[b]["focal"] - overall["model"]["focal"],
            "model_better_dice_share": dice_share,
            "model_better_peak_share": peak_share,
        }
        margins[b]["beats_on_dice"] = margins[b]["dice"] > 0
        margins[b]["beats_on_peak_distance"] = margins[b]["peak_px_mean"] > 0
    meta = wdata.get("meta", {})
    return {
        "split": split,
        "samples": len(indices),
        "data": str(data),
        "dataset_command": ds.manifest.get("command", ""),
        "target": ds.target_form,
        "checkpoint": str(checkpoint),
        "checkpoint_sha256": _sha256(Path(checkpoint)),
        "preset": wdata["preset"],
        "trained_steps": meta.get("step"),
        "seconds": round(time.perf_counter() - t0, 1),
        "figures": figures,
        "margins": margins,
    }


def _world_of_frame(ds) -> dict[int, str]:
    out = {}
    for e in ds.episodes:
        for f in range(e["first_frame"], e["first_frame"] + e["num_frames"]):
            out[f] = e["world"]
    return out


def markdown(res: dict, command: str) -> str:
    f, m = res["figures"], res["margins"]
    empty_share = 1 - f["all"]["model"]["peak_samples"] / res["samples"]
    lines = [
        f"# Attention model vs baselines, held-out `{res['split']}` split",
        "",
        f"{res['samples']} samples ({f['all']['model']['peak_samples']} with a person in the target frame), "
        f"target form `{res['target']}`, model preset `{res['preset']}` after {res['trained_steps']} updates "
        f"(`{res['checkpoint']}`, sha256 {res['checkpoint_sha256'][:12]}).",
        "",
        "Dice: the soft Dice coefficient per sample, averaged over the samples whose target frame has "
        "a person (on an empty target an all-zero map scores ~1, so averaging over all samples would "
        "reward predicting nobody), and pooled over every pixel of the split (empty targets count "
        "through their false positives); the mean over all samples is shown too (an all-zero map "
        f"would score about the share of empty targets there, {empty_share:.2f}). "
        "Peak distance: px between the argmax of the prediction and of the target, on samples whose "
        "target frame has a person (an all-zero prediction peaks at (0, 0)); the 'person in view now' "
        f"column keeps only the {f['all']['model']['peak_seen_now_samples']} of them whose current frame "
        "has a person too, where the current-position baseline has a peak of its own.",
        "",
        f"Command: `{command}`",
        "",
        f"Dataset: `{res['dataset_command']}`",
        "",
        "| method | Dice, target has a person | Dice, pooled over all | Dice, mean over all samples | "
        "peak distance mean (px) | peak distance median (px) | peak distance mean, person in view now (px) "
        "| RMSE | focal |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for meth in METHODS:
        s = f["all"][meth]
        lines.append(
            f"| {meth} | {s['dice']:.4f} | {s['dice_global']:.4f} | {s['dice_all_samples']:.4f} | "
            f"{s['peak_px_mean']:.1f} | "
            f"{s['peak_px_median']:.1f} | "
            f"{s['peak_px_mean_seen_now']:.1f} | {s['rmse']:.4f} | {s['focal']:.5f} |"
        )
    lines += ["", "Margins of the model (positive = the model is better):", ""]
    lines += [
        "| baseline | Dice | Dice pooled | Dice all samples | peak mean (px) | peak median (px) | "
        "peak mean, person in view now (px) | "
        "samples model better, Dice | samples model better, peak |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for b in BASELINES:
        g = m[b]
        lines.append(
            f"| {b} | {g['dice']:+.4f} | {g['dice_global']:+.4f} | {g['dice_all_samples']:+.4f} | "
            f"{g['peak_px_mean']:+.1f} | "
            f"{g['peak_px_median']:+.1f} | "
            f"{g['peak_px_mean_seen_now']:+.1f} | {100 * g['model_better_dice_share']:.0f} % | "
            f"{100 * g['model_better_peak_share']:.0f} % |"
        )
    lines += ["", "Per world (Dice / peak distance mean px):", ""]
    lines += ["| world | " + " | ".join(METHODS) + " |", "|---|" + "---|" * len(METHODS)]
    for w in sorted(k for k in f if k != "all"):
        cells = [f"{f[w][x]['dice']:.3f} / {f[w][x]['peak_px_mean']:.1f}" for x in METHODS]
        lines.append(f"| {w} ({f[w]['model']['samples']}) | " + " | ".join(cells) + " |")
    verdict = []
    for b in BASELINES:
        g = m[b]
        verdict.append(
            f"- vs {b}: Dice {'better' if g['beats_on_dice'] else 'NOT better'} by {g['dice']:+.4f}; "
            f"mean peak distance {'better' if g['beats_on_peak_distance'] else 'NOT better'} "
            f"by {g['peak_px_mean']:+.1f} px."
        )
    return "\n".join([*lines, "", "Verdict:", "", *verdict, ""])


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [attention] %(levelname)s %(message)s")
    p = argparse.ArgumentParser(
        prog="python -m avsn.perception.attention.evaluate", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("--data", required=True, help="attention dataset directory")
    p.add_argument("--checkpoint", required=True, help="weights.pt / checkpoint.pt / attention_cpu.pt")
    p.add_argument("--split", default="val")
    p.add_argument("--out", default="docs/results/attention", help="directory for the .md and .json")
    p.add_argument("--name", default=None, help="file stem (default: the split)")
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--limit", type=int, default=0, help="score this many evenly spaced samples (0 = all)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    from .batches import TrainError

    try:
        res = evaluate(
            args.data, args.checkpoint, args.split, args.batch_size, args.limit, not args.no_progress
        )
    except (TrainError, weights.WeightsError) as e:
        print(f"evaluate: {e}", file=sys.stderr)
        return 2
    command = "python -m avsn.perception.attention.evaluate " + " ".join(
        sys.argv[1:] if argv is None else argv
    )
    res["command"] = command
    text = markdown(res, command)
    print(text)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = args.name or args.split
    (out / f"{name}.md").write_text(text)
    (out / f"{name}.json").write_text(json.dumps(res, indent=1) + "\n")
    log.info("wrote %s and %s", out / f"{name}.md", out / f"{name}.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
