"""Unsteady forcing: the driving Shields number as a function of time, from the scene to the fix.

The paper drives every run with a constant shear velocity u_* (τ^f(zhi) = ρ_f u_*², Eq. 16).
A scene's ``forcing`` (a string, ``""`` by default: steady at the scene's ``shields``) gives
instead Θ(t), in code units (t in √(d/g) from the start of the transport run, Θ of Eq. 27):

``step T THETA``
    Θ = ``shields`` until T, then THETA (a sudden change of u_*: Sec. V's premise).
``ramp T0 T1 THETA``
    Θ = ``shields`` until T0, linear in t up to THETA at T1, then THETA.
``periodic PERIOD AMPLITUDE [PHASE]``
    Θ = ``shields`` (1 + AMPLITUDE sin(2π t/PERIOD + PHASE)), 0 ≤ AMPLITUDE ≤ 1 (a gust, a tide).
``table t1 THETA1 t2 THETA2 ...``
    Θ linear in t between the points (t non-decreasing; two points at one time are a jump),
    THETA1 before t1, the last value after the last point.

The fix applies it (its keyword ``schedule``, fix_rans_column/README.md) at every fluid
solve on its own clock, which its restart file keeps, so a run continues mid-schedule.
Θ is linear in u_*², so the fix interpolates u_*² and a ramp or table in Θ is exact; one
implementation of u_*(t) serves the fix and Python (:func:`shields_at`, through the solver
library's ``rc_forcing_ustar``).
"""
from __future__ import annotations

import ctypes
import functools
import math

import numpy as np

from . import units
from .column import ColumnError, _bind_block

__all__ = ["KINDS", "ForcingError", "parse", "is_steady", "fix_keywords", "shields_at", "ustar_at", "set_ustar",
           "from_si", "largest_shields"]

#: The forms of a forcing string and their arguments (after the kind).
KINDS = {"step": "T THETA", "ramp": "T0 T1 THETA", "periodic": "PERIOD AMPLITUDE [PHASE]",
         "table": "t1 THETA1 t2 THETA2 ..."}


class ForcingError(ValueError):
    """A forcing string that cannot be applied; the message names the offending value."""


_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


@functools.cache
def _lib():
    """The solver library with the signatures of its forcing block (rans_column_capi.h)."""
    H, D, err = ctypes.c_void_p, ctypes.c_double, (ctypes.c_char_p, ctypes.c_int)
    sig = {"rc_set_ustar": (ctypes.c_int, [H, D, *err]),
           "rc_forcing_ustar": (ctypes.c_int, [ctypes.c_int, ctypes.c_int, _DOUBLE_P, D, ctypes.c_int, _DOUBLE_P,
                                               _DOUBLE_P, *err])}
    return _bind_block(sig)


def is_steady(spec: str) -> bool:
    """Whether a forcing string is the steady default (empty or ``steady``)."""
    return str(spec).strip() in ("", "steady")


def _words(spec: str, name: str, forms: dict) -> tuple[str, list[float]]:
    """The kind and the numbers of a forcing string; ``name`` and ``forms[kind]`` (what the
    arguments are) go into the error naming the offending word."""
    words = str(spec).split()
    kind, args = words[0], words[1:]
    if kind not in KINDS:
        raise ForcingError(f"{name} kind {kind!r} is not one of {', '.join(KINDS)} (or steady)")
    try:
        values = [float(a) for a in args]
    except ValueError:
        raise ForcingError(f"{name} {spec!r}: every argument of {kind} ({forms[kind]}) must be a number") from None
    bad = next((a for a, v in zip(args, values) if not math.isfinite(v)), None)
    if bad is not None:
        raise ForcingError(f"{name} {spec!r}: {bad} is not a finite number")
    return kind, values


def parse(spec: str, shields: float) -> tuple[str, list[float]]:
    """A forcing string as the fix's schedule in Shields numbers: ``("steady", [])``,
    ``("periodic", [PERIOD, AMPLITUDE, PHASE])`` or ``("table", [t1, Θ1, ...])``.  Raises
    :class:`ForcingError` naming the offending word or value."""
    if is_steady(spec):
        return "steady", []
    kind, values = _words(spec, "forcing", KINDS)

    def need(ok, what):
        if not ok:
            raise ForcingError(f"forcing {spec!r}: {what}")

    if kind == "periodic":
        need(len(values) in (2, 3), f"periodic takes {KINDS[kind]}, got {len(values)} numbers")
        period, amplitude, phase = (values + [0.0])[:3]
        need(period > 0.0, f"PERIOD = {period:g} must be > 0 (sqrt(d/g))")
        need(0.0 <= amplitude <= 1.0, f"AMPLITUDE = {amplitude:g} must be in [0, 1] (of the mean Shields number)")
        return "periodic", [period, amplitude, phase]
    if kind == "step":
        need(len(values) == 2, f"step takes {KINDS[kind]}, got {len(values)} numbers")
        t, theta = values
        table = [t, shields, t, theta]
    elif kind == "ramp":
        need(len(values) == 3, f"ramp takes {KINDS[kind]}, got {len(values)} numbers")
        t0, t1, theta = values
        need(t1 > t0, f"T1 = {t1:g} must be after T0 = {t0:g}")
        table = [t0, shields, t1, theta]
    else:
        need(len(values) >= 2 and len(values) % 2 == 0, f"table takes pairs {KINDS[kind]}, got {len(values)} numbers")
        table = values
        times = table[0::2]
        for i in range(1, len(times)):
            need(times[i] >= times[i - 1], f"t{i + 1} = {times[i]:g} is before t{i} = {times[i - 1]:g}")
            need(i < 2 or times[i] > times[i - 2], f"t{i + 1} = {times[i]:g}: at most two points at one time")
    for i, theta in enumerate(table[1::2]):
        need(theta >= 0.0, f"Shields number {theta:g} (point {i + 1}) must be >= 0")
    return "table", table


