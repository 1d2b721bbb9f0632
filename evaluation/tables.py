"""Table 1 and Table 2 in the paper's layout (Markdown and CSV), plus the superset metrics table."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from .conditions import CONDITIONS, TABLE_LABELS, WORLDS
from .report import CellResult
from .stats import Comparison, stars

TABLE1_COLUMNS = ("<0.5m", "<0.8m", "<1.2m", "Goals", "Goals per <0.5m", "Goals per all <0.8m")
TABLE1_KEYS = ("lt_0.5", "0.5_0.8", "0.8_1.2", "goals", "goals_per_lt_0.5", "goals_per_all_lt_0.8")
SUPERSET_KEYS = (
    "sim_s", "goals", "timeouts", "success_rate", "timeout_rate", "obstacle_collisions", "obstacle_contact_s",
    "pedestrian_collisions", "pedestrian_contact_s", "min_ped_dist_m", "mean_ped_dist_m", "share_intimate",
    "share_personal", "share_social", "path_length_m", "path_efficiency", "time_per_goal_s",
    "risk_s_per_goal",
)  # fmt: skip


def fmt(v, digits: int = 2) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "n/a"
        if math.isinf(v):
            return "inf"
        if v == int(v) and abs(v) >= 10:
            return str(int(v))
        return f"{v:.{digits}f}"
    return str(v)


def cell_status(r: CellResult | None) -> str:
    """``not run``, ``partial`` (fewer units done than planned) or ``complete``."""
    if r is None or r.units_done == 0:
        return "not run"
    return "partial" if r.units_done < r.units_planned else "complete"


def _status(r: CellResult | None, missing: dict[str, str], cond: str) -> str:
    return "missing" if cond in missing else cell_status(r)


COLLISION_NOTE = (
    "A negative surface distance means the rover's and a pedestrian's bodies overlap: a collision "
    "(the pedestrians do not yield). Such samples fall in the <0.5m band; collisions are the "
    "events of touching or overlapping (distance <= 0)."
)


def collision_notes(cells, worlds=WORLDS, conditions=tuple(CONDITIONS)) -> list[str]:
    """One line per (world, condition) with data: its pedestrian collisions and deepest overlap."""
    lines = []
    for world in worlds:
        for cond in conditions:
            r = cells.get((cond, world))
            if r is None or not r.units_done or not r.metrics:
                continue
            m = r.metrics
            n = int(m["pedestrian_collisions"])
            overlap = m["min_ped_dist_m"]
            deepest = f", deepest overlap {-overlap:.2f} m" if overlap < 0 else ""
            lines.append(
                f"- {world}, {TABLE_LABELS.get(cond, cond)}: {n} pedestrian collision{'s' * (n != 1)} "
                f"({fmt(m['pedestrian_contact_s'])} s in contact{deepest})"
            )
    return lines


def table1(cells, missing, conditions=tuple(CONDITIONS), worlds=WORLDS) -> tuple[str, list[dict]]:
    lines = ["| Condition | " + " | ".join(TABLE1_COLUMNS) + " | Sim min |", "|---" * 8 + "|"]
    rows = []
    for world in worlds:
        lines.append(f"| **{world.capitalize()}** |" + " |" * 7)
        for cond in conditions:
            r = cells.get((cond, world))
            status = _status(r, missing, cond)
            label = TABLE_LABELS.get(cond, cond)
            row = {"world": world, "condition": cond, "status": status}
            if status in ("complete", "partial"):
                vals = [fmt(r.metrics[k]) for k in TABLE1_KEYS]
                sim_min = r.metrics["sim_s"] / 60
                note = "" if status == "complete" else f" (partial {r.units_done}/{r.units_planned})"
                lines.append(f"| {label} | " + " | ".join(vals) + f" | {sim_min:.0f}{note} |")
                row.update({k: r.metrics[k] for k in TABLE1_KEYS}, sim_minutes=sim_min)
                row["pedestrian_collisions"] = r.metrics["pedestrian_collisions"]
            else:
                lines.append(f"| {label} | " + " | ".join([status] * 6) + " | 0 |")
            rows.append(row)
    notes = collision_notes(cells, worlds, conditions)
    if notes:
        lines += ["", f"Notes. {COLLISION_NOTE}", "", *notes]
    return "\n".join(lines), rows


def superset_table(cells, worlds=WORLDS) -> tuple[str, list[dict]]:
    keys = SUPERSET_KEYS
    lines = ["| World | Condition | " + " | ".join(keys) + " |", "|---" * (len(keys) + 2) + "|"]
    rows = []
    for world in worlds:
        for cond in CONDITIONS:
            r = cells.get((cond, world))
            if r is None or not r.units_done:
                continue
            lines.append(f"| {world} | {cond} | " + " | ".join(fmt(r.metrics[k]) for k in keys) + " |")
            rows.append({"world": world, "condition": cond, **{k: r.metrics[k] for k in keys}})
    return "\n".join(lines), rows


def table2(comps: dict[str, dict[str, list[Comparison]]], worlds=WORLDS) -> tuple[str, list[dict]]:
    head = "| Social Encounters per Goal (d_min < 0.5 m) | Δ | d | p_corr | | 95% CI of Δ | n windows (A/B) |"
    lines = [head, "|---" * 7 + "|"]
    rows = []
    for family, title in (
        ("planned", "planned comparisons (paper)"),
        ("extra", "additional, not in the paper"),
    ):
        for world in worlds:
            lines.append(f"| **{world.capitalize()} World**, {title} |" + " |" * 6)
            for c in comps[world][family]:
                label = f"{TABLE_LABELS.get(c.a, c.a)} vs {TABLE_LABELS.get(c.b, c.b)}".replace(" (ours)", "")
                if c.missing:
                    lines.append(f"| {label} | {c.missing} | | | | | |")
                else:
                    p = "<0.001" if c.p_corr < 0.001 else f"{c.p_corr:.3f}"
                    lines.append(
                        f"| {label} | {c.delta:.4f} | {c.d:.2f} | {p} | {stars(c.p_corr)} | "
                        f"[{c.ci_low:.4f}, {c.ci_high:.4f}] | {c.n_a}/{c.n_b} |"
                    )
                rows.append({"world": world, "family": family, "comparison": c.label, "a": c.a, "b": c.b,
                             "n_a": c.n_a, "n_b": c.n_b, "delta": c.delta, "d": c.d, "ci_low": c.ci_low,
                             "ci_high": c.ci_high, "U": c.u, "p": c.p, "p_corr": c.p_corr,
                             "significant": c.significant, "missing": c.missing})  # fmt: skip
    return "\n".join(lines), rows


def write_csv(path: Path, rows: list[dict]) -> None:
    path = Path(path)
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
