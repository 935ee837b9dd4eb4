"""The paper's figures from a campaign store (matplotlib; any backend, none needed to save).

One function per figure group, each returning a :class:`matplotlib.figure.Figure`
drawn from the numbers of :mod:`sedtrans.paper` (which calls :mod:`sedtrans.analysis`):
the notebooks in ``notebooks/`` call these, and :mod:`sedtrans.reproduce` saves them
as small PNGs for REPRODUCTION.md.  Filled symbols are the moving branch of a walk
(down from a moving state), open ones the branch up from rest; the fits and the
figures against Θ − Θ_d or √(Θ/Θ_d) show the runs that transport (:data:`paper.MIN_MOVING_GRAINS`).
"""
from __future__ import annotations

import math
import textwrap
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from . import analysis, laws, paper

__all__ = ["fig1", "fig2", "fig3_4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10", "fig11", "fig12", "fig13",
           "fig14", "FIGURES", "save_all", "RATIOS", "PNG_METADATA"]

#: √(Θ/Θ_d) of the profiles drawn in Figs. 7, 9, 10 (the paper shows about four).
RATIOS = (1.2, 1.5, 2.0, 3.0)


def _panels(n: int, width: float = 4.2, height: float = 3.4):
    fig, ax = plt.subplots(1, n, figsize=(width * n, height), squeeze=False)
    return fig, ax[0]


def _empty(ax, text):
    """Why a panel is empty, wrapped to the panel's width (matplotlib's own wrap uses the figure's)."""
    width = max(12, int(ax.get_position().width * ax.figure.get_figwidth() * 72 / 5))   # ~5 pt per character at 8 pt
    ax.text(0.5, 0.5, textwrap.fill(text, width), ha="center", va="center", transform=ax.transAxes, fontsize=7)


def _finish(fig, ax, xlabel: str, ylabel: str | None = None, legend_size: int = 6):
    """Labels, legend and layout of a one-panel figure; returns the figure."""
    ax.set_xlabel(xlabel)
    if ylabel:
        ax.set_ylabel(ylabel)
    ax.legend(fontsize=legend_size, frameon=False)
    fig.tight_layout()
    return fig


def _water_air(curves):
    return [(s, curves["by_s"].get(s)) for s in (2.0, 2000.0)]


def fig1(data: dict | None = None):
    """Fig. 1: u⁺(z⁺) over a smooth wall, Eq. 20 (R_c = 7) against van Driest (Eq. 21)."""
    d = data or paper.smooth_wall()
    fig, (ax,) = _panels(1, 5.0, 3.8)
    z = d["z"]
    m = z > 0
    ax.semilogx(z[m], d["u_vandriest"][m], "k-", label="van Driest, $R_{vD}$ = 26 (Eq. 21)")
    ax.semilogx(z[m], d["u_differential"][m], "C3--", label="Eq. 20, $R_c$ = 7")
    zz = np.geomspace(0.1, 20, 50)
    ax.semilogx(zz, zz, "C0:", label="viscous sublayer $u^+ = z^+$")
    zl = np.geomspace(10, z[-1], 50)
    ax.semilogx(zl, np.log(zl / d["z0_vandriest"]) / analysis.KAPPA, "C2:", label=r"log law, $z_0^+$ = "
                f"{d['z0_vandriest']:.2f}")
    ax.set_xlim(0.1, z[-1])
    ax.set_ylim(0, None)
    ax.set_xlabel(r"$z u_*/\nu$")
    ax.set_ylabel(r"$u/u_*$")
    ax.set_title(f"largest difference {d['max_difference']:.2f} ({d['relative_difference']:.1%})", fontsize=9)
    ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    return fig


def fig2(data: dict | None = None):
    """Fig. 2: z0/d of a static bed against d u_*/ν, with the smooth-wall z0 = 0.1 ν/u_*."""
    d = data or paper.static_bed_roughness()
    fig, (ax,) = _panels(1, 5.0, 3.8)
    re = d["roughness_reynolds"]
    ax.loglog(re, d["z0"], "ko", label="static bed (column solver)")
    ax.loglog(re, 0.1 / re, "k-", label=r"smooth: $z_0 = 0.1\,\nu/u_*$")
    ax.axhline(0.2, color="0.5", ls="--", lw=0.8, label="paper's rough limit d/5")
    return _finish(fig, ax, r"$d u_*/\nu$", r"$z_0/d$", 7)


