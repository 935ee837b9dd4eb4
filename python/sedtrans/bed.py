"""The settled bed: generated, poured and settled once per bed key, then cached.

The bed is prepared dry (it does not depend on the fluid), so every scene with
the same grains, contacts and box shares it: the cache key is
:func:`sedtrans.identity.bed_key`.  A bed directory is written under a
temporary name and renamed when complete, under a lock, so a killed or
concurrent preparation never leaves a half-made bed in the cache.
"""
from __future__ import annotations

import fcntl
import hashlib
import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import decks, engine, units
from .deckvalues import bed_values
from .packing import bed_packing, surface_height, volume_fraction_profile
from .paths import cache_dir, inputs_dir
from .rawio import load_dump
from .scene import Scene

__all__ = ["BedError", "Bed", "cache_dir", "initial_packing", "write_data_file", "prepare_bed",
           "bed_recipe", "SETTLED_KE", "LAYOUT_VERSION", "REPLICA_SETTLE"]

#: Mean kinetic energy per grain (m g d) below which a bed counts as settled:
#: an rms speed of about 1.4e-3 sqrt(gd), far below any transport velocity.
SETTLED_KE = 1e-6
#: Version of the bed generation in this module, part of the cache key (bump when
#: initial_packing or _measure change; the decks are hashed into the key anyway).
LAYOUT_VERSION = 4


def _recipe_hash() -> str:
    """Hash of the decks that make a bed: editing them invalidates cached beds."""
    h = hashlib.sha256()
    for name in ("bed_prepare.in", "contacts.in"):
        h.update((inputs_dir() / name).read_bytes())
    return h.hexdigest()[:8]


def bed_recipe() -> str:
    """What the beds are made by: the layout version and the hash of the bed decks (part
    of every bed's cache key, and of the bench runs' keys)."""
    return f"v{LAYOUT_VERSION}-{_recipe_hash()}"


class BedError(RuntimeError):
    pass


# ---------------------------------------------------------------------------
# generation

