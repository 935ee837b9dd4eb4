"""Turbulent velocity fluctuations seen by the grains, from the column's mixing length.

The model of ``fix_rans_column/rans_column_fluct.h``, called from Python through the solver
library: an Ornstein-Uhlenbeck (Langevin) model for the fluid velocity a grain sees, with
its amplitude and Lagrangian time from the mixing-length closure (Eqs. 19-20 of Durán,
Andreotti & Claudin, Phys. Fluids 24, 103306 (2012)):

    u_t = l ∂z u  (−⟨u′w′⟩ = u_t |u_t|, Eq. 19),   σ_x, σ_y, σ_z = C_x, C_y, C_z |u_t|,
    1/T_L = Sc C_z² |∂z u|   so that   K = σ_z² T_L = ν_t/Sc,  ν_t = l² |∂z u|,

and a normalised state η per grain (stationary N(0, 1)) with the well-mixed drift ∂zσ_z in
the wall-normal component (Thomson 1987; Wilson, Legg & Thomson 1983).  The draws are
Philox4x64-10 blocks, a pure function of (seed, grain tag, index), so that a grain's
fluctuations do not depend on the MPI rank, the order of the grains or a restart.  The
fix applies the model with ``fluctuations on SEED`` (``Scene.fluctuations``), advancing each
grain's state once per evaluation of its force with the step as the draws' index.
"""
from __future__ import annotations

import ctypes
import functools
from dataclasses import field, make_dataclass

import numpy as np

from .column import Column, ColumnError, _bind_block, _ptr

__all__ = ["FluctParams", "FluctProfile", "philox4x64", "normal_quantile", "normals", "initial_state", "tracer_walk",
           "taylor_dispersion", "ou_dispersion"]

_D = ctypes.POINTER(ctypes.c_double)
_U = ctypes.POINTER(ctypes.c_ulonglong)
_STREAMS = ("update", "initial")


@functools.cache
def _lib():
    """The solver library with the signatures of its fluctuation block (rans_column_capi.h)."""
    H, I, S, U64 = ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_ulonglong
    err = (ctypes.c_char_p, ctypes.c_int)
    sig = {
        "rc_fluct_param_count": (I, []),
        "rc_fluct_param_name": (S, [I]),
        "rc_fluct_param_doc": (S, [I]),
        "rc_fluct_default_params": (None, [_D]),
        "rc_philox4x64": (None, [_U, _U, _U]),
        "rc_normal_quantile": (None, [I, _U, _D]),
        "rc_fluct_normals": (None, [U64, I, _U, _U, I, _D]),
        "rc_fluct_create": (H, [_D, H, *err]),
        "rc_fluct_create_nodes": (H, [_D, I, _D, _D, _D, *err]),
        "rc_fluct_destroy": (None, [H]),
        "rc_fluct_nodes": (I, [H]),
        "rc_fluct_node_data": (None, [H, _D, _D]),
        "rc_fluct_local": (None, [H, I, _D, _D, _D, _D, _D]),
        "rc_fluct_advance": (I, [H, I, _D, ctypes.c_double, U64, _U, _U, _D, _D, _D, *err]),
        "rc_fluct_initial": (None, [U64, I, _U, _U, _D]),
    }
    return _bind_block(sig)


@functools.cache
def _param_table():
    """(name, default, doc) of every constant of the model, from the solver."""
    lib = _lib()
    n = lib.rc_fluct_param_count()
    defaults = np.empty(n)
    lib.rc_fluct_default_params(_ptr(defaults))
    return tuple((lib.rc_fluct_param_name(i).decode(), float(defaults[i]), lib.rc_fluct_param_doc(i).decode())
                 for i in range(n))


def _fluct_params_c(self) -> np.ndarray:
    return np.array([float(getattr(self, name)) for name, _, _ in _param_table()])