def _middle_run(c):
    t = c["table"]
    td = c["scale"] if np.isfinite(c["scale"]) else float(np.nanmin(t["shields"]))
    i = analysis.select_by_ratio(t["shields"], td, [math.sqrt(2.0)])
    return t.result(i[0]) if i else None


def fig3_4(store=None, curves=None):
    """Figs. 3-4: the profiles of a bed-load run (φ/φ_b, u/u_*, ℓ/d, τ^f/ρ_f u_*²) and the flux
    density ϑ(z) and φ(z) in water and air, each at Θ ≈ 2 Θ_d."""
    curves = curves or paper.flux_curves(store)
    fig, ax = _panels(3)
    water = curves["by_s"].get(2.0)
    r = _middle_run(water) if water else None
    if r is None:
        _empty(ax[0], "no water run")
    else:
        p, sc = r.profiles, r.scene
        ustar = math.sqrt(sc["shields"] * (sc["density_ratio"] - 1))
        ax[0].plot(p["phi"] / r.summary["phi_bed"], p["z"], label=r"$\phi/\phi_b$")
        ax[0].plot(p["u"] / ustar, p["z"], label=r"$u/u_*$")
        ax[0].plot(p["ell"], p["z"], label=r"$\ell/d$")
        ax[0].plot(p["tau_f"] / sc["shields"], p["z"], label=r"$\tau^f/\rho_f u_*^2$")
        ax[0].set_ylim(-3, 10)
        ax[0].set_xlim(0, 3)
        ax[0].set_title(f"Fig. 3: s = 2, Θ = {sc['shields']:g}", fontsize=9)
        ax[0].legend(fontsize=7, frameon=False)
        ax[0].set_ylabel("z/d")
    for k, (s, c) in enumerate(_water_air(curves)):
        r = _middle_run(c) if c else None
        if r is None:
            _empty(ax[1], f"no run at s = {s:g}")
            continue
        g = r.grain_profiles
        style = "-" if s == 2.0 else "--"
        ax[1].semilogx(np.clip(g["flux_density"], 1e-8, None), g["z"], "k" + style, label=f"s = {s:g}")
        ax[2].plot(r.profiles["phi"], r.profiles["z"], "k" + style, label=f"s = {s:g}")
    ax[1].set_xlim(1e-5, None)
    ax[1].set_xlabel(r"$\vartheta/\sqrt{(s-1)gd}$")
    ax[1].set_title("Fig. 4: flux density", fontsize=9)
    ax[2].set_xlabel(r"$\phi$")
    ax[2].set_title("Fig. 4: volume fraction", fontsize=9)
    for a in ax[1:]:
        a.legend(fontsize=7, frameon=False)
        a.set_ylim(-3, 60)
    fig.tight_layout()
    return fig


def _value_text(fit, name: str) -> str:
    """A fitted value with its error for a title, or "not measured" where the fit has none."""
    v = fit[name] if fit.ok else math.nan
    return f"{v:.2f} ± {fit.error(name):.2f}" if np.isfinite(v) else "not measured"


