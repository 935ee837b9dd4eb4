"""The fluid column with its inertia: one implicit time step of Eq. 7, called from Python.

The steady column (:class:`sedtrans.column.Column`, Eqs. 15-20) neglects the fluid's
inertia; :class:`UnsteadyColumn` keeps it, through the same solver library
(``Column::solve_step``, ``fix_rans_column/rans_column_unsteady.h``):

    ∂z τ^f = w [F_x + ρ_f (1 − φ) ∂t u],   w = 1/(1 − φ) (archimedes on) or 1 (off),

the x component of Eq. 7 (divided by 1 − φ with the Archimedes force on), backward Euler in
time on the steady solver's finite volumes, with the mixing length of Eq. 20 at the new
profile.  Per step, exactly: d/dt ∫ρ_f(1 − φ)u dz = ρ_f u_*² − τ^f(zlo) − Σf_p/A.  Equation
numbers refer to Durán, Andreotti & Claudin, Phys. Fluids 24, 103306 (2012).
"""
from __future__ import annotations

import ctypes
import functools

import numpy as np

from .column import Column, ColumnError, Profile, _bound, _ptr

__all__ = ["UnsteadyColumn", "laminar_startup"]

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


@functools.cache
def _lib():
    """The solver library with the signatures of its unsteady block (rans_column_capi.h)."""
    H, D, err = ctypes.c_void_p, ctypes.c_double, (ctypes.c_char_p, ctypes.c_int)
    sig = {
        "rc_solve_step": (ctypes.c_int, [H, D, *err]),
        "rc_step_dt": (D, [H]),
        "rc_fluid_momentum": (D, [H]),
        "rc_fluid_inertia": (D, [H]),
        "rc_state_size": (ctypes.c_int, [H]),
        "rc_pack_state": (None, [H, _DOUBLE_P]),
        "rc_unpack_state": (ctypes.c_int, [H, ctypes.c_int, _DOUBLE_P, *err]),
    }
    return _bound(sig)


class UnsteadyColumn(Column):
    """A fluid column advanced in time with the fluid's inertia (Eq. 7).

    Everything of :class:`~sedtrans.column.Column` (cell data, profile, per-grain forces,
    :meth:`solve` for the steady profile), plus :meth:`step`.  ``time`` counts the time
    stepped since creation, in the units of the parameters (infinite after a step of
    ``dt = inf``, the steady solve; :meth:`solve` leaves it).

    Examples
    --------
    >>> from sedtrans.column import ColumnGrid, ColumnParams
    >>> col = UnsteadyColumn(ColumnParams(rho=1.0, nu=1.0, ustar=1.0), ColumnGrid(0.0, 100.0, 0.1, 2.0, 1.05))
    >>> prof = col.step(5.0)        # the first 5 nu/u_*^2 of a spin-up from rest
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._ulib = _lib()
        self.time = 0.0

    def step(self, dt: float) -> Profile:
        """One backward-Euler step of ``dt`` from the current profile with the current cell
        data; ``dt = inf`` is the steady solve.  Raises ColumnError (naming ``dt`` when it is
        not > 0)."""
        err = ctypes.create_string_buffer(512)
        if self._ulib.rc_solve_step(self._h, float(dt), err, 512):
            raise ColumnError(err.value.decode())
        self.time += float(dt)
        return self.profile()

    def advance(self, duration: float, steps: int) -> Profile:
        """``steps`` equal steps over ``duration`` with the cell data held."""
        if not (steps >= 1):
            raise ColumnError(f"steps = {steps} is out of range: must be >= 1")
        for _ in range(int(steps)):
            prof = self.step(duration / steps)
        return prof

    @property
    def step_dt(self) -> float:
        """The time step of the last solve (0 after a steady :meth:`solve`)."""
        return self._ulib.rc_step_dt(self._h)

    def fluid_momentum(self) -> float:
        """∫ρ_f(1 − φ)u dz per unit area at the current profile and cell data (u linear
        in each cell)."""
        return self._ulib.rc_fluid_momentum(self._h)

    def momentum_budget(self) -> dict:
        """:meth:`Column.momentum_budget` and ``inertia``, the fluid's momentum gain rate
        over the last step (0 after :meth:`solve`): ``loss = drag + archimedes + inertia``,
        and ``archimedes`` includes the share of the fluid's acceleration (ρ_f φ ∂t u)."""
        out = super().momentum_budget()
        out["inertia"] = self._ulib.rc_fluid_inertia(self._h)
        return out

    def state(self) -> np.ndarray:
        """The solver's restart state (profile, cell data, the last step's inertia)."""
        out = np.empty(self._ulib.rc_state_size(self._h))
        self._ulib.rc_pack_state(self._h, _ptr(out))
        return out

    def set_state(self, state) -> None:
        """Continue from a :meth:`state` taken on the same grid."""
        s = np.ascontiguousarray(state, dtype=float)
        err = ctypes.create_string_buffer(512)
        if self._ulib.rc_unpack_state(self._h, len(s), _ptr(s), err, 512):
            raise ColumnError(err.value.decode())


def laminar_startup(z, t, height: float, nu: float, shear_rate: float, dt: float | None = None,
                    modes: int = 2000) -> np.ndarray:
    """Start-up from rest of a laminar layer under a suddenly applied shear stress.

    The analytic solution the unsteady column is checked against: u_t = ν u_zz on
    0 < z < H, u(0, t) = 0 (no slip), ν u_z(H, t) = ν a (the stress ρ_f ν a at the top, the
    column's ρ_f u_*² with a = u_*²/ν), u(z, 0) = 0.  By separation of variables,

        u = a z − (2a/H) Σ_n (−1)^n sin(λ_n z) E_n(t)/λ_n²,  λ_n = (n + ½)π/H,

    with E_n = exp(−ν λ_n² t).  With ``dt``, the same problem exact in space and advanced
    by backward Euler in steps of dt: E_n = (1 + ν λ_n² dt)^(−t/dt), so that the column's
    error splits into its time-stepping part (this series against the exact one) and its
    spatial part (the column against this series).

    Parameters
    ----------
    z : array_like
        Heights above the wall.
    t : float
        Time since the stress was applied (> 0; with ``dt``, a whole number of steps).
    height, nu, shear_rate : float
        H, ν and the steady shear rate a.
    dt : float, optional
        Backward-Euler time step.
    modes : int
        Terms of the series; the truncation error is below (2a/H) Σ_{n >= modes} 1/λ_n²
        ~ 2aH/(π² modes), and E_n makes it far smaller once ν λ_modes² t >> 1.

    Returns
    -------
    ndarray
        u(z, t).
    """
    z = np.asarray(z, float)
    n = np.arange(modes)
    lam = (n + 0.5) * np.pi / height
    decay = np.exp(-nu * lam**2 * t) if dt is None else (1.0 + nu * lam**2 * dt) ** (-round(t / dt))
    terms = ((-1.0) ** n * decay / lam**2)[:, None] * np.sin(lam[:, None] * z.ravel()[None, :])
    return (shear_rate * z.ravel() - 2.0 * shear_rate / height * terms.sum(axis=0)).reshape(z.shape)
