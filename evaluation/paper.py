"""Our evaluation beside the paper's published numbers, and which of its claims hold here.

The paper's Table 1 and Table 2 are data below, transcribed as printed (section 4). From an
evaluation's cells, :func:`paper_comparison` writes ``paper_comparison.md``: Table 1 and the
planned comparisons of Table 2 with our value and the paper's in each cell, then one verdict per
claim and world. A claim is judged only on what it needs: "Active Vision has the fewest < 0.5 m
samples" fails as soon as one evaluated condition has fewer, and holds only when all six were
evaluated; until then it is *not judged*, with what was seen.

    avsn-eval report --out runs/eval     # also writes runs/eval/paper_comparison.md
"""

from __future__ import annotations

import dataclasses
import enum
import math

from .conditions import CONDITIONS, TABLE_LABELS, WORLDS
from .report import CellResult
from .stats import ALPHA, Comparison
from .tables import TABLE1_COLUMNS, TABLE1_KEYS, cell_status, fmt

# (world, condition) -> Table 1's row: <0.5m, <0.8m, <1.2m, Goals, Goals per <0.5m, Goals per all <0.8m
PAPER_TABLE1: dict[tuple[str, str], tuple[float, ...]] = {
    ("construction", "Nav2 (forward)"): (92, 65, 124, 278, 3.02, 1.77),
    ("construction", "Nav2 (w/reverse)"): (97, 61, 138, 320, 3.30, 2.03),
    ("construction", "YOLO+Depth"): (14, 17, 77, 142, 10.14, 4.58),
    ("construction", "No Social Nav"): (64, 88, 168, 284, 4.44, 1.87),
    ("construction", "Attention"): (5, 11, 54, 104, 20.8, 6.50),
    ("construction", "Active Vision"): (3, 13, 59, 153, 51, 9.56),
    ("island", "Nav2 (forward)"): (192, 213, 245, 485, 2.53, 1.20),
    ("island", "Nav2 (w/reverse)"): (236, 217, 261, 597, 2.53, 1.32),
    ("island", "YOLO+Depth"): (20, 40, 137, 440, 22, 7.33),
    ("island", "No Social Nav"): (214, 208, 247, 531, 2.48, 1.26),
    ("island", "Attention"): (13, 46, 139, 448, 34.46, 7.59),
    ("island", "Active Vision"): (11, 45, 186, 537, 48.82, 9.59),
    ("inspection", "Nav2 (forward)"): (206, 250, 239, 196, 0.95, 0.43),
    ("inspection", "Nav2 (w/reverse)"): (196, 211, 283, 197, 1.01, 0.48),
    ("inspection", "YOLO+Depth"): (77, 84, 123, 361, 4.69, 2.24),
    ("inspection", "No Social Nav"): (108, 108, 129, 439, 4.06, 2.03),
    ("inspection", "Attention"): (54, 74, 121, 324, 6, 2.53),
    ("inspection", "Active Vision"): (29, 39, 126, 293, 10.10, 4.31),
}

# (world, A, B) -> Table 2's row: delta (A - B) of risk seconds per goal, Cohen's d, p_corr as printed
PAPER_TABLE2: dict[tuple[str, str, str], tuple[float, float, str]] = {
    ("construction", "Attention", "YOLO+Depth"): (-0.0808, -0.68, "0.26"),
    ("construction", "Attention", "No Social Nav"): (-0.2107, -1.14, "0.002"),
    ("construction", "Attention", "Nav2 (w/reverse)"): (-0.3016, -1.10, "0.008"),
    ("construction", "Active Vision", "Attention"): (-0.0300, -0.65, "0.26"),
    ("construction", "Active Vision", "No Social Nav"): (-0.2407, -1.39, "<0.001"),
    ("construction", "Active Vision", "Nav2 (w/reverse)"): (-0.3316, -1.28, "<0.001"),
    ("island", "Attention", "YOLO+Depth"): (-0.0216, -0.28, "0.71"),
    ("island", "Attention", "No Social Nav"): (-0.4262, -2.57, "<0.001"),
    ("island", "Attention", "Nav2 (w/reverse)"): (-0.3874, -1.90, "<0.001"),
    ("island", "Active Vision", "Attention"): (-0.0045, -0.08, "0.71"),
    ("island", "Active Vision", "No Social Nav"): (-0.4308, -2.72, "<0.001"),
    ("island", "Active Vision", "Nav2 (w/reverse)"): (-0.3919, -2.00, "<0.001"),
    ("inspection", "Attention", "YOLO+Depth"): (-0.0684, -0.60, "0.01"),
    ("inspection", "Attention", "No Social Nav"): (-0.1103, -0.66, "0.01"),
    ("inspection", "Attention", "Nav2 (w/reverse)"): (-0.3734, -1.72, "<0.001"),
    ("inspection", "Active Vision", "Attention"): (-0.0722, -0.63, "0.01"),
    ("inspection", "Active Vision", "No Social Nav"): (-0.1825, -1.11, "<0.001"),
    ("inspection", "Active Vision", "Nav2 (w/reverse)"): (-0.4456, -2.04, "<0.001"),
}


