"""Suspended load: the Rouse profile of the concentration of settling grains.

Pure functions, arrays in and numbers out.  Rouse (1937): in steady, horizontally uniform
turbulence the settling flux balances the turbulent diffusion, w_s c + K ∂z c = 0, and with
the eddy diffusivity of a channel of depth H, K = κ u_* z (1 − z/H)/Sc (log law and a
stress falling linearly to 0 at the free surface),

    c(z)/c(a) = [((H − z)/z) (a/(H − a))]^P,   P = Sc w_s/(κ u_*),

the Rouse number P.  As H → ∞ (the constant-stress layer of ``fix rans/column``, whose
stress is ρ_f u_*² up to its top, Eq. 16) K = κ u_* z/Sc and c(z)/c(a) = (a/z)^P.  Heights
are measured from the origin of the log law.  The settling velocity w_s of a grain in
still fluid is :func:`sedtrans.analysis.terminal_velocity` (Eqs. 3-4).
"""
from __future__ import annotations

import math

import numpy as np

from .analysis import Fit, failed_fit, weighted_line

__all__ = ["PHI_MAX", "STRESS_FRACTION", "rouse_exponent", "rouse_profile", "fit_rouse", "rouse_range"]

#: Rouse's dilute limit: hindered settling (Richardson & Zaki 1954, w = w_s (1 − φ)^n with
#: n ≈ 4.5 at small grain Reynolds numbers) slows the grains by 4.5% at φ = 0.01.
PHI_MAX = 0.01
#: The fluid carries the stress: with the grains' share below 5%, the turbulence's friction
#: velocity u_t = √(τ^f/ρ_f) is u_* to 2.5%, and so is P.
STRESS_FRACTION = 0.05


def rouse_exponent(settling_velocity, ustar, kappa: float = 0.4, schmidt: float = 1.0):
    """The Rouse number P = Sc w_s/(κ u_*) (Sc the turbulent Schmidt number, K = ν_t/Sc)."""
    if not (np.all(np.asarray(ustar) > 0) and kappa > 0 and schmidt > 0):
        raise ValueError(f"rouse_exponent needs u_* > 0, kappa > 0 and schmidt > 0, got u_* = {ustar}, "
                         f"kappa = {kappa}, schmidt = {schmidt}")
    return schmidt * np.asarray(settling_velocity, float) / (kappa * np.asarray(ustar, float))


def _rouse_argument(z, reference_height: float, depth: float):
    """((H − z)/z) (a/(H − a)), or a/z for H = ∞, after checking 0 < z, a < H."""
    z = np.asarray(z, float)
    if not (depth > 0):
        raise ValueError(f"depth = {depth} is out of range: must be > 0 (inf: no free surface)")
    for name, v in (("z", z), ("reference_height", np.asarray(reference_height, float))):
        bad = ~((v > 0) & (v < depth))
        if np.any(bad):
            raise ValueError(f"{name} = {np.atleast_1d(v)[np.atleast_1d(bad)][0]} is out of range: the Rouse "
                             f"profile holds for 0 < z < depth = {depth}")
    a = float(reference_height)
    if math.isinf(depth):
        return a / z
    return (depth - z) / z * (a / (depth - a))


def rouse_profile(z, reference_height: float, reference_concentration: float, exponent: float,
                  depth: float = math.inf):
    """c(z) = c_a [((H − z)/z) (a/(H − a))]^P (Rouse 1937), c_a at the reference height a;
    ``depth`` = ∞: c_a (a/z)^P.

    Parameters
    ----------
    z : array_like
        Heights above the log law's origin, 0 < z < depth.
    reference_height, reference_concentration : float
        a and c(a).
    exponent : float
        The Rouse number P (:func:`rouse_exponent`).
    depth : float
        H, the flow depth (the free surface); ∞ for a constant-stress layer.

    Examples
    --------
    >>> rouse_profile([1.0, 2.0, 4.0], 1.0, 0.01, 1.0)
    array([0.01  , 0.005 , 0.0025])
    """
    return reference_concentration * _rouse_argument(z, reference_height, depth) ** exponent


