"""Code units (paper Table I) and the dimensionless numbers of Eqs. 27-28."""
from __future__ import annotations

import math

import pytest

from sedtrans import units
from sedtrans.units import PhysicalScale


def test_grain_of_mean_diameter_has_unit_mass():
    assert math.pi / 6 * units.GRAIN_DENSITY == pytest.approx(1.0, rel=1e-15)


def test_table_I_units_for_sand():
    d, g, rho = 2e-4, 9.81, 2650.0
    sc = PhysicalScale(d=d, g=g, rho_p=rho)
    m = math.pi / 6 * rho * d**3
    assert sc.length == d
    assert sc.time == pytest.approx(math.sqrt(d / g))
    assert sc.velocity == pytest.approx(math.sqrt(g * d))
    assert sc.angular_velocity == pytest.approx(math.sqrt(g / d))
    assert sc.mass == pytest.approx(m)
    assert sc.moment_of_inertia == pytest.approx(m * d**2)
    assert sc.force == pytest.approx(m * g)
    assert sc.stiffness == pytest.approx(m * g / d)
    assert sc.damping == pytest.approx(m * math.sqrt(g / d))
    # grain density 6/pi in code units is rho_p in SI
    assert units.GRAIN_DENSITY * sc.density == pytest.approx(rho)


def test_code_unit_fluid_of_the_paper_water_case():
    # s = 2, R_e = 10, Shields 0.3
    assert units.fluid_density(2.0) == pytest.approx(3.0 / math.pi)
    assert units.viscosity(2.0, 10.0) == pytest.approx(0.1)
    assert units.shear_velocity(2.0, 0.3) == pytest.approx(math.sqrt(0.3))
    assert units.stress_unit(2.0) == pytest.approx(3.0 / math.pi)
    # Eq. 27 with these numbers: rho_f u*^2 / ((rho_p - rho_f) g d)
    rf, us = units.fluid_density(2.0), units.shear_velocity(2.0, 0.3)
    assert rf * us**2 / (units.GRAIN_DENSITY - rf) == pytest.approx(0.3)


@pytest.mark.parametrize("s,shields,re", [(2.0, 0.3, 10.0), (2000.0, 0.01, 10.0), (2.65, 0.05, 300.0)])
def test_dimensionless_numbers_round_trip_in_code_units(s, shields, re):
    assert units.shields_number(s, units.shear_velocity(s, shields)) == pytest.approx(shields, rel=1e-14)
    assert units.grain_reynolds(s, units.viscosity(s, re)) == pytest.approx(re, rel=1e-14)


@pytest.mark.parametrize("d,rho_p,rho_f,nu,ustar", [
    (2e-4, 2650.0, 1000.0, 1.0e-6, 0.02),     # fine sand in water
    (2e-4, 2650.0, 1.2, 1.5e-5, 0.3),         # dune sand in air
    (5e-4, 2650.0, 0.02, 6.0e-4, 1.0),        # sand on Mars (thin CO2)
])
def test_physical_values_round_trip(d, rho_p, rho_f, nu, ustar):
    sc = PhysicalScale(d=d, g=9.81 if rho_f > 0.1 else 3.71, rho_p=rho_p)
    dims = sc.dimensionless(rho_f=rho_f, nu=nu, ustar=ustar)
    back = sc.fluid(**dims)
    assert back["rho_f"] == pytest.approx(rho_f, rel=1e-13)
    assert back["nu"] == pytest.approx(nu, rel=1e-13)
    assert back["ustar"] == pytest.approx(ustar, rel=1e-13)


def test_bad_physical_scale_is_named():
    with pytest.raises(ValueError, match="d = -1"):
        PhysicalScale(d=-1.0)


def test_contact_of_two_grains_at_the_paper_parameters():
    """Sec. II.E: t_c = pi / sqrt(2k/m - (gamma/m)^2) for k = 5000, gamma = 4.7 (m = 1)."""
    tc = units.contact_time(5000.0, 4.7, 0.5)
    assert tc == pytest.approx(math.pi / math.sqrt(2 * 5000 - 4.7**2), rel=1e-14)
    assert tc == pytest.approx(0.0314507, rel=1e-5)
    assert units.restitution(5000.0, 4.7, 0.5) == pytest.approx(math.exp(-4.7 * tc), rel=1e-14)


def test_contact_against_an_immovable_grain():
    tc = units.contact_time(5000.0, 4.7, 1.0)
    assert tc == pytest.approx(math.pi / math.sqrt(5000 - (4.7 / 2) ** 2), rel=1e-14)
    assert units.restitution(5000.0, 4.7, 1.0) == pytest.approx(0.9008, abs=1e-4)


def test_overdamped_contact_is_refused():
    with pytest.raises(ValueError, match="overdamped"):
        units.contact_time(1.0, 10.0, 1.0)
