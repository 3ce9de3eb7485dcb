"""bench/rhc.py's table keeps its columns for every verdict (issue 27 leftover: `satisfied_below_margin`,
22 characters, ran into the robustness column of a 10-character status column)."""

from __future__ import annotations

from mtlmilp.bench.rhc import format_rows
from mtlmilp.control import RunVerdict


def _row(status, rho):
    return {"scenario": "m3pi_dynamic", "method": "bnb", "budget_s": 0.5, "median_s": 0.01, "p95_s": 0.02,
            "max_s": 0.03, "total_s": 0.4, "over_budget": 0, "status": status, "robustness": rho,
            "counts": {"planned": 39, "kept": 1}}


def test_every_verdict_keeps_the_robustness_column():
    rows = [_row(RunVerdict.SATISFIED, 0.05), _row(RunVerdict.SATISFIED_BELOW_MARGIN, 0.0486),
            _row(RunVerdict.VIOLATED, -0.6)]
    head, *lines = format_rows(rows).splitlines()
    end = head.index("rho") + len("rho")  # the robustness column is right-aligned under its header
    for line, row in zip(lines, rows):
        status = str(row["status"])
        assert f"  {status} " in line  # the whole word, apart from its neighbours
        assert line[end - 8:end] == f"{row['robustness']:>8.3g}", line
        assert line[head.index("steps"):].startswith("kept 1, planned 39")


def test_the_usual_table_is_unchanged():
    """Without a long verdict the column keeps its old width (10)."""
    head, line = format_rows([_row(RunVerdict.SATISFIED, 0.05)]).splitlines()
    assert head.index("rho") - head.index("status") == 10 + 5  # "status" padded to 10, "rho" right-aligned in 8
    assert line.index("satisfied") == head.index("status")
