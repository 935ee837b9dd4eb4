"""Command line interface ``sedtrans``.

    sedtrans run --density-ratio 2 --shields 0.3 --out results/water
    sedtrans run --preset quartz-water --grain-diameter 0.5e-3 --ustar 0.03 --out results/sand
    sedtrans sweep --grid shields=0.15,0.2,0.3 --param density_ratio=2 --out results/sweep
    sedtrans sweep --grid shields=0.15,0.2,0.3 --param density_ratio=2 --scheduler slurm --out results/sweep
    sedtrans sweep --grid shields=0.1,0.2,0.3 --param density_ratio=2 --walk shields:both --out results/walk
    sedtrans show results/water/result.h5
    sedtrans movie results/water
    sedtrans export results/water --format ovito
    sedtrans presets
    sedtrans demo

Bad input gives one line naming the parameter, its value and the allowed range,
and exit status 2.  A failed run exits with status 1.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

from . import __version__, engine, schema
from .scene import RunControl, SceneError

__all__ = ["main", "error_line", "DEMO_SCENE", "DEMO_CONTROL", "PHYSICAL_OPTIONS", "SUMMARY_ORDER"]

DEMO_SCENE = {"density_ratio": 2.0, "shields": 0.3, "length": 120.0, "bed_depth": 8.0}
DEMO_CONTROL = {"max_time": 160.0, "average_time": 100.0, "min_transient": 20.0, "segment_time": 20.0,
                "block_time": 5.0, "snapshot_interval": 5.0, "min_average_time": 0.0}

#: Command-line options of a scene in physical units -> PhysicalScene field, unit.
PHYSICAL_OPTIONS = {"grain-diameter": ("grain_diameter", "m"), "grain-density": ("grain_density", "kg/m^3"),
                    "fluid-density": ("fluid_density", "kg/m^3"),
                    "kinematic-viscosity": ("kinematic_viscosity", "m^2/s"), "gravity": ("gravity", "m/s^2"),
                    "ustar": ("shear_velocity", "m/s")}
#: Order in which `show` lists the summary (others follow alphabetically), with the equation of each.
#: What `show` prints, in order, with the equation of each: the result schema, and the
#: mass flux the SI view adds after q_sat.
SUMMARY_ORDER = {f.name: f.equation for f in schema.SUMMARY}
SUMMARY_ORDER = {**dict(list(SUMMARY_ORDER.items())[:1]), "q_sat_mass": "rho_p phi_b q_sat",
                 **dict(list(SUMMARY_ORDER.items())[1:])}


def _value(text: str):
    if text.lower() == "none":
        return None
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _pairs(items, what):
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"{what} {item!r} must be NAME=VALUE")
        k, v = item.split("=", 1)
        out[k.strip()] = v
    return out


def _control_args(p):
    g = p.add_argument_group("run control (times in sqrt(d/g))")
    for f in dataclasses.fields(RunControl):
        if f.name == "nprocs":
            continue
        g.add_argument("--" + f.name.replace("_", "-"), type=float, dest=f"control_{f.name}",
                       help=f"default {f.default}")
    g.add_argument("--np", type=int, default=None, dest="control_nprocs", help="MPI ranks per run (default 1)")


def _physical_args(p):
    from .physical import PRESETS
    g = p.add_argument_group("scene in physical units (SI; instead of --density-ratio and --reynolds)")
    g.add_argument("--preset", choices=sorted(PRESETS), help="materials and gravity (see `sedtrans presets`); "
                   "the options below override its values")
    for opt, (name, unit) in PHYSICAL_OPTIONS.items():
        g.add_argument("--" + opt, type=float, dest=f"physical_{name}", metavar=unit.upper().replace("^", ""),
                       help=f"{name.replace('_', ' ')} [{unit}]" + (" (or --shields)" if opt == "ustar" else ""))


def _physical_values(args) -> dict:
    vals = {k[9:]: v for k, v in vars(args).items() if k.startswith("physical_") and v is not None}
    if getattr(args, "preset", None):
        vals["preset"] = args.preset
    return vals


def _control(args, defaults=None):
    vals = dict(defaults or {})
    vals.update({k[8:]: v for k, v in vars(args).items() if k.startswith("control_") and v is not None})
    return vals


def _fmt(v, err=None) -> str:
    if err is not None and math.isfinite(err):
        return f"{v:.4g} +- {err:.2g}"
    return f"{v:.4g}" if isinstance(v, float) else f"{v}"


def error_line(attrs) -> str:
    """What the summary says of q_sat's error (:mod:`sedtrans.blocking`): whether its blocking
    reached a plateau, else that it is a lower bound, and the flux's integrated correlation
    time (at least that, without a plateau).  Empty for a result without the two attributes."""
    if "q_sat_plateau" not in attrs or "q_sat_correlation_time" not in attrs:
        return ""
    from .blocking import BLOCKS_PER_CORRELATION, MIN_BLOCKS, PLATEAU_LEVELS
    tau = float(attrs["q_sat_correlation_time"])
    need = BLOCKS_PER_CORRELATION * MIN_BLOCKS * 2 ** PLATEAU_LEVELS  # blocks of 10 tau, 32 of them
    if bool(attrs["q_sat_plateau"]):
        return f"  q_sat error: blocking plateau reached; correlation time {tau:.3g} sqrt(d/g)"
    return (f"  q_sat error: no blocking plateau, so a lower bound; correlation time >= {tau:.3g} sqrt(d/g) "
            f"(a plateau needs a window of ~{need:.0f} of them)")


def _print_summary(res, scale=None) -> None:
    """The summary: the short code-unit block, then every summary value in code units and
    in SI when the physical scale is known (``scale`` = (PhysicalScale, record))."""
    s = res.summary
    print(f"result: {res.path} ({res.attrs.get('status')})")
    print(f"  q_sat   = {s['q_sat']:.4g} +- {s['q_sat_err']:.2g}   [d sqrt((s-1) g d)]  (Eq. 29)")
    print(f"  n       = {s['n']:.4g} +- {s['n_err']:.2g}   [1/d^2]  (Eq. 32)")
    print(f"  u_bar   = {s['u_bar']:.4g} +- {s['u_bar_err']:.2g}   [sqrt(g d)]  (Eq. 33)")
    print(f"  lambda  = {s['lambda']:.4g} d  (Eq. 30),  z_bar = {s['z_bar']:.4g} d")
    print(f"  z0      = {s['z0']:.4g} d,  phi_b = {s['phi_bed']:.4g},  tau_f(z=0) = {s['tau_f_bed']:.4g} (rho_p-rho_f) g d")
    print(f"  averaged over t = {s['t_steady']:.1f} .. {s['t_end']:.1f} sqrt(d/g) ({int(s['n_blocks'])} blocks)")
    line = error_line(res.attrs)
    if line:
        print(line)
    code_units = {k.split("/", 1)[1]: v for k, v in res.units.items() if k.startswith("summary/")}
    si = {}
    if scale is not None:
        from .physical import result_si
        sc, rec = scale
        density_ratio = float(res.scene["density_ratio"])
        si = result_si(res, sc, density_ratio)
        fluid = sc.fluid(density_ratio, float(res.scene["shields"]), float(res.scene["reynolds"]))
        print(f"  in SI: d = {sc.d:.4g} m, g = {sc.g:.4g} m/s^2, rho_p = {sc.rho_p:.4g} kg/m^3, rho_f = "
              f"{fluid['rho_f']:.4g} kg/m^3, nu = {fluid['nu']:.4g} m^2/s, u_* = {fluid['ustar']:.4g} m/s"
              + (f"  (preset {rec['preset']})" if rec.get("preset") else ""))
    else:
        print("  every summary value (sedtrans.schema), in code units:")
    names = [n for n in SUMMARY_ORDER if n in s or n in si]
    names += sorted(n for n in set(s) | set(si) if n not in SUMMARY_ORDER and not n.endswith("_err"))
    width = max(len(n) for n in names) + 2
    for name in names:
        err = f"{name}_err"
        shown = {"1": ""}  # a pure number has no unit to print
        code = (f"{_fmt(float(s[name]), float(s[err]) if err in s else None)} "
                f"{shown.get(code_units.get(name, ''), code_units.get(name, ''))}" if name in s else "")
        if name in si:
            v, unit = si[name]
            e = si[err][0] if err in si else None
            other = f"= {_fmt(v, e)} {shown.get(unit, unit)}"
        else:
            other = "(a number)" if name in s and name not in code_units else ""
        eq = SUMMARY_ORDER.get(name, "")
        print(f"    {name:<{width}}{code:<38}{other:<36}{eq}".rstrip())


def _scene_values(args) -> dict:
    values = {}
    for name in ("density_ratio", "shields", "reynolds"):
        if getattr(args, name, None) is not None:
            values[name] = getattr(args, name)
    values.update(_physical_values(args))
    values.update({k: _value(v) for k, v in _pairs(args.param, "--param").items()})
    return values


def _pictures(res, out: Path) -> None:
    from .pictures import grain_picture
    from .plots import profile_figure
    print(f"  profiles: {profile_figure(res, out / 'profiles.png')}")
    try:
        print(f"  grains:   {grain_picture(res, out / 'grains.png')}")
    except ValueError as exc:  # a run without snapshots still has its result
        print(f"  grains:   none ({exc})")


def _run(args) -> int:
    from . import physical
    from .results import read_result
    from .run import run_scene

    values = _scene_values(args)
    phys_keys = set(physical.split_values(values)[0])
    if "density_ratio" not in values and not phys_keys:
        raise SceneError("density_ratio", None, "", "give the paper's numbers (--density-ratio and --shields) or a "
                         "scene in physical units (--preset and/or --grain-diameter, --grain-density, "
                         "--fluid-density, --kinematic-viscosity, --gravity, with --ustar or --shields)")
    if "shields" not in values and not phys_keys:
        raise SceneError("shields", None, "", "--shields is needed with --density-ratio")
    scene, phys = physical.scene_from_values(values)
    control = dataclasses.replace(RunControl(), **_control(args)).validate()
    out = Path(args.out)
    if phys is not None:
        out.mkdir(parents=True, exist_ok=True)
        physical.write_record(out, phys)
    path = run_scene(scene, control, out, progress=None if args.progress is None else args.progress,
                     start_from=Path(args.start_from) if args.start_from else None)
    if phys is not None:
        physical.write_record(out, phys)
    res = read_result(path)
    _print_summary(res, physical.scale_of(res))
    if not args.no_plot:
        _pictures(res, out)
    return 0


def _sweep(args) -> int:
    from .sweep import load_spec, parse_walk, run_sweep

    grid = {k: [_value(x) for x in v.split(",")] for k, v in _pairs(args.grid, "--grid").items()}
    fixed = {k: _value(v) for k, v in _pairs(args.param, "--param").items()}
    fixed.update(_physical_values(args))
    if args.shields is not None:
        fixed["shields"] = args.shields
    spec = load_spec(Path(args.spec) if args.spec else None, grid=grid, fixed=fixed, control=_control(args),
                     walk=parse_walk(args.walk) if args.walk else None)
    out = Path(args.out)
    if args.scheduler == "slurm" and spec.walk is not None:
        raise ValueError("a walk (--walk or [walk]) runs with --scheduler local only: each scene waits for the "
                         "previous one's final state")
    if args.scheduler == "slurm":
        from .slurm import POLL_SECONDS, run_sweep_slurm
        sbatch = list(args.sbatch_arg or [])
        try:
            counts = run_sweep_slurm(spec, out, minutes=args.time_limit, partition=args.partition,
                                     sbatch_args=sbatch, wait=not args.no_wait, poll=args.poll or POLL_SECONDS,
                                     progress=args.progress)
        except KeyboardInterrupt:  # the jobs go on; the same command follows them later
            print(f"sweep (slurm): stopped following; the submitted jobs go on. Run the same command again to "
                  f"follow and collect them (table {out / 'sweep.h5'})", file=sys.stderr)
            return 130
        print(f"sweep (slurm): {counts['submitted']} submitted, {counts['done']} done, {counts['failed']} failed, "
              f"{counts['skipped']} already finished, {counts['unfinished']} still queued or running; "
              f"table {out / 'sweep.h5'} and sweep.csv")
        return 1 if counts["failed"] else 0
    for opt in ("time_limit", "partition", "sbatch_arg", "poll"):
        if getattr(args, opt):
            raise ValueError(f"--{opt.replace('_', '-')} applies to --scheduler slurm only")
    counts = run_sweep(spec, out, cores=args.cores, progress=args.progress)
    print(f"sweep: {counts['done']} done, {counts['failed']} failed, {counts['skipped']} already finished; "
          f"table {out / 'sweep.h5'} and sweep.csv")
    return 1 if counts["failed"] else 0


def _result_path(text: str) -> Path:
    p = Path(text)
    if p.is_dir():
        p = p / "result.h5"
    if not p.exists():
        raise ValueError(f"result {str(p)!r} does not exist (give a run directory or its result.h5)")
    return p


def _scale_for_show(res, args):
    from .physical import PRESETS, scale_of
    from .units import PhysicalScale
    found = scale_of(res)
    given = _physical_values(args)
    if not given:
        return found
    extra = set(given) - {"preset", "grain_diameter", "grain_density", "gravity"}
    if extra:
        raise ValueError(f"show takes --preset, --grain-diameter, --grain-density and --gravity (the code units); "
                         f"the fluid follows from the result's s and R_e, not --{sorted(extra)[0].replace('_', '-')}")
    base = {"grain_density": found[0].rho_p, "gravity": found[0].g} if found else {}
    if "preset" in given:
        p = PRESETS[given["preset"]]
        base = {"grain_density": p.grain_density, "gravity": p.gravity}
    base.update({k: v for k, v in given.items() if k != "preset"})
    if "grain_diameter" not in base and found:
        base["grain_diameter"] = found[0].d
    if "grain_diameter" not in base or "grain_density" not in base or "gravity" not in base:
        raise ValueError("SI needs the code units: --grain-diameter and --preset (or --grain-density and --gravity)")
    try:
        sc = PhysicalScale(d=base["grain_diameter"], g=base["gravity"], rho_p=base["grain_density"])
    except ValueError as exc:
        raise ValueError(f"show: {exc}") from None
    label = f"grain density and gravity of {given['preset']}; the fluid from s and R_e" if "preset" in given else ""
    return sc, {"preset": label}


def _show(args) -> int:
    from .results import read_result
    res = read_result(_result_path(args.result))
    scale = _scale_for_show(res, args)
    _print_summary(res, scale)
    if scale is None:
        print("  (code units only: give --grain-diameter with --preset or --grain-density and --gravity for SI)")
    return 0


def _movie(args) -> int:
    from .pictures import grain_movie
    from .results import read_result
    path = _result_path(args.run)
    res = read_result(path)
    out = Path(args.output) if args.output else path.parent / "grains.mp4"
    print(f"movie: {grain_movie(res, out, fps=args.fps, window=args.window)} "
          f"({len(res.snapshots()['t'])} snapshots)")
    return 0


def _export(args) -> int:
    from .export import export
    from .results import read_result
    path = _result_path(args.run)
    out = Path(args.output) if args.output else path.parent / "export"
    files = export(read_result(path), args.format, out)
    print(f"export ({args.format}): {len(files)} file(s) in {out}" + (f": {files[0].name}" if len(files) == 1 else
          f": {files[0].name} .. {files[-1].name}"))
    return 0


def _presets(args) -> int:
    from .physical import PRESETS
    for p in PRESETS.values():
        s = p.grain_density / p.fluid_density
        re_per_d = math.sqrt((s - 1) * p.gravity) / p.kinematic_viscosity  # R_e / d^(3/2), Eq. 28
        print(f"{p.name}: {p.description}")
        print(f"  rho_p = {p.grain_density:g} kg/m^3, rho_f = {p.fluid_density:g} kg/m^3, nu = "
              f"{p.kinematic_viscosity:.4g} m^2/s, g = {p.gravity:g} m/s^2;  s = {s:.4g}, "
              f"R_e = {re_per_d * 2.5e-4 ** 1.5:.3g} at d = 0.25 mm")
        print(f"  source: {p.source}")
    return 0


def _demo(args) -> int:
    from .results import read_result
    from .run import run_scene
    from .scene import Scene

    scene = Scene.from_dict(DEMO_SCENE).validate()
    control = dataclasses.replace(RunControl(), **_control(args, DEMO_CONTROL)).validate()
    print(f"demo: bed load, s = {scene.density_ratio:g}, Shields = {scene.shields:g}, R_e = {scene.reynolds:g}, "
          f"box {scene.length:g} x {scene.width:g} d, {scene.n_grains} grains -> {args.out}")
    path = run_scene(scene, control, Path(args.out), progress=args.progress)
    res = read_result(path)
    _print_summary(res)
    _pictures(res, Path(args.out))
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="sedtrans", description="Turbulent sediment transport (DEM + RANS column), "
                                     "after Duran, Andreotti & Claudin, Phys. Fluids 24, 103306 (2012).")
    parser.add_argument("--version", action="version", version=f"sedtrans {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    def progress_flags(p):
        p.add_argument("--progress", dest="progress", action="store_true", default=None,
                       help="progress bar (default: on a terminal)")
        p.add_argument("--no-progress", dest="progress", action="store_false")

    p = sub.add_parser("run", help="run one scene to a steady flux")
    p.add_argument("--density-ratio", type=float, help="s = rho_p/rho_f > 1")
    p.add_argument("--shields", type=float, help="Shields number (Eq. 27), >= 0")
    p.add_argument("--reynolds", type=float, help="grain Reynolds number (Eq. 28), default 10")
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="any other scene parameter, physical (sedtrans.scene.Scene) or numerical "
                        "(sedtrans.numerics.Numerics), e.g. length=200 or fluid_hold=1")
    p.add_argument("--out", required=True, help="run directory (resumable)")
    p.add_argument("--no-plot", action="store_true", help="do not write profiles.png and grains.png")
    p.add_argument("--start-from", metavar="RUN_DIR",
                   help="start from the final grains and fluid of another finished run on the same bed "
                        "(instead of the bed at rest): e.g. a walk in Shields number, or a run at another time step")
    _physical_args(p)
    _control_args(p)
    progress_flags(p)
    p.set_defaults(func=_run)

    p = sub.add_parser("sweep", help="run a grid of scenes concurrently (or as SLURM jobs), resumable")
    p.add_argument("spec", nargs="?", help="TOML file with [scene], [grid], [control] tables")
    p.add_argument("--grid", action="append", metavar="NAME=V1,V2,...",
                   help="a swept scene parameter (also a physical one: shear_velocity, grain_diameter, ...)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="a fixed scene parameter")
    p.add_argument("--shields", type=float, help="a fixed Shields number (with the physical options: instead of "
                   "--ustar)")
    p.add_argument("--cores", type=int, help="core budget (default: all; local scheduler)")
    p.add_argument("--walk", metavar="NAME:DIRECTION",
                   help="chain the scenes along grid parameter NAME, each starting from the previous one's final "
                        "state: down (from the largest value, the first from rest), up, or both (e.g. shields:both)")
    p.add_argument("--out", required=True, help="sweep directory")
    g = p.add_argument_group("scheduler")
    g.add_argument("--scheduler", choices=("local", "slurm"), default="local",
                   help="local: concurrent runs on this machine (default); slurm: one sbatch job per scene")
    g.add_argument("--time-limit", type=int, metavar="MINUTES",
                   help="SLURM time limit of each job (default: estimated from the scene)")
    g.add_argument("--partition", help="SLURM partition")
    g.add_argument("--sbatch-arg", action="append", metavar="OPTION",
                   help="another sbatch option, e.g. --sbatch-arg=--account=abc (repeatable)")
    g.add_argument("--no-wait", action="store_true", help="SLURM: submit and return (a later call follows the jobs)")
    g.add_argument("--poll", type=float, metavar="SECONDS", help="SLURM: seconds between squeue calls (default 30)")
    _physical_args(p)
    _control_args(p)
    progress_flags(p)
    p.set_defaults(func=_sweep)

    p = sub.add_parser("show", help="print the summary of a result (code units, and SI when known)")
    p.add_argument("result", help="a result.h5 or its run directory")
    g = p.add_argument_group("physical scale for a run given in code units")
    from .physical import PRESETS
    g.add_argument("--preset", choices=sorted(PRESETS), help="grain density and gravity from a preset")
    for opt in ("grain-diameter", "grain-density", "gravity"):
        name, unit = PHYSICAL_OPTIONS[opt]
        g.add_argument("--" + opt, type=float, dest=f"physical_{name}", help=f"[{unit}]")
    p.set_defaults(func=_show)

    p = sub.add_parser("movie", help="an MP4 of the grains through the run's snapshots (needs ffmpeg)")
    p.add_argument("run", help="a run directory or its result.h5")
    p.add_argument("--output", help="the MP4 (default RUN/grains.mp4)")
    p.add_argument("--fps", type=float, default=4.0, help="snapshots per second of movie (default 4)")
    p.add_argument("--window", type=float, help="length of box shown, in d (default 40 d or more)")
    p.set_defaults(func=_movie)

    p = sub.add_parser("export", help="the snapshots as files for OVITO (LAMMPS dump) or ParaView (VTK)")
    p.add_argument("run", help="a run directory or its result.h5")
    p.add_argument("--format", choices=("ovito", "vtk"), required=True,
                   help="ovito: one LAMMPS text dump, every snapshot a frame; vtk: legacy VTK, one file per snapshot")
    p.add_argument("--output", help="directory (default RUN/export)")
    p.set_defaults(func=_export)

    p = sub.add_parser("presets", help="list the physical presets and their sources")
    p.set_defaults(func=_presets)

    p = sub.add_parser("demo", help="the default scene (bed load, s = 2), under a minute")
    p.add_argument("--out", default="results/demo", help="output directory (default: results/demo)")
    _control_args(p)
    progress_flags(p)
    p.set_defaults(func=_demo)

    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (SceneError, ValueError) as exc:
        print(f"sedtrans: error: {exc}", file=sys.stderr)
        return 2
    except engine.LiggghtsError as exc:
        print(f"sedtrans: error: {exc}", file=sys.stderr)
        return 1
    except RuntimeError as exc:
        print(f"sedtrans: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
