"""tools/peer.py without running Yade: the units of the comparison on made-up numbers, the driver's output."""
from __future__ import annotations

import json
import math

import pytest

import peer
from sedtrans.scene import Scene

# The lines of the example that the scaling reads or changes, with its values (the rest does not matter here).
FAKE_EXAMPLE = """\
phiPartMax = 0.61  #Value of the dense packing solid volume fraction
lengthCell = 10  #Streamwise length of the periodic cell, in diameter
widthCell = 10  #Spanwise length
Nlayer = 10.  #nb of layer of particle
slope = atan(0.05)
saveData = 1  #If put to 1, save
O.run()
"""


def raw_output(**over) -> dict:
    """A driver measurement with round numbers: m* = 1 and k_n = pi^2 make t_c = 1 when c_n = 0."""
    raw = {"version": "2023.02a", "threads": 1, "grains": 1000, "fixed_grains": 100, "contacts": 2500,
           "steps": 3000, "simulated_time": 0.3, "wall": 6.0,
           "blocks": [[1000, 1.5, 1.5], [1000, 2.0, 1.5], [1000, 2.5, 1.5]],  # [steps, wall s, CPU s]
           "setup_wall": 10.0, "setup_steps": 3200, "warmup": 6000, "dt_last": 1e-4, "kn": math.pi ** 2, "cn": 0.0,
           "mass1": 2.0, "mass2": 2.0, "young": math.pi ** 2 / 0.5, "radius": 0.5, "density": 2500.0,
           "restitution": 0.7, "diameter": 1.0, "gravity": 4.0}
    raw.update(over)
    return raw


def test_per_grain_on_made_up_numbers():
    r = peer.per_grain(2e-3, 1000, dt=1e-5, t_c=5e-5, d=4.0, g=1.0)
    assert r["steps_per_contact"] == pytest.approx(5.0)
    assert r["wall_per_contact_time"] == pytest.approx(1e-2)
    assert r["wall_per_grain_per_contact_time"] == pytest.approx(1e-5)
    assert r["sqrt_d_over_g"] == pytest.approx(2.0)
    assert r["wall_per_sqrt_d_over_g"] == pytest.approx(400.0)
    assert r["wall_per_grain_per_sqrt_d_over_g"] == pytest.approx(0.4)
    assert r["grain_steps_per_second"] == pytest.approx(5e5)


def test_ours_per_grain_is_per_grain_in_code_units():
    assert peer.ours_per_grain(1e-3, 500, 0.01, 0.5) == peer.per_grain(1e-3, 500, 0.01, 0.5, 1.0, 1.0)


def test_the_issues_measurement_yade_is_1_7_times_faster_per_contact_time():
    scene = Scene.from_dict({"density_ratio": 2.0, "shields": 0.3, "steps_per_contact": 50.0})  # the landed t_c/50
    ours = peer.ours_per_grain(0.9e-3, 3000, scene.resolved.timestep, scene.contact_time)
    yade = peer.per_grain(4.05e-3, 3000, dt=1.0, t_c=6.5, d=1.0, g=1.0)
    assert ours["wall_per_contact_time"] == pytest.approx(0.045)
    assert yade["wall_per_contact_time"] == pytest.approx(0.026, rel=0.02)
    assert 1 / peer.speedup(ours, yade)["per_contact_time"] == pytest.approx(1.7, rel=0.02)
    assert peer.speedup(ours, yade)["per_step"] == pytest.approx(4.5)


@pytest.mark.parametrize("name", ["wall_per_step", "grains", "dt", "t_c", "d", "g"])
def test_per_grain_rejects_a_non_positive_input(name):
    args = {"wall_per_step": 1e-3, "grains": 10, "dt": 1e-5, "t_c": 1e-4, "d": 1.0, "g": 1.0}
    args[name] = 0
    with pytest.raises(ValueError, match=name):
        peer.per_grain(**args)


def test_driver_output_is_read_from_its_last_tagged_line():
    text = "\n".join(["Welcome to Yade 2023.02a", "Shields number 0.4",
                      peer.RESULT_TAG + json.dumps(raw_output(grains=1)),
                      peer.RESULT_TAG + json.dumps(raw_output()), "bye"])
    assert peer.parse_driver_output(text) == raw_output()


def test_driver_output_without_a_tagged_line_quotes_the_tail():
    with pytest.raises(RuntimeError, match="Traceback"):
        peer.parse_driver_output("Welcome to Yade\nTraceback (most recent call last):\nNameError: gravDepo")


