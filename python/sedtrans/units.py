"""Code units and dimensionless numbers (paper Sec. II.E, Table I).

Code units: the mean grain diameter d, gravity g and the grain density ρ_p.  In
these units d = g = 1 and ρ_p = 6/π, so that a grain of mean diameter has mass
m = (π/6) ρ_p d³ = 1 (Table I: mass unit (π/6) ρ_p d³, time √(d/g), velocity
√(gd), force mg, stiffness mg/d, damping m√(g/d)).  Fluid shear stresses are
quoted in the Table I unit (ρ_p − ρ_f) g d.

Equation numbers refer to Durán, Andreotti & Claudin, Phys. Fluids 24, 103306
(2012).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "GRAIN_DENSITY",
    "fluid_density",
    "viscosity",
    "shear_velocity",
    "shields_number",
    "grain_reynolds",
    "stress_unit",
    "flux_unit",
    "PhysicalScale",
    "contact_time",
    "restitution",
]

#: ρ_p in code units: a grain of diameter d = 1 has mass 1 (Table I).
GRAIN_DENSITY = 6.0 / math.pi


def fluid_density(density_ratio: float) -> float:
    """ρ_f = ρ_p / s in code units."""
    return GRAIN_DENSITY / density_ratio


def viscosity(density_ratio: float, reynolds: float) -> float:
    """Kinematic viscosity ν in code units from R_e = (d/ν)√((s−1) g d) (Eq. 28)."""
    return math.sqrt(density_ratio - 1.0) / reynolds


def shear_velocity(density_ratio: float, shields: float) -> float:
    """u_* in code units from Θ = ρ_f u_*² / ((ρ_p − ρ_f) g d) (Eq. 27): u_*² = Θ (s − 1)."""
    return math.sqrt(shields * (density_ratio - 1.0))


def shields_number(density_ratio: float, ustar: float) -> float:
    """Θ of Eq. 27 from u_* in code units."""
    return ustar * ustar / (density_ratio - 1.0)


def grain_reynolds(density_ratio: float, nu: float) -> float:
    """R_e of Eq. 28 from ν in code units."""
    return math.sqrt(density_ratio - 1.0) / nu


def stress_unit(density_ratio: float) -> float:
    """(ρ_p − ρ_f) g d in code units: the Table I unit of fluid shear stress."""
    return GRAIN_DENSITY * (1.0 - 1.0 / density_ratio)


def flux_unit(density_ratio: float) -> float:
    """d √((s−1) g d) in code units: the unit of the saturated flux (Fig. 5)."""
    return math.sqrt(density_ratio - 1.0)


@dataclass(frozen=True)
class PhysicalScale:
    """The physical size of the code units: mean diameter ``d`` [m], gravity ``g``
    [m/s²] and grain density ``rho_p`` [kg/m³].  Multiplying a code-unit value by
    the matching attribute gives it in SI (Table I)."""

    d: float
    g: float = 9.81
    rho_p: float = 2650.0

    def __post_init__(self):
        for name in ("d", "g", "rho_p"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"PhysicalScale: {name} = {v!r} must be finite and > 0")

    @property
    def length(self) -> float:
        return self.d

    @property
    def time(self) -> float:
        return math.sqrt(self.d / self.g)

    @property
    def velocity(self) -> float:
        return math.sqrt(self.g * self.d)

    @property
    def mass(self) -> float:
        return math.pi / 6.0 * self.rho_p * self.d**3

    @property
    def force(self) -> float:
        return self.mass * self.g

    @property
    def stiffness(self) -> float:
        return self.mass * self.g / self.d

    @property
    def damping(self) -> float:
        return self.mass * math.sqrt(self.g / self.d)

    @property
    def density(self) -> float:
        return self.mass / self.d**3

    @property
    def kinematic_viscosity(self) -> float:
        return self.d * self.velocity

    @property
    def angular_velocity(self) -> float:
        return 1.0 / self.time

    @property
    def moment_of_inertia(self) -> float:
        return self.mass * self.d**2

    def fluid(self, density_ratio: float, shields: float, reynolds: float) -> dict:
        """Physical fluid properties of a scene: ρ_f [kg/m³], ν [m²/s], u_* [m/s]."""
        return {"rho_f": self.rho_p / density_ratio,
                "nu": viscosity(density_ratio, reynolds) * self.kinematic_viscosity,
                "ustar": shear_velocity(density_ratio, shields) * self.velocity}

    def dimensionless(self, rho_f: float, nu: float, ustar: float) -> dict:
        """(s, Θ, R_e) of Eqs. 27-28 from physical ρ_f [kg/m³], ν [m²/s], u_* [m/s]."""
        if not (0 < rho_f < self.rho_p):
            raise ValueError(f"rho_f = {rho_f!r} must be in (0, rho_p = {self.rho_p})")
        s = self.rho_p / rho_f
        return {"density_ratio": s,
                "shields": rho_f * ustar**2 / ((self.rho_p - rho_f) * self.g * self.d),
                "reynolds": self.d / nu * math.sqrt((s - 1.0) * self.g * self.d)}


def contact_time(stiffness: float, damping: float, reduced_mass: float) -> float:
    """Duration of a linear spring-dashpot contact, π/√(k/m* − (γ/2m*)²).

    For two grains of mass m, m* = m/2 and this is the paper's
    t_c = π/√(2k/m − (γ/m)²) (Sec. II.E); against an immovable base grain m* = m.
    """
    w2 = stiffness / reduced_mass - (damping / (2.0 * reduced_mass)) ** 2
    if w2 <= 0:
        raise ValueError(f"overdamped contact: k/m* = {stiffness / reduced_mass:g} <= (gamma/2m*)^2 "
                         f"= {(damping / (2 * reduced_mass)) ** 2:g}")
    return math.pi / math.sqrt(w2)


def restitution(stiffness: float, damping: float, reduced_mass: float) -> float:
    """Normal restitution of the same contact, exp(−γ t_c / (2 m*))."""
    return math.exp(-damping / (2.0 * reduced_mass) * contact_time(stiffness, damping, reduced_mass))
