"""Geometry of a packing of spheres: exact-slice volume fraction and the bed surface.

Used by the bed preparation (to measure a settled bed) and by the analysis of
runs (the reference height z = 0), so it lives below both.
"""
from __future__ import annotations

import numpy as np

from . import column
from .column import Column, ColumnGrid

__all__ = ["volume_fraction_profile", "surface_height", "bed_packing", "BASE_CLEARANCE", "SURFACE_CLEARANCE"]

#: The bed's packing phi_b is the mean over the layer from this far above the top of the
#: fixed base (its roughness orders the first layer of grains)...
BASE_CLEARANCE = 1.0
#: ... to this far below the top of the highest grain (the surface layer is loose).
SURFACE_CLEARANCE = 3.0


def volume_fraction_profile(z, radius, area, zlo, zhi, dz=0.02):
    """Exact-slice volume fraction φ(z) of spheres (Eq. 10), on cells of size dz.

    The very routine of ``fix rans/column`` (through the C API).
    Returns the cell centres and φ.
    """
    col = Column(column.ColumnParams(rho=1.0, nu=1.0, ustar=0.0), ColumnGrid(zlo, zhi, dz, zhi - zlo, 1.0))
    col.add_grains(np.asarray(z, float), np.asarray(radius, float), 0.0, 0.0)
    col.end_sample(area)
    col.end_block(1.0)
    phi, _, _ = col.cell_data()
    return col.z_mid, phi


def surface_height(z, phi, phi_bed: float) -> float:
    """Height where φ falls through φ_b/2 above the bed: the paper's z = 0 (Sec. II.D.3).

    The last upward crossing of φ_b/2, by linear interpolation.
    """
    z, phi = np.asarray(z, float), np.asarray(phi, float)
    half = 0.5 * phi_bed
    dense = np.nonzero(phi >= half)[0]
    if len(dense) == 0:
        raise ValueError(f"no bed: the volume fraction never reaches phi_b/2 = {half:g}")
    i = dense[-1]
    if i + 1 >= len(phi):
        return float(z[-1])
    return float(z[i] + (half - phi[i]) * (z[i + 1] - z[i]) / (phi[i + 1] - phi[i]))


def bed_packing(zc, phi, base_top: float, top: float) -> float:
    """φ_b, the volume fraction of the bed: the mean of φ over the cells centred between
    :data:`BASE_CLEARANCE` above the fixed base and :data:`SURFACE_CLEARANCE` below the
    highest grain.  The one φ_b of a run: q_sat (Eq. 29), the flux density and z = 0.

    Raises
    ------
    ValueError
        When fewer than 10 cells lie in that layer (a bed too shallow to measure).
    """
    zc, phi = np.asarray(zc, float), np.asarray(phi, float)
    inner = (zc > base_top + BASE_CLEARANCE) & (zc < top - SURFACE_CLEARANCE)
    if inner.sum() < 10:
        raise ValueError(f"bed too shallow to measure its packing: grains reach z = {top:.2f} d, the base "
                         f"{base_top:.2f} d; need more than {BASE_CLEARANCE + SURFACE_CLEARANCE:g} d between")
    return float(np.mean(phi[inner]))
