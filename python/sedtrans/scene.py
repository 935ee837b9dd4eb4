"""A scene: the paper's dimensionless numbers, the box and the contacts, with its numerics, validated.

A :class:`Scene` is everything that defines one transport simulation (Sec. II.E,
Table I): the physical scene (density ratio s = ρ_p/ρ_f, Shields number Θ of Eq. 27,
grain Reynolds number R_e of Eq. 28, contact parameters, polydispersity, box, seed)
and, in its field ``numerics``, how it is integrated (:class:`sedtrans.numerics.Numerics`:
time step, fluid grid and schedule, skin, deep bed; every choice left open is made by
:func:`sedtrans.numerics.resolve`, read as ``scene.resolved``).  Defaults are the
paper's.  Its identity (run directories, the bed cache) is :mod:`sedtrans.identity`.
:class:`RunControl` says how long to run and what to record.  Every value is checked
by :meth:`Scene.validate` before anything runs.

Outside Python (``--param NAME=VALUE``, sweep files, ``scene.json``, result files) a
scene is one flat table of names, physical and numerical together: :meth:`Scene.to_dict`,
:meth:`Scene.from_dict` and :meth:`Scene.replace` speak it.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import operator
import re
import warnings
from dataclasses import dataclass, field, fields

from . import column, forcing, identity, numerics, units
from .decks import template_parameters
from .numerics import Numerics, ResolvedNumerics, normalise_numbers

#: The contact defaults, declared once in inputs/contacts.in (with their reasons).
CONTACT_DEFAULTS = {k: float(v) for k, v in template_parameters("contacts.in").items()}

__all__ = ["SceneError", "Scene", "Numerics", "RunControl", "BED_PACKING_GUESS", "GEOMETRIES", "CONTACT_DEFAULTS",
           "SUPPORTED_RANGE", "UNSUPPORTED_GEOMETRY", "HOLD_FRACTION", "UPDATE_FRACTION", "FORCE_HOLD_FRACTION",
           "WINDOW_TIMES", "SKIPS_MAX_SHIELDS", "SKIPS_STEPS_PER_CONTACT", "FIX_OPTION_FIELDS", "RETIRED", "MOVED",
           "MIN_TARGET_BLOCKS"]

#: Packing used to turn a bed depth into a number of grains before the bed exists:
#: for ``periodic`` the volume fraction of a settled random packing of spheres
#: (0.55-0.6; Sec. II.D.2 quotes φ_b ≈ 0.6), for ``planar`` the area fraction of a
#: settled random packing of polydisperse discs (0.80-0.84).
BED_PACKING_GUESS = {"periodic": 0.58, "planar": 0.82}

#: The box geometries (see :class:`Scene`).
GEOMETRIES = ("planar", "periodic")

#: The supported range: where the stability map (``make stress``, docs/stress.csv) found
#: every check to hold.  :meth:`Scene.validate` warns (UserWarning, with the reason) about a
#: scene outside it; it still runs.  name -> (lowest, highest, what happens beyond).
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
#: Geometries outside the supported range, with the reason (warned about).
UNSUPPORTED_GEOMETRY: dict = {}  # both geometries are supported (the map's periodic cases pass)

#: The drag is explicit in the grain velocity, one time step at a time: dv/dt = -(v - u)/t_d
#: relaxes a perturbation in t_d/2 or faster (drag up to quadratic in the slip), so the step
#: must stay well below t_d.  Refused beyond this fraction of t_d (of the smallest grain, at
#: its terminal slip: m/c = w_s/((1 - 1/s) g)).
HOLD_FRACTION = 0.5
#: Fluid solves further apart than this fraction of t_d: the grains relax within a solve
#: interval, while the column takes their drag from the samples of the interval before, so
#: the exchange is conserved on time average only to ~2e-3 Theta (measured at 1.0 t_d,
#: s = 1.1, R_e = 0.5; at 0.2 t_d to 1e-6 Theta).  Warned about, with the largest interval within it.
UPDATE_FRACTION = 0.5
#: Evaluations of the held fluid force (``fluid_hold``) no further apart than this fraction of
#: t_d: between two, a transient of a grain's slip relaxes as forward Euler with step N dt, a
#: rate off by ~N dt/(2 t_d) (5% at this bound).  A steady slip is exact.  Refused beyond.
FORCE_HOLD_FRACTION = 0.1
#: The column averages the grain data over fluid_window solve intervals: longer than this
#: many t_d, it lags a transient (the exchange missed by 15% of Theta while the flux rose, at
#: 13 t_d; a steady state closes).  Warned about.
WINDOW_TIMES = 4.0
#: Above this Shields number fewer than SKIPS_STEPS_PER_CONTACT steps per contact cost the
#: grain-fluid exchange a few per cent of Theta: at Theta = 3 (12 d box) the grains received
#: 4-6% of Theta less than the column took at the defaults against 1-2% at t_c/50 with no
#: hold, and with solves every 10 steps -0.6% (defaults), -0.3% (no hold), -0.1% (no hold,
#: t_c/50).  Up to Theta = 0.5 it closes within 0.2% of Theta.  Warned about.
SKIPS_MAX_SHIELDS = 1.0
SKIPS_STEPS_PER_CONTACT = 50.0

#: The fix's options whose rules the solver checks (:func:`sedtrans.column.check_fix_options`):
#: fix keyword -> the numerics field that sets it.
FIX_OPTION_FIELDS = {"update": "fluid_update", "sample": "fluid_sample", "hold": "fluid_hold",
                     "window": "fluid_window"}

#: Scene parameters retired, with the reason; naming one is an error that says so.
RETIRED = {
    "fluid_forces_every": "it held the fluid at each grain (velocity and Archimedes force) for N steps while the "
                          "drag followed the grain, with a per-grain error that nothing bounds (a flying grain "
                          "keeps the fluid of N steps before); fluid_hold does the saving within 0.1 t_d",
    "fluid_follow": "it skipped the fluid lookups of grains that had not moved; the default hold (fluid_hold) "
                    "saves more, with an error bounded by the drag relaxation time",
    "fluid_hold_order": "the first-order hold biased the flux by -0.2% (paired windows at the paper's size); "
                        "a held force is held unchanged",
    "fluid_sample_offset": "the fix offsets the samples by itself, exactly when fluid_hold > 1 and fluid_sample "
                           "> fluid_hold",
}

#: Names of Scene attributes that moved: old name -> (where it is now, how to read it).  Read
#: through the old name they still work, with a DeprecationWarning naming the new place.
MOVED = {
    **{f.name: (f"scene.numerics.{f.name}", operator.attrgetter(f"numerics.{f.name}")) for f in fields(Numerics)},
    **{name: (f"scene.resolved.{name}", operator.attrgetter(f"resolved.{name}"))
       for name in ("timestep", "update_every", "sample_every", "hold_every", "skin")},
    "auto_hold": ("sedtrans.numerics.auto_hold(scene)", numerics.auto_hold),
}
_NUMERICS_FIELDS = tuple(f.name for f in fields(Numerics))
#: What a scene derived from a retired parameter, retired with it.
_RETIRED_DERIVED = {"forces_every": "fluid_forces_every", "hold_order": "fluid_hold_order",
                    "sample_offset": "fluid_sample_offset"}


class SceneError(ValueError):
    """A parameter is out of its allowed range; the message names it, its value and the range."""

    def __init__(self, name: str, value, allowed: str, message: str | None = None):
        super().__init__(message or f"{name} = {value!r} is out of range: {allowed}")
        self.name, self.value, self.allowed = name, value, allowed

    @classmethod
    def unknown(cls, name: str, value, known) -> "SceneError":
        return cls(name, value, "", f"unknown parameter {name} = {value!r}; known: {', '.join(sorted(known))}")

    @classmethod
    def retired(cls, name: str, value) -> "SceneError":
        return cls(name, value, "", f"{name} = {value!r}: the parameter {name} was retired ({RETIRED[name]}); "
                                    "leave it out")


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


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
    seed : int
        Seed of the random bed (diameters and initial positions).
    forcing : str
        The driving Shields number as a function of time (:mod:`sedtrans.forcing`): ``""``
        (default, the paper's) steady at ``shields``; ``"step T THETA"``, ``"ramp T0 T1 THETA"``,
        ``"periodic PERIOD AMPLITUDE [PHASE]"`` or ``"table t1 THETA1 t2 THETA2 ..."``, times in
        sqrt(d/g) from the start of the transport run.  The fix applies it at every fluid solve.
    fluctuations : bool
        Whether the grains see the turbulent fluctuations of the fluid velocity, u(z) + u′
        (fix rans/column's ``fluctuations on``: an Ornstein-Uhlenbeck model with σ and T_L from
        the mixing length, ``fix_rans_column/rans_column_fluct.h``, :mod:`sedtrans.fluct`).
        Default False: the paper's mean flow.
    fluctuation_seed : int
        The fluctuations' seed (a whole number in [0, 2^64)): another seed, another realisation
        on the same bed.  Used only with ``fluctuations``.
    lid : bool or None
        Whether a lid at the top of the box keeps the grains in it: fix rans/column's ``lid``
        at the column top, a frictionless, elastic reflection of each grain centre that rises
        above it (no horizontal momentum exchanged: the free surface of a channel as its grains
        see it).  Default None: a lid exactly when the grains see the fluctuations
        (:attr:`has_lid`), which can carry any grain to the top of the box (suspension;
        measured: s = 2, Θ = 0.3 in the default 100 d box lost a grain through the top after
        ~200 √(d/g)); without them the paper's box, open at the top (its grains never reach
        it).  True or False forces it.
    numerics : Numerics
        How the scene is integrated (:class:`sedtrans.numerics.Numerics`; its fields are
        named in the flat table of :meth:`to_dict` and ``--param`` like the others).

    Examples
    --------
    >>> scene = Scene(density_ratio=2.0, shields=0.3, length=120.0)
    >>> scene.replace(fluid_hold=1).resolved.hold_every      # the paper's every-step scheme
    1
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
    seed: int = 1
    forcing: str = ""  # steady: the paper's constant u_*
    fluctuations: bool = False  # the paper's mean flow: a grain sees u(z) only
    fluctuation_seed: int = 1  # any whole number will do: 1, as the bed's seed
    lid: bool | None = None  # a lid with the fluctuations, else the paper's open top
    numerics: Numerics = field(default_factory=Numerics)

    def __post_init__(self):
        normalise_numbers(self)

    def __getattr__(self, name: str):
        # only for names normal lookup does not find: the moved ones and the retired ones
        if name in MOVED:
            where, read = MOVED[name]
            warnings.warn(f"Scene.{name} is deprecated: read {where}", DeprecationWarning, stacklevel=2)
            return read(self)
        knob = _RETIRED_DERIVED.get(name, name)
        if knob in RETIRED:
            raise AttributeError(f"Scene.{name} was retired" + (f" with {knob}" if knob != name else "")
                                 + f": {RETIRED[knob]}")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @functools.cached_property
    def resolved(self) -> ResolvedNumerics:
        """The numerics this scene's runs use, every choice made (:func:`sedtrans.numerics.resolve`)."""
        return numerics.resolve(self)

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
    def has_lid(self) -> bool:
        """Whether the run has the lid: ``lid``, or when None, ``fluctuations``."""
        return self.fluctuations if self.lid is None else self.lid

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
        d, params = self.min_diameter, column.ColumnParams
        a, b = math.sqrt(params.cd_inf), math.sqrt(params.Ru_c * self.viscosity / d)
        c = math.sqrt(4.0 / 3.0 * (self.density_ratio - 1.0) * d)  # C_d w^2 = (4/3)(s - 1) g d, Eqs. 3-4
        w_s = ((-b + math.sqrt(b * b + 4.0 * a * c)) / (2.0 * a)) ** 2 if a > 0 else (c / b) ** 2
        return w_s / (1.0 - 1.0 / self.density_ratio)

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
    def _value(self, name: str):
        """A parameter's value by its flat name (physical or numerical)."""
        return getattr(self.numerics, name) if name in _NUMERICS_FIELDS else getattr(self, name)

    def validate(self) -> "Scene":
        """Check every value; raise :class:`SceneError` naming the first bad one."""
        def need(name, ok, allowed):
            if not ok:
                raise SceneError(name, self._value(name), allowed)

        n, r = self.numerics, self.resolved
        need("geometry", self.geometry in GEOMETRIES, f"must be one of {', '.join(GEOMETRIES)}")
        optional = {"height", "bed_grains", *(f.name for f in fields(Numerics) if "None" in str(f.type))}
        for name in self.to_dict():
            v = self._value(name)
            if name in ("geometry", "forcing", "fluid_inertia", "fluctuations", "lid") or (v is None and name in optional):
                continue
            need(name, _finite(v), "must be a finite number")
        need("density_ratio", self.density_ratio > 1.0, "must be > 1 (grains denser than the fluid)")
        need("shields", self.shields >= 0.0, "must be >= 0")
        need("forcing", isinstance(self.forcing, str), "must be a string (sedtrans.forcing)")
        try:
            forcing.parse(self.forcing, self.shields)
        except forcing.ForcingError as e:
            raise SceneError("forcing", self.forcing, str(e), f"forcing = {self.forcing!r} is refused: {e}") from None
        need("fluid_inertia", isinstance(n.fluid_inertia, bool), "must be true or false")
        need("fluctuations", isinstance(self.fluctuations, bool), "must be true or false")
        need("lid", self.lid is None or isinstance(self.lid, bool), "must be true, false or None (with the "
             "fluctuations)")
        need("fluctuation_seed", float(self.fluctuation_seed).is_integer() and 0 <= self.fluctuation_seed < 2**64,
             "must be a whole number in [0, 2^64) (fix rans/column: fluctuations on SEED)")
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
        if n.bed_unit is not None:
            need("bed_unit", n.bed_unit >= 20.0 * self.max_diameter,
                 f"must be None or >= 20 largest diameters ({20 * self.max_diameter:g} d)")
        need("column_depth", 1.0 <= n.column_depth <= self.mobile_bed_depth,
             f"must be in [1, bed depth {self.mobile_bed_depth:.3g}] (d)")
        min_height = self.mobile_bed_depth + self.hop_allowance
        if self.height is not None:
            need("height", self.height >= min_height,
                 f"must be >= bed depth + hop allowance = {min_height:.4g} d (10 d + s d/4 above the bed)")
        need("steps_per_contact", n.steps_per_contact >= 10.0, "must be >= 10")
        if n.grid_fraction is not None:
            need("grid_fraction", 0.0 < n.grid_fraction <= 1.0, "must be None or in (0, 1]")
        need("neighbor_skin", n.neighbor_skin is None or 0.05 <= n.neighbor_skin <= 2.0,
             "must be None or in [0.05, 2] (d)")
        if n.frozen_depth is not None:
            need("frozen_depth", 1.0 <= n.frozen_depth < self.mobile_bed_depth,
                 f"must be None or in [1, bed depth {self.mobile_bed_depth:.3g}) (d below the surface)")
        for name in ("fluid_update", "fluid_sample", "fluid_hold"):
            v = getattr(n, name)
            need(name, v is None or float(v).is_integer(), "must be None or a whole number")
        # the rules between the fix's options: the solver's own copy (fix rans/column applies it too)
        problem = column.check_fix_options(r.update_every, r.sample_every, r.hold_every, r.window)
        if problem:
            # the message names the keywords of its rule: blame the first whose field was given
            named = [FIX_OPTION_FIELDS[w] for w in re.findall(r"[a-z]+", problem) if w in FIX_OPTION_FIELDS]
            blamed = next((f for f in named if getattr(n, f) is not None), named[0] if named else "fluid_update")
            raise SceneError(blamed, getattr(n, blamed), problem,
                             f"{blamed} = {getattr(n, blamed)!r} is out of range (fix rans/column: {problem})")
        need("seed", self.seed >= 1 and float(self.seed).is_integer(), "must be a whole number >= 1")
        # the drag is explicit in the grain velocity: its step (dt, or the hold) within HOLD_FRACTION t_d
        t_drag, dt = self.drag_relaxation_time, r.timestep
        if dt > HOLD_FRACTION * t_drag:
            need("steps_per_contact", False,
                 f"the time step {dt:.3g} sqrt(d/g) is more than {HOLD_FRACTION:g} x the drag relaxation "
                 f"time t_d = {t_drag:.3g} sqrt(d/g) of the smallest grain (an explicit drag step is unstable "
                 f"beyond t_d)")
        if r.hold_every > 1 and r.hold_every * dt > FORCE_HOLD_FRACTION * t_drag:
            need("fluid_hold", False,
                 f"a hold of {r.hold_every} steps = {r.hold_every * dt:.3g} sqrt(d/g) is more "
                 f"than {FORCE_HOLD_FRACTION:g} x the drag relaxation time t_d = {t_drag:.3g} sqrt(d/g) of the smallest "
                 f"grain (at most {max(1, int(FORCE_HOLD_FRACTION * t_drag / dt))} steps)")
        if r.update_every * dt > UPDATE_FRACTION * t_drag:
            warnings.warn(f"fluid_update = {r.update_every} solves the fluid every "
                          f"{r.update_every * dt:.3g} sqrt(d/g), more than {UPDATE_FRACTION:g} x the drag "
                          f"relaxation time t_d = {t_drag:.3g} sqrt(d/g): the grains relax between solves and the "
                          "grain-fluid exchange holds on time average to ~2e-3 Theta only; fluid_update <= "
                          f"{max(1, int(UPDATE_FRACTION * t_drag / dt))} (and fluid_sample dividing it) "
                          "keeps it to 1e-3 Theta", UserWarning, stacklevel=2)
        if r.window > 1 and r.window * r.update_every * dt > WINDOW_TIMES * t_drag:
            warnings.warn(f"fluid_window = {r.window:g} averages the grains over {r.window * r.update_every * dt:.3g}"
                          f" sqrt(d/g), more than {WINDOW_TIMES:g} drag relaxation times t_d = {t_drag:.3g}: the column "
                          "lags transients (the grain-fluid exchange then misses by up to 15% of Theta until the flux "
                          "is steady)", UserWarning, stacklevel=2)
        if self.shields > SKIPS_MAX_SHIELDS and n.steps_per_contact < SKIPS_STEPS_PER_CONTACT:
            warnings.warn(f"shields = {self.shields:g} with steps_per_contact = {n.steps_per_contact:g}: above "
                          f"Theta = {SKIPS_MAX_SHIELDS:g} fewer than {SKIPS_STEPS_PER_CONTACT:g} steps per contact "
                          "cost the grain-fluid exchange a few per cent of Theta (4-6% at Theta = 3 against 1-2% "
                          f"with steps_per_contact = {SKIPS_STEPS_PER_CONTACT:g} and fluid_hold = 1)", UserWarning,
                          stacklevel=2)
        if self.geometry in UNSUPPORTED_GEOMETRY:
            warnings.warn(f"geometry = {self.geometry!r} is outside the supported range: "
                          f"{UNSUPPORTED_GEOMETRY[self.geometry]}", UserWarning, stacklevel=2)
        for name, (lo, hi, why) in SUPPORTED_RANGE.items():
            v = getattr(self, name)
            if not lo <= v <= hi:
                warnings.warn(f"{name} = {v!r} is outside the supported range [{lo:g}, {hi:g}]: {why}",
                              UserWarning, stacklevel=2)
        top = forcing.largest_shields(self.forcing, self.shields)
        if top > self.shields:  # what the forcing drives, against the same range
            driven = {"shields": top, "shear_velocity": units.shear_velocity(self.density_ratio, top)}
            for name, v in driven.items():
                lo, hi, why = SUPPORTED_RANGE.get(name, (-math.inf, math.inf, ""))
                if not lo <= v <= hi and lo <= getattr(self, name) <= hi:
                    warnings.warn(f"forcing = {self.forcing!r} drives {name} up to {v:.4g}, outside the supported "
                                  f"range [{lo:g}, {hi:g}]: {why}", UserWarning, stacklevel=2)
        return self

    # ---- the flat table of values, identity ----------------------------
    def to_dict(self) -> dict:
        """Every parameter by its name, the physical ones and those of :attr:`numerics` in one
        flat table (what ``--param``, sweep files, ``scene.json`` and result files hold)."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "numerics"}
        d.update(dataclasses.asdict(self.numerics))
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Scene":
        """The scene of a flat table of values (:meth:`to_dict`); a ``numerics`` entry (a
        :class:`Numerics` or a table of its fields) is taken too.  An unknown or retired
        name is refused by name."""
        d = dict(d)
        nested = d.pop("numerics", None)
        num = dataclasses.asdict(nested) if isinstance(nested, Numerics) else dict(nested or {})
        physical = {f.name for f in fields(cls)} - {"numerics"}
        for name, value in {**d, **num}.items():
            if name in RETIRED:
                raise SceneError.retired(name, value)
            if name not in physical and name not in _NUMERICS_FIELDS:
                raise SceneError.unknown(name, value, physical | set(_NUMERICS_FIELDS))
        num.update({k: d.pop(k) for k in list(d) if k in _NUMERICS_FIELDS})
        return cls(**d, numerics=Numerics(**num))

    def replace(self, **values) -> "Scene":
        """This scene with some values changed, by their flat names (physical or numerical)."""
        return Scene.from_dict({**self.to_dict(), **values})

    def bed_dict(self) -> dict:
        """The parameters the settled bed depends on (:func:`sedtrans.identity.bed_dict`)."""
        return identity.bed_dict(self)

    def bed_key(self) -> str:
        """Cache key of the settled bed (:func:`sedtrans.identity.bed_key`)."""
        return identity.bed_key(self)

    def key(self) -> str:
        """Identity of the scene's run (:func:`sedtrans.identity.key`)."""
        return identity.key(self)

    @property
    def label(self) -> str:
        return f"s{self.density_ratio:g}_shields{self.shields:g}_Re{self.reynolds:g}"


