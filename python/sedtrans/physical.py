"""Scenes in physical units: presets of sand and fluid, the map to (s, Θ, R_e), SI output.

A user who starts from a sand (mean diameter d, grain density ρ_p), a fluid
(density ρ_f, kinematic viscosity ν), gravity g and a shear velocity u_* (or a
Shields number Θ) describes a :class:`PhysicalScene`; it maps to the paper's
dimensionless numbers through :class:`sedtrans.units.PhysicalScale`:

- s = ρ_p / ρ_f,
- Θ = ρ_f u_*² / ((ρ_p − ρ_f) g d)   (Eq. 27),
- R_e = (d/ν) √((s − 1) g d)         (Eq. 28),

and a result in code units (Table I: d, g, ρ_p) converts back to SI with
:func:`to_si`, driven by the ``units`` attribute that every summary dataset of
``result.h5`` carries.  The physical values are checked first (each finite and
positive, named with its unit), then the dimensionless scene is checked by
:meth:`sedtrans.scene.Scene.validate`, whose refusal of a dimensionless number
is restated in terms of the physical quantities that made it.

Equation numbers refer to Durán, Andreotti & Claudin, Phys. Fluids 24, 103306
(2012).
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Mapping

import numpy as np

from . import forcing, units
from .results import annotate_result, read_result
from .scene import Scene, SceneError
from .units import PhysicalScale

__all__ = ["Preset", "PRESETS", "sutherland_viscosity", "PhysicalScene", "PHYSICAL_UNITS",
           "split_values", "scene_from_values", "to_si", "from_si", "flux_packing", "summary_si", "SI_UNITS", "write_record",
           "result_si", "scale_of"]


def sutherland_viscosity(temperature: float, mu0: float, t0: float, s: float) -> float:
    """Dynamic viscosity μ(T) [Pa s] of a dilute gas by Sutherland's law.

    Notes
    -----
    μ = μ_0 (T/T_0)^{3/2} (T_0 + S)/(T + S) (F. M. White, *Viscous Fluid Flow*,
    3rd ed., McGraw-Hill 2006, Eq. 1-36, constants in its Table 1-2).
    """
    return mu0 * (temperature / t0) ** 1.5 * (t0 + s) / (temperature + s)


#: Sutherland constants of CO2 (White 2006, Table 1-2): μ_0 = 1.370e-5 Pa s at 273 K, S = 222 K.
_CO2 = {"mu0": 1.370e-5, "t0": 273.0, "s": 222.0}


@dataclass(frozen=True)
class Preset:
    """A sand in a fluid under a gravity, in SI, with the source of each value."""

    name: str
    description: str
    grain_density: float        # kg/m^3
    fluid_density: float        # kg/m^3
    kinematic_viscosity: float  # m^2/s
    gravity: float              # m/s^2
    source: str


_QUARTZ = "quartz grains, rho_p = 2650 kg/m^3 (R. Soulsby, Dynamics of Marine Sands, Thomas Telford 1997, Sec. 2)"
_BASALT = "basaltic grains, rho_p = 3000 kg/m^3 (the middle of the 2900-3100 kg/m^3 of basalt)"

#: The presets, by name.  A preset fixes the materials and gravity; the grain
#: diameter and u_* (or Θ) are the user's.
PRESETS: dict[str, Preset] = {p.name: p for p in (
    Preset("quartz-water", "quartz sand in water at 20 C on Earth",
           grain_density=2650.0, fluid_density=998.2, kinematic_viscosity=1.0016e-3 / 998.2, gravity=9.81,
           source=f"{_QUARTZ}; water at 20 C and 101.325 kPa: rho_f = 998.2 kg/m^3, mu = 1.0016e-3 Pa s "
                  "(IAPWS 2008 release on the viscosity of ordinary water), nu = mu/rho_f; g = 9.81 m/s^2"),
    Preset("quartz-air", "quartz sand in air at sea level on Earth",
           grain_density=2650.0, fluid_density=1.2250, kinematic_viscosity=1.7894e-5 / 1.2250, gravity=9.80665,
           source=f"{_QUARTZ}; air at sea level, 288.15 K: rho_f = 1.2250 kg/m^3, mu = 1.7894e-5 Pa s, "
                  "g = 9.80665 m/s^2 (U.S. Standard Atmosphere 1976), nu = mu/rho_f"),
    Preset("basalt-mars", "basaltic sand in the CO2 atmosphere of Mars",
           grain_density=3000.0, fluid_density=0.020,
           kinematic_viscosity=sutherland_viscosity(210.0, **_CO2) / 0.020, gravity=3.71,
           source=f"{_BASALT}; Mars surface: g = 3.71 m/s^2, atmospheric density ~0.020 kg/m^3, mean temperature "
                  "~210 K (NASA NSSDCA Mars Fact Sheet); nu = mu/rho_f with mu of CO2 at 210 K by Sutherland's law "
                  "(White, Viscous Fluid Flow 2006, Table 1-2) = 1.06e-5 Pa s"),
    Preset("basalt-venus", "basaltic sand in the dense CO2 atmosphere of Venus",
           grain_density=3000.0, fluid_density=65.0,
           kinematic_viscosity=sutherland_viscosity(737.0, **_CO2) / 65.0, gravity=8.87,
           source=f"{_BASALT}; Venus surface: g = 8.87 m/s^2, atmospheric density ~65 kg/m^3, mean temperature "
                  "737 K (NASA NSSDCA Venus Fact Sheet); nu = mu/rho_f with mu of CO2 at 737 K by Sutherland's law "
                  "(dilute-gas value, White 2006, Table 1-2) = 3.14e-5 Pa s"),
)}

#: Physical inputs and their SI units.  ``shields`` may stand instead of ``shear_velocity``.
PHYSICAL_UNITS = {"grain_diameter": "m", "grain_density": "kg/m^3", "fluid_density": "kg/m^3",
                  "kinematic_viscosity": "m^2/s", "gravity": "m/s^2", "shear_velocity": "m/s"}
#: How each input is called in messages.
_SPOKEN = {"grain_diameter": "grain diameter", "grain_density": "grain density", "fluid_density": "fluid density",
           "kinematic_viscosity": "kinematic viscosity", "gravity": "gravity", "shear_velocity": "shear velocity u_*",
           "shields": "Shields number"}
_PHYSICAL_KEYS = {"preset", "forcing_si", *PHYSICAL_UNITS}


def _say(name: str, value) -> str:
    unit = PHYSICAL_UNITS.get(name, "")
    return f"{_SPOKEN[name]} {value:.4g}{' ' + unit if unit else ''}"


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@dataclass(frozen=True)
class PhysicalScene:
    """A sand, a fluid, gravity and the flow strength in SI.

    Parameters
    ----------
    grain_diameter : float
        Mean grain diameter d [m]: the code unit of length.
    grain_density, fluid_density : float
        ρ_p and ρ_f [kg/m³].
    kinematic_viscosity : float
        ν [m²/s].
    gravity : float
        g [m/s²].
    shear_velocity : float, optional
        u_* [m/s]; exactly one of ``shear_velocity`` and ``shields`` is given.
    shields : float, optional
        Θ of Eq. 27 instead of u_*.
    preset : str, optional
        The name of the :data:`PRESETS` entry the materials came from (recorded only).
    forcing_si : str, optional
        The driving u_* as a function of time in SI (:func:`sedtrans.forcing.from_si`: times
        in s, u_* in m/s, e.g. ``"step 2.5 0.045"``); it becomes the scene's ``forcing`` in
        code units.  Empty: steady at ``shear_velocity`` (or ``shields``).
    """

    grain_diameter: float
    grain_density: float
    fluid_density: float
    kinematic_viscosity: float
    gravity: float
    shear_velocity: float | None = None
    shields: float | None = None
    preset: str | None = None
    forcing_si: str = ""

    @classmethod
    def from_values(cls, values: Mapping) -> "PhysicalScene":
        """From a preset name (``preset``) and/or explicit values, which take precedence."""
        values = dict(values)
        name = values.pop("preset", None)
        merged = {}
        if name is not None:
            if name not in PRESETS:
                raise SceneError("preset", name, "", f"unknown preset {name!r}; known: {', '.join(PRESETS)}")
            p = PRESETS[name]
            merged = {k: getattr(p, k) for k in ("grain_density", "fluid_density", "kinematic_viscosity", "gravity")}
        merged.update({k: v for k, v in values.items() if v is not None})
        known = {f.name for f in fields(cls)} - {"preset"}
        unknown = sorted(set(merged) - known)
        if unknown:
            raise SceneError.unknown(unknown[0], merged[unknown[0]], known)
        missing = [k for k in ("grain_diameter", "grain_density", "fluid_density", "kinematic_viscosity", "gravity")
                   if k not in merged]
        if missing:
            raise SceneError(missing[0], None, "", f"a scene in physical units needs the {_SPOKEN[missing[0]]} "
                             f"({missing[0]}, in {PHYSICAL_UNITS[missing[0]]})" +
                             ("" if name else "; a --preset gives the densities, viscosity and gravity"))
        if ("shear_velocity" in merged) == ("shields" in merged):
            raise SceneError("shear_velocity", merged.get("shear_velocity"), "",
                             "a scene in physical units needs exactly one of the shear velocity u_* "
                             "(shear_velocity, in m/s) and the Shields number (shields)")
        return cls(**merged, preset=name).validate()

    def validate(self) -> "PhysicalScene":
        """Each physical value finite and > 0 (u_* and Θ >= 0); raise :class:`SceneError` naming it."""
        for name in PHYSICAL_UNITS:
            v = getattr(self, name)
            if name == "shear_velocity" and v is None:
                continue
            zero_ok = name == "shear_velocity"
            if not _finite(v) or v < 0 or (v == 0 and not zero_ok):
                unit = PHYSICAL_UNITS[name]
                raise SceneError(name, v, "", f"{_SPOKEN[name]} = {v!r} {unit} is out of range: must be a finite "
                                 f"number {'>= 0' if zero_ok else '> 0'} ({unit})")
        if self.shields is not None and (not _finite(self.shields) or self.shields < 0):
            raise SceneError("shields", self.shields, "must be a finite number >= 0")
        if not isinstance(self.forcing_si, str):
            raise SceneError("forcing_si", self.forcing_si, "", f"forcing_si = {self.forcing_si!r} must be a string "
                             "(times in s, u_* in m/s: sedtrans.forcing.from_si)")
        if self.density_ratio > 1.0:  # else Scene's rule on s speaks first (scene)
            self.forcing_code()
        return self

    def forcing_code(self) -> str:
        """``forcing_si`` as the scene's ``forcing`` in code units (t in √(d/g), Θ of Eq. 27)."""
        sc = self.scale
        rho = (self.grain_density - self.fluid_density) * self.gravity * self.grain_diameter
        try:
            return forcing.from_si(self.forcing_si, sc.time, lambda u: self.fluid_density * u * u / rho)
        except forcing.ForcingError as e:
            raise SceneError("forcing_si", self.forcing_si, "", str(e)) from None

    @property
    def scale(self) -> PhysicalScale:
        """The code units in SI (Table I): d, g, ρ_p."""
        return PhysicalScale(d=self.grain_diameter, g=self.gravity, rho_p=self.grain_density)

    @property
    def density_ratio(self) -> float:
        """s = ρ_p/ρ_f."""
        return self.grain_density / self.fluid_density

    def dimensionless(self) -> dict:
        """(s, Θ, R_e) of Eqs. 27-28; Θ and R_e are NaN when s <= 1 (no buoyancy-free weight)."""
        s = self.density_ratio
        if s <= 1.0:
            return {"density_ratio": s, "shields": math.nan, "reynolds": math.nan}
        sc = self.scale
        ustar = self.shear_velocity if self.shear_velocity is not None else self.ustar_from_shields()
        dims = sc.dimensionless(rho_f=self.fluid_density, nu=self.kinematic_viscosity, ustar=ustar)
        if self.shields is not None:
            dims["shields"] = float(self.shields)  # exact, not through u_* and back
        return dims

    def ustar_from_shields(self) -> float:
        """u_* [m/s] from Θ by Eq. 27."""
        return math.sqrt(self.shields * (self.grain_density - self.fluid_density) * self.gravity
                         * self.grain_diameter / self.fluid_density)

    def scene(self, **params) -> Scene:
        """The validated :class:`Scene` of these physical values, with any other scene
        parameters in ``params`` (code units).  A dimensionless number that
        :meth:`Scene.validate` refuses is named with the physical values that made it."""
        for k in ("density_ratio", "shields", "reynolds") + (("forcing",) if self.forcing_si else ()):
            if k in params:
                raise SceneError(k, params[k], "", f"{k} = {params[k]!r} given together with a scene in physical "
                                 f"units, which sets it; give one or the other")
        dims = self.dimensionless()
        s = dims["density_ratio"]
        trial = {**params, **dims}
        if self.forcing_si and s > 1.0:
            trial["forcing"] = self.forcing_code()
        if s <= 1.0:  # let Scene's rule on s speak first: Θ and R_e do not exist then
            trial.update(shields=0.0, reynolds=1.0)
        try:
            return Scene.from_dict(trial).validate()
        except SceneError as exc:
            raise self._restate(exc, dims) from None

    def _restate(self, exc: SceneError, dims: dict) -> SceneError:
        s, theta, re = dims["density_ratio"], dims["shields"], dims["reynolds"]
        why = exc.allowed or str(exc)
        if exc.name == "density_ratio":
            msg = (f"{_say('fluid_density', self.fluid_density)} and {_say('grain_density', self.grain_density)} "
                   f"give s = rho_p/rho_f = {s:.4g}: density_ratio {why}")
        elif exc.name == "shields":
            src = (_say("shields", self.shields) if self.shields is not None else
                   f"{_say('shear_velocity', self.shear_velocity)} with {_say('grain_diameter', self.grain_diameter)}")
            msg = f"{src} gives Shields = {theta:.4g} (Eq. 27): shields {why}"
        elif exc.name == "reynolds":
            msg = (f"{_say('grain_diameter', self.grain_diameter)} gives R_e = {re:.4g} (Eq. 28, with "
                   f"{_say('kinematic_viscosity', self.kinematic_viscosity)}, g = {self.gravity:.4g} m/s^2, "
                   f"s = {s:.4g}): reynolds {why}")
        else:
            return exc
        return SceneError(exc.name, exc.value, exc.allowed, msg)

    def record(self) -> dict:
        """What a run records of its physical scene: the inputs (SI), u_* and Θ both, the
        dimensionless numbers, and the preset with its source."""
        dims = self.dimensionless()
        ustar = self.shear_velocity if self.shear_velocity is not None else self.ustar_from_shields()
        rec = {k: v for k, v in asdict(self).items() if k not in ("preset", "shields", "shear_velocity")}
        rec.update(shear_velocity=ustar, shields=dims["shields"], density_ratio=dims["density_ratio"],
                   reynolds=dims["reynolds"], preset=self.preset or "",
                   preset_source=PRESETS[self.preset].source if self.preset else "")
        return rec


