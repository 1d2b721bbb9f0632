"""The paper's numbers as we transcribed them, and the verdicts on its claims from our cells."""

from __future__ import annotations

import numpy as np
import pytest

from avsn.evaluation.conditions import CONDITIONS, WORLDS
from avsn.evaluation.paper import (
    PAPER_TABLE1,
    PAPER_TABLE2,
    Outcome,
    agrees_with_paper,
    best_of_all,
    fewer_than,
    paper_significant,
)
from avsn.evaluation.report import CellResult
from avsn.evaluation.stats import PLANNED_COMPARISONS, Comparison


@pytest.mark.parametrize("key", sorted(PAPER_TABLE1))
def test_the_transcribed_table1_rows_agree_with_their_own_ratios(key):
    # the two ratio columns are the paper's goals / (<0.5) and goals / (<0.5 + <0.8): a mistyped
    # count shows up as a ratio that no longer matches (they are printed to 2 decimals)
    lt05, b08, _, goals, per05, per08 = PAPER_TABLE1[key]
    assert goals / lt05 == pytest.approx(per05, abs=0.006)
    assert goals / (lt05 + b08) == pytest.approx(per08, abs=0.006)


def test_the_paper_tables_cover_every_cell_and_planned_comparison():
    assert set(PAPER_TABLE1) == {(w, c) for w in WORLDS for c in CONDITIONS}
    assert set(PAPER_TABLE2) == {(w, a, b) for w in WORLDS for a, b in PLANNED_COMPARISONS}


def test_paper_p_values_as_printed():
    assert paper_significant("<0.001") and paper_significant("0.01") and paper_significant("0.008")
    assert not paper_significant("0.26") and not paper_significant("0.71")


def _cells(values: dict[str, float], key="lt_0.5", world="island"):
    return {
        (c, world): CellResult(c, world, 1, 1, {key: v}, np.zeros(0), {}, np.zeros(0), [], [])
        for c, v in values.items()
    }


def test_fewest_holds_only_when_all_six_were_evaluated():
    six = {"Nav2 (forward)": 9, "Nav2 (w/reverse)": 8, "YOLO+Depth": 7, "No Social Nav": 6,
           "Attention": 5, "Active Vision": 4}  # fmt: skip
    claim = "fewest"
    assert best_of_all(_cells(six), "island", "lt_0.5", True, claim).outcome is Outcome.HOLDS
    three = {k: six[k] for k in ("Nav2 (forward)", "Nav2 (w/reverse)", "Active Vision")}
    v = best_of_all(_cells(three), "island", "lt_0.5", True, claim)
    assert v.outcome is Outcome.NOT_JUDGED and "YOLO+Depth" in v.evidence
    # one evaluated condition with as few (a tie) already decides it, whatever is missing
    tied = {**three, "Nav2 (forward)": 4}
    assert best_of_all(_cells(tied), "island", "lt_0.5", True, claim).outcome is Outcome.FAILS
    assert best_of_all(_cells({"Nav2 (forward)": 1}), "island", "lt_0.5", True, claim).outcome is (
        Outcome.NOT_JUDGED
    )


def test_highest_ratio_ignores_undefined_values():
    # 0 goals over 0 encounters is undefined (nan): that condition is not evaluated for this claim
    vals = {"Nav2 (forward)": float("nan"), "Active Vision": 2.0}
    v = best_of_all(_cells(vals, "goals_per_lt_0.5"), "island", "goals_per_lt_0.5", False, "most")
    assert v.outcome is Outcome.NOT_JUDGED and "Nav2 (forward) (undefined (0/0))" in v.evidence
    vals["Nav2 (w/reverse)"] = 2.5
    v = best_of_all(_cells(vals, "goals_per_lt_0.5"), "island", "goals_per_lt_0.5", False, "most")
    assert v.outcome is Outcome.FAILS


def test_fewer_than_every_pair():
    pairs = [("Active Vision", "Nav2 (forward)"), ("Attention", "Nav2 (forward)")]
    cells = _cells({"Active Vision": 3, "Attention": 4, "Nav2 (forward)": 10})
    assert fewer_than(cells, "island", pairs, "lt_0.5", "c").outcome is Outcome.HOLDS
    cells = _cells({"Active Vision": 3, "Nav2 (forward)": 10})
    assert fewer_than(cells, "island", pairs, "lt_0.5", "c").outcome is Outcome.NOT_JUDGED
    cells = _cells({"Active Vision": 3, "Attention": 10, "Nav2 (forward)": 10})  # equal is not fewer
    assert fewer_than(cells, "island", pairs, "lt_0.5", "c").outcome is Outcome.FAILS


def _comp(a, b, delta, p_corr):
    return Comparison(a, b, 12, 15, delta=delta, d=delta * 3, p_corr=p_corr, significant=p_corr <= 0.05)


def test_a_table2_row_agrees_when_it_finds_what_the_paper_found():
    # paper, Island: Active Vision vs No Social Nav -0.4308 (p < 0.001); vs Attention -0.0045 (0.71)
    nsn = ("Active Vision", "No Social Nav")
    assert agrees_with_paper("island", _comp(*nsn, -0.2, 0.001)).outcome is Outcome.HOLDS
    assert agrees_with_paper("island", _comp(*nsn, +0.2, 0.001)).outcome is Outcome.FAILS  # wrong sign
    assert agrees_with_paper("island", _comp(*nsn, -0.2, 0.3)).outcome is Outcome.FAILS  # not significant
    att = ("Active Vision", "Attention")
    assert agrees_with_paper("island", _comp(*att, 0.1, 0.4)).outcome is Outcome.HOLDS
    assert agrees_with_paper("island", _comp(*att, -0.1, 0.01)).outcome is Outcome.FAILS
    missing = Comparison(*att, missing="missing condition Attention")
    v = agrees_with_paper("island", missing)
    assert v.outcome is Outcome.NOT_JUDGED and v.evidence == "missing condition Attention"


def test_a_partial_cell_is_not_compared_with_complete_ones():
    # 30 of 90 sim minutes have fewer encounters because they are shorter: not evidence either way
    cells = _cells({"Active Vision": 45, "No Social Nav": 0})
    cells[("No Social Nav", "island")] = CellResult(
        "No Social Nav", "island", 3, 9, {"lt_0.5": 0}, np.zeros(0), {}, np.zeros(0), [], []
    )
    v = fewer_than(cells, "island", [("Active Vision", "No Social Nav")], "lt_0.5", "c")
    assert v.outcome is Outcome.NOT_JUDGED
    assert "not evaluated: Active Vision vs No Social Nav (No Social Nav partial 3/9)" in v.evidence
    cells[("No Social Nav", "island")].units_done = 9
    assert fewer_than(cells, "island", [("Active Vision", "No Social Nav")], "lt_0.5", "c").outcome is (
        Outcome.FAILS
    )