@functools.cache
def _params_class():
    table = _param_table()
    cls = make_dataclass("FluctParams", [(n, float, field(default=v)) for n, v, _ in table], frozen=True,
                         namespace={"_c": _fluct_params_c})
    cls.__module__ = __name__
    cls.__doc__ = ("Constants of the fluctuation model; fields, defaults and descriptions come from the\n"
                   "solver's list (RANS_COLUMN_FLUCT_PARAMS in rans_column_fluct.h).\n\n"
                   "Parameters\n----------\n" + "\n".join(f"{n} : default {v!r}\n    {doc}" for n, v, doc in table))
    return cls


def __getattr__(name: str):
    """``FluctParams`` comes from the solver library, loaded when first asked for."""
    if name == "FluctParams":
        return _params_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _u64(a, n=None) -> np.ndarray:
    """``a`` as contiguous uint64 words, flat, or broadcast to n (ValueError if it cannot be)."""
    out = np.asarray(a, dtype=np.uint64)
    return np.ascontiguousarray(out.ravel() if n is None else np.broadcast_to(out.ravel(), (n,)))


def _seed(seed) -> int:
    if not (isinstance(seed, (int, np.integer)) and 0 <= seed < 2**64):
        raise ValueError(f"seed = {seed!r} is out of range: must be an integer in [0, 2^64)")
    return int(seed)


def _uptr(a: np.ndarray):
    return a.ctypes.data_as(_U)


def philox4x64(key, counter) -> np.ndarray:
    """The Philox4x64-10 block of ``counter`` (4 words) under ``key`` (2 words), as uint64."""
    k, c, out = _u64(key), _u64(counter), np.empty(4, np.uint64)
    if k.size != 2 or c.size != 4:
        raise ValueError(f"philox4x64 takes a key of 2 words and a counter of 4, got {k.size} and {c.size}")
    _lib().rc_philox4x64(_uptr(k), _uptr(c), _uptr(out))
    return out


def normal_quantile(words) -> np.ndarray:
    """The standard normal quantile of the uniform (k + ½) 2^−52, k the top 52 bits of each
    uint64 word (AS 241, as the draws use it)."""
    w = _u64(words)
    out = np.empty(w.size)
    _lib().rc_normal_quantile(w.size, _uptr(w), _ptr(out))
    return out.reshape(np.shape(words))


def _tags_indices(tag, index):
    shape = np.broadcast(np.asarray(tag), np.asarray(index)).shape
    t, i = (np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=np.uint64), shape)).ravel()
            for a in (tag, index))
    return shape, t, i


def normals(seed: int, tag, index, stream: str = "update") -> np.ndarray:
    """Four standard normals per (tag, index) of a stream (``"update"`` or ``"initial"``),
    shape ``broadcast(tag, index).shape + (4,)``: a pure function of its arguments."""
    if stream not in _STREAMS:
        raise ValueError(f"stream = {stream!r} is not one of {_STREAMS}")
    shape, t, i = _tags_indices(tag, index)
    out = np.empty((t.size, 4))
    _lib().rc_fluct_normals(_seed(seed), t.size, _uptr(t), _uptr(i), _STREAMS.index(stream), _ptr(out))
    return out.reshape(shape + (4,))


def initial_state(seed: int, tag, index) -> np.ndarray:
    """A grain's first normalised state η (three standard normals of the initial stream)."""
    shape, t, i = _tags_indices(tag, index)
    out = np.empty((t.size, 3))
    _lib().rc_fluct_initial(_seed(seed), t.size, _uptr(t), _uptr(i), _ptr(out))
    return out.reshape(shape + (3,))