def split_values(values: Mapping) -> tuple[dict, dict]:
    """Split scene values into (physical, code-unit) parts.  ``shields`` goes with the
    physical part when that part is not empty (it then stands for u_*)."""
    phys = {k: v for k, v in values.items() if k in _PHYSICAL_KEYS}
    rest = {k: v for k, v in values.items() if k not in _PHYSICAL_KEYS}
    if phys and "shields" in rest:
        phys["shields"] = rest.pop("shields")
    return phys, rest


def scene_from_values(values: Mapping) -> tuple[Scene, PhysicalScene | None]:
    """A validated scene from mixed values: the paper's numbers and any scene parameter,
    or physical inputs (``preset``, ``grain_diameter``, ..., ``shear_velocity`` or
    ``shields``) and any scene parameter other than s, Θ and R_e."""
    phys, rest = split_values(values)
    if not phys:
        return Scene.from_dict(rest).validate(), None
    p = PhysicalScene.from_values(phys)
    return p.scene(**rest), p


# ---------------------------------------------------------------------------
# code units -> SI, by the unit strings result.h5 carries (Table I)

def _stress(sc: PhysicalScale, s: float) -> float:
    # (rho_p - rho_f) g d in code units is stress_unit(s) m g/d^2; m g/d^2 in SI is force/length^2
    return units.stress_unit(s) * sc.force / sc.length**2


