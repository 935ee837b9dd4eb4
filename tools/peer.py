"""The peer of ``make bench``: Yade's HydroForceEngine sediment-transport example, timed.

Yade (Debian package ``yade``, 2023.02a on Debian 12) ships the DEM-1D RANS
example ``examples/FluidCouplingVANS1D/twoWayCoupling/
sedimentTransportExample_1DRANSCoupling.py`` (R. Maurin): monodisperse spheres
of 6 mm with a linear spring-dashpot contact (``ViscElMat``) in a periodic
inclined channel, driven by a volume-averaged 1D mixing-length fluid column,
the closest relative of sedtrans.  :func:`yade_timing` runs it headless on one
thread at about ``n_grains`` mobile grains, times a fixed number of steps after
its own set-up, and states the cost in the units where codes with different
contact stiffnesses compare fairly: wall time per grain per contact time t_c and
per grain per √(d/g).  :func:`ours_per_grain` puts sedtrans's numbers in the
same units through the same formula (:func:`per_grain`).

The example takes no parameters, so a temporary copy of it is changed by the
documented :data:`SUBSTITUTIONS` (nothing of Yade enters this repository);
``tools/install_yade.sh`` installs the package when the benchmark needs it.
``python tools/peer.py`` runs it from the command line (``tools/bench.py peer`` beside
sedtrans).  Not part of ``make test``; it uses sedtrans's public API only.
"""
from __future__ import annotations

import argparse
import ast
import contextlib
import glob
import gzip
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sedtrans import units

__all__ = ["EXAMPLE", "SUBSTITUTIONS", "WARMUP_STEPS", "BLOCK_STEPS", "install_script", "ensure_yade",
           "find_example", "read_example", "example_parameters", "mobile_grains", "cell_length", "substituted",
           "driver_source", "parse_driver_output", "per_grain", "ours_per_grain", "peer_result", "speedup",
           "yade_timing"]

#: The example, relative to Yade's documentation folder (``/usr/share/doc/yade*``); Debian may gzip it.
EXAMPLE = "examples/FluidCouplingVANS1D/twoWayCoupling/sedimentTransportExample_1DRANSCoupling.py"

#: What a temporary copy of the example gets changed, as (line pattern, replacement, reason); each
#: pattern must match exactly one line, so that a changed example fails loudly instead of running unscaled.
SUBSTITUTIONS = (
    (r"^lengthCell = .*$", "lengthCell = {length_cell}",
     "the streamwise cell length (d) that gives about n_grains mobile grains; width (10 d) and bed "
     "depth (10 layers) stay the example's, as in the issue's 26 d x 10 d measurement"),
    (r"^saveData = .*$", "saveData = 0",
     "no post-processing files written (its measure() still averages and prints every 0.1 s, the example's own "
     "monitoring)"),
    (r"^O\.run\(\)$", "",
     "the driver runs the set-up and then the timed steps itself, in the foreground"),
)

#: The line of the driver's output that carries its measurement (JSON after the tag).
RESULT_TAG = "sedtrans-peer: "

#: Keys the driver's JSON must have.
DRIVER_KEYS = ("version", "threads", "grains", "fixed_grains", "contacts", "steps", "simulated_time", "wall",
               "blocks", "setup_wall", "setup_steps", "warmup", "dt_last", "kn", "cn", "mass1", "mass2", "young",
               "radius", "density", "restitution", "diameter", "gravity")

# Steps per O.run() call while waiting for the end of set-up: the example checks for the end of its
# gravity deposition every 0.01 s of simulated time (~210 steps), so set-up ends at most this many
# untimed steps after the fluid is switched on.
_SETUP_CHUNK = 200

#: Untimed steps after the set-up: the freshly deposited bed compacts once the fluid is on (at 3,029
#: grains the real contacts grow from ~4,900 to ~7,000 over the first ~5,000 steps, then stay), and
#: sedtrans is timed on a settled bed, so the peer is too.
WARMUP_STEPS = 6000

#: Timed steps per block: each block holds ~5 of the example's fluid solves (every ~210 steps), so the
#: spread of the blocks' times shows the machine's noise rather than where the solves fall.
BLOCK_STEPS = 1000

