"""tools/window.py: the comparison of fluid windows, on rows of known values (the runs
themselves are the campaign's, not a test's)."""
from __future__ import annotations

import math

import pytest

import window


def run_row(window_blocks: float, seed: int, q: float, err: float = 0.001, stopped: bool = False) -> dict:
    row = {"medium": "air", "shields": 0.03, "seed": seed, "fluid_window": window_blocks,
           "window_time": 0.19 * window_blocks, "hop_time": 8.0, "q_sat_plateau": False, "stopped": stopped}
    for f in window.COMPARED:
        row[f], row[f + "_err"] = q, err
    return row


def test_error_of_a_mean_over_beds_is_the_spread_where_the_beds_disagree():
    mean, err, spread = window._mean_err([1.0, 3.0], [0.1, 0.1])
    assert mean == 2.0 and spread == pytest.approx(1.0) and err == pytest.approx(1.0)


def test_error_of_a_mean_over_beds_is_the_runs_own_where_they_agree():
    mean, err, spread = window._mean_err([2.0, 2.0], [0.3, 0.4])
    assert mean == 2.0 and spread == 0.0 and err == pytest.approx(0.25)  # sqrt(0.3^2 + 0.4^2)/2


@pytest.mark.parametrize("which", ["all", "moving"])
def test_window_differs_from_the_default_by_the_paired_mean_difference(which):
    rows = [run_row(1, 1, 0.02), run_row(1, 2, 0.03), run_row(90, 1, 0.01), run_row(90, 2, 0.02)]
    c = {(r["runs"], r["fluid_window"]): r for r in window.compare(rows)}
    row = c[(which, 90)]
    assert row["q_fix_diff_pct"] == pytest.approx(-40.0) and row["seeds"] == "1 2"  # -0.01 of 0.025
    # the paired differences agree (-0.01 both): the error is the runs' own, combined
    assert row["q_fix_diff_pct_err"] == pytest.approx(100 * math.hypot(0.001, 0.001) / math.sqrt(2) / 0.025)
    assert math.isnan(c[(which, 1)]["q_fix_diff_pct"])


def test_a_stopped_run_is_counted_and_left_out_of_the_moving_means():
    rows = [run_row(1, 1, 0.02), run_row(1, 2, 0.03), run_row(90, 1, 0.02), run_row(90, 2, 0.0, stopped=True)]
    c = {(r["runs"], r["fluid_window"]): r for r in window.compare(rows)}
    assert c[("all", 90)]["stopped"] == c[("moving", 90)]["stopped"] == 1
    assert c[("all", 90)]["q_fix"] == pytest.approx(0.01)
    assert c[("moving", 90)]["q_fix"] == pytest.approx(0.02) and c[("moving", 90)]["seeds"] == "1"
    assert c[("moving", 90)]["q_fix_diff_pct"] == pytest.approx(0.0)  # paired with seed 1 only