#: Code-unit string -> (SI unit, factor(scale, s)): a value in code units times the factor is in SI.
SI_UNITS = {
    "1": ("1", lambda sc, s: 1.0),
    "d": ("m", lambda sc, s: sc.length),
    "1/d^2": ("1/m^2", lambda sc, s: 1.0 / sc.length**2),
    "sqrt(d/g)": ("s", lambda sc, s: sc.time),
    "sqrt(g d)": ("m/s", lambda sc, s: sc.velocity),
    "g d": ("m^2/s^2", lambda sc, s: sc.velocity**2),
    "sqrt((s-1) g d)": ("m/s", lambda sc, s: units.flux_unit(s) * sc.velocity),
    "d sqrt((s-1) g d)": ("m^2/s", lambda sc, s: units.flux_unit(s) * sc.velocity * sc.length),
    "(rho_p - rho_f) g d": ("Pa", _stress),
    "m g / d^3": ("N/m^3", lambda sc, s: sc.force / sc.length**3),
}


def to_si(value: float, unit: str, scale: PhysicalScale, density_ratio: float) -> tuple[float, str]:
    """A value in the code unit ``unit`` (a ``units`` attribute of result.h5) in SI: (value, SI unit)."""
    if unit not in SI_UNITS:
        raise ValueError(f"no SI conversion for the code unit {unit!r} (known: {', '.join(SI_UNITS)})")
    si, factor = SI_UNITS[unit]
    return value * factor(scale, density_ratio), si


