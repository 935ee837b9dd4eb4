"""The numerics of a scene: time step, fluid grid and schedule, neighbour skin, deep bed.

:class:`Numerics` is how a :class:`sedtrans.scene.Scene` is integrated, apart from what
it is (the physical scene).  Each field left ``None`` is chosen from the scene;
:func:`resolve` makes every choice, in this one place, and returns the values a run
uses (:class:`ResolvedNumerics`, also ``Scene.resolved``).  The fix's own defaults come
from the solver library (:data:`sedtrans.column.FIX_DEFAULTS`, with their reasons).
Equation numbers refer to Durán, Andreotti & Claudin, Phys. Fluids 24, 103306 (2012).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

from . import column

__all__ = ["Numerics", "ResolvedNumerics", "resolve", "auto_hold", "normalise_numbers", "AUTO_HOLD_FRACTION",
           "AUTO_HOLD_MAX", "AUTO_SAMPLE_MAX"]

#: The default hold (``fluid_hold`` None): the whole fluid force evaluated every N steps, N
#: the largest number up to AUTO_HOLD_MAX with N dt <= AUTO_HOLD_FRACTION t_d that divides
#: the solve interval (and ``fluid_sample`` when given); 1 (every step, the paper's scheme)
#: when t_d is too short.  Both are the largest values measured: at the paper's size
#: (s = 2, Theta = 0.3, R_e = 10: N = 15, 0.064 t_d) over paired 10 sqrt(d/g) windows from 10
#: states the flux moved by +0.20% +- 0.09% with samples every 30 steps, and the fix's own
#: time fell from 8-10% of a one-rank run to ~2.6% (with the samples offset by the hold).
#: Light grains get a short hold or none (s = 2.65, R_e = 1: 2 steps).
AUTO_HOLD_FRACTION = 0.065
AUTO_HOLD_MAX = 15
#: With the default hold the samples are taken on the evaluations, the sparsest up to this
#: many steps: three per 90-step solve.  One per solve (90) would save another ~0.4% of a
#: paper-size run (flux +0.27% +- 0.12%), but each solve then rests on one instant of the
#: grains: the profile jitters more from solve to solve, and the drag's second-order
#: residual about its linearisation (the grains receive the exact drag, the column its
#: tangent) grew to 0.6% of Theta in a 12 d box (2.4e-4 at the paper's size).
AUTO_SAMPLE_MAX = 30


def normalise_numbers(obj) -> None:
    """Give every numeric field of a frozen dataclass the type it is declared with: a whole
    float for an ``int`` field becomes an int, an int for a ``float`` field a float, so that
    ``steps_per_contact=50`` (as ``--param`` parses it) and ``50.0`` are one scene with one
    cache key and one run identity (their JSON differs).  Anything else is left for
    ``validate`` to name."""
    for f in fields(obj):
        v, kind = getattr(obj, f.name), str(f.type).split("|")[0].strip()
        if isinstance(v, bool) or v is None:
            continue
        number = isinstance(v, (int, float)) or hasattr(v, "dtype")  # numpy scalars too
        if kind == "float" and number and type(v) is not float:
            object.__setattr__(obj, f.name, float(v))
        elif kind == "int" and number and type(v) is not int and float(v).is_integer():
            object.__setattr__(obj, f.name, int(v))


@dataclass(frozen=True)
class Numerics:
    """How a scene is integrated; every ``None`` is chosen from the scene by :func:`resolve`.

    Parameters
    ----------
    steps_per_contact : float
        DEM time step dt = t_c / steps_per_contact, t_c the contact time of two
        mean grains (Sec. II.E).  15: a binary collision keeps its restitution within
        0.4% from t_c/50 to t_c/10 (grain-grain and grain-base); at the paper's size on
        flat beds (1000 d, averaged over t = 100-503 in bed load, 150-403 in saltation)
        t_c/15 against t_c/50 on the same seed gives +0.2% and +0.5% (bed load, s = 2,
        Theta = 0.3, two seeds) and -1.5% (saltation, s = 2000, Theta = 0.1, one seed),
        inside the spread of equivalent runs (1-2.5%); 0.68x (bed load) and ~0.8x
        (saltation) the wall time of t_c/25 per sqrt(d/g).  The drag's guard (dt <=
        t_d/2) asks for more only at R_e ~ 0.1 (9 steps at s = 2).
    column_depth : float
        How far below the settled bed surface the fluid column starts, in d
        (paper Sec. II.D.2: "typically 4-5 grains depth is enough").
    grid_fraction : float or None
        Fluid grid spacing dz as a fraction of min(λ_b d, ν/u_*) (Sec. II.D.2c); ``None``:
        the fix's default (``dz_fraction`` of :data:`sedtrans.column.FIX_DEFAULTS`).
    fluid_update, fluid_sample : int or None
        Steps between fluid solves and between drag samples of ``fix rans/column``
        (keywords ``update`` and ``sample``); ``None``: the fix's defaults (100 and 10, with
        their reasons in fix_rans_column/README.md), the solve interval rounded down to
        whole contact times (90 steps at t_c/15) and the sample interval to the largest
        divisor of it up to 10 (with the default hold, the largest multiple of the hold
        dividing it up to :data:`AUTO_SAMPLE_MAX`).  A bed at rest jitters at about the
        contact frequency; a block of whole contact times sampled evenly averages that out,
        where 100 steps at t_c/15 (6.67 t_c) left a residual that returned every third block
        (u 1.35-1.50 at s = 10^4, Theta = 0.05, against 0.95 at t_c/25).
    fluid_hold : int or None
        Hold of the whole fluid force on each grain, drag included (fix keyword ``hold``):
        the fix evaluates it every N steps and reuses it unchanged at the steps in between.
        A steady slip is exact (a settling grain keeps its terminal velocity to 1e-5 at
        N dt = 0.47 t_d); N must divide the sample interval, and N dt <= 0.1 t_d is asked
        (:data:`sedtrans.scene.FORCE_HOLD_FRACTION`).  With N > 1 and a sample interval
        longer than N the fix takes the samples N steps before the multiples of the sample
        interval, all on evaluations.
        1: every step, the paper's scheme.  ``None`` (default): the default hold, chosen
        from the smallest grain's drag relaxation time t_d (:func:`auto_hold`): 15 steps
        with samples every 30 steps in the paper's bed load (s = 2, R_e = 10) and in air,
        2 steps at s = 2.65, R_e = 1, every step for lighter or slower grains.  Over paired
        10 sqrt(d/g) windows from 10 paper-size bed-load states the default hold moves the
        flux by +0.13% +- 0.09% from every step; at Theta = 0.2 (200 d) by -0.18% +- 0.27%,
        in 100 d air boxes by -0.06% +- 0.39% (none resolved), while the fix's own time falls
        from 8-10% of a one-rank paper-size bed-load run to 2.6%.
    fluid_window : float or None
        Blocks in the fluid's running average of the grain data (fix keyword ``window``);
        ``None``: the fix's default.
    neighbor_skin : float or None
        LIGGGHTS neighbour-list skin (d).  ``None``: 0.3 d in bed load (the lists are
        rebuilt every few hundred steps), 1.0 d from s = 10 on (saltating grains fly at up to
        ~100 sqrt(gd): with 0.3 d the lists were rebuilt every 3 steps and the builds took
        half the time of a 100 d air box; 1.0 d: every 8 steps, -33% wall time).
    frozen_depth : float or None
        Skip of the deep bed: at the start of every segment, the grains centred more
        than this (d) below the current bed surface are frozen (held at rest, not
        integrated, no contacts among themselves) for that segment; the fluid still
        sees their volume.  ``None``: every grain moves (the paper's).
    bed_unit : float or None
        A bed longer than this (d) is built from a settled bed of length L/n (n the
        smallest whole number that makes it no longer than ``bed_unit``), copied n times
        along x and settled again.  ``None`` (default): poured directly.  The copies keep
        the packing and the surface of their unit (``tests/test_run.py``), but not the
        flux: at the paper's size (s = 2, Theta = 0.3, 1000 d) a bed of ten 100 d copies
        gave q_sat = 0.566 +- 0.002 over t = 150-201 sqrt(d/g), a poured bed 0.634 +-
        0.002 and the long reference 0.628 over the same window (ten copies repeat one
        100 d bed's disorder, which a 1000 d bed should average out), for a saving of
        20 s of a 40 s preparation.  Hence off by default.
    fluid_inertia : bool
        The fluid's inertia (fix keyword ``inertia``): each fluid solve after the first is one
        backward-Euler step of Eq. 7 over the solve interval (``Column::solve_step``), so the
        column lags a change of the forcing or of the grains by its own spin-up.  ``False``
        (default): the steady solve of Eqs. 15-20 at every update, the paper's.
    """

    steps_per_contact: float = 15.0
    column_depth: float = 5.0
    grid_fraction: float | None = None
    fluid_update: int | None = None
    fluid_sample: int | None = None
    fluid_hold: int | None = None
    fluid_window: float | None = None
    neighbor_skin: float | None = None
    frozen_depth: float | None = None
    bed_unit: float | None = None
    fluid_inertia: bool = False  # the paper's steady column

    def __post_init__(self):
        normalise_numbers(self)


@dataclass(frozen=True)
class ResolvedNumerics:
    """The numerics a run of a scene uses, every choice made (:func:`resolve`)."""

    #: t_c / steps_per_contact (sqrt(d/g))
    timestep: float
    steps_per_contact: float
    #: steps between fluid solves (fix keyword ``update``)
    update_every: int
    #: steps between drag samples (``sample``)
    sample_every: int
    #: steps the whole fluid force is held between evaluations (``hold``; 1: every step)
    hold_every: int
    #: blocks in the column's running average (``window``)
    window: float
    #: dz / min(λ_b d, ν/u_*) (``dzfraction``)
    grid_fraction: float
    #: neighbour-list skin (d)
    skin: float
    column_depth: float
    frozen_depth: float | None
    bed_unit: float | None
    #: fix keyword ``inertia``: each solve a step of Eq. 7 (True) or the steady solve
    fluid_inertia: bool = False


def _update_every(n: Numerics) -> int:
    """``fluid_update``, else the fix's default rounded down to whole contact times (at least one)."""
    if n.fluid_update is not None:
        return int(n.fluid_update)
    default, per_contact = int(column.FIX_DEFAULTS["update"]), n.steps_per_contact
    if not float(per_contact).is_integer() or per_contact > default:
        return default
    return int(per_contact * (default // per_contact))


def _timestep(scene) -> float:
    """dt = t_c / steps_per_contact (Sec. II.E); NaN for a scene validate refuses."""
    try:
        return scene.contact_time / scene.numerics.steps_per_contact
    except (ArithmeticError, ValueError, TypeError):
        return math.nan


def _auto_hold(scene, dt: float, update: int) -> int:
    try:
        t_drag = scene.drag_relaxation_time
        top = min(AUTO_HOLD_MAX, int(AUTO_HOLD_FRACTION * t_drag / dt))
    except (ArithmeticError, ValueError, TypeError):  # a scene validate refuses, naming the bad value
        return 1
    if not (t_drag > 0.0 and dt > 0.0):
        return 1
    sample = scene.numerics.fluid_sample
    divides = [update] + ([int(sample)] if sample is not None else [])
    return next((k for k in range(top, 1, -1) if all(m % k == 0 for m in divides)), 1)


def auto_hold(scene) -> int:
    """The default hold of a scene (``fluid_hold`` None), whatever its ``fluid_hold``: the
    largest N up to :data:`AUTO_HOLD_MAX` with N dt <= :data:`AUTO_HOLD_FRACTION` t_d that
    divides the solve interval (and ``fluid_sample`` when given), else 1 (every step)."""
    return _auto_hold(scene, _timestep(scene), _update_every(scene.numerics))


def resolve(scene) -> ResolvedNumerics:
    """Every numerical choice of a scene, made here once: the time step, the fluid's
    schedule (solves, samples, hold, window), grid, skin.  Never raises for a bad value:
    :meth:`sedtrans.scene.Scene.validate` names it."""
    n = scene.numerics
    defaults = column.FIX_DEFAULTS
    dt, update = _timestep(scene), _update_every(n)
    hold = int(n.fluid_hold) if n.fluid_hold is not None else _auto_hold(scene, dt, update)
    if n.fluid_sample is not None:
        sample = int(n.fluid_sample)
    else:
        # the samples fall on the evaluations of a held force: the largest multiple of the hold
        # dividing the solve interval, up to the fix's default (or the hold itself); with the
        # default hold, up to AUTO_SAMPLE_MAX (the setting measured)
        step = max(1, hold)  # (validate names a bad hold)
        top = max(int(defaults["sample"]), step)
        if n.fluid_hold is None and step > 1:
            top = max(AUTO_SAMPLE_MAX, step)
        sample = next((k for k in range(top, 0, -1) if update % k == 0 and k % step == 0), update)
    return ResolvedNumerics(
        timestep=dt, steps_per_contact=n.steps_per_contact, update_every=update, sample_every=sample,
        hold_every=hold, window=defaults["window"] if n.fluid_window is None else n.fluid_window,
        grid_fraction=defaults["dz_fraction"] if n.grid_fraction is None else n.grid_fraction,
        skin=float(n.neighbor_skin) if n.neighbor_skin is not None else (0.3 if scene.density_ratio < 10.0 else 1.0),
        column_depth=n.column_depth, frozen_depth=n.frozen_depth, bed_unit=n.bed_unit,
        fluid_inertia=bool(n.fluid_inertia))
