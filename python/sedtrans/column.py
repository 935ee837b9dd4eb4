"""The fluid column of ``fix rans/column``, called from Python.

This module loads the solver library (``build/librans_column.so``, the very solver
compiled into LIGGGHTS) through ctypes, so analysis code computes clear-fluid and
static-bed reference profiles with the same numerics as a run.  The library is
loaded on first use, not at import: a scene can be described without a build.
Without ``build/librans_column.so`` (and without ``$SEDTRANS_LIBRANS``) the first
use compiles the solver's two sources with the system C++ compiler into the user
cache (:func:`sedtrans.paths.cache_dir`), keyed by a hash of the sources and flags.
Equation numbers refer to Durán, Andreotti & Claudin, Phys. Fluids 24, 103306 (2012).
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass, field, make_dataclass
from pathlib import Path

import numpy as np

from .paths import cache_dir, repo_root, solver_library, solver_sources

__all__ = [
    "ColumnParams",
    "ColumnGrid",
    "Column",
    "ColumnError",
    "FIX_DEFAULTS",
    "check_fix_options",
    "drag_coefficient",
    "drag_coefficients",
    "drag_linearised",
    "library_path",
    "replay_failure",
    "clear_fluid_profile",
    "static_bed_profile",
    "Profile",
]

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


class ColumnError(RuntimeError):
    """The column solver refused its input or failed to converge, or its library is missing."""


class _Grid(ctypes.Structure):
    _fields_ = [(n, ctypes.c_double) for n in ("zlo", "zhi", "dz", "fine", "stretch", "dzmax")]


def library_path() -> Path:
    """Path of the solver library (:func:`sedtrans.paths.solver_library`)."""
    return solver_library()


def _solver_flags() -> list[str]:
    """The compiler flags of the solver library: the Makefile's ``SOLVER_CXXFLAGS`` (declared there once)."""
    makefile = repo_root() / "Makefile"
    m = re.search(r"^SOLVER_CXXFLAGS\s*:?=(.*)$", makefile.read_text(), re.M) if makefile.is_file() else None
    if m is None:
        raise ColumnError(f"cannot compile the column solver: no SOLVER_CXXFLAGS in {makefile}")
    return m.group(1).split()


def _compiled_library() -> Path:
    """The solver library compiled from ``fix_rans_column/`` into the user cache, once per
    version of its sources, flags and compiler (an atomic rename: concurrent first uses agree)."""
    sources = solver_sources()
    missing = [str(p) for p in sources if not p.is_file()]
    if missing:
        raise ColumnError(f"column solver library not found at {solver_library()}, and its sources are missing "
                          f"({missing[0]}): run `make` in a full checkout")
    compiler = shlex.split(os.environ.get("CXX", "")) or [shutil.which("c++") or shutil.which("g++") or ""]
    if not shutil.which(compiler[0]):
        raise ColumnError(f"column solver library not found at {solver_library()}, and no C++ compiler to build it "
                          f"(looked for $CXX, c++ and g++): run `make` at the repository root, or install a C++17 "
                          f"compiler (Debian: apt-get install g++)")
    flags = _solver_flags()
    h = hashlib.sha256(" ".join([*compiler, *flags]).encode())
    for p in sources:
        h.update(p.read_bytes())
    target = cache_dir() / "solver" / f"librans_column-{h.hexdigest()[:16]}.so"
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f"{target.name}.{os.getpid()}.tmp")
    cpp = [str(p) for p in sources if p.suffix == ".cpp"]
    print(f"sedtrans: no {solver_library()}: compiling the column solver into {target}", file=sys.stderr)
    proc = subprocess.run([*compiler, *flags, "-shared", "-o", str(tmp), *cpp], capture_output=True, text=True)
    if proc.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise ColumnError(f"compiling the column solver with {shlex.join(compiler)} failed (status "
                          f"{proc.returncode}):\n"
                          + "\n".join(proc.stderr.strip().splitlines()[-20:]))
    os.replace(tmp, target)
    return target