def _accept_moved_names(init):
    """``Scene(..., fluid_hold=10)`` and ``dataclasses.replace(scene, fluid_hold=10)``, from
    before the numerics had their own class: the numerical names are taken into ``numerics``
    with a DeprecationWarning; a retired name is refused."""
    @functools.wraps(init)
    def __init__(self, *args, numerics: Numerics | None = None, **kw):
        for name in kw:
            if name in RETIRED:
                raise SceneError.retired(name, kw[name])
        moved = {name: kw.pop(name) for name in list(kw) if name in _NUMERICS_FIELDS}
        if moved:
            warnings.warn(f"Scene({', '.join(f'{k}=...' for k in moved)}) is deprecated: "
                          f"{', '.join(moved)} {'is a field' if len(moved) == 1 else 'are fields'} of Scene.numerics "
                          "now: write Scene(..., numerics=Numerics(...)), scene.replace(...) or Scene.from_dict(...)",
                          DeprecationWarning, stacklevel=2)
        numerics = numerics if numerics is not None else Numerics()
        init(self, *args, numerics=dataclasses.replace(numerics, **moved) if moved else numerics, **kw)
    return __init__


Scene.__init__ = _accept_moved_names(Scene.__init__)


#: With a target error, at least this many blocks are averaged (the blocking error of
#: fewer is itself too uncertain to stop on).
MIN_TARGET_BLOCKS = 8