def fit_rouse(z, concentration, depth: float = math.inf, reference_height: float | None = None,
              counts=None) -> Fit:
    """The Rouse number and reference concentration of a measured profile.

    Parameters
    ----------
    z, concentration : array_like
        Bin heights (from the log law's origin) and concentrations; bins with c <= 0 are
        left out (the fit is in log c).  Select the bins where Rouse's assumptions hold
        first (:func:`rouse_range`).
    depth : float
        H of the Rouse profile (∞: the power law of a constant-stress layer).
    reference_height : float, optional
        a; the lowest height fitted by default.
    counts : array_like, optional
        Grains counted in each bin: Poisson errors σ(ln c) = 1/√N weight the fit.  Without
        them the fit is unweighted and its errors come from the scatter.  A histogram's
        concentration is a bin mean, not the value at the bin's centre: with 20 log-spaced
        bins over a factor 40 in z the difference biases P by 0.09% in a channel (none for
        the power law of H = ∞).

    Returns
    -------
    Fit
        ``exponent`` P and ``reference_concentration`` c(a), with standard errors
        (:func:`sedtrans.analysis.weighted_line`: errors scaled by √χ²_red when it
        exceeds 1); ``extra["reference_height"]``.

    Notes
    -----
    ln c = ln c_a + P ln[((H − z)/z)(a/(H − a))]: a straight line in that argument, whose
    intercept is ln c_a at z = a.
    """
    form = "c = c_a [((H - z)/z) (a/(H - a))]^P (Rouse 1937)"
    names = ("exponent", "reference_concentration")
    z, c = np.asarray(z, float), np.asarray(concentration, float)
    n = None if counts is None else np.asarray(counts, float)
    keep = np.isfinite(z) & np.isfinite(c) & (c > 0) & (True if n is None else n > 0)
    z, c = z[keep], c[keep]
    if len(z) < 2 or np.ptp(z) == 0:
        return failed_fit(form, names, len(z), f"{len(z)} bin(s) with c > 0 at distinct z: a Rouse fit needs 2")
    a = float(z.min()) if reference_height is None else float(reference_height)
    x = np.log(_rouse_argument(z, a, depth))
    err = None if n is None else 1.0 / np.sqrt(n[keep])
    coef, cov, chi2 = weighted_line(x, np.log(c), err)
    ca = math.exp(coef[0])
    return Fit(form, {"exponent": float(coef[1]), "reference_concentration": ca},
               {"exponent": math.sqrt(cov[1, 1]), "reference_concentration": ca * math.sqrt(cov[0, 0])},
               len(z), chi2, extra={"reference_height": a})


def rouse_range(phi, tau_fluid, shear_stress: float, phi_max: float = PHI_MAX,
                stress_fraction: float = STRESS_FRACTION):
    """Where a profile meets Rouse's assumptions on the grains and the fluid stress.

    Parameters
    ----------
    phi : array_like
        Volume fraction of grains per bin.
    tau_fluid : array_like
        The fluid's shear stress τ^f per bin (the column's profile).
    shear_stress : float
        ρ_f u_*², the stress the fluid carries where it carries all of it.
    phi_max, stress_fraction : float
        The dilute limit (:data:`PHI_MAX`) and the grains' largest share of the stress
        (:data:`STRESS_FRACTION`).

    Returns
    -------
    ndarray of bool
        phi <= phi_max and tau_fluid >= (1 − stress_fraction) ρ_f u_*²: dilute, above the
        layer where the grains carry the stress (the bed and the saltation or bed-load layer),
        so that the turbulence is the clear fluid's, K = κ u_* z/Sc.

    Notes
    -----
    Rouse's other assumptions are for the caller: a steady state (time averages), a settling
    velocity independent of height (one grain size) and grains that follow the eddies
    (a Stokes number w_s/g over T_L well below 1).
    """
    phi, tau = np.asarray(phi, float), np.asarray(tau_fluid, float)
    if not (shear_stress > 0 and phi_max > 0 and 0 <= stress_fraction < 1):
        raise ValueError(f"rouse_range needs shear_stress > 0, phi_max > 0 and 0 <= stress_fraction < 1, got "
                         f"{shear_stress}, {phi_max}, {stress_fraction}")
    return (phi <= phi_max) & (tau >= (1.0 - stress_fraction) * shear_stress)