@functools.cache
def _load():
    """The solver library, opened once: ``$SEDTRANS_LIBRANS`` or ``build/librans_column.so``,
    else compiled into the cache (:func:`_compiled_library`)."""
    path = library_path()
    if not path.exists():
        if os.environ.get("SEDTRANS_LIBRANS"):
            raise ColumnError(f"column solver library not found at {path} (set by $SEDTRANS_LIBRANS)")
        path = _compiled_library()
    lib = ctypes.CDLL(str(path))
    P, G, H = _DOUBLE_P, ctypes.POINTER(_Grid), ctypes.c_void_p
    err = (ctypes.c_char_p, ctypes.c_int)
    S, I = ctypes.c_char_p, ctypes.c_int
    sig = {
        "rc_param_count": (I, []),
        "rc_param_name": (S, [I]),
        "rc_param_keyword": (S, [I]),
        "rc_param_doc": (S, [I]),
        "rc_param_required": (I, [I]),
        "rc_default_params": (None, [P]),
        "rc_fix_default_count": (I, []),
        "rc_fix_default_name": (S, [I]),
        "rc_fix_default_value": (ctypes.c_double, [I]),
        "rc_fix_default_doc": (S, [I]),
        "rc_check_fix_options": (I, [I, I, I, ctypes.c_double, *err]),
        "rc_create": (H, [P, G, *err]),
        "rc_create_nodes": (H, [P, ctypes.c_int, _DOUBLE_P, *err]),
        "rc_destroy": (None, [H]),
        "rc_nodes": (ctypes.c_int, [H]),
        "rc_cells": (ctypes.c_int, [H]),
        "rc_node_heights": (None, [H, _DOUBLE_P]),
        "rc_set_cells": (ctypes.c_int, [H, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, *err]),
        "rc_add_grains": (None, [H, ctypes.c_int, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P]),
        "rc_end_sample": (None, [H, ctypes.c_double]),
        "rc_end_block": (None, [H, ctypes.c_double]),
        "rc_cell_data": (None, [H, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P]),
        "rc_solve": (ctypes.c_int, [H, *err]),
        "rc_profile": (None, [H] + [_DOUBLE_P] * 7),
        "rc_velocity": (ctypes.c_double, [H, ctypes.c_double]),
        "rc_dtau_dz": (ctypes.c_double, [H, ctypes.c_double]),
        "rc_archimedes_force": (None, [H, ctypes.c_int, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P]),
        "rc_fluid_on_grain": (None, [H, ctypes.c_int, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P]),
        "rc_fluid_on_grains": (None, [H, ctypes.c_int, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P]),
        "rc_momentum_budget": (None, [H, _DOUBLE_P]),
        "rc_bed_mode": (ctypes.c_int, [H]),
        "rc_lambda_b": (ctypes.c_double, [H]),
        "rc_iterations": (ctypes.c_int, [H]),
        "rc_drag_coefficient": (ctypes.c_double, [P, ctypes.c_double, ctypes.c_double]),
        "rc_drag_coefficients": (None, [P, ctypes.c_int, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P]),
        "rc_drag_linearised": (None, [P] + [ctypes.c_double] * 5 + [_DOUBLE_P, _DOUBLE_P]),
    }
    for name, (res, args) in sig.items():
        fn = getattr(lib, name, None)  # a missing function is named by _function when used
        if fn is not None:
            fn.restype, fn.argtypes = res, args
    return lib


def _bound(sig: dict):
    """The solver library with the signatures ``sig`` (name -> (restype, argtypes)) of one of
    its C API blocks set; a ColumnError names a function the library lacks (it is older)."""
    lib = _load()
    for name, (res, args) in sig.items():
        fn = getattr(lib, name, None)
        if fn is None:
            raise ColumnError(f"the column solver library has no {name}: it is older than this package "
                              "(run `make` to rebuild it)")
        fn.restype, fn.argtypes = res, args
    return lib


def _function(name: str):
    """A function of the solver library, or a ColumnError naming it when the library is older."""
    fn = getattr(_load(), name, None)
    if fn is None:
        raise ColumnError(f"the column solver library {library_path()} has no {name}: it is older than this "
                          "package (run `make` to rebuild it)")
    return fn