# The driver, run by Yade (`yade -x` executes it in Yade's globals: O, Sphere, ... are there).  The
# example's gravityDeposition() ends the set-up: it switches the fluid on, then kills its own PyRunner.
_DRIVER_BODY = '''\
import json, time
from yade import config
t_start = time.perf_counter()
with open(PARAMS["example"]) as f:
    exec(compile(f.read(), PARAMS["example"], "exec"), globals())
while not gravDepo.dead:
    O.run(PARAMS["setup_chunk"], True)
setup_steps = O.iter
if PARAMS["warmup"]:
    O.run(PARAMS["warmup"], True)
setup_wall = time.perf_counter() - t_start
iter0, time0 = O.iter, O.time
blocks = []
while O.iter - iter0 < PARAMS["steps"]:
    n = min(PARAMS["block"], PARAMS["steps"] - (O.iter - iter0))
    t0, c0 = time.perf_counter(), time.process_time()
    O.run(n, True)
    blocks.append([n, time.perf_counter() - t0, time.process_time() - c0])
spheres = [b for b in O.bodies if isinstance(b.shape, Sphere)]
mobile = {b.id for b in spheres if b.dynamic}
real = [i for i in O.interactions if i.isReal]
contact = next(i for i in real if i.id1 in mobile and i.id2 in mobile)
print(PARAMS["tag"] + json.dumps({
    "version": config.version, "threads": O.numThreads,
    "grains": len(mobile), "fixed_grains": len(spheres) - len(mobile), "contacts": len(real),
    "steps": O.iter - iter0, "simulated_time": O.time - time0, "wall": sum(b[1] for b in blocks),
    "blocks": blocks, "setup_wall": setup_wall, "setup_steps": setup_steps, "warmup": PARAMS["warmup"],
    "dt_last": O.dt, "kn": contact.phys.kn, "cn": contact.phys.cn,
    "mass1": O.bodies[contact.id1].state.mass, "mass2": O.bodies[contact.id2].state.mass,
    "young": youngMod, "radius": diameterPart / 2.0, "density": densPart, "restitution": restitCoef,
    "diameter": diameterPart, "gravity": gravityVector.norm()}), flush=True)
'''


def install_script() -> Path:
    """``tools/install_yade.sh``: checks for Yade, installs Debian's package as root, else names it."""
    return Path(__file__).resolve().parent / "install_yade.sh"


def ensure_yade(install: bool = True) -> str:
    """Path of the ``yade`` executable, installing Debian's package first when it is missing.

    Parameters
    ----------
    install : bool
        With False only check (``SEDTRANS_NO_INSTALL``): a missing Yade raises and names the package.

    Raises
    ------
    RuntimeError
        Yade is missing and could not be installed; the message is the install script's.
    """
    exe = shutil.which("yade")
    if exe:
        return exe
    env = dict(os.environ)
    if not install:
        env["SEDTRANS_NO_INSTALL"] = "1"
    proc = subprocess.run([str(install_script())], env=env, capture_output=True, text=True)
    exe = shutil.which("yade")
    if proc.returncode or not exe:
        raise RuntimeError(f"Yade is needed for the peer benchmark and is missing:\n"
                           f"{proc.stdout}{proc.stderr}".rstrip())
    return exe


def find_example() -> Path:
    """The example as installed by Debian's ``yade`` package (plain or gzipped)."""
    patterns = [f"/usr/share/doc/yade*/{EXAMPLE}", f"/usr/share/doc/yade*/{EXAMPLE}.gz"]
    for pattern in patterns:
        found = sorted(glob.glob(pattern))
        if found:
            return Path(found[0])
    raise FileNotFoundError(f"Yade's example not found ({' or '.join(patterns)}); is the package yade installed?")


def read_example(path: Path) -> str:
    """The example's source text (gunzipped when Debian ships it compressed)."""
    if path.suffix == ".gz":
        with gzip.open(path, "rt", encoding="utf-8") as f:
            return f.read()
    return path.read_text(encoding="utf-8")


