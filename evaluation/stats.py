"""Inferential statistics of section 4: Mann-Whitney U, Cohen's d, Welch CI, Holm-Bonferroni.

Each condition's observations are its risk-seconds-per-goal windows (:func:`metrics.risk_windows`).
For a comparison "A vs B": the difference of means A - B, Cohen's d with the pooled standard
deviation, the 95% confidence interval of the difference with Welch-Satterthwaite degrees of
freedom, and the two-sided Mann-Whitney U p-value (scipy). Within each world the family of the
planned comparisons is corrected with Holm's step-down procedure at alpha = 0.05.

The six planned comparisons per world are those of the paper's Table 2 (and its text): Attention
against each baseline (YOLO+Depth, No Social Nav, Nav2 (w/reverse)) and Active Vision against
Attention, No Social Nav and Nav2 (w/reverse).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import stats

PLANNED_COMPARISONS = (
    ("Attention", "YOLO+Depth"),
    ("Attention", "No Social Nav"),
    ("Attention", "Nav2 (w/reverse)"),
    ("Active Vision", "Attention"),
    ("Active Vision", "No Social Nav"),
    ("Active Vision", "Nav2 (w/reverse)"),
)
ALPHA = 0.05


class StatsError(ValueError):
    pass


def _check(a: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(a, np.float64)
    if a.ndim != 1 or len(a) < 2:
        raise StatsError(f"{name}: need a 1-D sample of at least 2 observations, got shape {a.shape}")
    return a


def cohens_d(a, b) -> float:
    """(mean a - mean b) / pooled SD, pooled SD = sqrt(((na-1) sa^2 + (nb-1) sb^2) / (na + nb - 2))."""
    a, b = _check(a, "a"), _check(b, "b")
    na, nb = len(a), len(b)
    pooled = math.sqrt(((na - 1) * a.var(ddof=1) + (nb - 1) * b.var(ddof=1)) / (na + nb - 2))
    diff = a.mean() - b.mean()
    if pooled == 0:
        return 0.0 if diff == 0 else math.copysign(math.inf, diff)
    return float(diff / pooled)


def welch_df(a, b) -> float:
    """Welch-Satterthwaite degrees of freedom of the difference of two means."""
    a, b = _check(a, "a"), _check(b, "b")
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    if va + vb == 0:
        return float(len(a) + len(b) - 2)
    return float((va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1)))


def welch_ci(a, b, level: float = 0.95) -> tuple[float, float]:
    """Confidence interval of mean(a) - mean(b) with Welch-Satterthwaite degrees of freedom."""
    a, b = _check(a, "a"), _check(b, "b")
    se = math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
    t = stats.t.ppf(0.5 + level / 2, welch_df(a, b))
    diff = a.mean() - b.mean()
    return float(diff - t * se), float(diff + t * se)


def mann_whitney_p(a, b) -> tuple[float, float]:
    """(U statistic of a, two-sided p) of scipy's Mann-Whitney U test."""
    res = stats.mannwhitneyu(_check(a, "a"), _check(b, "b"), alternative="two-sided")
    return float(res.statistic), float(res.pvalue)


def holm(pvalues, alpha: float = ALPHA) -> tuple[np.ndarray, np.ndarray]:
    """Holm-Bonferroni step-down: (adjusted p-values, rejected) in the input order.

    Sorted ascending, the k-th smallest (k = 0..m-1) is multiplied by m - k; adjusted values are
    made non-decreasing along that order and capped at 1; a hypothesis is rejected when its
    adjusted p is <= alpha (equivalently: reject while p_(k) <= alpha / (m - k), then stop).
    """
    p = np.asarray(pvalues, np.float64)
    m = len(p)
    order = np.argsort(p, kind="stable")
    adj_sorted = np.minimum(1.0, np.maximum.accumulate(p[order] * (m - np.arange(m))))
    adj = np.empty(m)
    adj[order] = adj_sorted
    return adj, adj <= alpha


@dataclasses.dataclass
class Comparison:
    a: str
    b: str
    n_a: int = 0
    n_b: int = 0
    delta: float = math.nan
    d: float = math.nan
    ci_low: float = math.nan
    ci_high: float = math.nan
    u: float = math.nan
    p: float = math.nan
    p_corr: float = math.nan
    significant: bool = False
    missing: str = ""  # why it could not be computed

    @property
    def label(self) -> str:
        return f"{self.a} vs {self.b}"


def compare(a_name: str, b_name: str, a, b) -> Comparison:
    c = Comparison(a_name, b_name, len(a), len(b))
    c.delta = float(np.mean(a) - np.mean(b))
    c.d = cohens_d(a, b)
    c.ci_low, c.ci_high = welch_ci(a, b)
    c.u, c.p = mann_whitney_p(a, b)
    return c


def compare_family(windows: dict[str, np.ndarray], pairs, alpha: float = ALPHA) -> list[Comparison]:
    """The comparisons ``pairs`` on per-condition windows; Holm over those that could be computed."""
    out = []
    for a, b in pairs:
        lack = [n for n in (a, b) if n not in windows]
        short = [n for n in (a, b) if n in windows and len(windows[n]) < 2]
        if lack or short:
            why = (f"missing condition {', '.join(lack)}" if lack
                   else f"fewer than 2 windows for {', '.join(short)}")  # fmt: skip
            out.append(Comparison(a, b, missing=why))
            continue
        out.append(compare(a, b, windows[a], windows[b]))
    done = [c for c in out if not c.missing]
    if done:
        adj, rej = holm([c.p for c in done], alpha)
        for c, pa, r in zip(done, adj, rej, strict=True):
            c.p_corr, c.significant = float(pa), bool(r)
    return out


def stars(p: float) -> str:
    if not math.isfinite(p):
        return ""
    return "***" if p < 0.001 else "**" if p < 0.01 else "*" if p < 0.05 else ""
