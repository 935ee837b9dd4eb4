"""A binary collision at the paper's contact parameters (k = 5000 mg/d, gamma = 4.7 m sqrt(g/d))
against the linear spring-dashpot solution: for reduced mass m*,
t_c = pi / sqrt(k/m* - (gamma/2m*)^2) and e = exp(-gamma t_c/(2 m*)).
Grain-grain (m* = m/2, the paper's t_c of Sec. II.E): t_c = 0.031451 sqrt(d/g), e = 0.8626.
Grain against an immovable base grain (m* = m): t_c = 0.044454 sqrt(d/g), e = 0.9008."""
from __future__ import annotations

import numpy as np
import pytest

from sedtrans import decks, engine, rawio, units


def _collide(tmp_path, target, dt):
    v0 = 1.0
    decks.write_deck(tmp_path / "collision.in", "collision.in",
                     {"target_type": 1 if target == "mobile" else 2, "v0": v0, "dt": dt, "steps": int(0.25 / dt)})
    engine.run_deck("collision.in", tmp_path)
    steps, rec = rawio.read_ave_time(tmp_path / "collision.txt")
    t = steps * dt
    overlap = 1.0 - rec[:, 0]                   # diameters 1: contact while dist < 1
    inside = np.nonzero(overlap > 0)[0]
    i0, i1 = inside[0], inside[-1]
    # contact start and end by linear interpolation of the overlap through zero
    t_in = t[i0 - 1] + overlap[i0 - 1] / (overlap[i0 - 1] - overlap[i0]) * dt
    t_out = t[i1] + overlap[i1] / (overlap[i1] - overlap[i1 + 1]) * dt
    e = -rec[-1, 1] / rec[0, 1]                 # relative velocity after / before
    return t_out - t_in, e


@pytest.mark.parametrize("target,reduced_mass", [("mobile", 0.5), ("base", 1.0)])
@pytest.mark.parametrize("dt,tol", [(6.2901e-5, 2e-3), (6.2901e-4, 2e-2)])
def test_collision_gives_the_spring_dashpot_restitution_and_duration(tmp_path, target, reduced_mass, dt, tol):
    """dt = t_c/500 checks the model to 0.2%; the default dt = t_c/50 still gets both within 2%."""
    tc_expected = units.contact_time(5000.0, 4.7, reduced_mass)
    e_expected = units.restitution(5000.0, 4.7, reduced_mass)
    tc, e = _collide(tmp_path, target, dt)
    assert tc == pytest.approx(tc_expected, rel=tol)
    assert e == pytest.approx(e_expected, rel=tol)


def test_stated_values_of_the_docstring():
    assert units.contact_time(5000.0, 4.7, 0.5) == pytest.approx(0.031451, abs=1e-6)
    assert units.restitution(5000.0, 4.7, 0.5) == pytest.approx(0.8626, abs=1e-4)
    assert units.contact_time(5000.0, 4.7, 1.0) == pytest.approx(0.044454, abs=1e-6)
    assert units.restitution(5000.0, 4.7, 1.0) == pytest.approx(0.9008, abs=1e-4)
