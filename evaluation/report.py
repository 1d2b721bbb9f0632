"""From stored units to per-condition results: records, Table 1 rows, risk windows, histograms.

Units of one (condition, world) are joined seed by seed, segment by segment; every table and figure
is computed from those raw records, so ``avsn-eval report`` can be rerun at any time (also on a
partial run: it reports the units that exist and says how many are planned).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from . import metrics as M
from .conditions import CONDITIONS, WORLDS
from .records import concatenate, load_records
from .stats import PLANNED_COMPARISONS, Comparison, compare_family

# not in the paper: a family of its own (Holm-corrected apart from the paper's planned one), so
# that Active Vision meets every other condition, and the two Nav2 variants each other
EXTRA_COMPARISONS = (
    ("Active Vision", "YOLO+Depth"),
    ("Active Vision", "Nav2 (forward)"),
    ("Nav2 (w/reverse)", "Nav2 (forward)"),
)


@dataclasses.dataclass
class CellResult:
    condition: str
    world: str
    units_done: int
    units_planned: int
    metrics: dict
    windows: np.ndarray  # risk seconds per goal, one per window of G goals
    histograms: dict
    dmin_1hz: np.ndarray
    throughput: list  # sim minutes per wall minute of each unit
    policy_ms: list


def load_manifest(out_dir: Path) -> dict:
    path = Path(out_dir) / "manifest.json"
    if not path.exists():
        raise FileNotFoundError(f"{path} not found: run `avsn-eval run --out {out_dir}` first")
    return json.loads(path.read_text())


def collect(out_dir: Path, goals_per_window: int = 10) -> tuple[dict, dict[tuple[str, str], CellResult]]:
    out_dir = Path(out_dir)
    manifest = load_manifest(out_dir)
    by_cell: dict[tuple[str, str], list[tuple[int, int, str]]] = {}
    metas = {}
    for uid in manifest["units"]:
        meta_path = out_dir / "units" / f"{uid}.json"
        key = None
        if meta_path.exists() and (out_dir / "units" / f"{uid}.npz").exists():
            meta = json.loads(meta_path.read_text())
            metas[uid] = meta
            key = (meta["condition"], meta["world"])
        else:  # planned, not done: recover condition and world from the uid
            slug, world, _, _ = uid.split("__")
            names = [c.name for c in CONDITIONS.values() if c.slug == slug]
            key = (names[0] if names else slug, world)
        by_cell.setdefault(key, []).append(uid)
    cells = {}
    for (cond, world), uids in by_cell.items():
        done = [u for u in uids if u in metas]
        done.sort(key=lambda u: (metas[u]["seed"], metas[u]["segment"]))
        runs, windows = {}, []
        for u in done:
            runs.setdefault(metas[u]["seed"], []).append(load_records(out_dir / "units" / f"{u}.npz"))
        per_seed = [concatenate(parts) for _, parts in sorted(runs.items())]
        for r in per_seed:
            windows.append(M.risk_windows(r, goals_per_window))
        allrec = concatenate([p for _, parts in sorted(runs.items()) for p in parts]) if done else None
        if allrec is not None and len(allrec["time_s"]):
            met = M.run_metrics(allrec)
            hist = M.histograms(allrec)
            dm = M.d_min(allrec)[M.sample_1hz(allrec)]
        else:
            met, hist, dm = {}, {}, np.zeros(0)
        cells[(cond, world)] = CellResult(
            cond, world, len(done), len(uids), met,
            np.concatenate(windows) if windows else np.zeros(0), hist, dm,
            [metas[u]["sim_min_per_wall_min"] for u in done], [metas[u]["policy_ms_per_step"] for u in done],
        )  # fmt: skip
    return manifest, cells


def comparisons(
    cells: dict[tuple[str, str], CellResult], worlds=WORLDS
) -> dict[str, dict[str, list[Comparison]]]:
    """Per world: the planned family and the extra family, each Holm-corrected on its own."""
    out = {}
    for world in worlds:
        win = {c: r.windows for (c, w), r in cells.items() if w == world and r.units_done}
        out[world] = {
            "planned": compare_family(win, PLANNED_COMPARISONS),
            "extra": compare_family(win, EXTRA_COMPARISONS),
        }
    return out
