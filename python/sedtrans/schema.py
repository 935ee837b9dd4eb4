"""The summary of a result, declared once: name, units, equation and description.

This table drives the writer (:func:`sedtrans.run.build_result` writes exactly these
datasets, with these units), the sweep table (``sweep.h5``/``sweep.csv`` columns),
``sedtrans show`` and the table of ``/summary`` in docs/results.md (a test checks it).  Units
are code units (Table I of Durán, Andreotti & Claudin 2012: d, g, ρ_p).  A value
with an error has a sibling ``<name>_err`` (its standard error, same units).
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Field", "SUMMARY", "STRESS", "summary_names", "summary_units", "field", "markdown_table"]

STRESS = "(rho_p - rho_f) g d"


@dataclass(frozen=True)
class Field:
    name: str
    units: str
    equation: str
    description: str
    has_error: bool = False


SUMMARY = (
    Field("q_sat", "d sqrt((s-1) g d)", "Eq. 29", "saturated flux; error by blocking grown to a plateau (a lower bound without one: attribute q_sat_plateau)", True),
    Field("n", "1/d^2", "Eq. 32", "moving grains per unit area, over every grain (Eq. 29 = Eq. 31)", True),
    Field("u_bar", "sqrt(g d)", "Eq. 33", "mean grain velocity, over every grain", True),
    Field("n_above", "1/d^2", "Eq. 32", "n over the grains centred above the dry bed's surface less 0.5 d", True),
    Field("u_bar_above", "sqrt(g d)", "Eq. 33", "u_bar over the same grains", True),
    Field("lambda", "d", "Eq. 30", "thickness of the transport layer"),
    Field("z_bar", "d", "Eq. 30", "centre of the transport layer"),
    Field("z0", "d", "log law", "hydrodynamic roughness above the grains"),
    Field("phi_bed", "1", "Eq. 10", "packing of the settled bed: the phi_b of q_sat, of the flux density and of z = 0"),
    Field("w2", "g d", "Fig. 8", "volume-weighted <w^2> of the grains above z = 0"),
    Field("tau_f_bed", STRESS, "Eq. 16", "fluid shear stress at z = 0"),
    Field("t_steady", "sqrt(d/g)", "", "start of the averaging window (steady flux)"),
    Field("t_end", "sqrt(d/g)", "", "end of the run"),
    Field("n_blocks", "1", "", "whole blocks of block_time in the averaging window (the unit of the steadiness test)"),
    Field("fluid_force_grains", STRESS, "Eqs. 3, 14", "drag + Archimedes applied to the grains, per unit area", True),
    Field("fluid_force_column", STRESS, "Eqs. 15, 18b", "what the fluid column lost to the grains, per unit area", True),
    Field("fluid_force_mismatch", STRESS, "", "fluid_force_grains - fluid_force_column", True),
    Field("contact_force_mobile", STRESS, "", "x force of contacts and walls on the moving grains, per unit area", True),
    Field("contact_force_base", STRESS, "", "x force of the mobile grains' contacts on the fixed ones (base, frozen bed), per unit area", True),
)

_BY_NAME = {f.name: f for f in SUMMARY}


def field(name: str) -> Field:
    return _BY_NAME[name]


def summary_names(errors: bool = True) -> list[str]:
    """Every dataset of ``/summary`` in order (with the ``_err`` siblings)."""
    out = []
    for f in SUMMARY:
        out.append(f.name)
        if errors and f.has_error:
            out.append(f"{f.name}_err")
    return out


def summary_units() -> dict:
    """Units of every summary dataset, the ``_err`` ones included."""
    out = {}
    for f in SUMMARY:
        out[f.name] = f.units
        if f.has_error:
            out[f"{f.name}_err"] = f.units
    return out


def markdown_table() -> str:
    """The table of ``/summary`` in docs/results.md (``python -m sedtrans.schema`` prints it)."""
    rows = ["| name | units | equation | what |", "|---|---|---|---|"]
    for f in SUMMARY:
        name = f"`{f.name}`" + (f", `{f.name}_err`" if f.has_error else "")
        rows.append(f"| {name} | {f.units} | {f.equation} | {f.description} |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(markdown_table())
