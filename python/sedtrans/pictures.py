"""Pictures of the grains: a side view of a window of the box, and a short movie.

Both are drawn from the per-grain snapshots of ``result.h5`` (``/snapshots``: ``t``,
``id``, ``radius``, and per snapshot and grain ``x``, ``z`` (from the reference
height z = 0 where φ = φ_b/2), ``vx``), with the box length from the attribute
``scene.length``.  Grains are discs of their true radius in a frame of equal
scales (d on both axes), coloured by their horizontal velocity u_x; the
time-averaged fluid velocity u(z) and grain velocity (from ``/profiles``) stand
beside, on the same height axis.
"""
from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402

from .physical import scale_of  # noqa: E402
from .results import Result  # noqa: E402

__all__ = ["View", "view_of", "side_view", "grain_picture", "grain_movie", "MIN_WINDOW", "BED_SHOWN", "CMAP"]

#: Default window length in d: about 40 grains across, so that at the 1000 d of the
#: paper's box a grain is still ~25 pixels wide in a 1000-pixel picture.
MIN_WINDOW = 40.0
#: Depth of bed shown below z = 0, in d: enough layers to see that the bed is static.
BED_SHOWN = 5.0
#: Colour map of u_x: dark for the static bed, bright for the moving grains.
CMAP = "viridis"


@dataclass(frozen=True)
class View:
    """What a picture shows: x in [x0, x0 + window], z in [zmin, zmax] (d), colours
    u_x in [0, umax] (√(gd))."""

    x0: float
    window: float
    zmin: float
    zmax: float
    umax: float


def _scene(result: Result) -> dict:
    return result.scene


def view_of(result: Result, snaps: dict, frames=None, window: float | None = None, x0: float = 0.0) -> View:
    """A view that holds the transport layer of the given frames (default: all)."""
    length = float(_scene(result)["length"])
    frames = range(len(snaps["t"])) if frames is None else frames
    z = np.concatenate([snaps["z"][i] for i in frames])
    vx = np.concatenate([snaps["vx"][i] for i in frames])
    r = snaps["radius"]
    s = result.summary
    layer = float(s["z_bar"] + 5 * s["lambda"]) if np.isfinite(s.get("lambda", np.nan)) else 0.0
    # the highest grains, but not a rare hop far above the layer that would squash the picture
    top = float(np.percentile(z, 99.9)) + float(r.max()) + 0.5
    zmin = max(float(z.min() - r.max()), -BED_SHOWN)
    zmax = max(4.0, layer, min(top, 3 * max(layer, 4.0)))
    if window is None:
        window = min(length, max(MIN_WINDOW, 2.5 * (zmax - zmin)))
    if not (window > 0 and math.isfinite(window)):
        raise ValueError(f"window = {window!r} must be a length > 0 (d)")
    moving = vx[z > 0]
    umax = float(np.percentile(moving, 99)) if moving.size else float(np.abs(vx).max())
    return View(x0=float(x0), window=float(min(window, length)), zmin=zmin, zmax=zmax, umax=max(umax, 1e-3))


def _discs(ax, snaps, i, view: View, length: float, cmap, norm):
    """The grains of frame i that overlap the window, with their periodic images in x."""
    x, z, vx, r = snaps["x"][i], snaps["z"][i], snaps["vx"][i], snaps["radius"]
    order = np.argsort(snaps["y"][i]) if "y" in snaps else slice(None)  # nearer grains drawn last
    x, z, vx, r = x[order], z[order], vx[order], r[order]
    xs = np.concatenate([x - length, x, x + length])
    zs, us, rs = np.tile(z, 3), np.tile(vx, 3), np.tile(r, 3)
    keep = (xs + rs > view.x0) & (xs - rs < view.x0 + view.window) & (zs + rs > view.zmin)
    coll = EllipseCollection(2 * rs[keep], 2 * rs[keep], np.zeros(keep.sum()), units="xy",
                             offsets=np.column_stack([xs[keep], zs[keep]]), offset_transform=ax.transData,
                             cmap=cmap, norm=norm, edgecolors="0.15", linewidths=0.3)
    coll.set_array(us[keep])
    ax.add_collection(coll)
    return coll