def example_parameters(source: str) -> dict:
    """The example's top-level ``name = number`` assignments (``lengthCell = 10`` ...), read without running it."""
    out = {}
    for node in ast.parse(source).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            try:
                value = ast.literal_eval(node.value)
            except ValueError:
                continue
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                out[node.targets[0].id] = value
    return out


def mobile_grains(length_cell: int, params: dict) -> int:
    """Mobile grains the example creates in a cell ``length_cell`` d long.

    Notes
    -----
    The example's own count: ``Nlayer`` layers at packing fraction ``phiPartMax`` over the
    ``lengthCell`` d x ``widthCell`` d cell, int(N φ L W / (π/6)) in grain diameters.
    """
    return int(params["Nlayer"] * params["phiPartMax"] * length_cell * params["widthCell"] / (math.pi / 6.0))


def cell_length(n_grains: int, params: dict) -> int:
    """The whole cell length (d) whose :func:`mobile_grains` is closest to ``n_grains``.

    Whole, because the example lays its fixed rough base on a grid of int(L/d) x int(W/d) grains.
    """
    if n_grains < 1:
        raise ValueError(f"n_grains must be >= 1, got {n_grains}")
    guess = max(1, round(n_grains * (math.pi / 6.0) / (params["Nlayer"] * params["phiPartMax"] * params["widthCell"])))
    return min((L for L in (guess - 1, guess, guess + 1) if L >= 1),
               key=lambda L: abs(mobile_grains(L, params) - n_grains))


def substituted(source: str, length_cell: int) -> str:
    """The example's source with :data:`SUBSTITUTIONS` applied (each pattern must match exactly one line)."""
    for pattern, replacement, _reason in SUBSTITUTIONS:
        source, n = re.subn(pattern, replacement.format(length_cell=length_cell), source, flags=re.M)
        if n != 1:
            raise ValueError(f"Yade's example changed: the pattern {pattern!r} matches {n} lines, expected one")
    return source


def driver_source(example: Path, steps: int, warmup: int = WARMUP_STEPS) -> str:
    """The driver Yade runs: its parameters, then the fixed body (set-up and ``warmup`` steps, then
    ``steps`` timed steps in blocks of :data:`BLOCK_STEPS`, then one JSON line)."""
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    if warmup < 0:
        raise ValueError(f"warmup must be >= 0, got {warmup}")
    params = {"example": str(example), "steps": int(steps), "warmup": int(warmup), "block": BLOCK_STEPS,
              "setup_chunk": _SETUP_CHUNK, "tag": RESULT_TAG}
    return ("# sedtrans's peer driver for Yade, generated at run time (see tools/peer.py)\n"
            f"PARAMS = {params!r}\n" + _DRIVER_BODY)


def parse_driver_output(text: str) -> dict:
    """The measurement in the driver's output: the JSON of its last ``sedtrans-peer:`` line.

    Raises
    ------
    RuntimeError
        No such line, or one without every key of :data:`DRIVER_KEYS`; the message quotes the output's tail.
    """
    lines = [ln for ln in text.splitlines() if ln.startswith(RESULT_TAG)]
    tail = "\n".join(text.splitlines()[-20:])
    if not lines:
        raise RuntimeError(f"Yade's driver printed no '{RESULT_TAG.strip()}' line; its last lines:\n{tail}")
    out = json.loads(lines[-1][len(RESULT_TAG):])
    missing = [k for k in DRIVER_KEYS if k not in out]
    if missing:
        raise RuntimeError(f"Yade's driver output lacks {', '.join(missing)}: {lines[-1]}")
    return out