def test_driver_output_missing_a_key_names_it():
    raw = raw_output()
    del raw["kn"]
    with pytest.raises(RuntimeError, match="lacks kn"):
        peer.parse_driver_output(peer.RESULT_TAG + json.dumps(raw))


def test_peer_result_takes_t_c_from_the_contact_and_dt_from_the_simulated_time():
    r = peer.peer_result(raw_output())
    assert r["reduced_mass"] == pytest.approx(1.0)
    assert r["t_c"] == pytest.approx(1.0)
    assert r["dt"] == pytest.approx(1e-4)
    assert r["steps_per_contact"] == pytest.approx(1e4)
    assert r["wall_per_step"] == pytest.approx(2e-3)
    assert r["wall_per_grain_per_contact_time"] == pytest.approx(2e-3 * 1e4 / 1000)
    assert r["wall_per_grain_per_sqrt_d_over_g"] == pytest.approx(2e-3 * 0.5 / 1e-4 / 1000)


def test_peer_result_reports_the_best_block_the_spread_and_the_cpu_share():
    r = peer.peer_result(raw_output())
    assert r["wall_per_step_best"] == pytest.approx(1.5e-3)
    assert r["block_spread"] == pytest.approx(0.5)
    assert r["cpu_per_step"] == pytest.approx(1.5e-3)
    assert r["cpu_share"] == pytest.approx(0.75)


def test_peer_result_refuses_a_stiffness_other_than_the_materials():
    with pytest.raises(RuntimeError, match="contact stiffness"):
        peer.peer_result(raw_output(kn=2 * math.pi ** 2))


def test_example_parameters_are_its_literal_numbers():
    assert peer.example_parameters(FAKE_EXAMPLE) == {"phiPartMax": 0.61, "lengthCell": 10, "widthCell": 10,
                                                      "Nlayer": 10.0, "saveData": 1}


@pytest.mark.parametrize("length, grains", [(10, 1165), (26, 3029)])
def test_mobile_grains_is_the_examples_count(length, grains):
    assert peer.mobile_grains(length, peer.example_parameters(FAKE_EXAMPLE)) == grains


@pytest.mark.parametrize("wanted, length", [(3000, 26), (1165, 10), (1, 1), (30000, 258)])
def test_cell_length_gives_the_closest_count(wanted, length):
    assert peer.cell_length(wanted, peer.example_parameters(FAKE_EXAMPLE)) == length


def test_substitutions_scale_the_cell_and_leave_the_run_to_the_driver():
    out = peer.substituted(FAKE_EXAMPLE, 26)
    assert peer.example_parameters(out)["lengthCell"] == 26
    assert peer.example_parameters(out)["saveData"] == 0
    assert "O.run()" not in out
    assert "slope = atan(0.05)" in out


@pytest.mark.parametrize("source", [FAKE_EXAMPLE.replace("saveData = 1", "save = 1"),
                                    FAKE_EXAMPLE + "saveData = 1\n"])
def test_a_substitution_that_does_not_match_one_line_fails(source):
    with pytest.raises(ValueError, match="saveData"):
        peer.substituted(source, 26)


def test_driver_compiles_and_carries_its_parameters(tmp_path):
    src = peer.driver_source(tmp_path / "example_scaled.py", steps=123, warmup=7)
    compile(src, "yade_driver.py", "exec")
    params = {}
    exec(src.splitlines()[1], params)
    assert params["PARAMS"]["steps"] == 123 and params["PARAMS"]["warmup"] == 7
    assert params["PARAMS"]["example"] == str(tmp_path / "example_scaled.py")


@pytest.mark.parametrize("steps, warmup", [(0, 0), (10, -1)])
def test_driver_rejects_bad_step_counts(tmp_path, steps, warmup):
    with pytest.raises(ValueError):
        peer.driver_source(tmp_path / "x.py", steps, warmup)


def _installed_example():
    try:
        return peer.find_example()
    except FileNotFoundError:
        return None


@pytest.mark.skipif(_installed_example() is None, reason="Yade's example is not installed (tools/install_yade.sh)")
def test_the_installed_example_takes_every_substitution_and_scales_to_the_issues_cell():
    source = peer.read_example(_installed_example())
    peer.substituted(source, 26)
    params = peer.example_parameters(source)
    assert peer.cell_length(3000, params) == 26
    assert peer.mobile_grains(26, params) == 3029