@dataclass(frozen=True)
class RunControl:
    """How long a transport run lasts and what it records (times in √(d/g)).

    The run goes on in segments of ``segment_time`` until the flux is steady
    (see :func:`sedtrans.analysis.steady_start`), then for ``average_time`` more,
    and stops at ``max_time`` whatever happens.  With ``target_error`` set, it
    averages instead until the relative standard error of q_sat has reached its
    blocking plateau (:mod:`sedtrans.blocking`) and is at most that, over at least
    :data:`MIN_TARGET_BLOCKS` blocks and for at least ``min_average_time``, or until
    ``max_time``; a plateau needs ~320 correlation times of the flux, more than
    ``max_time`` at the paper's defaults, so such a run goes on to ``max_time``.  Per-grain snapshots are taken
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
    #: t_c/50, while the surface coarsens and the bed compacts): docs/accuracy.md, "150 sqrt(d/g) of transient"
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
    #: little.  It stops a run only on a plateau of the blocking error: without one the error
    #: is a lower bound (docs/accuracy.md, "How long to average")
    target_error: float | None = 0.02
    #: with target_error: average for at least this long after steadiness, whatever the
    #: blocking error says (0: no minimum).  At 1000 d in bed load (s = 2, Theta = 0.3, flat
    #: beds, eight long runs on four beds) a window's mean is off the converged flux by 1.5%
    #: rms over 50 sqrt(d/g), 1.2% over 100, 1.0% over 150 and 0.9% over 200 (95% of windows
    #: within 2.9%, 2.6%, 2.3% and 2.0%; the worst 6.6%, 5.5%, 4.1% and 2.8%), while its
    #: blocking error of fixed 5 sqrt(d/g) blocks said 0.3-0.7%: the flux wanders for up to
    #: ~250 sqrt(d/g), which a short window cannot see (docs/accuracy.md, "How long to average")
    min_average_time: float = 200.0

    def __post_init__(self):
        normalise_numbers(self)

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


#: Module constants that moved to :mod:`sedtrans.numerics` (read here with a DeprecationWarning).
_MOVED_CONSTANTS = ("AUTO_HOLD_FRACTION", "AUTO_HOLD_MAX", "AUTO_SAMPLE_MAX")


def __getattr__(name: str):
    if name in _MOVED_CONSTANTS:
        warnings.warn(f"sedtrans.scene.{name} is deprecated: it is sedtrans.numerics.{name}", DeprecationWarning,
                      stacklevel=2)
        return getattr(numerics, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