def per_grain(wall_per_step: float, grains: int, dt: float, t_c: float, d: float, g: float) -> dict:
    """Wall time per step in the units where two DEM codes compare: per grain per t_c and per √(d/g).

    Parameters
    ----------
    wall_per_step : float
        Wall time of one time step (s).
    grains : int
        Mobile grains (the ones integrated).
    dt, t_c : float
        Time step and contact time, in the code's own time unit.
    d, g : float
        Grain diameter and gravity in the same units (d = g = 1 in sedtrans's code units).

    Returns
    -------
    dict
        ``wall_per_step`` (s), ``steps_per_contact`` = t_c/dt, ``wall_per_contact_time`` = wall_per_step
        t_c/dt (s per simulated t_c), ``wall_per_grain_per_contact_time`` (that / grains),
        ``wall_per_sqrt_d_over_g`` and ``wall_per_grain_per_sqrt_d_over_g`` likewise for √(d/g),
        ``grain_steps_per_second``.

    Notes
    -----
    Per t_c is the fair unit when the stiffnesses differ: a code's time step is set by its contact
    duration, so a softer contact law buys larger steps without being faster per step.  Per √(d/g)
    is what a run of given physical length costs with each code's own stiffness.

    Examples
    --------
    The issue's measurement of Yade: 4.05 ms/step for 3,029 grains at dt = t_c/6.5, 26 ms per t_c.

    >>> round(per_grain(4.05e-3, 3029, 1.0, 6.5, 1.0, 1.0)["wall_per_contact_time"], 4)
    0.0263
    """
    for name, value in (("wall_per_step", wall_per_step), ("grains", grains), ("dt", dt), ("t_c", t_c),
                        ("d", d), ("g", g)):
        if not value > 0:
            raise ValueError(f"{name} must be > 0, got {value}")
    time_unit = math.sqrt(d / g)
    return {"wall_per_step": wall_per_step, "steps_per_contact": t_c / dt,
            "wall_per_contact_time": wall_per_step * t_c / dt,
            "wall_per_grain_per_contact_time": wall_per_step * t_c / dt / grains,
            "sqrt_d_over_g": time_unit,
            "wall_per_sqrt_d_over_g": wall_per_step * time_unit / dt,
            "wall_per_grain_per_sqrt_d_over_g": wall_per_step * time_unit / dt / grains,
            "grain_steps_per_second": grains / wall_per_step}


def ours_per_grain(per_step_seconds: float, grains: int, dt: float, t_c: float, d: float = 1.0,
                   g: float = 1.0) -> dict:
    """sedtrans's side of the comparison: :func:`per_grain` in code units (d = g = 1, Table I).

    Examples
    --------
    >>> from sedtrans.scene import Scene
    >>> s = Scene.from_dict({"density_ratio": 2.0, "shields": 0.3, "steps_per_contact": 50.0})
    >>> r = ours_per_grain(0.9e-3, 2969, s.resolved.timestep, s.contact_time)   # the issue's 0.9 ms/step at t_c/50
    >>> round(r["wall_per_contact_time"], 3)
    0.045
    """
    return per_grain(per_step_seconds, grains, dt, t_c, d, g)


