"""What the transport deck records, declared once.

This is the contract between ``inputs/transport.in`` and the readers: each
recorded quantity is declared here with the name it has in the deck, the name
it gets in the run's data and in ``result.h5``, and its units.  The value lists
the deck needs (the inputs of ``compute sums``, the columns of ``fix ts`` and
``fix budget``, the values of the grain profiles, the snapshot fields and the
thermo fields) are rendered from these declarations into the deck's
parameters, and the readers look every column up by the name in the file's
header, failing with a message naming a missing one.  Reordering a list here
changes nothing in a result; a quantity removed from the deck is an error.
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Quantity", "SUMS", "EXTRA_TIMESERIES", "BUDGET", "GRAIN_PROFILE", "SNAPSHOT", "PROGRESS",
           "timeseries_columns", "deck_values", "Intervals", "intervals",
           "thermo_header_name"]


@dataclass(frozen=True)
class Quantity:
    """One recorded quantity: its expression in the deck, its name in the data, its units."""

    deck: str
    name: str
    units: str
    description: str


#: Per-atom inputs of ``compute sums grains reduce sum`` (V = (4/3) pi r^3 of each grain;
#: ``c_grain`` is ``compute transport/grain``, fix_rans_column/README.md): the sums of Eqs.
#: 29, 32, 33, and of the grains above the cut ``zcut``.
SUMS = (
    Quantity("c_grain[2]", "sum_volume_u", "d^3 sqrt(g d)", "sum of V u over the mobile grains (Eq. 29)"),
    Quantity("vx", "sum_u", "sqrt(g d)", "sum of u over the mobile grains (Eqs. 32-33)"),
    Quantity("c_grain[3]", "sum_u2", "g d", "sum of u^2 over the mobile grains (Eqs. 32-33)"),
    Quantity("c_grain[4]", "sum_volume_u2", "d^3 g d", "sum of V u^2 over the mobile grains"),
    Quantity("c_grain[5]", "sum_volume_w2", "d^3 g d", "sum of V w^2 over the mobile grains (Fig. 8)"),
    Quantity("c_grain[1]", "sum_volume", "d^3", "sum of V over the mobile grains"),
    Quantity("c_grain[6]", "sum_u_above", "sqrt(g d)", "sum of u over the grains centred above zcut"),
    Quantity("c_grain[7]", "sum_u2_above", "g d", "sum of u^2 over the grains centred above zcut"),
)
#: Further columns of the time series.
EXTRA_TIMESERIES = (
    Quantity("c_basefx", "contact_force_base", "m g",
             "x force on the fixed grains (base and frozen: they are not integrated), fluid included"),
)
#: The momentum budget: the global vector of fix rans/column (fix_rans_column/README.md).
BUDGET = (
    Quantity("f_fluid[1]", "drag_grains", "m g", "drag applied to the mobile grains, summed"),
    Quantity("f_fluid[2]", "archimedes_grains", "m g", "Archimedes force applied to them, summed"),
    Quantity("f_fluid[3]", "drag_column", "m g", "A int F_x dz: the drag the column's cell data take"),
    Quantity("f_fluid[4]", "archimedes_column", "m g", "A int phi dtau/dz dz: the Archimedes part"),
    Quantity("f_fluid[5]", "loss_column", "m g", "A (rho_f u_*^2 - tau_f(zlo)): what the fluid loses"),
    Quantity("f_fluid[6]", "contact_force_mobile", "m g",
             "x force on the mobile grains before the fluid's (contacts and walls), summed"),
    Quantity("f_fluid[7]", "fluid_force_held", "m g",
             "fluid x force on the grains held at rest (frozen bed), summed: they pass it to the base"),
    Quantity("f_fluid[8]", "inertia_column", "m g",
             "A (P - P0)/dt: the fluid's own momentum gain rate over the last step (0 without inertia)"),
    Quantity("f_fluid[9]", "shear_velocity", "sqrt(g d)", "u_* of the last fluid solve (Eq. 16; the forcing's)"),
)
#: Values of the grain profiles (``fix gp ave/spatial``, centre-binned, norm all: per bin
#: the mean count over the samples and the per-grain means of the values).
GRAIN_PROFILE = (
    Quantity("c_grain[1]", "volume", "d^3", "grain volume V"),
    Quantity("c_grain[2]", "volume_u", "d^3 sqrt(g d)", "V u (flux density, Eq. 29)"),
    Quantity("c_grain[5]", "volume_w2", "d^3 g d", "V w^2"),
)
#: The grain profiles are sampled on every fluid solve (fix rans/column's update): ~0.06
#: sqrt(d/g) at the defaults, far below the time over which a bed-load profile changes
#: (a grain's drag relaxation, ~1 sqrt(d/g)), and cheap (compute transport/grain: one
#: pass over the grains; the atom-style variables it replaced cost 2% of a run).
#: Per-grain fields of the snapshots (``dump snap``).
SNAPSHOT = ("id", "radius", "x", "y", "z", "vx", "vz")
#: Thermo fields: the progress display reads the step and the flux sum by name.
PROGRESS = ("step", "atoms", "c_sums[1]")


def timeseries_columns() -> tuple[Quantity, ...]:
    """Every column of the time series file, as ``fix ts`` writes them (c_sums[i] for SUMS[i-1])."""
    sums = tuple(Quantity(f"c_sums[{i + 1}]", q.name, q.units, q.description) for i, q in enumerate(SUMS))
    return sums + EXTRA_TIMESERIES


def thermo_header_name(field: str) -> str:
    """How LIGGGHTS heads a thermo column: ``step`` -> ``Step``, ``c_sums[1]`` -> ``sums[1]``."""
    if field[:2] in ("c_", "f_", "v_"):
        return field[2:]
    return field.capitalize()


def deck_values() -> dict:
    """The value lists of inputs/transport.in, rendered from the declarations (the grain
    profiles' sampling stride, ``gp_sample``, is the fluid update: see
    :func:`sedtrans.deckvalues.transport_values`)."""
    return {"sum_inputs": [q.deck for q in SUMS],
            "ts_values": [q.deck for q in timeseries_columns()],
            "budget_values": [q.deck for q in BUDGET],
            "gp_values": [q.deck for q in GRAIN_PROFILE],
            "snap_fields": list(SNAPSHOT),
            "thermo_fields": list(PROGRESS)}


@dataclass(frozen=True)
class Intervals:
    """Recording intervals in steps, nested so that a segment holds whole records."""

    dt: float
    timeseries: int
    profile: int
    snapshot: int
    segment: int


def intervals(dt: float, update_every: int, control) -> Intervals:
    """Recording intervals for a time step ``dt`` and a fluid update every ``update_every``
    steps: the time series on fluid-update steps (so each record sees a fresh solve, and the
    grain profiles, sampled on the same steps, fit), the profiles on time-series records,
    snapshots on profile records, segments on snapshots.  ``control`` is a
    :class:`sedtrans.scene.RunControl`."""
    base = int(update_every)

    def multiple(seconds, unit):
        return unit * max(1, round(seconds / (unit * dt)))

    ts = multiple(control.timeseries_interval, base)
    prof = multiple(control.profile_interval, ts)
    snap = multiple(control.snapshot_interval, prof)
    seg = multiple(control.segment_time, snap)
    return Intervals(dt, ts, prof, snap, seg)