def fig5(store=None, curves=None):
    """Fig. 5: q_sat/√Θ against Θ in water, q_sat against Θ in air; the fits of Eq. 40 and of
    the flux law with a free zero (:func:`paper.threshold`), the up branch (open), and
    literature laws (Meyer-Peter & Müller 1948, Wong & Parker 2006; Bagnold 1941, Kawamura
    1951)."""
    curves = curves or paper.flux_curves(store)
    fig, ax = _panels(2)
    for a, (s, c) in zip(ax, _water_air(curves)):
        if c is None:
            _empty(a, f"no runs at s = {s:g}")
            continue
        t = c["table"]
        water = s <= paper.BED_LOAD_MAX_S
        scale = np.sqrt(t["shields"]) if water else 1.0
        a.errorbar(t["shields"], t["q_sat"] / scale, t["q_sat_err"] / scale, fmt="ko", ms=4, label="ours (down)")
        up = paper.by_density_ratio(store, branch="up").get(s)
        if up is not None and len(up):
            us = np.sqrt(up["shields"]) if water else 1.0
            a.plot(up["shields"], up["q_sat"] / us, "ko", mfc="none", ms=5, label="ours (up from rest)")
        th = np.linspace(0.0, float(np.nanmax(t["shields"])) * 1.05, 300)
        phi = float(np.nanmean(t["phi_bed"]))
        thd = c["threshold"]
        m = c["model"]
        if m.ok and water:
            a.plot(th, analysis.bed_load_flux(th, m["shields_threshold"], m["mu_d"], m["mu_s"], phi) /
                   np.sqrt(np.maximum(th, 1e-12)), "k-", lw=1, label=f"Eq. 40 fit, Θ_d = {m['shields_threshold']:.3g}")
        elif m.ok:   # the flux law with a free zero (paper.threshold); beta = 1 is Eq. 46
            law = m["amplitude"] * th ** (m["exponent"] - 1.0) * np.clip(th - m["shields_threshold"], 0.0, None)
            a.plot(th, law, "k-", lw=1, label=f"A Θ^(β−1)(Θ − Θ_d) fit, β = {m['exponent']:.2f}, "
                                           f"Θ_d = {m['shields_threshold']:.3g}")
        names = [n for n, (regime, _) in laws.LAWS.items() if (regime == "bed load") == water]
        for k, name in enumerate(names):
            f = getattr(laws, name)
            q = f(th, phi) if water else f(th, s, phi)
            a.plot(th, q / (np.sqrt(np.maximum(th, 1e-12)) if water else 1.0), ls=("--", ":")[k % 2],
                   color=f"C{k}", lw=1, label=laws.LAWS[name][1])
        if thd.ok:
            a.axvline(thd["shields_threshold"], color="0.6", lw=0.8, ls="-.")
        a.set_xlabel(r"$\Theta$")
        a.set_ylabel(r"$q_{sat}/\sqrt{\Theta}$" if water else r"$q_{sat}$")
        a.set_title(f"s = {s:g}: slope change over Θ ≥ 2Θ_d {_value_text(c['linearity'], 'slope_change')}; "
                    f"β = {_value_text(c['exponent'], 'exponent')}", fontsize=8)
        a.set_ylim(0, 1.3 * float(np.nanmax(t["q_sat"] / scale)) if np.nanmax(t["q_sat"]) > 0 else 1)
        a.legend(fontsize=6, frameon=False)
    fig.tight_layout()
    return fig


