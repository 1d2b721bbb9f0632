"""Statistics against scipy and hand-computed values: d, Welch df and CI, Mann-Whitney, Holm."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from avsn.evaluation import stats as S

A = np.array([0.1, 0.3, 0.2, 0.5, 0.4])
B = np.array([0.6, 0.9, 0.7, 1.2, 0.8, 1.0])


def test_cohens_d_by_hand():
    # means 0.3 and 5.2 / 6; sums of squared deviations 0.10 and 0.2333.. -> pooled sqrt(0.3333.. / 9)
    pooled = math.sqrt((0.10 + 0.23333333333333334) / 9)
    assert S.cohens_d(A, B) == pytest.approx((0.3 - 5.2 / 6) / pooled, rel=1e-9)
    assert S.cohens_d(A, B) == pytest.approx(-2.9445, abs=1e-4)


def test_welch_df_and_ci_against_scipy():
    va, vb = A.var(ddof=1) / 5, B.var(ddof=1) / 6
    df = (va + vb) ** 2 / (va**2 / 4 + vb**2 / 5)
    assert S.welch_df(A, B) == pytest.approx(df)
    ci = sps.ttest_ind(A, B, equal_var=False).confidence_interval(0.95)
    assert S.welch_ci(A, B) == pytest.approx((ci.low, ci.high), rel=1e-9)


def test_mann_whitney_against_scipy_and_by_hand():
    u, p = S.mann_whitney_p(A, B)
    ref = sps.mannwhitneyu(A, B, alternative="two-sided")
    assert (u, p) == pytest.approx((ref.statistic, ref.pvalue))
    assert u == 0.0  # every value of A is below every value of B
    assert p == pytest.approx(2 / math.comb(11, 5))  # exact two-sided p: 2 of C(11, 5) orderings


def test_holm_known_example():
    p = [0.01, 0.04, 0.03, 0.005]
    adj, rej = S.holm(p, 0.05)
    # sorted: 0.005*4 = 0.02, 0.01*3 = 0.03, 0.03*2 = 0.06, 0.04*1 = 0.04 -> monotone 0.06
    assert adj.tolist() == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert rej.tolist() == [True, False, False, True]
    adj, rej = S.holm([0.5, 0.9], 0.05)
    assert adj.tolist() == pytest.approx([1.0, 1.0]) and not rej.any()


def test_family_reports_missing_conditions_and_corrects_the_rest():
    rng = np.random.default_rng(0)
    win = {"Attention": rng.normal(0.1, 0.05, 30), "Nav2 (w/reverse)": rng.normal(0.5, 0.1, 30),
           "No Social Nav": rng.normal(0.3, 0.1, 30)}  # fmt: skip
    out = S.compare_family(win, S.PLANNED_COMPARISONS)
    assert len(out) == 6
    missing = [c for c in out if c.missing]
    assert {c.label for c in missing} == {
        "Attention vs YOLO+Depth", "Active Vision vs Attention", "Active Vision vs No Social Nav",
        "Active Vision vs Nav2 (w/reverse)",
    }  # fmt: skip
    done = [c for c in out if not c.missing]
    raw = [c.p for c in done]
    adj, _ = S.holm(raw)
    assert [c.p_corr for c in done] == pytest.approx(adj.tolist())
    assert all(c.significant for c in done) and all(c.delta < 0 for c in done)


def test_stars():
    assert [S.stars(p) for p in (0.0005, 0.005, 0.02, 0.2)] == ["***", "**", "*", ""]


def test_short_samples_are_an_error():
    with pytest.raises(S.StatsError, match="at least 2"):
        S.cohens_d([1.0], [1.0, 2.0])
