"""tools/fluct_threshold.py: where the walks stop and the joint fit, on synthetic walks of known
threshold (the runs themselves are the campaign's, not a test's)."""
from __future__ import annotations

import numpy as np
import pytest

import fluct_threshold as ft
import measured
from sedtrans import analysis

GRID = (0.3, 0.2, 0.16, 0.14, 0.13, 0.12, 0.11)


def _walks(stops: dict, theta_d: float, ratio: float = 6.0):
    """Per (fluctuations, seed): a walk down GRID whose flux is Eq. 40 (Theta_d, mu_s/mu_d =
    ratio, 2% errors) down to where it stops (then n A = 0.02: a bed at rest)."""
    rows = []
    for (fluct, seed), stop in stops.items():
        for i, th in enumerate(GRID):
            moving = th > stop
            q = float(analysis.bed_load_flux(th, theta_d, 1.0, ratio, 0.57)) if moving else 1e-7
            rows.append({"seed": seed, "fluctuations": fluct, "shields": th, "q_sat": q, "q_sat_err": 0.02 * q,
                         "n": 0.5 * q if moving else 2e-4, "n_err": 0.0, "phi_bed": 0.57, "length": 100.0,
                         "width": 1.0, "walk_order": i, "status": "steady"})
    return rows


def test_summary_brackets_each_walk_and_fits_eq40(tmp_path):
    """Walks that stop below 0.16, 0.13 and 0.12 (without fluctuations) give the brackets
    0.14-0.16, 0.12-0.13, 0.11-0.12 and the mean of their midpoints with its standard error;
    the joint fit of their transporting runs, Eq. 40 with Theta_d = 0.1, gives it back."""
    stops = {(False, 1): 0.15, (False, 2): 0.125, (False, 3): 0.115, (True, 1): 0.18, (True, 2): 0.17,
             (True, 3): 0.15}
    measured.write_csv(tmp_path / "threshold-runs.csv", _walks(stops, 0.1), "fluct_threshold.py", "test")
    off, on = ft.summary(tmp_path)
    assert off["fluctuations"] is False and off["beds"] == 3
    assert off["brackets"] == "0.14-0.16 0.12-0.13 0.11-0.12"
    mids = np.array([0.15, 0.125, 0.115])
    assert off["theta_stop"] == pytest.approx(mids.mean())
    assert off["theta_stop_err"] == pytest.approx(mids.std(ddof=1) / np.sqrt(3))
    assert off["theta_d_fit"] == pytest.approx(0.1, rel=1e-3) and off["fit_note"] == "ok"
    assert on["brackets"] == "0.16-0.2 0.16-0.2 0.14-0.16" and on["theta_stop"] == pytest.approx((0.18 * 2 + 0.15) / 3)