def from_si(value: float, unit: str, scale: PhysicalScale, density_ratio: float) -> float:
    """The inverse of :func:`to_si`: a SI value back in the code unit ``unit``."""
    if unit not in SI_UNITS:
        raise ValueError(f"no SI conversion for the code unit {unit!r} (known: {', '.join(SI_UNITS)})")
    return value / SI_UNITS[unit][1](scale, density_ratio)


def flux_packing(timeseries: Mapping, area: float, density_ratio: float) -> float:
    """The φ_b that Eq. 29 divided by, recovered from the time series of a result.

    q = Σ_p V_p u_p / (A φ_b) / √(s−1) at every record (Eq. 29 in the unit of Fig. 5), so
    φ_b = Σ V_p u_p / (A q √(s−1)); the median over the records with a flux.  NaN when
    the series holds no flux (or lacks ``sum_volume_u``).
    """
    if "sum_volume_u" not in timeseries or "q" not in timeseries:
        return math.nan
    q, svu = np.asarray(timeseries["q"], float), np.asarray(timeseries["sum_volume_u"], float)
    ok = np.abs(q) > 1e-12
    if not ok.any():
        return math.nan
    return float(np.median(svu[ok] / (q[ok] * area * units.flux_unit(density_ratio))))


def summary_si(summary: Mapping, summary_units: Mapping, scale: PhysicalScale, density_ratio: float,
               phi_flux: float | None = None) -> dict:
    """Every summary value that has a code unit, in SI: name -> (value, SI unit).

    Adds the mass flux ``q_sat_mass`` (and ``q_sat_mass_err``) in kg/(m s): q_sat of
    Eq. 29 is a bulk volume flux (grain volume per area, divided by φ_b), so the mass
    of grains crossing a unit width per unit time is ρ_p φ_b q_sat, with the φ_b
    that Eq. 29 divided by (``phi_flux``, see :func:`flux_packing`; by default the
    summary's ``phi_bed``).
    """
    out = {}
    for name, value in summary.items():
        unit = summary_units.get(name)
        if unit is None or unit not in SI_UNITS:
            continue
        out[name] = to_si(float(value), unit, scale, density_ratio)
    phi = phi_flux if phi_flux is not None and math.isfinite(phi_flux) else summary.get("phi_bed")
    if "q_sat" in out and phi is not None:
        mass = scale.rho_p * float(phi)
        for name in ("q_sat", "q_sat_err"):
            if name in out:
                out[f"{name.replace('q_sat', 'q_sat_mass')}"] = (out[name][0] * mass, "kg/(m s)")
    return out


