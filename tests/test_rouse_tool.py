"""tools/rouse.py: the suspension tables' fit, on synthetic profiles of known Rouse number (the
runs themselves are the campaign's, not a test's)."""
from __future__ import annotations

import numpy as np
import pytest

import measured
import rouse
from sedtrans.suspension import rouse_exponent

WS, ORIGIN = 0.3454, 0.9


def _rows(theta, ustar, exponent, phi_scale, seeds=(1, 2), lid=50.0):
    """Per-run 0.1 d bins from -5 to the lid: c = phi = phi_scale (z - origin)^-P above the bed,
    the blocks the same times 0.9, 1.0, 1.1, 1.0 (so their fits spread by nothing in P), the
    fluid carrying the whole stress above z = 3."""
    out = []
    for seed in seeds:
        for z in np.arange(-5.0, lid, 0.1):
            zo = z - ORIGIN
            c = phi_scale * zo ** -exponent if zo > 0.05 else 0.5
            tau = theta if z > 3.0 else 0.5 * theta
            out.append({"shields": theta, "seed": seed, "ustar": ustar, "w_s": WS, "lid": lid, "origin": ORIGIN,
                        "t_steady": 300.0, "t_end": 1000.0, "z": z, "c": c,
                        **{f"c_block{j}": c * f for j, f in enumerate((0.9, 1.0, 1.1, 1.0))},
                        "phi_fluid": c, "tau_f": tau, "ell": 0.4 * max(zo, 0.0),
                        "clear": int(3.0 < z < lid - rouse.LID_MARGIN),
                        "rouse": int(3.0 < z < lid - rouse.LID_MARGIN and c <= 0.01)})
    return out


def test_fit_recovers_the_rouse_number_of_a_dilute_profile_and_flags_a_dense_one(tmp_path):
    """A dilute profile of P = 1.3 (phi <= 0.01 from 5 d above the origin, where the fit starts,
    and populated: a grain per log bin up to ~13.5 d) gives P back to 1e-3 over Rouse's range; a
    dense one (phi above 0.01 everywhere) is fitted where the fluid carries the stress and said
    to be outside the dilute limit; each beside P = w_s/(kappa u_*) of its u_*.  A profile too
    thin to hold a grain per log bin above 5 d is not fitted, and says why."""
    rows = _rows(0.5, 0.70711, 1.3, 0.08) + _rows(1.0, 1.0, 1.1, 1.0)
    measured.write_csv(tmp_path / "profiles.csv", rows, "rouse.py", "test")
    fits = {f["shields"]: f for f in rouse.fit(tmp_path)}
    dilute, dense = fits[0.5], fits[1.0]
    assert dilute["range"] == "rouse" and dilute["seeds"] == 2
    assert dilute["P_fit"] == pytest.approx(1.3, abs=1e-3)
    assert dilute["P_err_blocks"] < 1e-3  # blocks that differ by a factor alone agree on P
    assert dilute["P_rouse"] == pytest.approx(float(rouse_exponent(WS, 0.70711)), rel=1e-12)
    assert dilute["phi_max_in_range"] <= 0.01
    assert dense["range"] == "not dilute (phi up to 0.17 > 0.01)"  # (5 - 0.9 + 0.9)^-1.1 at the fit's start
    assert dense["P_fit"] == pytest.approx(1.1, abs=1e-3)
    assert dilute["z_lo"] == pytest.approx(rouse.Z_MIN, abs=0.06) and dense["z_lo"] == pytest.approx(rouse.Z_MIN, abs=0.06)
    assert 10.0 < dilute["z_hi"] < 20.0  # a grain per log bin up to ~13.5 d: 0.08 z^-1.3 x 100 x 0.15 z / (pi/6) = 1
    measured.write_csv(tmp_path / "profiles.csv", _rows(0.3, 0.548, 1.6, 0.004), "rouse.py", "test")
    (thin,) = rouse.fit(tmp_path)
    assert thin["range"].startswith("not resolved: fewer than 1 grain on average per log bin above z = 5")
    assert np.isnan(thin["P_fit"]) and thin["P_rouse"] == pytest.approx(float(rouse_exponent(WS, 0.548)))