def paper_significant(p_text: str) -> bool:
    """Whether a p_corr as the paper prints it ("<0.001", "0.01", "0.26") is below alpha."""
    return p_text.startswith("<") or float(p_text) < ALPHA


class Outcome(enum.Enum):
    HOLDS = "holds"
    FAILS = "does not hold"
    NOT_JUDGED = "not judged"


@dataclasses.dataclass(frozen=True)
class Verdict:
    claim: str
    world: str
    outcome: Outcome
    evidence: str


@dataclasses.dataclass(frozen=True)
class NoValue:
    """Why a cell gives no Table 1 value to judge a claim with: ``not run``, ``partial 3/9`` (counts
    over fewer sim minutes than the other cells' do not compare with theirs) or ``undefined (0/0)``."""

    why: str


def _value(cells: dict[tuple[str, str], CellResult], cond: str, world: str, key: str) -> float | NoValue:
    """A Table 1 value of ours, or why there is none."""
    r = cells.get((cond, world))
    status = cell_status(r)
    if status == "not run" or not r.metrics:
        return NoValue("not run")
    if status == "partial":
        return NoValue(f"partial {r.units_done}/{r.units_planned}")
    v = r.metrics[key]  # a count stays an int, so the evidence prints "3", not "3.00"
    return NoValue("undefined (0/0)") if isinstance(v, float) and math.isnan(v) else v


def _label(cond: str) -> str:
    return TABLE_LABELS.get(cond, cond).replace(" (ours)", "")


def best_of_all(cells, world: str, key: str, lower: bool, claim: str) -> Verdict:
    """Claim: "Active Vision has the lowest (``lower``) or highest ``key`` of the six conditions"."""
    values = {c: _value(cells, c, world, key) for c in CONDITIONS}
    seen = {c: v for c, v in values.items() if not isinstance(v, NoValue)}
    evidence = ", ".join(f"{_label(c)} {fmt(v)}" for c, v in seen.items()) or "no data"
    av = values["Active Vision"]
    if isinstance(av, NoValue):
        return Verdict(claim, world, Outcome.NOT_JUDGED, f"no Active Vision value ({av.why}); {evidence}")
    beaten = [c for c, v in seen.items() if c != "Active Vision" and (v <= av if lower else v >= av)]
    if beaten:
        return Verdict(claim, world, Outcome.FAILS, evidence)
    absent = [f"{_label(c)} ({v.why})" for c, v in values.items() if isinstance(v, NoValue)]
    if absent:
        return Verdict(claim, world, Outcome.NOT_JUDGED, f"{evidence}; no value for {', '.join(absent)}")
    return Verdict(claim, world, Outcome.HOLDS, evidence)


def fewer_than(cells, world: str, pairs, key: str, claim: str) -> Verdict:
    """Claim: "A has less ``key`` than B" for every (A, B) of ``pairs``."""
    shown, absent, failed = [], [], False
    for a, b in pairs:
        va, vb = _value(cells, a, world, key), _value(cells, b, world, key)
        why = [f"{_label(c)} {v.why}" for c, v in ((a, va), (b, vb)) if isinstance(v, NoValue)]
        if why:
            absent.append(f"{_label(a)} vs {_label(b)} ({', '.join(why)})")
            continue
        shown.append(f"{_label(a)} {fmt(va)} vs {_label(b)} {fmt(vb)}")
        failed |= not va < vb
    evidence = "; ".join(shown) or "no data"
    if failed:
        return Verdict(claim, world, Outcome.FAILS, evidence)
    if absent:
        return Verdict(claim, world, Outcome.NOT_JUDGED, f"{evidence}; not evaluated: {', '.join(absent)}")
    return Verdict(claim, world, Outcome.HOLDS, evidence)


def _p_text(p: float) -> str:
    return "<0.001" if p < 0.001 else f"{p:.3f}"


def agrees_with_paper(world: str, ours: Comparison) -> Verdict:
    """Our Table 2 row against the paper's: the same finding (a significant difference of the same
    sign, or no significant difference)."""
    delta, _, p_text = PAPER_TABLE2[(world, ours.a, ours.b)]
    sig = paper_significant(p_text)
    claim = f"{_label(ours.a)} vs {_label(ours.b)}: " + (
        f"{'lower' if delta < 0 else 'higher'} risk per goal (p_corr {p_text})"
        if sig
        else f"no significant difference (p_corr {p_text})"
    )
    if ours.missing:
        return Verdict(claim, world, Outcome.NOT_JUDGED, ours.missing)
    evidence = f"Δ {ours.delta:.4f}, d {ours.d:.2f}, p_corr {_p_text(ours.p_corr)}, n {ours.n_a}/{ours.n_b}"
    same = (
        (ours.significant and math.copysign(1, ours.delta) == math.copysign(1, delta))
        if sig
        else (not ours.significant)
    )
    return Verdict(claim, world, Outcome.HOLDS if same else Outcome.FAILS, evidence)


