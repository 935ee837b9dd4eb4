"""Figures from result files (matplotlib, no display needed)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .results import Result  # noqa: E402

__all__ = ["profile_figure"]


def profile_figure(result: Result, path: Path, zmax: float | None = None) -> Path:
    """The main profiles of a run against height (z = 0 where φ = φ_b/2, as Fig. 3):
    volume fraction φ/φ_b, flux density ϑ, fluid velocity u/u_*, fluid shear stress τ^f."""
    p, g, s = result.profiles, result.grain_profiles, result.summary
    sc = result.scene
    ustar = np.sqrt(sc["shields"] * (sc["density_ratio"] - 1.0))
    if zmax is None:
        zmax = max(5.0, float(s["z_bar"] + 6 * s["lambda"])) if np.isfinite(s["lambda"]) else 10.0
    z = p["z"]
    fig, ax = plt.subplots(1, 4, figsize=(12, 4), sharey=True)
    ax[0].plot(p["phi"] / s["phi_bed"], z)
    ax[0].set_xlabel(r"$\phi/\phi_b$")
    ax[1].plot(g["flux_density"], g["z"])
    ax[1].set_xlabel(r"$\vartheta / \sqrt{(s-1)gd}$")
    ax[2].plot(p["u"] / ustar if ustar > 0 else p["u"], z)
    ax[2].set_xlabel(r"$u/u_*$" if ustar > 0 else r"$u/\sqrt{gd}$")
    ax[3].plot(p["tau_f"], z, label=r"$\tau^f$")
    ax[3].axvline(sc["shields"], color="0.6", ls=":", label=r"$\Theta$")
    ax[3].set_xlabel(r"$\tau^f / (\rho_p-\rho_f) g d$")
    ax[3].legend(frameon=False)
    ax[0].set_ylabel(r"$z/d$")
    ax[0].set_ylim(-3, zmax)
    for a in ax:
        a.axhline(0.0, color="0.8", lw=0.8)
    fig.suptitle(f"s = {sc['density_ratio']:g}, Θ = {sc['shields']:g}, R_e = {sc['reynolds']:g}: "
                 f"q_sat = {s['q_sat']:.3g} ± {s['q_sat_err']:.2g}")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