@functools.cache
def _param_table():
    """(name, fix keyword, default, required, doc) of every column parameter, from the solver."""
    lib = _load()
    n = lib.rc_param_count()
    defaults = np.empty(n)
    lib.rc_default_params(_ptr(defaults))
    return tuple((lib.rc_param_name(i).decode(), lib.rc_param_keyword(i).decode(), float(defaults[i]),
                  bool(lib.rc_param_required(i)), lib.rc_param_doc(i).decode()) for i in range(n))


@functools.cache
def _fix_defaults() -> dict:
    lib = _load()
    return {lib.rc_fix_default_name(i).decode(): lib.rc_fix_default_value(i) for i in range(lib.rc_fix_default_count())}


def check_fix_options(update: int, sample: int, hold: int, window: float) -> str:
    """The fix's rules between its options ``update``, ``sample``, ``hold`` and ``window``,
    by the solver's one copy of them (``rc_check_fix_options``, which ``fix rans/column``
    applies to its keywords too): ``""`` when they hold, else the message, which names the
    keyword, its value and the rule."""
    err = ctypes.create_string_buffer(512)
    if _function("rc_check_fix_options")(int(update), int(sample), int(hold), float(window), err, 512):
        return err.value.decode()
    return ""


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_DOUBLE_P)


_MIXING = ("differential", "vandriest")


def _params_c(self) -> np.ndarray:
    """The parameters as the C API's array (in the solver's order)."""
    if self.mixing not in _MIXING:
        raise ColumnError(f"mixing must be 'differential' or 'vandriest', got {self.mixing!r}")
    table = _param_table()
    out = np.empty(len(table))
    for i, (name, *_rest) in enumerate(table):
        value = getattr(self, name)
        out[i] = float(_MIXING.index(value) if name == "mixing" else value)
    return out


@functools.cache
def _params_class():
    fields_, doc = [], []
    for name, keyword, default, required, text in _param_table():
        if name == "mixing":
            fields_.append((name, str, field(default=_MIXING[int(default)])))
        elif name == "archimedes":
            fields_.append((name, bool, field(default=bool(default))))
        elif required:
            fields_.append((name, float))
        else:
            fields_.append((name, float, field(default=default)))
        doc.append(f"{name} : {'required' if required else f'default {fields_[-1][2].default!r}'}\n"
                   f"    {text}" + (f" (fix keyword ``{keyword}``)" if keyword and keyword != name else ""))
    cls = make_dataclass("ColumnParams", fields_, frozen=True, namespace={"_c": _params_c})
    cls.__module__ = __name__
    cls.__doc__ = ("Fluid parameters of the column, in any consistent units; fields, defaults and\n"
                   "descriptions come from the solver's parameter list (rans_column_solver.h).\n\n"
                   "Parameters\n----------\n" + "\n".join(doc))
    return cls


_LAZY = {
    #: The column parameters (a frozen dataclass made from the solver's parameter list).
    "ColumnParams": _params_class,
    #: The fix's numerical defaults (``update``, ``sample``, ``stretch``, ...), from the solver
    #: (RANS_COLUMN_FIX_DEFAULTS in rans_column_solver.h, with their reasons).
    "FIX_DEFAULTS": _fix_defaults,
}


def __getattr__(name: str):
    """``ColumnParams`` and ``FIX_DEFAULTS`` come from the solver library, loaded when first asked for."""
    if name in _LAZY:
        return _LAZY[name]()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class ColumnGrid:
    """Grid of Sec. II.D.2c: spacing ``dz`` up to ``zlo + fine``, then growing by
    ``stretch`` per cell (``None``: the fix's default, :data:`FIX_DEFAULTS`) up to
    ``dzmax``, ending at ``zhi``."""

    zlo: float
    zhi: float
    dz: float
    fine: float = 0.0
    stretch: float | None = None
    dzmax: float = float("inf")

    def _c(self) -> _Grid:
        stretch = _fix_defaults()["stretch"] if self.stretch is None else self.stretch
        return _Grid(*(float(stretch if n == "stretch" else getattr(self, n)) for n, _ in _Grid._fields_))