def peer_result(raw: dict) -> dict:
    """The driver's measurement (:func:`parse_driver_output`) in the units of :func:`per_grain`, in Yade's SI units.

    Notes
    -----
    t_c is the duration of a contact between two mobile grains of Yade's linear spring-dashpot law
    (``Law2_ScGeom_ViscElPhys_Basic``), π/√(k_n/m* − (c_n/2m*)²) (:func:`sedtrans.units.contact_time`,
    the formula of sedtrans's own t_c), with k_n and c_n read from a real contact and m* = m₁m₂/(m₁+m₂).
    Linear, so it does not depend on the impact velocity.  k_n is checked against the example's
    material: each grain's 2 E R in series, E R; c_n is Yade's, solved from the restitution e_n.
    dt is the mean time step of the timed steps (Yade's GlobalStiffnessTimeStepper adapts it).
    ``wall_per_step`` is the mean over all timed steps; ``wall_per_step_best`` that of the fastest
    block, the least disturbed by other work on the machine (``block_spread``: (slowest − fastest)
    / mean, a measure of that disturbance); ``cpu_share`` is Yade's CPU time over its wall time in
    the timed steps: below 1, other processes took turns on its core (the machine had more runnable
    processes than cores), and ``cpu_per_step`` is then the better estimate of an undisturbed step.
    """
    mass_reduced = raw["mass1"] * raw["mass2"] / (raw["mass1"] + raw["mass2"])
    kn_material = raw["young"] * raw["radius"]
    if not math.isclose(raw["kn"], kn_material, rel_tol=1e-6):
        raise RuntimeError(f"Yade's contact stiffness {raw['kn']:g} differs from the example's material's "
                           f"E R = {kn_material:g}: the contact law is not the one peer_result assumes")
    t_c = units.contact_time(raw["kn"], raw["cn"], mass_reduced)
    dt = raw["simulated_time"] / raw["steps"]
    per_block = [wall / n for n, wall, _cpu in raw["blocks"]]
    mean = raw["wall"] / raw["steps"]
    cpu = sum(c for _n, _wall, c in raw["blocks"])
    out = {"code": f"Yade {raw['version']} (HydroForceEngine example)", "version": raw["version"],
           "threads": raw["threads"], "grains": raw["grains"], "fixed_grains": raw["fixed_grains"],
           "contacts": raw["contacts"], "steps": raw["steps"], "wall": raw["wall"],
           "wall_per_step_best": min(per_block), "block_spread": (max(per_block) - min(per_block)) / mean,
           "cpu_per_step": cpu / raw["steps"], "cpu_share": cpu / raw["wall"],
           "setup_wall": raw["setup_wall"], "setup_steps": raw["setup_steps"], "warmup": raw["warmup"],
           "dt": dt, "dt_last": raw["dt_last"], "t_c": t_c,
           "kn": raw["kn"], "cn": raw["cn"], "reduced_mass": mass_reduced,
           "restitution": raw["restitution"], "d": raw["diameter"], "g": raw["gravity"]}
    out.update(per_grain(mean, raw["grains"], dt, t_c, raw["diameter"], raw["gravity"]))
    return out


def speedup(ours: dict, peer: dict) -> dict:
    """How many times faster sedtrans is than the peer (> 1: faster), per grain per t_c, per grain per
    √(d/g) and per step, from two results of :func:`per_grain`."""
    return {"per_contact_time": peer["wall_per_grain_per_contact_time"] / ours["wall_per_grain_per_contact_time"],
            "per_sqrt_d_over_g": peer["wall_per_grain_per_sqrt_d_over_g"] / ours["wall_per_grain_per_sqrt_d_over_g"],
            "per_step": peer["wall_per_step"] / ours["wall_per_step"]}