# ---------------------------------------------------------------------------
# what a run directory records

def write_record(run_dir: Path, phys: PhysicalScene) -> Path:
    """Write ``run_dir/physical.json`` (the physical scene) and, when ``result.h5`` exists,
    add to it the attributes ``physical.<name>`` and the group ``/summary_si`` (every
    summary value in SI, with its ``units``); physical.json then holds the SI summary too.
    Safe to repeat (a resumed or re-shown run)."""
    run_dir = Path(run_dir)
    rec = phys.record()
    data = {"physical": rec, "units": {**PHYSICAL_UNITS, "shields": "1", "density_ratio": "1", "reynolds": "1"}}
    result = run_dir / "result.h5"
    if result.exists():
        res = read_result(result)
        si = result_si(res, phys.scale, rec["density_ratio"])
        data["summary_si"] = {k: {"value": v, "units": u} for k, (v, u) in si.items()}
        annotate_result(result, {f"physical.{k}": v for k, v in rec.items()}, "summary_si", si)
    tmp = run_dir / "physical.json.tmp"
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, run_dir / "physical.json")
    return run_dir / "physical.json"


def result_si(res, scale: PhysicalScale, density_ratio: float) -> dict:
    """:func:`summary_si` of an opened result (units and time series read by name)."""
    summary_units = {k.split("/", 1)[1]: v for k, v in res.units.items() if k.startswith("summary/")}
    phi = flux_packing(res.timeseries, float(res.attrs.get("area", math.nan)), density_ratio)
    return summary_si(res.summary, summary_units, scale, density_ratio, phi)


def scale_of(res) -> tuple[PhysicalScale, dict] | None:
    """The physical scale a result was run at, from its ``physical.*`` attributes or the
    ``physical.json`` beside it: (scale, record); None for a run given in code units only."""
    rec = {k[9:]: v for k, v in res.attrs.items() if k.startswith("physical.")}
    if not rec:
        side = Path(res.path).parent / "physical.json"
        if not side.exists():
            return None
        rec = json.loads(side.read_text())["physical"]
    return PhysicalScale(d=float(rec["grain_diameter"]), g=float(rec["gravity"]),
                         rho_p=float(rec["grain_density"])), rec