class FluctProfile:
    """The model's coefficients over a column: from a solved :class:`~sedtrans.column.Column`
    (:meth:`from_column`) or from node arrays (:meth:`from_nodes`).

    Examples
    --------
    >>> from sedtrans.column import Column, ColumnGrid, ColumnParams
    >>> col = Column(ColumnParams(rho=1.0, nu=1.0, ustar=1.0), ColumnGrid(0.0, 1e3, 0.1, 10.0))
    >>> _ = col.solve()
    >>> fp = FluctProfile.from_column(col)
    >>> fp.diffusivity(500.0)   # ≈ ν_t = κ u_* z in the log layer
    """

    def __init__(self, handle, params: FluctParams):
        self._lib, self._h, self.params = _lib(), handle, params
        n = self._lib.rc_fluct_nodes(handle)
        self.ut, self.rate = np.empty(n), np.empty(n)
        self._lib.rc_fluct_node_data(handle, _ptr(self.ut), _ptr(self.rate))

    @classmethod
    def from_column(cls, column: Column, params: FluctParams | None = None) -> "FluctProfile":
        """From the column's l and ∂z u at its nodes (its last solve)."""
        params = _params_class()() if params is None else params
        err = ctypes.create_string_buffer(512)
        h = _lib().rc_fluct_create(_ptr(params._c()), column._h, err, 512)
        if not h:
            raise ColumnError(err.value.decode())
        out = cls(h, params)
        out.z = column.z.copy()
        return out

    @classmethod
    def from_nodes(cls, z, ut, dudz, params: FluctParams | None = None) -> "FluctProfile":
        """From node heights and, per node, u_t = l ∂z u and ∂z u."""
        params = _params_class()() if params is None else params
        arrs = [np.ascontiguousarray(np.ravel(a), dtype=float) for a in (z, ut, dudz)]
        if not len(arrs[0]) == len(arrs[1]) == len(arrs[2]):
            raise ColumnError(f"fluctuation profile: u_t and du/dz need one value per node ({len(arrs[0])}), "
                              f"got {len(arrs[1])} and {len(arrs[2])}")
        err = ctypes.create_string_buffer(512)
        h = _lib().rc_fluct_create_nodes(_ptr(params._c()), len(arrs[0]), *(_ptr(a) for a in arrs), err, 512)
        if not h:
            raise ColumnError(err.value.decode())
        out = cls(h, params)
        out.z = arrs[0].copy()
        return out

    def __del__(self):
        h = getattr(self, "_h", None)
        if h:
            self._lib.rc_fluct_destroy(h)
            self._h = None

    def local(self, z) -> dict:
        """The coefficients at heights z: ``sigma`` (σ_x, σ_y, σ_z) along a last axis,
        ``corr`` (of u′ with w′), ``dsigma_dz`` (∂zσ_z, the drift of η_z), ``rate`` (1/T_L)."""
        zz = np.asarray(z, dtype=float)
        flat = np.ascontiguousarray(zz.ravel())
        sigma, corr, ds, rate = np.empty((flat.size, 3)), *(np.empty(flat.size) for _ in range(3))
        self._lib.rc_fluct_local(self._h, flat.size, _ptr(flat), _ptr(sigma), _ptr(corr), _ptr(ds), _ptr(rate))
        return {"sigma": sigma.reshape(zz.shape + (3,)), "corr": corr.reshape(zz.shape),
                "dsigma_dz": ds.reshape(zz.shape), "rate": rate.reshape(zz.shape)}

    def lifetime(self, z) -> np.ndarray:
        """T_L at heights z (infinite where ∂z u = 0)."""
        with np.errstate(divide="ignore"):
            return 1.0 / self.local(z)["rate"]

    def diffusivity(self, z) -> np.ndarray:
        """The model's tracer diffusivity K = σ_z² T_L (= ν_t/Sc) at heights z."""
        q = self.local(z)
        sz = q["sigma"][..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(sz > 0, sz**2 / q["rate"], 0.0)

    def advance(self, z, dt: float, seed: int, tag, index, eta):
        """One update of the grains' states over ``dt`` at heights z with the draws of
        (seed, tag, index) (``FluctProfile::advance``, what the fix calls per grain, index = the step).

        Returns
        -------
        (eta_out, v) : ndarray, ndarray
            The new states and the fluctuations (u′, v′, w′) at them, shape (n, 3).
        """
        zz = np.ascontiguousarray(z, dtype=float).ravel()
        n = zz.size
        t, i = (_u64(a, n) for a in (tag, index))
        e = np.ascontiguousarray(np.broadcast_to(np.asarray(eta, float), (n, 3)))
        eta_out, v = np.empty((n, 3)), np.empty((n, 3))
        err = ctypes.create_string_buffer(512)
        if self._lib.rc_fluct_advance(self._h, n, _ptr(zz), float(dt), _seed(seed), _uptr(t), _uptr(i), _ptr(e),
                                      _ptr(eta_out), _ptr(v), err, 512):
            raise ColumnError(err.value.decode())
        return eta_out, v


def tracer_walk(profile: FluctProfile, z, dt: float, steps: int, seed: int, *, eta=None, first_index: int = 1,
                settling_velocity: float = 0.0, walls=None):
    """Tracers of negligible inertia carried by the model's vertical fluctuation.

    Each of ``steps`` updates advances every tracer's state over ``dt`` at its height
    (:meth:`FluctProfile.advance`, draw index ``first_index``, ``first_index + 1``, ...;
    tag = the tracer's position in ``z``), then moves it by (w′ − w_s) dt.  With ``walls``
    (z_a, z_b) a tracer that crosses one is reflected, its height mirrored and η_z reversed
    (perfect reflection, consistent with the well-mixed condition for a Gaussian velocity).

    Parameters
    ----------
    profile : FluctProfile
    z : array_like
        Starting heights.
    dt, steps, seed :
        Update interval, number of updates, the draws' seed.
    eta : array_like (n, 3), optional
        Starting states; by default each tracer's first state (:func:`initial_state`, index 0).
    settling_velocity : float
        w_s, downwards (0: fluid tracers).
    walls : (float, float), optional

    Returns
    -------
    (z, eta) : ndarray, ndarray
        Heights and states after the last update (pass them back, with ``first_index``
        advanced by ``steps``, to continue the same walk).
    """
    z = np.array(z, dtype=float).ravel()
    tags = np.arange(z.size, dtype=np.uint64)
    eta = initial_state(seed, tags, 0) if eta is None else np.array(eta, dtype=float)
    for n in range(first_index, first_index + int(steps)):
        eta, v = profile.advance(z, dt, seed, tags, n, eta)
        z += (v[:, 2] - settling_velocity) * dt
        if walls is not None:
            for wall, out in ((walls[0], z < walls[0]), (walls[1], z > walls[1])):
                z[out] = 2.0 * wall - z[out]
                eta[out, 2] *= -1.0
    return z, eta


def taylor_dispersion(t, sigma, lifetime):
    """Variance of a tracer's displacement under stationary homogeneous Ornstein-Uhlenbeck
    velocities (Taylor 1921): 2 σ² T_L [t − T_L (1 − e^{−t/T_L})], → 2 K t with K = σ² T_L."""
    t = np.asarray(t, float)
    return 2.0 * sigma**2 * lifetime * (t + lifetime * np.expm1(-t / lifetime))


def ou_dispersion(steps, dt: float, sigma: float, lifetime: float):
    """The same for the discrete model: Var(Σ_{n=1..N} w_n dt) for N = ``steps`` updates of a
    stationary exact Ornstein-Uhlenbeck velocity (autocorrelation a^k, a = e^{−dt/T_L}):
    σ² dt² [N + 2 Σ_{k=1}^{N−1} (N − k) a^k] = σ² dt² [N (1 + a)/(1 − a) − 2a (1 − a^N)/(1 − a)²]."""
    n = np.asarray(steps, float)
    a = np.exp(-dt / lifetime)
    return sigma**2 * dt**2 * (n * (1 + a) / (1 - a) - 2 * a * (1 - a**n) / (1 - a) ** 2)