def initial_packing(scene: Scene):
    """Grains of a fresh bed: a rough base and a loose lattice of mobile grains above it.

    Returns
    -------
    dict with arrays ``type`` (1 mobile, 2 base), ``diameter``, ``x``, ``y``, ``z``.

    Notes
    -----
    Diameters are uniform in [(1-p) d, (1+p) d] (paper Sec. II.A: largest grain
    about 20% above the mean).  The base is one row of fixed grains resting on
    z = 0 (in the periodic geometry, rows across the width no further apart than the
    smallest grain), one per mean diameter of length; the gaps between them are smaller
    than the smallest grain.  Mobile grains start on a lattice with spacing
    1.02 (1+p) d, odd layers shifted by half a spacing; a partial top layer takes
    sites spread evenly along the box, so that every stretch of the box holds the same
    number of grains (layout 4; a top layer filled from x = 0 made a thickness step).  In the
    ``planar`` geometry every centre is at y = width/2 (exactly the same float, so
    no y force ever arises); in the ``periodic`` one the lattice has as many rows
    across the width as are (1+p) d apart, neighbouring rows shifted in x by half a
    spacing (one row: random y).
    """
    rng = np.random.default_rng(scene.seed)
    L, W, p = scene.length, scene.width, scene.polydispersity
    lo, hi = 1.0 - p, 1.0 + p

    per_base_row = max(1, int(math.floor(L)))
    # periodic: rows of base grains across the width, no further apart than the smallest
    # grain, so no mobile grain finds a way down to the floor
    base_rows = 1 if scene.planar else max(1, int(math.ceil(W / lo)))
    n_base = per_base_row * base_rows
    step = L / per_base_row
    d_base = rng.uniform(lo, hi, n_base)
    jx, jy = np.arange(n_base) % per_base_row, np.arange(n_base) // per_base_row
    x_base = (jx + 0.5 + 0.5 * (jy % 2)) * step + rng.uniform(-0.1, 0.1, n_base) * step
    y_base = np.full(n_base, 0.5 * W) if scene.planar else (jy + 0.5) * (W / base_rows)
    z_base = 0.5 * d_base

    a = 1.02 * hi
    per_row = int(math.floor(L / a))
    if per_row < 1:
        raise BedError(f"box length {L} d holds no lattice site of spacing {a:.3g} d")
    # rows across a periodic width, their centres W/rows >= (1+p) d apart
    rows = 1 if scene.planar else max(1, int(math.floor(W / hi)))
    per_layer = per_row * rows
    n = scene.n_grains
    layers = -(-n // per_layer)
    ix = np.arange(n) % per_row
    iy = (np.arange(n) // per_row) % rows
    iz = np.arange(n) // per_layer
    # the top layer, when partial, takes sites spread evenly along the whole length: filled
    # from x = 0 it made the poured bed one layer thicker over part of the box (a 1000 d
    # bed +4% over x < 600, -3 to -6% beyond), a step the flux then took ~500 sqrt(d/g) of
    # transport to smooth out, raising it by up to 15% meanwhile (docs/numerics.md, "The bed")
    full = (layers - 1) * per_layer
    m = n - full
    if m < per_layer:
        site = np.floor((np.arange(m) + 0.5) * (per_layer / m)).astype(int)  # x-major: rows at each x
        ix[full:], iy[full:] = site // rows, site % rows
    x = ((ix + 0.5 * ((iz + iy) % 2)) * (L / per_row) + rng.uniform(-0.05, 0.05, n)) % L
    z0 = 2.0 * hi + 0.5 * a
    z = z0 + iz * a
    d = rng.uniform(lo, hi, n)
    if scene.planar:
        y = np.full(n, 0.5 * W)
    elif rows > 1:
        y = (iy + 0.5) * (W / rows)
    else:
        y = rng.uniform(0.0, W, n)
    top = z0 + (layers - 1) * a + 0.5 * hi
    if top > scene.box_height - 1.0:
        raise BedError(f"the loose initial packing reaches z = {top:.1f} d, above the box height "
                       f"{scene.box_height:.1f} d less 1 d: make the box taller or the bed shallower")
    return {"type": np.concatenate([np.ones(n, int), np.full(n_base, 2)]),
            "diameter": np.concatenate([d, d_base]),
            "x": np.concatenate([x, x_base % L]),
            "y": np.concatenate([y, y_base]),
            "z": np.concatenate([z, z_base])}


def write_data_file(path: Path, scene: Scene, grains: dict) -> Path:
    """LIGGGHTS data file (atom_style granular: id type diameter density x y z)."""
    n = len(grains["type"])
    lines = [f"LIGGGHTS data file: sedtrans bed {scene.bed_key()} (seed {scene.seed})", "",
             f"{n} atoms", "3 atom types", "",
             f"0 {scene.length!r} xlo xhi", f"0 {scene.width!r} ylo yhi", f"0 {scene.box_height!r} zlo zhi",
             "", "Atoms", ""]
    rho = units.GRAIN_DENSITY
    for i in range(n):
        vals = (float(grains[k][i]) for k in ("diameter", "x", "y", "z"))
        d, x, y, z = (repr(v) for v in vals)
        lines.append(f"{i + 1} {int(grains['type'][i])} {d} {rho!r} {x} {y} {z}")
    path.write_text("\n".join(lines) + "\n")
    return path


# ---------------------------------------------------------------------------
# reading and measuring

@dataclass(frozen=True)
class Bed:
    """A settled bed in the cache."""

    path: Path
    info: dict

    @property
    def restart(self) -> Path:
        return self.path / "bed.restart"

    @property
    def surface(self) -> float:
        """z where φ = φ_b/2 (the paper's z = 0)."""
        return self.info["surface"]

    @property
    def phi_bed(self) -> float:
        return self.info["phi_bed"]

    def grains(self) -> dict:
        """The mobile grains of the settled bed (id, type, radius, x, y, z, vx, vy, vz)."""
        dump = load_dump(self.path / "bed_settled.dump")
        keep = dump["type"] == 1
        return {k: (v[keep] if isinstance(v, np.ndarray) else v) for k, v in dump.items()}


def _measure(scene: Scene, dump: dict, n_base: int) -> dict:
    mobile = dump["type"] == 1
    z, r = dump["z"][mobile], dump["radius"][mobile]
    area = scene.area
    zc, phi = volume_fraction_profile(z, r, area, 0.0, float(np.max(z + r)) + 1.0)
    base_top = scene.max_diameter  # the base grains rest on z = 0
    top = float(np.max(z + r))
    try:
        phi_bed = bed_packing(zc, phi, base_top, top)
    except ValueError as exc:
        raise BedError(str(exc)) from None
    ke = 0.5 * np.sum(units.GRAIN_DENSITY * np.pi / 6 * (2 * r) ** 3
                      * (dump["vx"][mobile] ** 2 + dump["vy"][mobile] ** 2 + dump["vz"][mobile] ** 2))
    return {"phi_bed": phi_bed, "surface": surface_height(zc[zc < top], phi[zc < top], phi_bed), "top": top,
            "base_top": base_top, "n_mobile": int(mobile.sum()), "n_base": n_base,
            "ke_per_grain": float(ke / mobile.sum())}


#: Settling time of a bed built from copies of a settled one (sqrt(d/g)): the copies join
#: without seams, so only the tangential contact history, lost in the copy, has to build
#: up again (a few contact times); further stretches follow until the bed is at rest.
REPLICA_SETTLE = 5.0


def _copies(scene: Scene) -> int:
    unit = scene.resolved.bed_unit
    if unit is None or scene.length <= unit * (1 + 1e-9):
        return 1
    return int(math.ceil(scene.length / unit - 1e-9))


def _unit_scene(scene: Scene, copies: int) -> Scene:
    grains = None if scene.bed_grains is None else max(1, round(scene.bed_grains / copies))
    return scene.replace(length=scene.length / copies, bed_grains=grains, bed_unit=None, height=scene.box_height)


def _replicated(dump: dict, length: float, copies: int) -> dict:
    """The grains (mobile and base) of a settled bed, ``copies`` times along x."""
    order = np.argsort(dump["id"])
    one = {k: np.asarray(dump[k])[order] for k in ("type", "radius", "x", "y", "z")}
    return {"type": np.tile(one["type"].astype(int), copies),
            "diameter": np.tile(2.0 * one["radius"], copies),
            "x": np.concatenate([one["x"] + i * length for i in range(copies)]),
            "y": np.tile(one["y"], copies), "z": np.tile(one["z"], copies)}


def prepare_bed(scene: Scene, *, settle_time: float = 30.0, max_chunks: int = 8, nprocs: int = 1, on_line=None,
                cache: Path | None = None) -> Bed:
    """Return the settled bed of ``scene``, preparing it when it is not cached.

    Raises
    ------
    BedError
        When the grains are still moving after ``settle_time`` (mean kinetic energy
        per grain above :data:`SETTLED_KE`), or the packing does not fit the box.
    """
    scene.validate()
    root = Path(cache or cache_dir()).resolve() / "beds"
    root.mkdir(parents=True, exist_ok=True)
    key = f"{scene.bed_key()}-{bed_recipe()}"
    final = root / key
    with open(root / f"{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if (final / "bed.json").exists():
            return Bed(final, json.loads((final / "bed.json").read_text()))
        work = root / f"{key}.partial"
        shutil.rmtree(work, ignore_errors=True)
        work.mkdir()
        copies = _copies(scene)
        if copies > 1:
            # from a settled bed a copy-length long: already packed, it settles in a few sqrt(d/g)
            unit = prepare_bed(_unit_scene(scene, copies), settle_time=settle_time, max_chunks=max_chunks,
                               nprocs=nprocs, on_line=on_line, cache=cache)
            grains = _replicated(load_dump(unit.path / "bed_settled.dump"), unit.info["scene"]["length"], copies)
            settle_time = REPLICA_SETTLE
        else:
            grains = initial_packing(scene)
        write_data_file(work / "bed_initial.data", scene, grains)
        steps = int(math.ceil(settle_time / scene.resolved.timestep))
        header = "Bed preparation for sedtrans\n" + json.dumps(scene.bed_dict(), sort_keys=True)
        values = bed_values(scene, steps)
        decks.write_deck(work / "bed_prepare.in", "bed_prepare.in", values, header)
        engine.run_deck("bed_prepare.in", work, nprocs=nprocs, on_line=on_line)
        n_base = int(np.sum(grains["type"] == 2))
        info = _measure(scene, load_dump(work / "bed_settled.dump"), n_base)
        chunks = 1
        # a large bed creeps for longer: go on from the restart until it is at rest
        while info["ke_per_grain"] > SETTLED_KE and chunks < max_chunks:
            (work / "bed.restart").rename(work / "bed_previous.restart")
            decks.write_deck(work / "bed_continue.in", "bed_prepare.in",
                             {**values, "from_restart": 1, "data": "bed_previous.restart"}, header)
            engine.run_deck("bed_continue.in", work, nprocs=nprocs, on_line=on_line,
                            log_name=f"log.continue{chunks}")
            (work / "bed_previous.restart").unlink()
            info = _measure(scene, load_dump(work / "bed_settled.dump"), n_base)
            chunks += 1
        if info["ke_per_grain"] > SETTLED_KE:
            raise BedError(f"bed not settled after {chunks * settle_time:g} sqrt(d/g): kinetic energy per grain "
                           f"{info['ke_per_grain']:.3g} m g d > {SETTLED_KE:g} (log in {work})")
        settle_time = chunks * settle_time
        info.update({"key": key, "scene": scene.bed_dict(), "settle_time": settle_time, "steps": steps,
                     "timestep": scene.resolved.timestep, "copies": copies})
        (work / "bed.json").write_text(json.dumps(info, indent=1, sort_keys=True))
        (work / "bed_initial.data").unlink()
        work.rename(final)
        return Bed(final, info)
