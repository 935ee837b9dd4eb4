"""Command line interface ``sedtrans``.

    sedtrans run --density-ratio 2 --shields 0.3 --out results/water
    sedtrans sweep --grid shields=0.15,0.2,0.3 --param density_ratio=2 --out results/sweep
    sedtrans show results/water/result.h5
    sedtrans demo

Bad input gives one line naming the parameter, its value and the allowed range,
and exit status 2.  A failed run exits with status 1.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from . import __version__, engine
from .scene import RunControl, SceneError

DEMO_SCENE = {"density_ratio": 2.0, "shields": 0.3, "length": 120.0, "bed_depth": 8.0}
DEMO_CONTROL = {"max_time": 160.0, "average_time": 100.0, "min_transient": 20.0, "segment_time": 20.0,
                "block_time": 5.0, "snapshot_interval": 5.0}


def _value(text: str):
    if text.lower() == "none":
        return None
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


def _control(args, defaults=None):
    vals = dict(defaults or {})
    vals.update({k[8:]: v for k, v in vars(args).items() if k.startswith("control_") and v is not None})
    return vals


def _print_summary(res) -> None:
    s = res.summary
    print(f"result: {res.path} ({res.attrs.get('status')})")
    print(f"  q_sat   = {s['q_sat']:.4g} +- {s['q_sat_err']:.2g}   [d sqrt((s-1) g d)]  (Eq. 29)")
    print(f"  n       = {s['n']:.4g} +- {s['n_err']:.2g}   [1/d^2]  (Eq. 32)")
    print(f"  u_bar   = {s['u_bar']:.4g} +- {s['u_bar_err']:.2g}   [sqrt(g d)]  (Eq. 33)")
    print(f"  lambda  = {s['lambda']:.4g} d  (Eq. 30),  z_bar = {s['z_bar']:.4g} d")
    print(f"  z0      = {s['z0']:.4g} d,  phi_b = {s['phi_bed']:.4g},  tau_f(z=0) = {s['tau_f_bed']:.4g} (rho_p-rho_f) g d")
    print(f"  averaged over t = {s['t_steady']:.1f} .. {s['t_end']:.1f} sqrt(d/g) ({int(s['n_blocks'])} blocks)")


def _run(args) -> int:
    from .plots import profile_figure
    from .results import read_result
    from .run import run_scene
    from .scene import Scene

    values = {"density_ratio": args.density_ratio, "shields": args.shields}
    if args.reynolds is not None:
        values["reynolds"] = args.reynolds
    values.update({k: _value(v) for k, v in _pairs(args.param, "--param").items()})
    scene = Scene.from_dict(values).validate()
    control = dataclasses.replace(RunControl(), **_control(args)).validate()
    path = run_scene(scene, control, Path(args.out), progress=None if args.progress is None else args.progress)
    res = read_result(path)
    _print_summary(res)
    if not args.no_plot:
        png = profile_figure(res, Path(args.out) / "profiles.png")
        print(f"  profiles: {png}")
    return 0


def _sweep(args) -> int:
    from .sweep import load_spec, run_sweep

    grid = {k: [_value(x) for x in v.split(",")] for k, v in _pairs(args.grid, "--grid").items()}
    fixed = {k: _value(v) for k, v in _pairs(args.param, "--param").items()}
    spec = load_spec(Path(args.spec) if args.spec else None, grid=grid, fixed=fixed, control=_control(args))
    counts = run_sweep(spec, Path(args.out), cores=args.cores, progress=args.progress)
    print(f"sweep: {counts['done']} done, {counts['failed']} failed, {counts['skipped']} already finished; "
          f"table {Path(args.out) / 'sweep.h5'} and sweep.csv")
    return 1 if counts["failed"] else 0


def _show(args) -> int:
    from .results import read_result
    _print_summary(read_result(Path(args.result)))
    return 0


def _demo(args) -> int:
    from .plots import profile_figure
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
    png = profile_figure(res, Path(args.out) / "profiles.png")
    print(f"  profiles: {png}")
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
    p.add_argument("--density-ratio", type=float, required=True, help="s = rho_p/rho_f > 1")
    p.add_argument("--shields", type=float, required=True, help="Shields number (Eq. 27), >= 0")
    p.add_argument("--reynolds", type=float, help="grain Reynolds number (Eq. 28), default 10")
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="any other scene parameter (see sedtrans.scene.Scene), e.g. length=200")
    p.add_argument("--out", required=True, help="run directory (resumable)")
    p.add_argument("--no-plot", action="store_true", help="do not write profiles.png")
    _control_args(p)
    progress_flags(p)
    p.set_defaults(func=_run)

    p = sub.add_parser("sweep", help="run a grid of scenes concurrently, resumable")
    p.add_argument("spec", nargs="?", help="TOML file with [scene], [grid], [control] tables")
    p.add_argument("--grid", action="append", metavar="NAME=V1,V2,...", help="a swept scene parameter")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="a fixed scene parameter")
    p.add_argument("--cores", type=int, help="core budget (default: all)")
    p.add_argument("--out", required=True, help="sweep directory")
    _control_args(p)
    progress_flags(p)
    p.set_defaults(func=_sweep)

    p = sub.add_parser("show", help="print the summary of a result.h5")
    p.add_argument("result")
    p.set_defaults(func=_show)

    p = sub.add_parser("demo", help="the default scene (bed load, s = 2), about 3 minutes")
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
