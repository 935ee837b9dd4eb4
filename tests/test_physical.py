"""Scenes in physical units: presets, the map to (s, Θ, R_e) of Eqs. 27-28, refusals
that name the physical quantity, and a real run that reports and records SI."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import h5py
import pytest

from sedtrans import physical, scene as scene_module
from sedtrans.physical import PRESETS, PhysicalScene, from_si, scene_from_values, to_si
from sedtrans.results import read_result
from sedtrans.scene import SceneError
from sedtrans.sweep import expand, load_spec
from sedtrans.units import PhysicalScale

TINY = {"length": 12.0, "bed_depth": 6.0, "column_depth": 4.0}
QUICK = ["--max-time", "14", "--average-time", "6", "--min-transient", "2", "--segment-time", "4",
         "--block-time", "0.5", "--snapshot-interval", "1", "--profile-interval", "0.5", "--no-progress"]
# quartz sand of 0.5 mm in water at u_* = 5 cm/s: Shields 0.31, the tiny scenes' bed load
SAND = ["--preset", "quartz-water", "--grain-diameter", "0.5e-3", "--ustar", "0.05"]


def _cli(args, env=None):
    return subprocess.run([sys.executable, "-m", "sedtrans.cli", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=300)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_cites_its_sources_and_gives_a_valid_scene(name):
    p = PRESETS[name]
    assert p.name == name and len(p.source) > 60   # each value with where it comes from
    ph = PhysicalScene.from_values({"preset": name, "grain_diameter": 3e-4, "shields": 0.1})
    sc = ph.scene(**TINY)
    assert sc.density_ratio == pytest.approx(p.grain_density / p.fluid_density, rel=1e-15)
    assert sc.shields == 0.1
    # Eq. 28 by hand from the preset's numbers
    re = 3e-4 / p.kinematic_viscosity * math.sqrt((p.grain_density / p.fluid_density - 1) * p.gravity * 3e-4)
    assert sc.reynolds == pytest.approx(re, rel=1e-12)


def test_quartz_sand_in_water_maps_to_eqs_27_and_28():
    ph = PhysicalScene.from_values({"preset": "quartz-water", "grain_diameter": 0.5e-3, "shear_velocity": 0.03})
    d, rho_p, rho_f, g = 0.5e-3, 2650.0, 998.2, 9.81
    nu = 1.0016e-3 / 998.2     # IAPWS mu(20 C) / rho_f
    dims = ph.dimensionless()
    assert dims["density_ratio"] == pytest.approx(rho_p / rho_f, rel=1e-15)
    assert dims["shields"] == pytest.approx(rho_f * 0.03**2 / ((rho_p - rho_f) * g * d), rel=1e-12)   # Eq. 27
    assert dims["reynolds"] == pytest.approx(d / nu * math.sqrt((rho_p / rho_f - 1) * g * d), rel=1e-12)  # Eq. 28
    assert dims["shields"] == pytest.approx(0.110883, rel=1e-5) and dims["reynolds"] == pytest.approx(44.8934, rel=1e-5)


def test_shields_instead_of_ustar_gives_the_same_scene_and_u_star_back():
    a = PhysicalScene.from_values({"preset": "quartz-air", "grain_diameter": 2.5e-4, "shear_velocity": 0.4})
    theta = a.dimensionless()["shields"]
    b = PhysicalScene.from_values({"preset": "quartz-air", "grain_diameter": 2.5e-4, "shields": theta})
    assert b.dimensionless() == pytest.approx(a.dimensionless(), rel=1e-13)
    assert b.record()["shear_velocity"] == pytest.approx(0.4, rel=1e-13)


def test_a_preset_value_can_be_overridden():
    ph = PhysicalScene.from_values({"preset": "quartz-water", "fluid_density": 1025.0, "grain_diameter": 3e-4,
                                    "shields": 0.2})
    assert ph.density_ratio == 2650.0 / 1025.0 and ph.gravity == 9.81


@pytest.mark.parametrize("values,message", [
    ({"fluid_density": 3000.0}, "fluid density 3000 kg/m^3 and grain density 2650 kg/m^3 give s = rho_p/rho_f = "
                                "0.8833: density_ratio must be > 1 (grains denser than the fluid)"),
    ({"grain_diameter": -5e-4}, "grain diameter = -0.0005 m is out of range: must be a finite number > 0 (m)"),
    ({"grain_diameter": float("nan")}, "grain diameter = nan m is out of range"),
    ({"kinematic_viscosity": 0.0}, "kinematic viscosity = 0.0 m^2/s is out of range: must be a finite number > 0"),
    ({"gravity": -9.81}, "gravity = -9.81 m/s^2 is out of range"),
    ({"shear_velocity": -0.1}, "shear velocity u_* = -0.1 m/s is out of range: must be a finite number >= 0"),
    ({"shields": 0.2}, "exactly one of the shear velocity u_*"),
    ({"preset": "quartz-honey"}, "unknown preset 'quartz-honey'; known: quartz-water, quartz-air"),
    ({"grain_diameter": None}, "needs the grain diameter (grain_diameter, in m)"),
    ({"density_ratio": 2.0}, "density_ratio = 2.0 given together with a scene in physical units"),
    ({"width": 0.5}, "width = 0.5 is out of range"),   # a code-unit parameter keeps Scene's own message
])
def test_a_bad_physical_scene_is_refused_naming_the_quantity(values, message):
    base = {"preset": "quartz-water", "grain_diameter": 5e-4, "shear_velocity": 0.05, **TINY}
    with pytest.raises(SceneError) as exc:
        scene_from_values({**base, **values})
    assert message in str(exc.value)


def test_a_rule_of_scene_validate_on_r_e_is_restated_with_the_grain_diameter(monkeypatch):
    """Scene.validate's rules are the ones applied: a bound on R_e (here a stand-in, as
    the current rules only ask R_e > 0) is reported as the grain diameter that broke it."""
    original = scene_module.Scene.validate

    def stricter(self):
        if self.reynolds < 1.0:
            raise SceneError("reynolds", self.reynolds, "must be >= 1 (test rule)")
        return original(self)
    monkeypatch.setattr(scene_module.Scene, "validate", stricter)
    with pytest.raises(SceneError) as exc:
        scene_from_values({"preset": "quartz-water", "grain_diameter": 5e-7, "shear_velocity": 0.001, **TINY})
    msg = str(exc.value)
    re = 5e-7 / (1.0016e-3 / 998.2) * math.sqrt((2650 / 998.2 - 1) * 9.81 * 5e-7)
    assert msg.startswith(f"grain diameter 5e-07 m gives R_e = {re:.4g} (Eq. 28, with kinematic viscosity")
    assert msg.endswith("reynolds must be >= 1 (test rule)")


def test_command_line_refuses_a_bad_physical_scene_in_one_line(tmp_path):
    res = _cli(["run", *SAND, "--fluid-density", "3000", "--out", str(tmp_path / "x")])
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "fluid density 3000 kg/m^3 and grain density 2650 kg/m^3 give s" in lines[0]
    assert not (tmp_path / "x").exists()


def test_command_line_asks_for_one_way_of_giving_the_scene(tmp_path):
    res = _cli(["run", "--out", str(tmp_path / "x")])
    assert res.returncode == 2 and "give the paper's numbers (--density-ratio and --shields) or a scene in " \
                                   "physical units" in res.stderr


@pytest.fixture(scope="module")
def sand_run(tmp_path_factory):
    """`sedtrans run` of a tiny scene given in SI (quartz sand in water)."""
    out = tmp_path_factory.mktemp("sand")
    cache = tmp_path_factory.getbasetemp() / "issue12-beds"
    res = _cli(["run", *SAND, *sum((["--param", f"{k}={v}"] for k, v in TINY.items()), []), *QUICK,
                "--out", str(out)], env={"SEDTRANS_CACHE": str(cache)})
    assert res.returncode == 0, res.stderr
    return out, res.stdout


def test_run_in_si_reports_q_sat_in_si_and_records_both(sand_run):
    out, stdout = sand_run
    lines = {ln.split()[0]: ln for ln in stdout.splitlines() if ln.startswith("    ")}
    assert "m^2/s" in lines["q_sat"] and "kg/(m s)" in lines["q_sat_mass"] and " m " in lines["lambda"] + " "
    assert (out / "grains.png").exists() and (out / "profiles.png").exists()
    ph = PhysicalScene.from_values({"preset": "quartz-water", "grain_diameter": 0.5e-3, "shear_velocity": 0.05})
    res = read_result(out / "result.h5")
    for k, v in ph.dimensionless().items():
        assert res.scene[k] == pytest.approx(v, rel=1e-15)
    assert res.attrs["physical.grain_diameter"] == 0.5e-3 and res.attrs["physical.preset"] == "quartz-water"
    assert res.attrs["physical.shear_velocity"] == 0.05
    rec = json.loads((out / "physical.json").read_text())
    assert rec["physical"]["fluid_density"] == 998.2 and rec["units"]["kinematic_viscosity"] == "m^2/s"
    with h5py.File(out / "result.h5", "r") as f:
        assert f["summary_si/q_sat"].attrs["units"] == "m^2/s"
        assert f["summary_si/q_sat"][()] == pytest.approx(rec["summary_si"]["q_sat"]["value"], rel=1e-15)


def _table_i(unit: str, d: float, g: float, rho_p: float, s: float) -> float:
    """The SI size of each code unit, written out from Table I (m = π/6 ρ_p d³)."""
    m = math.pi / 6 * rho_p * d**3
    return {"1": 1.0, "d": d, "1/d^2": d**-2, "sqrt(d/g)": math.sqrt(d / g), "sqrt(g d)": math.sqrt(g * d),
            "g d": g * d, "sqrt((s-1) g d)": math.sqrt((s - 1) * g * d), "d sqrt((s-1) g d)": d * math.sqrt((s - 1) * g * d),
            "(rho_p - rho_f) g d": (rho_p - rho_p / s) * g * d, "m g / d^3": m * g / d**3}[unit]


def test_every_summary_value_round_trips_between_code_units_and_si(sand_run):
    out, _ = sand_run
    res = read_result(out / "result.h5")
    d, g, rho_p = 0.5e-3, 9.81, 2650.0
    s = float(res.scene["density_ratio"])
    sc = PhysicalScale(d=d, g=g, rho_p=rho_p)
    # the scale's Table I units are the ones written out here
    assert (sc.length, sc.velocity, sc.time) == pytest.approx((d, math.sqrt(g * d), math.sqrt(d / g)), rel=1e-15)
    with h5py.File(out / "result.h5", "r") as f:
        stored = {k: (f["summary_si"][k][()], f["summary_si"][k].attrs["units"]) for k in f["summary_si"]}
    checked = 0
    for name, unit in ((k.split("/", 1)[1], u) for k, u in res.units.items() if k.startswith("summary/")):
        value = float(res.summary[name])
        assert unit in physical.SI_UNITS, f"summary/{name}: code unit {unit!r} has no SI conversion"
        si, si_unit = to_si(value, unit, sc, s)
        if math.isnan(value):  # e.g. w2 when no grain was above z = 0 (a tiny box can stop moving)
            assert math.isnan(si) and math.isnan(from_si(si, unit, sc, s)), name
            assert math.isnan(stored[name][0]) and stored[name][1] == si_unit, name
            checked += 1
            continue
        assert si == pytest.approx(value * _table_i(unit, d, g, rho_p, s), rel=1e-13), name
        assert from_si(si, unit, sc, s) == pytest.approx(value, rel=1e-14), name
        assert stored[name] == (pytest.approx(si, rel=1e-14), si_unit), name
        checked += 1
    assert checked >= 13   # q_sat, n, u_bar and their errors, lambda, z_bar, z0, phi_bed, w2, tau_f_bed, times
    # mass flux: rho_p times the phi_b that Eq. 29 divided by, from the time series by hand
    ts = res.timeseries
    i = int(abs(ts["q"]).argmax())
    phi = ts["sum_volume_u"][i] / (ts["q"][i] * res.attrs["area"] * math.sqrt(s - 1))
    assert stored["q_sat_mass"] == (pytest.approx(rho_p * phi * stored["q_sat"][0], rel=1e-9), "kg/(m s)")


def test_show_gives_si_for_a_run_given_in_code_units_when_told_the_grain(sand_run, tmp_path):
    out, _ = sand_run
    # the same result without its physical record: only code units, until the grain is given
    plain = tmp_path / "plain.h5"
    with h5py.File(out / "result.h5", "r") as src, h5py.File(plain, "w") as dst:
        for k in src:
            if k != "summary_si":
                src.copy(k, dst)
        dst.attrs.update({k: v for k, v in src.attrs.items() if not k.startswith("physical.")})
    res = _cli(["show", str(plain)])
    assert res.returncode == 0 and "m^2/s" not in res.stdout and "code units only" in res.stdout
    res = _cli(["show", str(plain), "--preset", "quartz-water", "--grain-diameter", "0.5e-3"])
    assert res.returncode == 0, res.stderr
    q_si = read_result(out / "result.h5").summary["q_sat"] * _table_i("d sqrt((s-1) g d)", 0.5e-3, 9.81, 2650.0,
                                                                       2650 / 998.2)
    line = next(ln for ln in res.stdout.splitlines() if ln.startswith("    q_sat "))   # the SI table
    assert f"= {q_si:.4g} +-" in line and "m^2/s" in line


def test_a_sweep_in_si_expands_over_the_shear_velocity():
    spec = load_spec(grid={"shear_velocity": [0.03, 0.05]}, fixed={"preset": "quartz-water", "grain_diameter": 5e-4,
                                                                    **TINY})
    scenes = expand(spec)
    theta = [998.2 * u**2 / ((2650 - 998.2) * 9.81 * 5e-4) for u in (0.03, 0.05)]   # Eq. 27
    assert [sc.shields for sc in scenes] == pytest.approx(theta, rel=1e-12)
    with pytest.raises(SceneError, match="fluid density 3000 kg/m.3 and grain density"):
        expand(load_spec(grid={"fluid_density": [1000.0, 3000.0]},
                         fixed={"preset": "quartz-water", "grain_diameter": 5e-4, "shields": 0.3, **TINY}))


def test_a_sweep_in_si_tabulates_the_physical_inputs_and_the_si_summary(tmp_path, tmp_path_factory):
    res = _cli(["sweep", "--preset", "quartz-water", "--param", "grain_diameter=0.5e-3", "--grid",
                "shear_velocity=0.05", *sum((["--param", f"{k}={v}"] for k, v in TINY.items()), []), *QUICK,
                "--out", str(tmp_path / "sweep")], env={"SEDTRANS_CACHE": str(tmp_path_factory.getbasetemp() /
                                                                              "issue12-beds")})
    assert res.returncode == 0, res.stderr
    with h5py.File(tmp_path / "sweep" / "sweep.h5", "r") as f:
        assert f["physical.shear_velocity"][0] == 0.05 and f["physical.grain_diameter"].attrs["units"] == "m"
        assert f["si.q_sat"].attrs["units"] == "m^2/s" and f["si.q_sat_mass"].attrs["units"] == "kg/(m s)"
        s = f["density_ratio"][0]
        assert f["si.q_sat"][0] == pytest.approx(f["q_sat"][0] * 0.5e-3 * math.sqrt((s - 1) * 9.81 * 0.5e-3),
                                                 rel=1e-12)


# ---- unsteady forcing in SI (issue 29, item 1) ------------------------------------------

_SAND = {"preset": "quartz-water", "grain_diameter": 1e-3, "shear_velocity": 0.03}


def _theta(u, d=1e-3, rho_p=2650.0, rho_f=998.2, g=9.81):
    return rho_f * u * u / ((rho_p - rho_f) * g * d)  # Eq. 27


def test_a_step_in_si_becomes_the_scene_s_forcing_in_code_units():
    sc, _ = scene_from_values({**_SAND, "forcing_si": "step 2.5 0.045"})
    kind, t, theta = sc.forcing.split()
    assert kind == "step"
    assert float(t) == pytest.approx(2.5 / math.sqrt(1e-3 / 9.81), rel=1e-12)  # t / sqrt(d/g)
    assert float(theta) == pytest.approx(_theta(0.045), rel=1e-12)
    assert sc.shields == pytest.approx(_theta(0.03), rel=1e-12)


def test_a_table_and_a_periodic_forcing_in_si_convert_times_and_shear_velocities():
    sc, _ = scene_from_values({**_SAND, "forcing_si": "table 0 0.03 1 0.03 1 0.05 3 0.02"})
    v = [float(x) for x in sc.forcing.split()[1:]]
    tu = math.sqrt(1e-3 / 9.81)
    assert v[0::2] == pytest.approx([0.0, 1 / tu, 1 / tu, 3 / tu], rel=1e-12)
    assert v[1::2] == pytest.approx([_theta(u) for u in (0.03, 0.03, 0.05, 0.02)], rel=1e-12)
    sc, _ = scene_from_values({**_SAND, "forcing_si": "periodic 10 0.5 1.0"})
    period, amplitude, phase = (float(x) for x in sc.forcing.split()[1:])
    assert (period, amplitude, phase) == (pytest.approx(10 / tu, rel=1e-12), 0.5, 1.0)


@pytest.mark.parametrize("spec, message", [
    ("step 2 -0.1", "u_* = -0.1 m/s must be >= 0"),
    ("ramp 1 x 0.3", "(times in s, u_* in m/s) must be a number"),
    ("wobble 1 2", "kind 'wobble' is not one of"),
    ("ramp 2 1 0.04", "T1 = "),          # the code-unit rule, restated for the converted times
    (5, "must be a string"),
])
def test_a_bad_forcing_in_si_is_refused_naming_it(spec, message):
    with pytest.raises(SceneError, match="forcing") as e:
        scene_from_values({**_SAND, "forcing_si": spec})
    assert message in str(e.value)


def test_forcing_in_si_and_in_code_units_together_are_refused():
    with pytest.raises(SceneError, match="forcing = 'step 1 0.3' given together"):
        PhysicalScene.from_values({**_SAND, "forcing_si": "step 1 0.04"}).scene(forcing="step 1 0.3")
