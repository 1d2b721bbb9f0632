"""The paper's complete comparison builds from records of all six conditions in all three worlds:
Table 1 has every cell filled, Table 2 compares Active Vision with each other condition."""

from __future__ import annotations

import json

import numpy as np

from avsn.evaluation.cli import write_report
from avsn.evaluation.conditions import CONDITIONS, WORLDS
from avsn.evaluation.records import FIELDS, save_records


def _write_units(out, rng):
    uids = []
    for c, cond in enumerate(CONDITIONS.values()):
        for world in WORLDS:
            n = 3000  # 300 s at 10 Hz
            rec = {k: np.zeros(n, dtype=t) for k, t in FIELDS.items()}
            rec["time_s"] = (np.arange(n) + 1) / 10.0
            d = np.full((n, 3), np.inf)
            d[:, 0] = 0.3 + np.abs(np.sin(np.arange(n) / (40.0 + 5 * c))) * 3.0 + rng.normal(0, 0.05, n)
            rec["ped_dist_m"] = d
            rec["goal_reached"][rng.choice(n, 30 + 3 * c, replace=False)] = True
            rec["goal_x"][:] = 5.0
            uid = f"{cond.slug}__{world}__s0__k000"
            save_records(out / "units" / f"{uid}.npz", rec)
            meta = {"unit": uid, "condition": cond.name, "world": world, "seed": 0, "segment": 0,
                    "sim_min_per_wall_min": 3.0, "policy_ms_per_step": 1.0}  # fmt: skip
            (out / "units" / f"{uid}.json").write_text(json.dumps(meta))
            uids.append(uid)
    settings = {"conditions": list(CONDITIONS), "worlds": list(WORLDS), "minutes": 5.0, "seeds": [0],
                "segment_minutes": 5.0, "source": "sim", "world_seed": 0,
                "num_pedestrians": None}  # fmt: skip
    manifest = {"settings": settings, "units": uids, "missing_conditions": {}, "git_commit": ""}
    (out / "manifest.json").write_text(json.dumps(manifest))


def test_report_with_all_six_conditions(tmp_path):
    _write_units(tmp_path, np.random.default_rng(0))
    write_report(tmp_path)
    table1 = (tmp_path / "table1.md").read_text()
    assert "missing" not in table1.lower()
    for name in ("Nav2 (forward)", "Nav2 (w/reverse)", "YOLO+Depth", "No Social Nav", "Attention (ours)",
                 "Active Vision (ours)"):  # fmt: skip
        assert name in table1, name
    csv = (tmp_path / "table1.csv").read_text().splitlines()
    assert len(csv) - 1 == 18  # six conditions x three worlds, every cell from records
    table2 = (tmp_path / "table2.md").read_text()
    others = [n for n in CONDITIONS if n != "Active Vision"]
    for other in others:
        assert f"Active Vision vs {other} |" in table2, other
    paper = (tmp_path / "paper_comparison.md").read_text()
    claims = paper.split("## The paper's claims here")[1]
    assert "missing condition" not in paper and "not judged" not in claims.split("| World |")[1]
    rows = [ln for ln in paper.split("## Table 2")[0].splitlines() if ln.startswith("| ") and "(" in ln]
    assert len(rows) == 18 and not any("| - (" in r for r in rows)  # every cell: ours (the paper's)
