"""What each deck template is given, from a scene: the mapping Scene -> deck parameters.

One function per template; every value a deck needs that the scene knows (contacts,
densities, time step, fluid, recording strides and lists) comes from here, so no
deck template carries a number that the scene would have to agree with.
"""
from __future__ import annotations

from pathlib import Path

from . import forcing, records
from .scene import Scene

__all__ = ["contact_values", "bed_values", "fluid_values", "fluctuation_keywords", "fluid_extent", "transport_values", "ABOVE_CUT"]

#: Grains centred above the dry bed's surface (phi = phi_b/2) less this, in d, enter the
#: second estimate of n and u_bar (Eqs. 32-33): the slowly creeping bed below carries a
#: few per cent of sum u (issue 7), and half a grain below z = 0 is where the paper's
#: Fig. 7 flux density has fallen to a few per cent of its maximum.
ABOVE_CUT = 0.5


def contact_values(scene: Scene) -> dict:
    """Values of inputs/contacts.in (code units, Sec. II.E)."""
    return {"kn": scene.stiffness, "kt_ratio": scene.tangential_stiffness, "gn": scene.damping,
            "gt_ratio": scene.tangential_damping, "mu": scene.friction}


def bed_values(scene: Scene, steps: int) -> dict:
    """Values of inputs/bed_prepare.in."""
    return {"dt": scene.resolved.timestep, "steps": steps, "ybound": "f" if scene.planar else "p",
            **contact_values(scene)}


def fluid_values(scene: Scene) -> dict:
    """The fluid of fix rans/column: density, viscosity, shear velocity (Table I, Eqs. 27-28),
    its schedule u_*(t) (:mod:`sedtrans.forcing`), whether it has its inertia (Eq. 7) and
    whether the grains see its fluctuations (the words after the fix keyword ``fluctuations``)."""
    return {"rho_f": scene.fluid_density, "nu": scene.viscosity, "ustar": scene.shear_velocity,
            "fluid_schedule": forcing.fix_keywords(scene.forcing, scene.density_ratio, scene.shields),
            "fluid_inertia": "on" if scene.resolved.fluid_inertia else "off",
            "fluid_fluctuations": fluctuation_keywords(scene)}


def fluctuation_keywords(scene: Scene) -> list:
    """The words after the fix keyword ``fluctuations``: ``off``, or ``on SEED``; in a planar
    box also ``sigma_y 0``: its grains move in one plane y = const between fixed y walls (no
    spanwise degree of freedom), which a spanwise fluctuation v' would push them out of (they
    leave through the walls: measured, hundreds of the 1109 grains of a 120 d bed within 6000
    steps at Theta = 0.3)."""
    if not scene.fluctuations:
        return ["off"]
    return ["on", str(scene.fluctuation_seed)] + (["sigma_y", "0"] if scene.planar else [])


def fluid_extent(scene: Scene, bed) -> tuple[float, float]:
    """The fluid column: from ``column_depth`` below the settled surface (at least half a
    diameter above the fixed base) to the top of the box."""
    zlo = max(bed.surface - scene.resolved.column_depth, bed.info["base_top"] + 0.5)
    return zlo, scene.box_height


def transport_values(scene: Scene, bed, iv: records.Intervals, restart_in: Path, steps: int,
                     surface: float | None = None) -> dict:
    """Values of inputs/transport.in for one segment of ``steps`` steps from ``restart_in``.

    ``surface``: the bed surface now (default: the settled bed's), below which the deep bed
    is frozen (``frozen_depth`` of :class:`sedtrans.numerics.Numerics`).
    """
    r = scene.resolved
    zlo, zhi = fluid_extent(scene, bed)
    surface = bed.surface if surface is None else surface
    zfreeze = surface - r.frozen_depth if r.frozen_depth is not None else -1.0e9
    return {"restart_in": str(restart_in), "restart_out": "segment.restart", "prefix": "seg_",
            "dt": iv.dt, "steps": steps, **fluid_values(scene), "zlo": zlo, "zhi": zhi,
            "fluid_lid": ["lid", zhi] if scene.has_lid else [],
            "zcut": bed.surface - ABOVE_CUT, "zfreeze": zfreeze,
            "fluid_update": r.update_every, "fluid_sample": r.sample_every, "fluid_hold": r.hold_every,
            "gp_sample": r.update_every, "skin": r.skin, "dz_fraction": r.grid_fraction, "fluid_window": r.window,
            "ts_every": iv.timeseries, "profile_every": iv.profile, "snap_every": iv.snapshot,
            "thermo_every": iv.timeseries, **contact_values(scene), **records.deck_values()}