def _figure(result: Result, view: View, title_lines: int = 1):
    """Figure with the grain panel (equal scales in x and z), its colour bar, and the
    profile panel beside it on the same height axis; laid out in inches so that the
    grain panel is exactly as tall as its window."""
    aspect = (view.zmax - view.zmin) / view.window
    grain_w = 9.0
    grain_h = grain_w * aspect
    if grain_h > 7.0:
        grain_h, grain_w = 7.0, 7.0 / aspect
    left, gap, bar_w, bar_gap, prof_w, right = 0.8, 0.1, 0.15, 0.85, 1.6, 0.2
    bottom, top = 0.55, 0.25 + 0.2 * title_lines
    width = left + grain_w + gap + bar_w + bar_gap + prof_w + right
    height = bottom + grain_h + top
    fig = plt.figure(figsize=(width, height))

    def box(x, w):
        return [x / width, bottom / height, w / width, grain_h / height]

    ax = fig.add_axes(box(left, grain_w))
    cax = fig.add_axes(box(left + grain_w + gap, bar_w))
    pax = fig.add_axes(box(left + grain_w + gap + bar_w + bar_gap, prof_w), sharey=ax)
    ax.set_xlim(view.x0, view.x0 + view.window)
    ax.set_ylim(view.zmin, view.zmax)
    ax.set_xlabel(r"$x/d$")
    ax.set_ylabel(r"$z/d$  (0 where $\phi = \phi_b/2$)")
    ax.axhline(0.0, color="0.75", lw=0.6, zorder=0)
    ax.set_facecolor("white")
    # fluid and grain velocity profiles (time averages of the steady window)
    p, g = result.profiles, result.grain_profiles
    zsel = (p["z"] >= view.zmin) & (p["z"] <= view.zmax)
    pax.plot(p["u"][zsel], p["z"][zsel], color="tab:blue", label="fluid $u$")
    if "u_grain" in g:
        gsel = (g["z"] >= view.zmin) & (g["z"] <= view.zmax) & np.isfinite(g["u_grain"])
        pax.plot(g["u_grain"][gsel], g["z"][gsel], ".", ms=2.5, color="tab:orange", label="grains")
    pax.axhline(0.0, color="0.75", lw=0.6)
    pax.set_xlabel(r"$u/\sqrt{gd}$")
    pax.set_xlim(left=min(0.0, float(np.nanmin(p["u"][zsel])) if zsel.any() else 0.0))
    pax.tick_params(labelleft=False)
    pax.legend(frameon=False, fontsize=7, loc="upper left")
    pax.set_title("time average", fontsize=8)
    return fig, ax, cax, pax


def _title(result: Result, t: float, view: View, physical: dict | None) -> str:
    sc = _scene(result)
    text = (f"s = {sc['density_ratio']:g}, Θ = {sc['shields']:g}, R_e = {sc['reynolds']:g}: grains at "
            f"t = {t:.1f} √(d/g), coloured by $u_x$; window {view.x0:g}–{view.x0 + view.window:g} d "
            f"of the {float(sc['length']):g} d box")
    if physical:
        text += f"\nd = {physical['grain_diameter'] * 1e3:.3g} mm"
        if physical.get("preset"):
            text += f", {physical['preset']}"
    return text


def _colour_label(physical: dict | None) -> str:
    label = r"$u_x/\sqrt{gd}$"
    if physical:
        label += f"  (1 = {math.sqrt(physical['gravity'] * physical['grain_diameter']):.3g} m/s)"
    return label


def _physical(result: Result) -> dict | None:
    got = scale_of(result)
    return got[1] if got else None