def drag_coefficient(params: ColumnParams, diameter, slip_speed):
    """Drag coefficient c with f_drag = c (u - u^p), Eqs. 3-4.

    Parameters
    ----------
    params : ColumnParams
    diameter, slip_speed : float or array_like
        Grain diameter and slip speed |u - u^p|.

    Returns
    -------
    float or ndarray
        (π/8) ρ_f d² C_d(R_u) |u - u^p|, which tends to 3πρ_f ν d as the slip vanishes.
    """
    lib, cp = _load(), params._c()
    f = np.vectorize(lambda d, s: lib.rc_drag_coefficient(_ptr(cp), float(d), float(s)))
    out = f(diameter, slip_speed)
    return float(out) if np.ndim(out) == 0 else out


def drag_coefficients(params: ColumnParams, diameter, slip_squared) -> np.ndarray:
    """The coefficient of :func:`drag_coefficient` by the fix's batched path
    (``DragLaw::coefficients``: two grains per SSE2 instruction), from the squared slip
    speeds |u - u^p|^2; equal bit for bit to the scalar path at the square root of
    ``slip_squared``."""
    lib, cp = _load(), params._c()
    shape = np.broadcast(diameter, slip_squared).shape
    d, s2 = (np.ascontiguousarray(np.broadcast_to(a, shape), dtype=float).ravel() for a in (diameter, slip_squared))
    out = np.empty(d.size)
    lib.rc_drag_coefficients(_ptr(cp), d.size, _ptr(d), _ptr(s2), _ptr(out))
    return out.reshape(shape)


def drag_linearised(params: ColumnParams, diameter, u0, vx=0.0, vy=0.0, vz=0.0):
    """A grain's horizontal drag (Eqs. 3-4) at fluid velocity u0 and its derivative
    in u (Newton): f_x(u) ≈ f + β (u − u0).  Returns (β, f) as arrays."""
    lib, cp = _load(), params._c()
    args = np.broadcast_arrays(*(np.asarray(a, float) for a in (diameter, u0, vx, vy, vz)))
    beta, gamma = np.empty(args[0].shape), np.empty(args[0].shape)
    b, g = ctypes.c_double(), ctypes.c_double()
    for idx in np.ndindex(args[0].shape):
        lib.rc_drag_linearised(_ptr(cp), *(float(a[idx]) for a in args), ctypes.byref(b), ctypes.byref(g))
        beta[idx], gamma[idx] = b.value, g.value
    return beta, gamma


@dataclass
class Profile:
    """Fluid profile at the grid nodes, in the units of the parameters."""

    z: np.ndarray
    u: np.ndarray
    dudz: np.ndarray
    ell: np.ndarray
    tau_f: np.ndarray
    tau_p: np.ndarray
    phi: np.ndarray
    fx: np.ndarray
    bed_mode: bool = False
    lambda_b: float = 0.0
    iterations: int = 0
    extra: dict = field(default_factory=dict)


