"""A scene: the paper's dimensionless numbers plus the numerical set-up, validated.

A :class:`Scene` is everything that defines one transport simulation (Sec. II.E,
Table I): density ratio s = ρ_p/ρ_f, Shields number Θ (Eq. 27), grain Reynolds
number R_e (Eq. 28), contact parameters, polydispersity and box.  Defaults are
the paper's.  :class:`RunControl` says how long to run and what to record.
Every value is checked by :meth:`Scene.validate` before anything runs.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import warnings
from dataclasses import dataclass, fields

from . import units
from .column import FIX_DEFAULTS, ColumnParams
from .decks import template_parameters

#: The contact defaults, declared once in inputs/contacts.in (with their reasons).
CONTACT_DEFAULTS = {k: float(v) for k, v in template_parameters("contacts.in").items()}

__all__ = ["SceneError", "Scene", "RunControl", "BED_PACKING_GUESS", "GEOMETRIES", "CONTACT_DEFAULTS",
           "MIN_TARGET_BLOCKS"]

#: Packing used to turn a bed depth into a number of grains before the bed exists:
#: for ``periodic`` the volume fraction of a settled random packing of spheres
#: (0.55-0.6; Sec. II.D.2 quotes φ_b ≈ 0.6), for ``planar`` the area fraction of a
#: settled random packing of polydisperse discs (0.80-0.84).
BED_PACKING_GUESS = {"periodic": 0.58, "planar": 0.82}

#: The box geometries (see :class:`Scene`).
GEOMETRIES = ("planar", "periodic")

#: The supported range (issue 11): where the stability map (``make stress``, docs/stress.csv)
#: found every check to hold.  :meth:`Scene.validate` warns (UserWarning, with the reason)
#: about a scene outside it; it still runs.  name -> (lowest, highest, what happens beyond).
SUPPORTED_RANGE = {
    "density_ratio": (1.1, 1e4, "mapped from 1.1 to 1e4; above, the box grows as s d/4 (hop allowance) and "
                                "its fluid grid with it, so the cost grows as s"),
    "shields": (0.0, 3.0, "mapped up to 3; at 10 colliding grains overlap by more than 0.1 d at the paper's "
                          "stiffness (raise stiffness)"),
    "reynolds": (0.1, 1000.0, "mapped from 0.1 to 1000; above, the default grid spacing 0.2 nu/u_* makes the "
                              "column very fine and costly (set grid_fraction)"),
    "polydispersity": (0.0, 0.4, "mapped up to 0.4"),
    "shear_velocity": (0.0, 25.0, "mapped up to u_* = 22 sqrt(g d) (s = 1e4, Theta = 0.05); at u_* = 71 "
                                  "(s = 1e4, Theta = 0.5) colliding grains overlap by 0.2 d at the paper's stiffness "
                                  "(the overlap goes as v sqrt(m/k): raise stiffness)"),
}
#: The drag is explicit in the grain velocity, one time step at a time: dv/dt = -(v - u)/t_d
#: relaxes a perturbation in t_d/2 or faster (drag up to quadratic in the slip), so the step
#: must stay well below t_d.  Refused beyond this fraction of t_d (of the smallest grain, at
#: its terminal slip: m/c = w_s/((1 - 1/s) g)).  (A first version of held fluid forces held
#: the drag itself for fluid_forces_every steps, and the map found holds of 1.3 t_d and 10 t_d
#: unstable; the fix now holds only the fluid velocity at the grain and the Archimedes force,
#: and evaluates the drag with the grain's velocity every step.)
HOLD_FRACTION = 0.5
#: Fluid solves further apart than this fraction of t_d: the grains relax within a solve
#: interval, while the column takes their drag from the samples of the interval before, so
#: the exchange is conserved on time average only to ~2e-3 Theta (measured at 1.0 t_d,
#: s = 1.1, R_e = 0.5; at 0.2 t_d to 1e-6 Theta).  Warned about, with the largest interval within it.
UPDATE_FRACTION = 0.5
#: Evaluations of the held fluid force (fluid_hold) no further apart than this fraction of t_d:
#: between two, a transient of a grain's slip is off to second order in N dt/t_d (drag
#: linearised in the grain velocity, fluid_hold_order 1) or relaxes as forward Euler with
#: step N dt, a rate off by ~N dt/(2 t_d) (5% at this bound; order 0).  A steady slip is
#: exact.  Refused beyond.
FORCE_HOLD_FRACTION = 0.1
#: The default hold (``fluid_hold`` None): the whole fluid force evaluated every N steps, N
#: the largest number up to AUTO_HOLD_MAX with N dt <= AUTO_HOLD_FRACTION t_d that divides
#: the solve interval (and ``fluid_sample`` when given); 1 (every step, the paper's scheme)
#: when t_d is too short, or with fluid_forces_every/fluid_follow.  Both are the largest
#: values measured: at the paper's size (s = 2, Theta = 0.3, R_e = 10: N = 15, 0.064 t_d)
#: over paired 10 sqrt(d/g) windows from 10 states the flux moved by +0.20% +- 0.09% with
#: samples every 30 steps (the default) and +0.27% +- 0.12% with one sample per solve, and
#: the fix's own time fell from 8-10% of a one-rank run to 2.7-2.9% (3.3-3.5% on 2 ranks,
#: where every rank solves the column) and 2.2-2.4% (README, "Holding the whole fluid
#: force"); with the samples offset (fluid_sample_offset) and the cheaper solve of
#: c119ed0, 2.6% on one rank and 2.35-2.57% on two.  Light grains get a short hold or none
#: (s = 2.65, R_e = 1: 2 steps).
AUTO_HOLD_FRACTION = 0.065
AUTO_HOLD_MAX = 15
#: With the default hold the samples are taken on the evaluations, the sparsest up to this
#: many steps: three per 90-step solve.  One per solve (90) would save another ~0.4% of a
#: paper-size run (flux +0.27% +- 0.12%), but each solve then rests on one instant of the
#: grains: the profile jitters more from solve to solve, and the drag's second-order
#: residual about its linearisation (the grains receive the exact drag, the column its
#: tangent) grew to 0.6% of Theta in a 12 d box (2.4e-4 at the paper's size).
AUTO_SAMPLE_MAX = 30
#: The column averages the grain data over fluid_window solve intervals: longer than this
#: many t_d, it lags a transient (the exchange missed by 15% of Theta while the flux rose, at
#: 13 t_d; a steady state closes).  Warned about.
WINDOW_TIMES = 4.0
#: Above this Shields number the skips of the benchmark (fluid held at each grain for
#: fluid_forces_every steps, fewer than 50 steps per contact) cost the grain-fluid exchange a
#: few per cent of Theta: at Theta = 3 (12 d box, make stress) the grains received 4-6% of
#: Theta less than the column took at the defaults against 1-2% at t_c/50 with no hold, and
#: with solves every 10 steps -0.6% (defaults), -0.3% (no hold), -0.1% (no hold, t_c/50).
#: Up to Theta = 0.5 (the quick campaign) it closes within 0.2% of Theta.  Warned about.
SKIPS_MAX_SHIELDS = 1.0
#: Geometries outside the supported range, with the reason (warned about).
UNSUPPORTED_GEOMETRY: dict = {}  # both geometries are supported (the map's periodic cases pass)


#: Scene parameters newer than existing runs, left out of Scene.key() when None (their default);
#: fluid_hold_order and fluid_sample_offset enter it by what they resolve to (Scene.key).
KEY_OMITS_AT_DEFAULT = ("fluid_hold",)


class SceneError(ValueError):
    """A parameter is out of its allowed range; the message names it, its value and the range."""

    def __init__(self, name: str, value, allowed: str, message: str | None = None):
        super().__init__(message or f"{name} = {value!r} is out of range: {allowed}")
        self.name, self.value, self.allowed = name, value, allowed

    @classmethod
    def unknown(cls, name: str, value, known) -> "SceneError":
        return cls(name, value, "", f"unknown parameter {name} = {value!r}; known: {', '.join(sorted(known))}")


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _normalise_numbers(obj) -> None:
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
class Scene:
    """One steady, homogeneous transport scene in code units (d, g, ρ_p; Table I).

    Parameters
    ----------
    density_ratio : float
        s = ρ_p/ρ_f > 1 (2 water-like, 2000 air-like; paper range 2-2000).
    shields : float
        Θ ≥ 0 of Eq. 27 (0 = still fluid; paper range 0.003-0.5).
    reynolds : float
        R_e of Eq. 28; the paper's figures all use 10.
    stiffness, damping : float
        Normal contact stiffness k [mg/d] and damping γ [m√(g/d)]: the paper's 5000 and 4.7.
    friction : float
        Microscopic friction coefficient μ: the paper's 0.5.
    tangential_stiffness : float
        k_t/k_n.  The paper does not give it; 2/7 makes the tangential and normal
        oscillation periods of a sphere equal (the usual DEM choice).
    tangential_damping : float
        γ_t/γ_n, likewise not in the paper; 1 (equal damping).
        The defaults of these five are those of inputs/contacts.in (:data:`CONTACT_DEFAULTS`).
    polydispersity : float
        Diameters uniform in [(1-p) d, (1+p) d]: the paper's largest grain is about
        20% above the mean, p = 0.2.
    geometry : str
        ``"planar"`` (default): every grain centre lies in the plane y = width/2 and
        stays there (no force or velocity ever has a y component), the box is not
        periodic in y, so no grain can touch a periodic image in y.  This is the
        paper's quasi-2D box of 1000 d x 1 d x 1000 d (Sec. II.A): with a width of 1 d
        and grains up to 1.2 d only a single plane of grains fits.  ``"periodic"``: a
        3D packing in a box periodic in y, which needs a width of at least twice the
        largest diameter so that no grain touches two periodic images of another
        (LIGGGHTS keeps one tangential contact history per partner atom: two
        simultaneous contacts with images of one grain corrupt it and create momentum).
    length, width : float
        Periodic box length (flow direction, x) and width (y) in d.  Paper: 1000 x 1.
        The width sets the horizontal area A = length x width of Eqs. 8-10 and 29; for
        ``planar`` it must be at least π/4 (1+p) d, so that a horizontal slice through a
        row of touching largest grains has φ < 1; for ``periodic`` at least 2 (1+p) d.
    height : float or None
        Box height in d; ``None`` picks ``bed_depth + 2 * hop_allowance`` (1030 d
        for s = 2000, as the paper's 1000 d).
    bed_depth : float
        Depth of the mobile bed in d above the rough base (paper: ~15000 grains in
        1000 d x 1 d, about 10 d).
    bed_grains : int or None
        Number of mobile grains; overrides ``bed_depth`` when given.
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
    column_depth : float
        How far below the settled bed surface the fluid column starts, in d
        (paper Sec. II.D.2: "typically 4-5 grains depth is enough").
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
    frozen_depth : float or None
        Skip of the deep bed: at the start of every segment, the grains centred more
        than this (d) below the current bed surface are frozen (held at rest, not
        integrated, no contacts among themselves) for that segment; the fluid still
        sees their volume.  ``None``: every grain moves (the paper's).
    grid_fraction : float or None
        Fluid grid spacing dz as a fraction of min(λ_b d, ν/u_*) (Sec. II.D.2c); ``None``:
        the fix's default (:data:`sedtrans.column.FIX_DEFAULTS`).
    fluid_window : float or None
        Blocks in the fluid's running average of the grain data (fix keyword ``window``);
        ``None``: the fix's default.
    fluid_forces_every : int or None
        Steps between recomputations of the fluid at each grain (its velocity there and the
        Archimedes force), held in between while the drag follows the grain's velocity
        every step (fix keyword ``forces``); ``None`` (default): the fix's default, every
        step.  A hold of 10 steps saves ~10% of the wall time and leaves the bed-load flux
        unchanged within the runs' scatter (paper size, s = 2, Theta = 0.3: 0.632 against
        0.628 over the same window).  In saltation (s = 2000, Theta = 0.1, 1000 d) it gave
        0.1206 over t = 150-250, against 0.1274 for one run at every step: first read as a
        -7% bias, but four runs at every step give 0.1206-0.1274 (sd 2.3%), so one run
        against one cannot tell.  It is off by default: its per-grain error is not bounded
        (a flying grain keeps the fluid of 10 steps before).
    fluid_follow : float or None
        Skip of the fluid lookups of grains that do not move (fix keyword ``follow``): the
        fluid at each grain (its velocity there and the Archimedes force) is held between
        fluid solves and recomputed as soon as the grain has moved this far (d) in z since
        its last computation; the drag still follows the grain's velocity at every step.
        A grain flying (or rolling) faster than ``fluid_follow``/dt is recomputed every
        step, a grain of the bed only on solves.  The held fluid velocity is off by at most
        |du/dz| fluid_follow <= (u_*^2/nu) fluid_follow, i.e. fluid_follow x u_* d/nu of u_*
        (bed load s = 2, R_e = 10, Theta = 0.3: 5.5e-3 u_* at 1e-3 d; air s = 2000,
        Theta = 0.1: 3.2e-3 u_*; measured in an air run with SEDTRANS_CHECK_HOLD=1: at most
        0.016 sqrt(gd) over 7.5e7 held grain-steps).  At 1e-3 d the fix's own time falls
        from ~13% of a one-rank run to ~8.5% (1000 d bed; on 2 ranks in air 10% -> 7% before
        the inline lookups), and from
        one shared state the summed fluid force differs from the every-step one by -2e-4 of
        the total in bed load, -6e-6 in air.  Paper-size saltation (s = 2000, Theta = 0.1,
        t = 150-250): 0.1206 and 0.1223 with it, 0.1199 with 1e-9 d (the machinery, no
        approximation), against 0.1274, 0.1249, 0.1250 and 0.1206 at every step: the spread
        between equivalent runs (2.3%) hides any effect.  ``None`` (every step) stays the
        default: the hold saves 3-6% of a 2-rank run, and eight runs cannot exclude an
        effect of 1-3%.  ``fluid_forces_every``, when also given, caps the hold.
    fluid_hold : int or None
        Hold of the whole fluid force on each grain, drag included (fix keyword ``hold``):
        the fix evaluates it every N steps and reuses it at the steps in between (per grain,
        through neighbour-list builds) (``fluid_hold_order``: unchanged, or with the drag following
        the grain's velocity to first order).  A steady slip is exact (a settling grain
        keeps its terminal velocity to 1e-5 at N dt = 0.47 t_d).  N must divide the sample
        interval, and N dt <= FORCE_HOLD_FRACTION t_d is asked.  1: every step, the
        paper's scheme.  ``None`` (default): the default hold, chosen from the smallest
        grain's drag relaxation time t_d (:attr:`hold_every`: N dt <= 0.065 t_d, N <= 15,
        the samples then on the evaluations, up to every 30 steps): 15 steps and samples
        every 30 steps in the paper's bed load (s = 2, R_e = 10) and in air, 2 steps at
        s = 2.65, R_e = 1, every step for lighter or slower grains.  The fix's own time
        falls from 8-10% of a one-rank paper-size bed-load run (every step) to 2.6% there
        (2.35-2.57% on 2 ranks) with the samples offset (``fluid_sample_offset``), the fix
        and the recording together to ~2.8-2.9%.  Over paired 10 sqrt(d/g) windows from
        the same 10 paper-size states (``bench paired``) the flux moves by +0.20% +- 0.09%
        (+0.05% +- 0.11% at N = 10; README, "Holding the whole fluid force").  The default
        hold came on 2026-12-20: a scene it holds has another identity (``key``) than the
        same scene before, which was evaluated every step.
    fluid_hold_order : int or None
        With ``fluid_hold`` > 1, how the held force follows the grain between two
        evaluations (fix keyword ``holdlinear``).
        0 (``None``, the default): held unchanged, a zero-order hold. A transient relaxes
        as forward Euler with step N dt: for a grain accelerating from rest at N dt = 0.09
        t_d the error is 1.6e-2 of the terminal velocity.
        1: the drag linearised in the grain's velocity at the evaluation, so that a
        collision changes the drag at once, to first order. The same error is 6e-5, second
        order in N dt/t_d. The mean force on the moving grains is 8 times closer too, yet
        the flux comes out 0.2% low: -0.19% +- 0.07% over paired 10 sqrt(d/g) windows at
        the paper's size, -0.18% +- 0.10% in 200 d boxes. Order 1 is there for transients.
        A run held to first order names its order in its identity (``key``). The zero-order
        hold keeps the identity it had before this parameter existed.
    fluid_sample_offset : bool or None
        With a hold of N > 1 steps, when the drag samples are taken (fix keyword
        ``offset``).  True: N steps before the multiples of the sample interval, so that
        every sample is taken by an evaluation of the force (none needs a pass over the
        grains of its own) and is summed over the MPI ranks while the run goes on; the
        newest sample of a solve is then N steps old.  False: on the multiples, the one at
        each solve in a pass of its own, so that the solve sees the grains of its own step.
        ``None`` (default): True with the default hold, False otherwise (an explicit
        ``fluid_hold`` keeps the scheme and the identity it had).  A scene sampled with the
        offset names it in its identity (``key``).  Over paired 10 sqrt(d/g) windows from
        10 paper-size bed-load states the default hold with the offset is +0.03% +- 0.08%
        from every step, without it +0.28% +- 0.08% (again with the one-step RK4 of Eq. 20:
        +0.13% +- 0.09% and +0.23% +- 0.10%); at Theta = 0.2 (200 d) -0.18% +- 0.27%
        and -0.40% +- 0.29%; in 100 d air boxes -0.06% +- 0.39% and -0.52% +- 0.38% (none
        resolved).  It removes the samples' own passes and the ranks' waits at the samples:
        with the cheaper solve of the same day the fix's own time in a paper-size segment
        fell from 3.34-3.43% to 2.35-2.57% on 2 ranks and from 2.86-2.93% to 2.6% on one
        (README, "The defaults").
    neighbor_skin : float or None
        LIGGGHTS neighbour-list skin (d).  ``None``: 0.3 d in bed load (the lists are
        rebuilt every few hundred steps), 1.0 d from s = 10 on (saltating grains fly at up to
        ~100 sqrt(gd): with 0.3 d the lists were rebuilt every 3 steps and the builds took
        half the time of a 100 d air box; 1.0 d: every 8 steps, -33% wall time).
    fluid_update, fluid_sample : int or None
        Steps between fluid solves and between drag samples of ``fix rans/column``;
        ``None``: the fix's defaults (:data:`sedtrans.column.FIX_DEFAULTS`, 100 and 10,
        with their reasons in fix_rans_column/README.md), the solve interval rounded down
        to whole contact times (90 steps at t_c/15) and the sample interval to the largest
        divisor of it up to 10.  A bed at rest jitters at about the contact frequency; a
        block of whole contact times sampled evenly averages that out, where 100 steps at
        t_c/15 (6.67 t_c) left a residual that returned every third block (the stress
        map's alternation of u, 1.35-1.50 at s = 10^4, Theta = 0.05, against 0.95 at t_c/25).
    seed : int
        Seed of the random bed (diameters and initial positions).
    """

    density_ratio: float
    shields: float
    reynolds: float = 10.0
    stiffness: float = CONTACT_DEFAULTS["kn"]
    damping: float = CONTACT_DEFAULTS["gn"]
    friction: float = CONTACT_DEFAULTS["mu"]
    tangential_stiffness: float = CONTACT_DEFAULTS["kt_ratio"]
    tangential_damping: float = CONTACT_DEFAULTS["gt_ratio"]
    polydispersity: float = 0.2
    geometry: str = "planar"
    length: float = 1000.0
    width: float = 1.0
    height: float | None = None
    bed_depth: float = 10.0
    bed_grains: int | None = None
    bed_unit: float | None = None
    column_depth: float = 5.0
    steps_per_contact: float = 15.0
    frozen_depth: float | None = None
    grid_fraction: float | None = None
    fluid_window: float | None = None
    fluid_forces_every: int | None = None
    fluid_follow: float | None = None
    fluid_hold: int | None = None
    fluid_hold_order: int | None = None
    fluid_sample_offset: bool | None = None
    neighbor_skin: float | None = None
    fluid_update: int | None = None
    fluid_sample: int | None = None
    seed: int = 1

    def __post_init__(self):
        _normalise_numbers(self)

    # ---- derived quantities (code units) -------------------------------
    @property
    def fluid_density(self) -> float:
        return units.fluid_density(self.density_ratio)

    @property
    def viscosity(self) -> float:
        return units.viscosity(self.density_ratio, self.reynolds)

    @property
    def shear_velocity(self) -> float:
        return units.shear_velocity(self.density_ratio, self.shields)

    @property
    def update_every(self) -> int:
        """Steps between fluid solves: ``fluid_update``, else the fix's default rounded down
        to whole contact times (at least one)."""
        if self.fluid_update is not None:
            return int(self.fluid_update)
        per_contact = self.steps_per_contact
        if not float(per_contact).is_integer() or per_contact > FIX_DEFAULTS["update"]:
            return int(FIX_DEFAULTS["update"])
        return int(per_contact * (FIX_DEFAULTS["update"] // per_contact))

    @property
    def sample_every(self) -> int:
        """Steps between drag samples: ``fluid_sample``, else the largest divisor of the
        solve interval up to the fix's default."""
        if self.fluid_sample is not None:
            return int(self.fluid_sample)
        update, hold = self.update_every, max(1, self.hold_every)  # (validate names a bad hold)
        # with a hold of N steps the samples fall on the evaluations: the largest multiple of
        # N dividing the solve interval, up to the default (or N itself); with the default
        # hold, up to AUTO_SAMPLE_MAX (the setting measured)
        top = max(int(FIX_DEFAULTS["sample"]), hold)
        if self.fluid_hold is None and hold > 1:
            top = max(AUTO_SAMPLE_MAX, hold)
        return next((n for n in range(top, 0, -1) if update % n == 0 and n % hold == 0), update)

    @property
    def hold_every(self) -> int:
        """Steps the whole fluid force is held between evaluations (fix keyword ``hold``):
        ``fluid_hold``, else the default hold chosen from the drag relaxation time t_d
        (:data:`AUTO_HOLD_FRACTION`, :data:`AUTO_HOLD_MAX`): the largest N up to 15 with
        N dt <= 0.065 t_d dividing the solve interval (and ``fluid_sample`` when given), 1
        (every step) when none is longer or with ``fluid_forces_every``/``fluid_follow``."""
        if self.fluid_hold is not None:
            return int(self.fluid_hold)
        if self.fluid_follow is not None or self.fluid_forces_every not in (None, 1):
            return int(FIX_DEFAULTS["hold"])
        return self.auto_hold

    @property
    def auto_hold(self) -> int:
        """The default hold of this scene (see :attr:`hold_every`), whatever ``fluid_hold``."""
        try:
            t_drag, dt = self.drag_relaxation_time, self.timestep
            top = min(AUTO_HOLD_MAX, int(AUTO_HOLD_FRACTION * t_drag / dt))
        except (ArithmeticError, ValueError):  # a scene validate refuses, naming the bad value
            return 1
        if not (t_drag > 0.0 and dt > 0.0):
            return 1
        divides = [self.update_every] + ([int(self.fluid_sample)] if self.fluid_sample is not None else [])
        return next((n for n in range(top, 1, -1) if all(m % n == 0 for m in divides)), 1)

    @property
    def hold_order(self) -> int:
        """How a held drag follows the grain between two evaluations (fix keyword
        ``holdlinear``): ``fluid_hold_order``, else the fix's default (0, held unchanged)."""
        return int(self.fluid_hold_order) if self.fluid_hold_order is not None else int(FIX_DEFAULTS["holdlinear"])

    @property
    def sample_offset(self) -> bool:
        """Whether the samples are taken ``hold_every`` steps before the multiples of the
        sample interval (fix keyword ``offset``): ``fluid_sample_offset``, else with the
        default hold whenever the sample interval is longer than the hold."""
        if self.fluid_sample_offset is not None:
            return bool(self.fluid_sample_offset)
        hold = self.hold_every
        return self.fluid_hold is None and hold > 1 and self.sample_every > hold

    @property
    def forces_every(self) -> int:
        """Steps between recomputations of the fluid at each grain (fix keyword ``forces``):
        ``fluid_forces_every``; else, with ``fluid_follow``, the solve interval (a grain is
        then recomputed on solves and when it moves); else the fix's default (every step)."""
        if self.fluid_forces_every is not None:
            return int(self.fluid_forces_every)
        return self.update_every if self.fluid_follow is not None else int(FIX_DEFAULTS["forces"])

    @property
    def skin(self) -> float:
        """Neighbour-list skin (d): ``neighbor_skin`` or the default for the regime."""
        if self.neighbor_skin is not None:
            return float(self.neighbor_skin)
        return 0.3 if self.density_ratio < 10.0 else 1.0

    @property
    def max_diameter(self) -> float:
        return 1.0 + self.polydispersity

    @property
    def min_diameter(self) -> float:
        return 1.0 - self.polydispersity

    @property
    def contact_time(self) -> float:
        """t_c of two mean grains (m* = 1/2), Sec. II.E."""
        return units.contact_time(self.stiffness, self.damping, 0.5)

    @property
    def drag_relaxation_time(self) -> float:
        """The shortest drag relaxation time t_d of the scene's grains (sqrt(d/g)): the
        smallest grain at its terminal slip w_s, where the drag balances the buoyant weight,
        so m/c = w_s/((1 - 1/s) g) (Eqs. 3-4)."""
        d = self.min_diameter
        a, b = math.sqrt(ColumnParams.cd_inf), math.sqrt(ColumnParams.Ru_c * self.viscosity / d)
        c = math.sqrt(4.0 / 3.0 * (self.density_ratio - 1.0) * d)  # C_d w^2 = (4/3)(s - 1) g d, Eqs. 3-4
        w_s = ((-b + math.sqrt(b * b + 4.0 * a * c)) / (2.0 * a)) ** 2 if a > 0 else (c / b) ** 2
        return w_s / (1.0 - 1.0 / self.density_ratio)

    @property
    def timestep(self) -> float:
        return self.contact_time / self.steps_per_contact

    @property
    def hop_allowance(self) -> float:
        """Room above the bed for grain hops, in d: 10 d plus a quarter of the drag
        length s d (Sec. III.C: the transport layer scales on s d for saltation,
        λ ≈ 50 d at s = 2000)."""
        return 10.0 + 0.25 * self.density_ratio

    @property
    def box_height(self) -> float:
        return self.height if self.height is not None else self.bed_depth + 2.0 * self.hop_allowance

    @property
    def mean_grain_volume(self) -> float:
        """E[π d³/6] for diameters uniform in [1-p, 1+p]."""
        a, b = self.min_diameter, self.max_diameter
        mean_d3 = (b**4 - a**4) / (4.0 * (b - a)) if b > a else a**3
        return math.pi / 6.0 * mean_d3

    @property
    def mean_disc_area(self) -> float:
        """E[π d²/4] for diameters uniform in [1-p, 1+p] (the footprint of a grain of a planar bed)."""
        a, b = self.min_diameter, self.max_diameter
        mean_d2 = (b**3 - a**3) / (3.0 * (b - a)) if b > a else a**2
        return math.pi / 4.0 * mean_d2

    @property
    def area(self) -> float:
        """Horizontal area A of the box (Eqs. 8-10, 29), d²."""
        return self.length * self.width

    @property
    def planar(self) -> bool:
        return self.geometry == "planar"

    def _grains_per_depth(self) -> float:
        packing = BED_PACKING_GUESS.get(self.geometry, BED_PACKING_GUESS["periodic"])
        if self.planar:
            return self.length * packing / self.mean_disc_area
        return self.area * packing / self.mean_grain_volume

    @property
    def n_grains(self) -> int:
        if self.bed_grains is not None:
            return int(self.bed_grains)
        return max(1, round(self.bed_depth * self._grains_per_depth()))

    @property
    def mobile_bed_depth(self) -> float:
        """Expected bed depth in d (from the number of grains when that is given)."""
        return self.n_grains / self._grains_per_depth()

    # ---- validation ----------------------------------------------------
    def validate(self) -> "Scene":
        """Check every value; raise :class:`SceneError` naming the first bad one."""
        def need(name, ok, allowed):
            if not ok:
                raise SceneError(name, getattr(self, name), allowed)

        need("geometry", self.geometry in GEOMETRIES, f"must be one of {', '.join(GEOMETRIES)}")
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None and f.name in ("height", "bed_grains", "bed_unit", "fluid_update", "fluid_sample",
                                        "frozen_depth",
                                        "grid_fraction", "fluid_window", "fluid_forces_every", "fluid_follow",
                                        "fluid_hold", "fluid_hold_order", "neighbor_skin") \
                    or f.name in ("geometry", "fluid_sample_offset"):
                continue
            need(f.name, _finite(v), "must be a finite number")
        need("density_ratio", self.density_ratio > 1.0, "must be > 1 (grains denser than the fluid)")
        need("shields", self.shields >= 0.0, "must be >= 0")
        need("reynolds", self.reynolds > 0.0, "must be > 0")
        need("stiffness", self.stiffness > 0.0, "must be > 0 (mg/d)")
        need("damping", self.damping >= 0.0, "must be >= 0 (m sqrt(g/d))")
        # underdamped for the lightest pair, so that a collision has a restitution at all
        m_small = self.min_diameter**3 / 2.0 if self.polydispersity < 1 else 0.0
        need("damping", m_small > 0 and self.stiffness / m_small > (self.damping / (2 * m_small)) ** 2,
             f"must leave the contact of the smallest pair underdamped (< {2 * math.sqrt(self.stiffness * m_small):.4g})")
        need("friction", self.friction >= 0.0, "must be >= 0")
        need("tangential_stiffness", 0.0 < self.tangential_stiffness <= 1.0, "must be in (0, 1] (k_t/k_n)")
        need("tangential_damping", 0.0 <= self.tangential_damping <= 1.0, "must be in [0, 1] (gamma_t/gamma_n)")
        need("polydispersity", 0.0 <= self.polydispersity < 0.5, "must be in [0, 0.5)")
        if self.planar:
            need("width", self.width >= math.pi / 4 * self.max_diameter,
                 f"must be >= pi/4 x the largest grain diameter = {math.pi / 4 * self.max_diameter:.4g} with "
                 "geometry planar (a slice through a row of the largest grains would have phi >= 1)")
        else:
            need("width", self.width >= 2.0 * self.max_diameter,
                 f"must be >= 2 x the largest grain diameter = {2 * self.max_diameter:g} with geometry periodic "
                 "(no grain may touch two periodic images of another: LIGGGHTS keeps one contact history "
                 "per partner)")
        need("length", self.length >= 4.0 * self.max_diameter,
             f"must be >= 4 largest diameters ({4 * self.max_diameter:g})")
        if self.bed_grains is not None:
            need("bed_grains", self.bed_grains >= 1 and float(self.bed_grains).is_integer(), "must be a whole number >= 1")
        need("bed_depth", self.bed_depth >= 2.0, "must be >= 2 (d)")
        if self.bed_unit is not None:
            need("bed_unit", self.bed_unit >= 20.0 * self.max_diameter,
                 f"must be None or >= 20 largest diameters ({20 * self.max_diameter:g} d)")
        need("column_depth", 1.0 <= self.column_depth <= self.mobile_bed_depth,
             f"must be in [1, bed depth {self.mobile_bed_depth:.3g}] (d)")
        min_height = self.mobile_bed_depth + self.hop_allowance
        if self.height is not None:
            need("height", self.height >= min_height,
                 f"must be >= bed depth + hop allowance = {min_height:.4g} d (10 d + s d/4 above the bed)")
        need("steps_per_contact", self.steps_per_contact >= 10.0, "must be >= 10")
        if self.grid_fraction is not None:
            need("grid_fraction", 0.0 < self.grid_fraction <= 1.0, "must be None or in (0, 1]")
        if self.fluid_window is not None:
            need("fluid_window", self.fluid_window >= 1.0, "must be None or >= 1 (blocks)")
        need("neighbor_skin", self.neighbor_skin is None or 0.05 <= self.neighbor_skin <= 2.0,
             "must be None or in [0.05, 2] (d)")
        if self.fluid_forces_every is not None:
            need("fluid_forces_every", self.fluid_forces_every >= 1 and float(self.fluid_forces_every).is_integer(),
                 "must be None or a whole number >= 1")
        if self.fluid_follow is not None:
            need("fluid_follow", 0.0 < self.fluid_follow <= 0.1, "must be None or in (0, 0.1] (d)")
        if self.fluid_hold is not None:
            need("fluid_hold", self.fluid_hold >= 1 and float(self.fluid_hold).is_integer(),
                 "must be None or a whole number >= 1")
            if self.fluid_hold > 1:
                need("fluid_hold", self.fluid_forces_every in (None, 1) and self.fluid_follow is None,
                     "must be None or 1 with fluid_forces_every or fluid_follow (two ways of applying the fluid "
                     "less often: choose one)")
        if self.fluid_hold_order is not None:
            need("fluid_hold_order", self.fluid_hold_order in (0, 1), "must be None, 0 or 1")
            need("fluid_hold_order", self.hold_every > 1, "has no effect without fluid_hold > 1: leave it None")
        if self.fluid_sample_offset is not None:
            need("fluid_sample_offset", isinstance(self.fluid_sample_offset, bool), "must be None, True or False")
            if self.fluid_sample_offset:
                need("fluid_sample_offset", self.hold_every > 1 and self.sample_every > self.hold_every,
                     f"needs a hold of more than one step and a sample interval longer than it (the samples "
                     f"are taken fluid_hold steps before its multiples): fluid_hold = {self.hold_every}, "
                     f"fluid_sample = {self.sample_every}")
        if self.frozen_depth is not None:
            need("frozen_depth", 1.0 <= self.frozen_depth < self.mobile_bed_depth,
                 f"must be None or in [1, bed depth {self.mobile_bed_depth:.3g}) (d below the surface)")
        need("fluid_update", self.update_every >= 1 and float(self.update_every).is_integer(),
             "must be a whole number >= 1")
        need("fluid_sample", self.sample_every >= 1 and float(self.sample_every).is_integer()
             and self.update_every % self.sample_every == 0, "must be a whole number dividing fluid_update")
        need("fluid_sample", self.sample_every % self.hold_every == 0,
             f"must be a multiple of fluid_hold = {self.hold_every} (the samples are taken by the evaluations)")
        need("seed", self.seed >= 1 and float(self.seed).is_integer(), "must be a whole number >= 1")
        # the drag is explicit in the grain velocity: its step (dt, or the hold) within HOLD_FRACTION t_d
        t_drag = self.drag_relaxation_time
        limit = HOLD_FRACTION * t_drag
        if self.timestep > limit:
            need("steps_per_contact", False,
                 f"the time step {self.timestep:.3g} sqrt(d/g) is more than {HOLD_FRACTION:g} x the drag relaxation "
                 f"time t_d = {t_drag:.3g} sqrt(d/g) of the smallest grain (an explicit drag step is unstable "
                 f"beyond t_d)")
        if self.hold_every > 1 and self.hold_every * self.timestep > FORCE_HOLD_FRACTION * t_drag:
            need("fluid_hold", False,
                 f"a hold of {self.hold_every} steps = {self.hold_every * self.timestep:.3g} sqrt(d/g) is more "
                 f"than {FORCE_HOLD_FRACTION:g} x the drag relaxation time t_d = {t_drag:.3g} sqrt(d/g) of the smallest "
                 f"grain (at most {max(1, int(FORCE_HOLD_FRACTION * t_drag / self.timestep))} steps)")
        if self.update_every * self.timestep > UPDATE_FRACTION * t_drag:
            warnings.warn(f"fluid_update = {self.update_every} solves the fluid every "
                          f"{self.update_every * self.timestep:.3g} sqrt(d/g), more than {UPDATE_FRACTION:g} x the drag "
                          f"relaxation time t_d = {t_drag:.3g} sqrt(d/g): the grains relax between solves and the "
                          "grain-fluid exchange holds on time average to ~2e-3 Theta only; fluid_update <= "
                          f"{max(1, int(UPDATE_FRACTION * t_drag / self.timestep))} (and fluid_sample dividing it) "
                          "keeps it to 1e-3 Theta", UserWarning, stacklevel=2)
        window = FIX_DEFAULTS["window"] if self.fluid_window is None else self.fluid_window
        if window > 1 and window * self.update_every * self.timestep > WINDOW_TIMES * t_drag:
            warnings.warn(f"fluid_window = {window:g} averages the grains over {window * self.update_every * self.timestep:.3g}"
                          f" sqrt(d/g), more than {WINDOW_TIMES:g} drag relaxation times t_d = {t_drag:.3g}: the column "
                          "lags transients (the grain-fluid exchange then misses by up to 15% of Theta until the flux "
                          "is steady)", UserWarning, stacklevel=2)
        held = self.fluid_forces_every is not None and self.fluid_forces_every > 1
        if self.shields > SKIPS_MAX_SHIELDS and (held or self.steps_per_contact < 50):
            warnings.warn(f"shields = {self.shields:g} with fluid_forces_every = {self.fluid_forces_every} and "
                          f"steps_per_contact = {self.steps_per_contact:g}: above Theta = {SKIPS_MAX_SHIELDS:g} these "
                          "skips cost the grain-fluid exchange a few per cent of Theta (4-6% at Theta = 3 against 1-2% "
                          "with fluid_forces_every = None, steps_per_contact = 50)", UserWarning, stacklevel=2)
        if self.geometry in UNSUPPORTED_GEOMETRY:
            warnings.warn(f"geometry = {self.geometry!r} is outside the supported range: "
                          f"{UNSUPPORTED_GEOMETRY[self.geometry]}", UserWarning, stacklevel=2)
        for name, (lo, hi, why) in SUPPORTED_RANGE.items():
            v = getattr(self, name)
            if not lo <= v <= hi:
                warnings.warn(f"{name} = {v!r} is outside the supported range [{lo:g}, {hi:g}]: {why}",
                              UserWarning, stacklevel=2)
        return self

    # ---- identity ------------------------------------------------------
    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Scene":
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise SceneError.unknown(unknown[0], d[unknown[0]], names)
        return cls(**d)

    def bed_dict(self) -> dict:
        """The parameters the settled bed depends on (it is prepared dry, so no fluid)."""
        keys = ("stiffness", "damping", "friction", "tangential_stiffness", "tangential_damping",
                "polydispersity", "geometry", "length", "width", "steps_per_contact", "seed", "bed_unit")
        d = {k: getattr(self, k) for k in keys}
        d["n_grains"] = self.n_grains
        d["box_height"] = self.box_height
        return d

    def bed_key(self) -> str:
        """Cache key of the settled bed."""
        blob = json.dumps(self.bed_dict(), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    def key(self) -> str:
        """Identity of the whole scene (run directories, sweep rows).  Parameters added after
        runs existed (:data:`KEY_OMITS_AT_DEFAULT`) are left out at their default, so that a
        scene that does not use them keeps the identity it had (its run directory, its sweep row)."""
        d = self.to_dict()
        # the hold by what it is: every step (None before the default hold, or 1) keeps the
        # identity of the runs made before it; the default hold names its N and samples
        # (2026-12-20: runs at the defaults made before are not resumed with it)
        if self.hold_every == 1:
            d["fluid_hold"] = None
        elif self.fluid_hold is None:
            d["fluid_hold_auto"] = [self.hold_every, self.sample_every]
        for name in KEY_OMITS_AT_DEFAULT:
            if d[name] is None:
                del d[name]
        # numerics named by what they resolve to, and only where that is not the scheme the
        # runs made before the parameter had, whether it is given or not: a hold to first
        # order (never resumed as a zero-order one), samples offset by the hold (the default
        # hold's from 2026-12-20 on)
        resolved = {"fluid_hold_order": self.hold_order if self.hold_every > 1 and self.hold_order != 0 else None,
                    "fluid_sample_offset": True if self.sample_offset else None}
        for name, value in resolved.items():
            d.pop(name, None)
            if value is not None:
                d[name] = value
        blob = json.dumps(d, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    @property
    def label(self) -> str:
        return f"s{self.density_ratio:g}_shields{self.shields:g}_Re{self.reynolds:g}"


#: With a target error, at least this many blocks are averaged (the blocking error of
#: fewer is itself too uncertain to stop on).
MIN_TARGET_BLOCKS = 8


@dataclass(frozen=True)
class RunControl:
    """How long a transport run lasts and what it records (times in √(d/g)).

    The run goes on in segments of ``segment_time`` until the flux is steady
    (see :func:`sedtrans.analysis.steady_start`), then for ``average_time`` more,
    and stops at ``max_time`` whatever happens.  With ``target_error`` set, it
    averages instead until the relative standard error of q_sat (by blocking) is
    at most that, over at least :data:`MIN_TARGET_BLOCKS` blocks and for at least
    ``min_average_time``, or until ``max_time``.  Per-grain snapshots are taken
    every ``snapshot_interval``: 14 per exchange time T_ex ~ 70 sqrt(d/g) (Sec. V.B),
    and the result keeps those of the steady window.
    """

    #: bed preparation, per stretch: a poured bed of 10 d comes to rest in one or two
    settle_time: float = 30.0
    #: the paper's run length (Sec. II.A: "typically 1000 sqrt(d/g)")
    max_time: float = 1000.0
    #: averaging after steadiness: about 3 exchange times T_ex ~ 70 (Sec. V.B)
    average_time: float = 200.0
    #: no steadiness test before this: the flux of a bed at rest rises in ~30 (bed load); in
    #: saltation it rises over ~80 and overshoots until ~150 (flat beds, 1000 d), and a drift
    #: test over a few blocks cannot see so slow a decay.  Chosen on
    #: the poured beds of layout 3, whose thickness step made the bed-load flux overshoot and
    #: relax for ~100 (200 d box) to ~500 (1000 d); on the flat beds of layout 4 the paper-size
    #: bed-load flux is level from t ~ 50 (50-sqrt(d/g) means 0.549-0.570 over t = 50-500 at
    #: t_c/50, while the surface coarsens and the bed compacts), README "Speed and accuracy"
    min_transient: float = 150.0
    #: a killed run loses at most one segment
    segment_time: float = 50.0
    #: block of the drift test and of the errors: several grain hops in water, one in air
    block_time: float = 5.0
    #: time series: well below the flux's correlation time (a few sqrt(d/g))
    timeseries_interval: float = 0.1
    #: fluid and grain profiles: each averages its interval
    profile_interval: float = 1.0
    #: per-grain snapshots: 14 per exchange time (Eq. 53)
    snapshot_interval: float = 5.0
    #: bins of the grain profiles (d): a tenth of the bed-load layer (~1 d, Fig. 7)
    profile_bin: float = 0.1
    #: MPI ranks per run
    nprocs: int = 1
    #: relative standard error of q_sat at which to stop averaging; None: average for
    #: average_time.  0.02: with the flux's slow fluctuations a smaller statistical error buys
    #: little.  Caution: the blocking error of a short window sees only the fast fluctuations;
    #: at 1000 d (s = 2, Theta = 0.3) 50 sqrt(d/g) means scatter by ~1.5% while it reports
    #: 0.3-0.6% (issue 9)
    target_error: float | None = 0.02
    #: with target_error: average for at least this long after steadiness, whatever the
    #: blocking error says (0: no minimum).  At 1000 d in bed load (s = 2, Theta = 0.3, flat
    #: beds, eight long runs on four beds) a window's mean is off the converged flux by 1.5%
    #: rms over 50 sqrt(d/g), 1.2% over 100, 1.0% over 150 and 0.9% over 200 (95% of windows
    #: within 2.9%, 2.6%, 2.3% and 2.0%; the worst 6.6%, 5.5%, 4.1% and 2.8%), while its
    #: blocking error says 0.3-0.7%: the flux wanders for up to ~250 sqrt(d/g), which a short
    #: window cannot see (README "Speed and accuracy")
    min_average_time: float = 200.0

    def __post_init__(self):
        _normalise_numbers(self)

    def validate(self) -> "RunControl":
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None and f.name == "target_error":
                continue
            if f.name == "min_average_time":
                if not (_finite(v) and v >= 0):
                    raise SceneError(f.name, v, "must be a finite number >= 0 (0: no minimum)")
                continue
            if not _finite(v) or v <= 0:
                raise SceneError(f.name, v, "must be a finite number > 0")
        if self.target_error is not None and not self.target_error < 1:
            raise SceneError("target_error", self.target_error, "must be in (0, 1) (a relative error)")
        if not float(self.nprocs).is_integer():
            raise SceneError("nprocs", self.nprocs, "must be a whole number >= 1")
        if self.average_time + self.min_transient > self.max_time:
            raise SceneError("max_time", self.max_time,
                             f"must be >= min_transient + average_time = {self.min_transient + self.average_time:g}")
        if self.block_time * 4 > self.average_time:
            raise SceneError("block_time", self.block_time, "must be <= average_time / 4 (at least 4 blocks)")
        for name in ("timeseries_interval", "profile_interval", "snapshot_interval"):
            if getattr(self, name) > self.segment_time:
                raise SceneError(name, getattr(self, name), f"must be <= segment_time = {self.segment_time:g}")
        return self

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)