def yade_timing(n_grains: int = 3000, steps: int = 3000, timeout: float = 600.0, install: bool = True,
                workdir: Path | None = None, warmup: int = WARMUP_STEPS) -> dict:
    """Run Yade's HydroForceEngine example at about ``n_grains`` mobile grains on one thread and time it.

    Parameters
    ----------
    n_grains : int
        Mobile grains wanted; the cell length is the whole number of d closest to it
        (3000 gives the issue's 26 d x 10 d cell, 3,029 grains).
    steps : int
        Timed steps after the set-up.  3000 (~13 s) span ~14 of the example's fluid solves
        (every 0.01 s, ~210 steps), so the fluid's share of the cost is averaged, not sampled once.
    timeout : float
        Seconds for the whole Yade run (set-up included) before it is killed: about ten times what
        the default takes on the 2-core machine (~50 s).
    install : bool
        Install Debian's ``yade`` when missing (as root); False only checks and names it.
    workdir : Path or None
        Where the driver, the scaled copy of the example and Yade's log are kept; None: a temporary
        folder, removed afterwards.
    warmup : int
        Untimed steps after the example's set-up (:data:`WARMUP_STEPS`).

    Returns
    -------
    dict
        :func:`peer_result`, plus ``command`` (the exact command line), ``example``, ``length_cell``,
        ``width_cell`` (d), ``total_wall`` (s, Yade's start-up and set-up included) and
        ``load_before``, ``load_after`` (the machine's 1-minute load average around the run; Yade
        itself adds about 1: above ~1.5 the other core was busy).
    """
    exe = ensure_yade(install)
    example = find_example()
    source = read_example(example)
    params = example_parameters(source)
    length = cell_length(n_grains, params)
    scaled = substituted(source, length)
    scratch = (tempfile.TemporaryDirectory(prefix="sedtrans-peer-") if workdir is None
               else contextlib.nullcontext(workdir))
    with scratch as where:
        folder = Path(where)
        folder.mkdir(parents=True, exist_ok=True)
        copy = folder / "example_scaled.py"
        copy.write_text(scaled, encoding="utf-8")
        driver = folder / "yade_driver.py"
        driver.write_text(driver_source(copy, steps, warmup), encoding="utf-8")
        cmd = [exe, "-j1", "-n", "-x", str(driver)]
        env = dict(os.environ, OMP_NUM_THREADS="1")
        load_before = os.getloadavg()[0]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as e:
            raise RuntimeError(f"Yade did not finish within {timeout:g} s: {shlex.join(cmd)}") from e
        total = time.perf_counter() - t0
        load_after = os.getloadavg()[0]
        (folder / "yade.log").write_text(proc.stdout + proc.stderr, encoding="utf-8")
        if proc.returncode:
            tail = "\n".join((proc.stdout + proc.stderr).splitlines()[-20:])
            raise RuntimeError(f"Yade exited with status {proc.returncode}: {shlex.join(cmd)}\n{tail}")
        out = peer_result(parse_driver_output(proc.stdout))
    out.update({"command": shlex.join(cmd), "example": str(example), "length_cell": length,
                "width_cell": params["widthCell"], "total_wall": total, "load_before": load_before,
                "load_after": load_after})
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="tools/peer.py",
                                description="time Yade's HydroForceEngine sediment-transport example")
    p.add_argument("--grains", type=int, default=3000, help="mobile grains wanted (default 3000)")
    p.add_argument("--steps", type=int, default=3000, help="timed steps after the set-up (default 3000)")
    p.add_argument("--warmup", type=int, default=WARMUP_STEPS,
                   help=f"untimed steps after the set-up (default {WARMUP_STEPS})")
    p.add_argument("--timeout", type=float, default=600.0, help="seconds before Yade is killed (default 600)")
    p.add_argument("--no-install", action="store_true", help="do not install Yade, only name what is missing")
    p.add_argument("--keep", type=Path, help="keep the driver, the scaled example and Yade's log in this folder")
    p.add_argument("--json", action="store_true", help="print the whole result as JSON")
    args = p.parse_args(argv)
    r = yade_timing(args.grains, args.steps, args.timeout, not args.no_install, args.keep, args.warmup)
    if args.json:
        print(json.dumps(r, indent=1))
        return 0
    print(f"{r['code']}, {r['threads']} thread: {r['grains']} mobile grains ({r['fixed_grains']} fixed) in a "
          f"{r['length_cell']} d x {r['width_cell']:g} d cell, {r['contacts']} contacts; {r['steps']} steps timed "
          f"after a set-up of {r['setup_steps']} + {r['warmup']} steps ({r['setup_wall']:.1f} s)")
    print(f"  wall per step:        {r['wall_per_step'] * 1e3:.3f} ms mean, {r['wall_per_step_best'] * 1e3:.3f} ms "
          f"best block (spread {r['block_spread'] * 100:.0f}%), {r['cpu_per_step'] * 1e3:.3f} ms CPU "
          f"({r['cpu_share'] * 100:.0f}% of wall), {r['grain_steps_per_second']:.3g} grain-steps/s")
    print(f"  dt = {r['dt']:.4g} s, t_c = {r['t_c']:.4g} s (t_c/dt = {r['steps_per_contact']:.2f}), "
          f"sqrt(d/g) = {r['sqrt_d_over_g']:.4g} s")
    print(f"  per t_c:              {r['wall_per_contact_time'] * 1e3:.2f} ms, "
          f"{r['wall_per_grain_per_contact_time'] * 1e6:.3f} us per grain")
    print(f"  per sqrt(d/g):        {r['wall_per_sqrt_d_over_g']:.3f} s, "
          f"{r['wall_per_grain_per_sqrt_d_over_g'] * 1e6:.1f} us per grain")
    print(f"  command: {r['command']}  (all in {r['total_wall']:.1f} s; load average {r['load_before']:.2f} "
          f"before, {r['load_after']:.2f} after)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