ATTENTION_BASED = ("Attention", "Active Vision")
NAV2 = ("Nav2 (forward)", "Nav2 (w/reverse)")


def verdicts(cells, comps, worlds=WORLDS) -> list[Verdict]:
    """Every claim of the paper's section 4 we can check, world by world."""
    out = []
    for world in worlds:
        out += [
            best_of_all(cells, world, "lt_0.5", True, "Active Vision has the fewest < 0.5 m samples"),
            best_of_all(cells, world, "goals_per_lt_0.5", False,
                        "Active Vision has the most goals per < 0.5 m sample"),
            fewer_than(cells, world, [("Active Vision", "No Social Nav")], "lt_0.5",
                       "No Social Nav has more < 0.5 m samples than Active Vision"),
            fewer_than(cells, world, [(a, b) for a in ATTENTION_BASED for b in NAV2], "lt_0.5",
                       "the attention-based conditions have fewer < 0.5 m samples than Nav2"),
        ]  # fmt: skip
        out += [agrees_with_paper(world, c) for c in comps[world]["planned"]]
    return out


def table1_side_by_side(cells, worlds=WORLDS) -> str:
    lines = ["| Condition | " + " | ".join(TABLE1_COLUMNS) + " | Sim min |", "|---" * 8 + "|"]
    for world in worlds:
        lines.append(f"| **{world.capitalize()}** |" + " |" * 7)
        for cond in CONDITIONS:
            paper = PAPER_TABLE1[(world, cond)]
            r = cells.get((cond, world))
            has = r is not None and r.units_done and r.metrics
            ours = [fmt(r.metrics[k]) if has else "-" for k in TABLE1_KEYS]
            sim = f"{r.metrics['sim_s'] / 60:.0f}" if has else "0"
            row = " | ".join(f"{o} ({fmt(p)})" for o, p in zip(ours, paper, strict=True))
            lines.append(f"| {TABLE_LABELS.get(cond, cond)} | {row} | {sim} |")
    return "\n".join(lines)


def table2_side_by_side(comps, worlds=WORLDS) -> str:
    head = "| Social Encounters per Goal (d_min < 0.5 m) | Δ | d | p_corr | n windows (A/B) |"
    lines = [head, "|---" * 5 + "|"]
    for world in worlds:
        lines.append(f"| **{world.capitalize()} World** |" + " |" * 4)
        for c in comps[world]["planned"]:
            delta, d, p_text = PAPER_TABLE2[(world, c.a, c.b)]
            label = f"{_label(c.a)} vs {_label(c.b)}"
            if c.missing:
                lines.append(f"| {label} | - ({delta:.4f}) | - ({d:.2f}) | - ({p_text}) | {c.missing} |")
            else:
                lines.append(
                    f"| {label} | {c.delta:.4f} ({delta:.4f}) | {c.d:.2f} ({d:.2f}) | "
                    f"{_p_text(c.p_corr)} ({p_text}) | {c.n_a}/{c.n_b} |"
                )
    return "\n".join(lines)


def paper_comparison(manifest: dict, cells, comps, goals_per_window: int, title: str) -> str:
    """The Markdown of ``paper_comparison.md`` from an evaluation's cells and comparisons
    (:func:`report.collect`, :func:`report.comparisons`)."""
    worlds = [w for w in WORLDS if w in manifest["settings"]["worlds"]]
    done = sum(r.units_done for r in cells.values())
    planned = sum(r.units_planned for r in cells.values())
    evaluated = [c for c in CONDITIONS if any(cells.get((c, w)) and cells[(c, w)].units_done for w in worlds)]
    missing = [c for c in CONDITIONS if c in manifest.get("missing_conditions", {})]
    claims = verdicts(cells, comps, worlds)
    tally = {o: sum(v.outcome is o for v in claims) for o in Outcome}
    lines = [
        f"# Our evaluation beside the paper ({title})",
        "",
        f"{done} of {planned} units done, {manifest['settings']['minutes']:g} sim minutes planned per cell; "
        f"conditions evaluated: {', '.join(evaluated) or 'none'}"
        + (f"; missing: {', '.join(missing)}" if missing else "")
        + ". Each cell: ours (the paper's).",
        "Our counts are 1 Hz samples of the rover's closest pedestrian distance in pybullet; the paper's "
        "are time steps in Gazebo.",
        "",
        "## Table 1",
        "",
        table1_side_by_side(cells, worlds),
        "",
        "## Table 2 (the planned comparisons; risk seconds per goal, G = "
        f"{goals_per_window} goals per window)",
        "",
        table2_side_by_side(comps, worlds),
        "",
        "## The paper's claims here",
        "",
        ", ".join(f"{tally[o]} {o.value}" for o in Outcome) + ".",
        "",
        "| World | Claim | Here | Evidence (ours) |",
        "|---|---|---|---|",
        *(f"| {v.world} | {v.claim} | {v.outcome.value} | {v.evidence} |" for v in claims),
    ]
    return "\n".join(lines) + "\n"