def side_view(result: Result, *, frame: int = -1, window: float | None = None, x0: float = 0.0,
              snaps: dict | None = None):
    """The side view of one snapshot as a matplotlib figure: (figure, grain axes, the
    collection of grain discs, whose offsets and widths are the drawn centres and
    diameters in d).  :func:`grain_picture` saves it."""
    snaps = result.snapshots() if snaps is None else snaps
    if len(snaps.get("t", [])) == 0:
        raise ValueError(f"{result.path}: no snapshots to draw (/snapshots/t is empty)")
    n = len(snaps["t"])
    if not -n <= frame < n:
        raise ValueError(f"frame = {frame} is out of range: the result has {n} snapshots")
    view = view_of(result, snaps, [frame], window, x0)
    physical = _physical(result)
    length = float(_scene(result)["length"])
    fig, ax, cax, _ = _figure(result, view, 2 if physical else 1)
    norm = matplotlib.colors.Normalize(0.0, view.umax)
    coll = _discs(ax, snaps, frame, view, length, plt.get_cmap(CMAP), norm)
    fig.colorbar(coll, cax=cax, label=_colour_label(physical), extend="both")
    fig.suptitle(_title(result, float(snaps["t"][frame]), view, physical), fontsize=9)
    return fig, ax, coll


def grain_picture(result: Result, path: Path, *, frame: int = -1, window: float | None = None,
                  x0: float = 0.0, dpi: int = 120) -> Path:
    """A side view of the grains of one snapshot (default: the last, the end of the run).

    Parameters
    ----------
    result : Result
        An opened result file with ``/snapshots``.
    path : Path
        The PNG to write.
    frame : int
        Index of the snapshot.
    window : float, optional
        Length of box shown, in d (default: :data:`MIN_WINDOW`, longer for a thick
        transport layer, at most the box).
    x0 : float
        Left end of the window, in d.

    Returns
    -------
    The path written.
    """
    fig, _, _ = side_view(result, frame=frame, window=window, x0=x0)
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def grain_movie(result: Result, path: Path, *, fps: float = 4.0, window: float | None = None, x0: float = 0.0,
                dpi: int = 100) -> Path:
    """An MP4 (H.264) of the side view through all snapshots, with one view and one
    colour scale for all frames; needs ``ffmpeg`` (Debian package ``ffmpeg``)."""
    from matplotlib.animation import FFMpegWriter

    if shutil.which("ffmpeg") is None:
        raise RuntimeError("ffmpeg not found: install the Debian package ffmpeg "
                           "(liggghts-src-patch/sysdeps.sh does, as root)")
    if not (fps > 0 and math.isfinite(fps)):
        raise ValueError(f"fps = {fps!r} must be > 0 (frames per second)")
    snaps = result.snapshots()
    n = len(snaps.get("t", []))
    if n == 0:
        raise ValueError(f"{result.path}: no snapshots to animate (/snapshots/t is empty)")
    view = view_of(result, snaps, None, window, x0)
    physical = _physical(result)
    length = float(_scene(result)["length"])
    fig, ax, cax, _ = _figure(result, view, 2 if physical else 1)
    # libx264 with yuv420p (what players expect) needs an even number of pixels each way
    w, h = fig.get_size_inches() * dpi
    fig.set_size_inches((2 * math.ceil(w / 2)) / dpi, (2 * math.ceil(h / 2)) / dpi)
    norm = matplotlib.colors.Normalize(0.0, view.umax)
    cmap = plt.get_cmap(CMAP)
    writer = FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"],
                          metadata={"title": f"sedtrans {result.path}"})
    path = Path(path)
    coll = None
    with writer.saving(fig, str(path), dpi):
        for i in range(n):
            if coll is not None:
                coll.remove()
            coll = _discs(ax, snaps, i, view, length, cmap, norm)
            if i == 0:
                fig.colorbar(coll, cax=cax, label=_colour_label(physical), extend="both")
            fig.suptitle(_title(result, float(snaps["t"][i]), view, physical), fontsize=9)
            writer.grab_frame()
    plt.close(fig)
    return path