def from_si(spec: str, time_unit: float, shields_of) -> str:
    """A forcing string in SI as the code-unit string of :func:`parse`.

    ``spec`` takes the forms of the module's docstring with times in s and the driving
    strength as a shear velocity u_* in m/s (``step T U``, ``ramp T0 T1 U``,
    ``table t1 U1 t2 U2 ...``); ``periodic PERIOD AMPLITUDE [PHASE]`` takes its period in s
    (AMPLITUDE and PHASE are numbers, as in code units).  ``time_unit`` is √(d/g) in s;
    ``shields_of(u)`` gives Θ of a u_* in m/s (Eq. 27).  Raises :class:`ForcingError`
    naming the offending SI value.
    """
    if is_steady(spec):
        return ""
    kind, values = _words(spec, "forcing_si", {k: "times in s, u_* in m/s" for k in KINDS})
    times = {"step": (0,), "ramp": (0, 1), "periodic": (0,)}.get(kind, range(0, len(values), 2))
    speeds = {"step": (1,), "ramp": (2,), "periodic": ()}.get(kind, range(1, len(values), 2))
    out = list(values)
    for i in times:
        if i < len(out):
            out[i] = values[i] / time_unit
    for i in speeds:
        if i < len(out):
            if values[i] < 0.0:
                raise ForcingError(f"forcing_si {spec!r}: u_* = {values[i]:g} m/s must be >= 0")
            out[i] = shields_of(values[i])
    return " ".join([kind, *(repr(v) for v in out)])


def largest_shields(spec: str, shields: float) -> float:
    """The largest Θ a forcing string drives (``shields`` when steady): a table's largest
    point (a step or ramp starts from ``shields``, a table from its first point), a periodic
    forcing's Θ (1 + AMPLITUDE)."""
    kind, values = parse(spec, shields)
    if kind == "periodic":
        return shields * (1.0 + values[1])
    return max(values[1::2]) if kind == "table" else shields


def fix_keywords(spec: str, density_ratio: float, shields: float) -> list[str]:
    """The words of fix rans/column's keyword ``schedule`` for a forcing string (``[]`` when
    steady): a table of u_* = sqrt(Θ (s - 1)) (Eq. 27), or periodic (about the fix's ustar)."""
    kind, values = parse(spec, shields)
    if kind == "steady":
        return []
    if kind == "periodic":
        return ["schedule", "periodic", *(repr(v) for v in values)]
    pairs = [(values[i], units.shear_velocity(density_ratio, values[i + 1])) for i in range(0, len(values), 2)]
    return ["schedule", "table", str(len(pairs)), *(repr(x) for p in pairs for x in p)]


def ustar_at(spec: str, density_ratio: float, shields: float, t) -> np.ndarray:
    """u_* (code units) of a forcing string at times ``t`` (√(d/g)), as the fix applies it."""
    kind, values = parse(spec, shields)
    ustar0 = units.shear_velocity(density_ratio, shields)
    if kind == "table":
        values = [x for i in range(0, len(values), 2)
                  for x in (values[i], units.shear_velocity(density_ratio, values[i + 1]))]
    code = {"steady": 0, "table": 1, "periodic": 2}[kind]
    vals = np.ascontiguousarray(values, dtype=float)
    tt = np.ascontiguousarray(np.atleast_1d(np.asarray(t, dtype=float)))
    out = np.empty_like(tt)
    err = ctypes.create_string_buffer(512)
    p = ctypes.cast(vals.ctypes.data, _DOUBLE_P) if len(vals) else None
    if _lib().rc_forcing_ustar(code, len(vals), p, ustar0, len(tt), tt.ctypes.data_as(_DOUBLE_P),
                               out.ctypes.data_as(_DOUBLE_P), err, 512):
        raise ForcingError(err.value.decode())
    return out if np.ndim(t) else out[0]


def shields_at(spec: str, density_ratio: float, shields: float, t) -> np.ndarray:
    """Θ (Eq. 27) of a forcing string at times ``t`` (√(d/g)), as the fix applies it."""
    return units.shields_number(density_ratio, ustar_at(spec, density_ratio, shields, t))


def set_ustar(column, ustar: float) -> None:
    """Sets u_* imposed at the top of a live :class:`sedtrans.column.Column` (Eq. 16) for its
    next solve and its budget (``Column::set_ustar``); raises ColumnError naming ustar."""
    err = ctypes.create_string_buffer(512)
    if _lib().rc_set_ustar(column._h, float(ustar), err, 512):
        raise ColumnError(err.value.decode())