def fig6(store=None, curves=None):
    """Fig. 6: Θ_d against ρ_p/ρ_f, with the paper's two quoted values: the fitted Θ_d where
    it is more than 2 sigma above zero (a refused zero has no place on a log axis), and at
    every s the bracket where the walk down stops (:func:`paper.walk_bracket`, no fit)."""
    curves = curves or paper.flux_curves(store)
    fig, (ax,) = _panels(1, 5.0, 3.8)
    s, td, te = curves["density_ratio"], curves["threshold"], curves["threshold_err"]
    ok = paper.above_zero(td, te)
    ax.errorbar(s[ok], td[ok], te[ok], fmt="ko", ms=4, label="ours (flux law's zero)")
    label = "where the walk stops (stopped to moving)"
    for x in s:
        lo, hi = paper.walk_bracket(curves["by_s"][x]["table"])
        if np.isfinite(lo) and np.isfinite(hi):
            ax.plot([x, x], [lo, hi], "-", color="0.55", lw=4, alpha=0.6, solid_capstyle="butt", label=label)
            label = None
    ax.plot([2, 2000], [0.12, 0.004], "rs", mfc="none", label="paper (Sec. III.B)")
    tr = curves["trend"]
    if tr.ok:
        x = np.geomspace(1.5, 3000, 50)
        ax.plot(x, tr["prefactor"] * x ** tr["exponent"], "k:", lw=1,
                label=f"Θ_d ∝ s^{tr['exponent']:.2f}±{tr.error('exponent'):.2f}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    return _finish(fig, ax, r"$\rho_p/\rho_f$", r"$\Theta_d$", 7)


def _profiles_at_ratios(c, draw, ax, label_unit=""):
    t, th, td = c["table"], c["threshold"], c["scale"]
    if not np.isfinite(td):
        _empty(ax, f"no threshold: {th.reason}")
        return
    for k, i in enumerate(analysis.select_by_ratio(t["shields"], td, RATIOS)):
        r = t.result(i)
        draw(ax, r, td, f"C{k}", f"√(Θ/Θ_d) = {math.sqrt(t['shields'][i] / td):.2f}")
    ax.legend(fontsize=6, frameon=False)


def _profile_figure(curves, draw, xlabel: str, zmax: tuple, insets: bool = False):
    """Profiles at several √(Θ/Θ_d) (:data:`RATIOS`) in water and air, one panel each (and an
    inset panel beside each with ``insets``); ``draw(ax, result, Θ_d, s, colour, label)``
    draws one.  Returns the figure and, per regime drawn, (inset axes or None, s, curve)."""
    fig, ax = _panels(4, 3.4) if insets else _panels(2)
    drawn = []
    for k, (s, c) in enumerate(_water_air(curves)):
        a = ax[2 * k] if insets else ax[k]
        if c is None:
            _empty(a, f"no runs at s = {s:g}")
            continue
        _profiles_at_ratios(c, lambda a_, r, td, color, label, s=s: draw(a_, r, td, s, color, label), a)
        a.set_ylim(-2, zmax[k])
        a.set_xlabel(xlabel)
        a.set_ylabel("z/d")
        a.set_title(f"s = {s:g}", fontsize=9)
        drawn.append((ax[2 * k + 1] if insets else None, s, c))
    return fig, drawn


def fig7(store=None, curves=None):
    """Fig. 7: ϑ(z) at several √(Θ/Θ_d) in water and air; λ against √(Θ/Θ_d) (insets)."""
    curves = curves or paper.flux_curves(store)

    def draw(a, r, td, s, color, label):
        a.plot(r.grain_profiles["flux_density"], r.grain_profiles["z"], color=color, label=label)

    fig, drawn = _profile_figure(curves, draw, r"$\vartheta/\sqrt{(s-1)gd}$", (6, 200), insets=True)
    for inset, s, c in drawn:
        t = c["table"].select(c["table"]["transport"])
        if np.isfinite(c["scale"]):
            inset.plot(analysis.shear_velocity_ratio(t["shields"], c["scale"]), t["lambda"], "ko", ms=4)
        inset.set_xlabel(r"$\sqrt{\Theta/\Theta_d}$")
        inset.set_ylabel(r"$\lambda/d$")
    fig.tight_layout()
    return fig


def fig8(store=None, curves=None):
    """Fig. 8: λ/d and ⟨w²⟩/gd of the moving grains (u > √(gd)/2) at Θ ≈ 2 Θ_d against ρ_p/ρ_f;
    λ = d and λ ∝ s d."""
    layers = paper.transport_layers(store, curves)
    fig, (ax,) = _panels(1, 5.0, 3.8)
    s = layers["density_ratio"]
    ax.loglog(s, layers["lambda"], "ko", label=r"$\lambda/d$")
    ax.loglog(s, layers["w2"], "ko", mfc="none", label=r"$\langle w^2\rangle/gd$, u > $\sqrt{gd}/2$")
    x = np.geomspace(1.5, 3000, 50)
    ax.loglog(x, np.ones_like(x), "k--", lw=0.8, label="d")
    sc = layers["scaling"]
    if np.isfinite(sc["drag_length_ratio"]):
        ax.loglog(x, sc["drag_length_ratio"] * x, "k-", lw=0.8, label=f"{sc['drag_length_ratio']:.3g} s d")
    return _finish(fig, ax, r"$\rho_p/\rho_f$", legend_size=7)


def fig9(store=None, curves=None):
    """Fig. 9: τ^f(z)/τ_d at several √(Θ/Θ_d) in water and air, and the height where τ^f
    reaches τ_d (:func:`analysis.threshold_height`)."""
    curves = curves or paper.flux_curves(store)

    def draw(a, r, td, s, color, label):
        p = r.profiles
        h = analysis.threshold_height(p["z"], p["tau_f"], td)
        a.plot(analysis.stress_over_threshold(p["tau_f"], td), p["z"], color=color, label=f"{label}, τ_d at z = {h:.2g}")
        a.axvline(1.0, color="0.6", lw=0.8)

    fig, _ = _profile_figure(curves, draw, r"$\tau^f/\tau_d$", (8, 60))
    fig.tight_layout()
    return fig


def fig10(store=None, curves=None):
    """Fig. 10: u(z)/u_*d at several √(Θ/Θ_d) in water and air; u at the height of the
    maximum of ϑ against √(Θ/Θ_d) (insets)."""
    curves = curves or paper.flux_curves(store)

    def draw(a, r, td, s, color, label):
        a.plot(analysis.velocity_over_threshold(r.profiles["u"], s, td), r.profiles["z"], color=color, label=label)

    fig, drawn = _profile_figure(curves, draw, r"$u/u_{*d}$", (10, 100), insets=True)
    for inset, s, c in drawn:
        t, td = c["table"], c["scale"]
        if np.isfinite(td) and td > 0:
            x, um = [], []
            for i in np.nonzero(t["transport"])[0]:
                r = t.result(int(i))
                x.append(math.sqrt(t["shields"][i] / td))
                um.append(analysis.velocity_at_max_transport(r.grain_profiles["z"], r.grain_profiles["flux_density"],
                                                             r.profiles["z"], r.profiles["u"])[1])
            inset.plot(x, um, "ko", ms=4)
        inset.set_xlabel(r"$\sqrt{\Theta/\Theta_d}$")
        inset.set_ylabel(r"$u(z_{max})/\sqrt{gd}$")
    fig.tight_layout()
    return fig


def fig11(store=None):
    """Fig. 11: z0/d against u_* for each density ratio, with the focal-point law (Eq. 47)
    where one exists."""
    rough = paper.roughness(store)
    fig, (ax,) = _panels(1, 5.5, 4.0)
    for k, (s, d) in enumerate(rough.items()):
        ax.semilogy(d["ustar"], d["z0"], "o", color=f"C{k}", ms=4, label=f"s = {s:g}")
        f = d["focal"]
        if f.ok:
            x = np.linspace(np.nanmin(d["ustar"]), np.nanmax(d["ustar"]), 50)
            ax.semilogy(x, f["height"] * np.exp(-analysis.KAPPA * f["velocity"] / x), "-", color=f"C{k}", lw=1,
                        label=f"Eq. 47: U_f = {f['velocity']:.3g}, H_f = {f['height']:.3g}")
    ax.set_xscale("log")
    return _finish(fig, ax, r"$u_*/\sqrt{gd}$", r"$z_0/d$", 6)


def fig12(store=None, curves=None):
    """Fig. 12: n d² against Θ − Θ_d for each density ratio, and Eq. 39 with μ_d = 1."""
    curves = curves or paper.flux_curves(store)
    fr = paper.friction(store, curves)
    fig, (ax,) = _panels(1, 5.0, 3.8)
    xmax = 0.0
    for k, (s, c) in enumerate(curves["by_s"].items()):
        th = c["threshold"]
        if not th.ok:
            continue
        t = c["table"].select(c["table"]["transport"])
        x = t["shields"] - th["shields_threshold"]
        xmax = max(xmax, float(np.nanmax(x)))
        ax.plot(x, t["n"], "o", color=f"C{k}", ms=4,
                label=f"s = {s:g}: μ_d = {fr[s]['fit']['mu_d']:.2f}")
    x = np.linspace(0, xmax or 0.4, 20)
    ax.plot(x, analysis.moving_grain_density(x, 0.0, 1.0), "k-", lw=1, label="Eq. 39, μ_d = 1")
    return _finish(fig, ax, r"$\Theta - \Theta_d$", r"$n d^2$", 6)


def fig13(store=None, curves=None):
    """Fig. 13: ū/√((s−1)gd) against √(Θ/Θ_d) for each density ratio, with Eq. 38 (fitted
    at s = 2) and Eq. 45 (constant, the mean at s = 2000)."""
    curves = curves or paper.flux_curves(store)
    fr = paper.friction(store, curves)
    fig, (ax,) = _panels(1, 5.0, 3.8)
    for k, (s, c) in enumerate(curves["by_s"].items()):
        if not np.isfinite(c["scale"]):
            continue
        t = c["table"].select(c["table"]["transport"])
        x = analysis.shear_velocity_ratio(t["shields"], c["scale"])
        ax.plot(x, t["u_bar"] / math.sqrt(s - 1), "o", color=f"C{k}", ms=4, label=f"s = {s:g}")
        uf = fr[s]["fit"].extra["u_fit"]
        if s == 2.0 and np.isfinite(uf["slope"]):
            xx = np.linspace(0.8, float(np.nanmax(x)), 20)
            ax.plot(xx, (uf["intercept"] + uf["slope"] * xx) / math.sqrt(s - 1), "-", color=f"C{k}", lw=1,
                    label=f"Eq. 38: μ_s/μ_d = {uf['mu_ratio']:.2g}")
        if s == 2000.0:
            ax.axhline(float(np.nanmean(t["u_bar"])) / math.sqrt(s - 1), color=f"C{k}", lw=1,
                       ls="--", label="Eq. 45: constant")
    return _finish(fig, ax, r"$\sqrt{\Theta/\Theta_d}$", r"$\bar u^p/\sqrt{(s-1)gd}$", 6)


def fig14(store=None):
    """Fig. 14: (a) n_t/n_0 against t with the fits of Eq. 54, (b) n_∞/n_0 and (c) T_ex
    against √Θ."""
    ex = paper.exchange(store)
    fig, ax = _panels(3, 3.6)
    for k, run in enumerate(ex["runs"]):
        f = run["fit"]
        d = f.extra
        if len(d.get("lag", [])) == 0 or not d["n_t"][0] > 0:
            continue
        ax[0].plot(d["lag"], d["n_t"] / d["n_t"][0], "o", color=f"C{k}", ms=3, label=f"Θ = {run['shields']:g}")
        if np.isfinite(f["exchange_time"]):
            ax[0].plot(d["lag"], ((f["n0"] - f["n_inf"]) * np.exp(-d["lag"] / f["exchange_time"]) + f["n_inf"])
                       / d["n_t"][0], "-", color=f"C{k}", lw=1)
        ax[1].errorbar(math.sqrt(run["shields"]), f["ratio"], f.error("ratio"), fmt="ko", ms=4)
        ax[2].errorbar(math.sqrt(run["shields"]), f["exchange_time"], f.error("exchange_time"), fmt="ko", ms=4)
    if not ex["runs"]:
        _empty(ax[0], ex["reason"])
    ax[2].axhline(70.0, color="0.6", ls="--", lw=0.8, label="paper: 70")
    ax[0].set_xlabel(r"$t/\sqrt{d/g}$")
    ax[0].set_ylabel(r"$n_t/n_0$")
    ax[0].legend(fontsize=6, frameon=False)
    ax[1].set_xlabel(r"$\sqrt{\Theta}$")
    ax[1].set_ylabel(r"$n_\infty/n_0$")
    ax[2].set_xlabel(r"$\sqrt{\Theta}$")
    ax[2].set_ylabel(r"$T_{ex}/\sqrt{d/g}$")
    ax[2].legend(fontsize=6, frameon=False)
    fig.tight_layout()
    return fig


#: Figure groups in order: name -> (function, whether it takes the store).
FIGURES = {"fig01": (fig1, False), "fig02": (fig2, False), "fig03_04": (fig3_4, True), "fig05": (fig5, True),
           "fig06": (fig6, True), "fig07": (fig7, True), "fig08": (fig8, True), "fig09": (fig9, True),
           "fig10": (fig10, True), "fig11": (fig11, True), "fig12": (fig12, True), "fig13": (fig13, True),
           "fig14": (fig14, True)}


#: PNG metadata of the saved figures: none, so that a figure's bytes are a function of its
#: pixels (matplotlib writes its version as "Software" unless told not to).
PNG_METADATA = {"Software": None}


def save_all(store, folder: Path, dpi: int = 70) -> list[Path]:
    """Every figure group as ``folder/figNN.png`` (small: ``dpi``), from one read of the store;
    without metadata (:data:`PNG_METADATA`): the same store gives the same bytes on one
    machine (the pixels depend on the matplotlib and FreeType builds)."""
    from .paper import load
    st = load(store)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    curves = paper.flux_curves(st)
    out = []
    for name, (f, with_store) in FIGURES.items():
        kwargs = {}
        if with_store:
            kwargs["store"] = st
            if "curves" in f.__code__.co_varnames:
                kwargs["curves"] = curves
        fig = f(**kwargs)
        path = folder / f"{name}.png"
        fig.savefig(path, dpi=dpi, metadata=PNG_METADATA)
        plt.close(fig)
        out.append(path)
    return out