class Column:
    """One fluid column: grid, grain averages, solve (Eqs. 15-20).

    Examples
    --------
    >>> col = Column(ColumnParams(rho=1.0, nu=1.0, ustar=1.0), ColumnGrid(0.0, 1e3, 0.1, 10.0))
    >>> prof = col.solve()          # clear fluid over a smooth wall (Sec. II.D.1)
    """

    def __init__(self, params: ColumnParams, grid: ColumnGrid | None = None, *, nodes=None):
        self._lib = _load()
        self.params, self.grid = params, grid
        err = ctypes.create_string_buffer(512)
        if nodes is not None:
            z = np.ascontiguousarray(nodes, dtype=float)
            self._h = self._lib.rc_create_nodes(_ptr(params._c()), len(z), _ptr(z), err, 512)
        else:
            self._h = self._lib.rc_create(_ptr(params._c()), ctypes.byref(grid._c()), err, 512)
        if not self._h:
            raise ColumnError(err.value.decode())
        self.z = np.empty(self._lib.rc_nodes(self._h))
        self._lib.rc_node_heights(self._h, _ptr(self.z))

    @classmethod
    def from_nodes(cls, params: ColumnParams, nodes) -> "Column":
        """A column on explicit node heights (e.g. the grid of a run)."""
        return cls(params, nodes=nodes)

    def __del__(self):
        h = getattr(self, "_h", None)
        if h:
            self._lib.rc_destroy(h)
            self._h = None

    @property
    def cells(self) -> int:
        return len(self.z) - 1

    @property
    def z_mid(self) -> np.ndarray:
        """Cell centres."""
        return 0.5 * (self.z[1:] + self.z[:-1])

    def set_cells(self, phi, beta, gamma=None) -> None:
        """Set the averaged cell data: volume fraction φ (Eq. 10), drag coefficient
        density β and grain momentum term γ, so that F_x = β u - γ."""
        n = self.cells
        arrs = [np.ascontiguousarray(np.broadcast_to(np.asarray(a, float), (n,)))
                for a in (phi, beta, np.zeros(n) if gamma is None else gamma)]
        err = ctypes.create_string_buffer(512)
        if self._lib.rc_set_cells(self._h, *(_ptr(a) for a in arrs), err, 512):
            raise ColumnError(err.value.decode())

    def add_grains(self, zc, radius, beta, force) -> None:
        """Add grains to the current sample (exact slice volumes), each with its drag
        ``force`` at the current profile and its derivative ``beta`` in u
        (:func:`drag_linearised`).  The cell data are then such that, at the current
        profile, the column takes exactly the grains' forces (Eqs. 8-9, 15)."""
        arrs = [np.ascontiguousarray(a, dtype=float) for a in np.broadcast_arrays(zc, radius, beta, force)]
        self._lib.rc_add_grains(self._h, len(arrs[0]), *(_ptr(a) for a in arrs))

    def end_sample(self, area: float) -> None:
        self._lib.rc_end_sample(self._h, float(area))

    def end_block(self, weight: float = 1.0) -> None:
        self._lib.rc_end_block(self._h, float(weight))

    def cell_data(self):
        """Averaged (φ, β, γ) per cell."""
        out = [np.empty(self.cells) for _ in range(3)]
        self._lib.rc_cell_data(self._h, *(_ptr(a) for a in out))
        return tuple(out)

    def solve(self) -> Profile:
        """Solve the column and return its profile; raises ColumnError."""
        err = ctypes.create_string_buffer(512)
        if self._lib.rc_solve(self._h, err, 512):
            raise ColumnError(err.value.decode())
        return self.profile()

    def profile(self) -> Profile:
        arr = {k: np.empty(len(self.z)) for k in ("u", "dudz", "ell", "tau_f", "tau_p", "phi", "fx")}
        self._lib.rc_profile(self._h, *(_ptr(arr[k]) for k in ("u", "dudz", "ell", "tau_f", "tau_p", "phi", "fx")))
        return Profile(z=self.z.copy(), bed_mode=bool(self._lib.rc_bed_mode(self._h)),
                       lambda_b=self._lib.rc_lambda_b(self._h),
                       iterations=self._lib.rc_iterations(self._h), **arr)

    def velocity(self, z):
        """Fluid velocity at heights z (cubic Hermite interpolation, as the fix)."""
        return np.vectorize(lambda x: self._lib.rc_velocity(self._h, float(x)))(z)

    def dtau_dz(self, z):
        """∂zτ^f at heights z (Eq. 15) of the last solve: F_x/(1 − φ) of the cell."""
        return np.vectorize(lambda x: self._lib.rc_dtau_dz(self._h, float(x)))(z)

    def archimedes_force(self, zc, radius) -> np.ndarray:
        """Horizontal Archimedes force on spheres (Eqs. 5, 14): ∂zτ^f integrated over
        each sphere's volume, as the fix applies it."""
        z, r = (np.ascontiguousarray(a, dtype=float) for a in np.broadcast_arrays(zc, radius))
        out = np.empty(len(z))
        self._lib.rc_archimedes_force(self._h, len(z), _ptr(z), _ptr(r), _ptr(out))
        return out

    def fluid_on_grain(self, zc, radius, batched: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(u, Archimedes force) at each grain by the fix's own per-grain path (one inline
        function, branch-free cell lookups); equal to :meth:`velocity` and
        :meth:`archimedes_force` to round-off.  ``batched``: through the loop the fix runs
        over a block of grains (``Column::fluid_on_grains``), which must give the same bits."""
        z, r = (np.ascontiguousarray(a, dtype=float) for a in np.broadcast_arrays(zc, radius))
        u, arch = np.empty(len(z)), np.empty(len(z))
        call = self._lib.rc_fluid_on_grains if batched else self._lib.rc_fluid_on_grain
        call(self._h, len(z), _ptr(z), _ptr(r), _ptr(u), _ptr(arch))
        return u, arch

    def momentum_budget(self) -> dict:
        """What the fluid gives the grains per unit area at the current profile and
        cell data: ``drag`` = ∫F_x dz, ``archimedes`` = ∫φ ∂zτ^f dz, and ``loss`` =
        ρ_f u_*² − τ^f(zlo) (Eqs. 15-18)."""
        out = np.empty(3)
        self._lib.rc_momentum_budget(self._h, _ptr(out))
        return {"drag": float(out[0]), "archimedes": float(out[1]), "loss": float(out[2])}


def replay_failure(path) -> Column:
    """Rebuild the column of a ``rans_column_failure_STEP.txt`` file written by the
    fix when its solve failed, with its cell data set, ready for ``solve()``."""
    path = Path(path)
    with path.open() as fh:
        words = fh.readline().lstrip("#").split()
    kv = dict(zip(words[::2], words[1::2]))
    values = {}
    for name, *_rest in _param_table():  # the fix writes the solver's list, by name
        if name not in kv:
            raise ColumnError(f"{path}: the header lacks parameter {name}")
        values[name] = float(kv[name])
    values["mixing"] = _MIXING[int(values["mixing"])]
    values["archimedes"] = values["archimedes"] != 0
    params = _params_class()(**values)
    data = np.loadtxt(path, skiprows=2)
    nodes = np.append(data[:, 0], data[-1, 1])
    col = Column.from_nodes(params, nodes)
    col.set_cells(data[:, 2], data[:, 3], data[:, 4])
    return col


def clear_fluid_profile(params: ColumnParams, grid: ColumnGrid) -> Profile:
    """Grain-free column over a smooth no-slip wall at ``grid.zlo`` (Sec. II.D.1)."""
    return Column(params, grid).solve()


def static_bed_profile(column: Column, z, radius, area: float, *, max_iterations: int = 100,
                       rtol: float = 1e-10) -> Profile:
    """Fluid over grains at rest, with the drag law of Eqs. 3-4 made self-consistent.

    Each grain's drag depends nonlinearly on its slip speed |u(z_p)|, so the column
    is solved with the drag linearised around the last profile, the linearisation
    renewed, and so on until the velocity settles (what ``fix rans/column`` does
    over successive updates when the grains do not move: a Newton iteration).  Grains centred below ``zlo`` add volume but no drag,
    as in the fix.

    Parameters
    ----------
    column : Column
        An empty column (its cell data are replaced).
    z, radius : array_like
        Grain centres and radii.
    area : float
        Horizontal area of the domain.

    Returns
    -------
    Profile
        With ``extra["drag_iterations"]``.
    """
    z = np.asarray(z, float)
    r = np.asarray(radius, float)
    inside = z > column.z[0]
    u = np.zeros_like(z)
    prev = None
    for it in range(1, max_iterations + 1):
        beta, force = drag_linearised(column.params, 2 * r, u)
        column.add_grains(z, r, np.where(inside, beta, 0.0), np.where(inside, force, 0.0))
        column.end_sample(area)
        column.end_block(1.0)
        prof = column.solve()
        u = np.where(inside, column.velocity(z), 0.0)
        if prev is not None and np.max(np.abs(prof.u - prev)) <= rtol * max(np.max(np.abs(prof.u)), 1e-300):
            prof.extra["drag_iterations"] = it
            return prof
        prev = prof.u
    raise ColumnError(f"static bed: drag coefficients did not settle in {max_iterations} iterations")
