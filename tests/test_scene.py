"""Scenes: the paper's defaults and one test per validation rule."""
from __future__ import annotations

import dataclasses
import re
import warnings

import numpy as np

import pytest

from sedtrans.scene import Numerics, RunControl, Scene, SceneError


def test_defaults_are_the_papers():
    s = Scene(density_ratio=2.0, shields=0.3)
    assert (s.reynolds, s.stiffness, s.damping, s.friction) == (10.0, 5000.0, 4.7, 0.5)
    assert s.max_diameter == pytest.approx(1.2)          # largest grain 20% above the mean
    assert s.length == 1000.0
    assert s.validate() is s


def test_air_scene_gets_the_papers_box_height():
    s = Scene(density_ratio=2000.0, shields=0.01)
    assert 1000 <= s.box_height <= 1100                   # paper: 1000 d


def test_timestep_resolves_the_contact():
    s = Scene(density_ratio=2.0, shields=0.3)
    # 15 steps per contact: a binary collision keeps its restitution to 0.4% (test_collision)
    assert s.contact_time / s.resolved.timestep == pytest.approx(15.0)


@pytest.mark.parametrize("field,value,words", [
    ("density_ratio", 1.0, "must be > 1"),
    ("density_ratio", 0.5, "must be > 1"),
    ("density_ratio", float("nan"), "finite"),
    ("shields", -0.01, ">= 0"),
    ("reynolds", 0.0, "> 0"),
    ("stiffness", -5.0, "> 0"),
    ("damping", -1.0, ">= 0"),
    ("damping", 200.0, "underdamped"),
    ("friction", -0.1, ">= 0"),
    ("tangential_stiffness", 0.0, "(0, 1]"),
    ("tangential_damping", 1.5, "[0, 1]"),
    ("polydispersity", 0.6, "[0, 0.5)"),
    ("width", 0.9, "largest grain diameter"),
    ("geometry", "hexagonal", "one of planar, periodic"),
    ("length", 3.0, "4 largest"),
    ("bed_depth", 1.0, ">= 2"),
    ("bed_grains", 0, ">= 1"),
    ("column_depth", 0.5, "[1,"),
    ("height", 15.0, "hop allowance"),
    ("steps_per_contact", 5.0, ">= 10"),
    ("bed_unit", 10.0, ">= 20 largest diameters"),
    ("frozen_depth", 0.5, "[1, bed depth"),
    ("grid_fraction", 1.5, "(0, 1]"),
    ("neighbor_skin", 3.0, "[0.05, 2]"),
    ("fluid_update", 0, ">= 1"),
    ("fluid_update", 2.5, "a whole number"),
    ("fluid_sample", 7, "must be a multiple of sample = 7"),
    ("fluid_window", float("inf"), "finite"),
    ("seed", 0, ">= 1"),
])
def test_bad_scene_value_is_named_with_its_range(field, value, words):
    s = Scene(density_ratio=2.0, shields=0.3, length=40.0).replace(**{field: value})
    with pytest.raises(SceneError) as info:
        s.validate()
    assert info.value.name == field
    assert str(info.value).startswith(f"{field} = {value!r} is out of range")
    assert words in str(info.value)


@pytest.mark.parametrize("width", [1.3, 2.3])
def test_periodic_width_that_allows_double_image_contacts_is_refused(width):
    """Two periodic images of a grain are `width` apart: a grain of diameter up to 1.2 d
    can touch both unless width >= 2 x 1.2 d."""
    s = Scene(density_ratio=2.0, shields=0.3, length=40.0, geometry="periodic", width=width)
    with pytest.raises(SceneError, match=r"width = .* must be >= 2 x the largest grain diameter = 2.4 .*two periodic images"):
        s.validate()
    assert dataclasses.replace(s, width=2.4).validate()


def test_planar_bed_has_fewer_grains_than_the_periodic_one_of_the_same_depth():
    planar = Scene(density_ratio=2.0, shields=0.3)
    periodic = Scene(density_ratio=2.0, shields=0.3, geometry="periodic", width=2.4)
    assert planar.mobile_bed_depth == pytest.approx(10.0, rel=1e-3)
    assert periodic.mobile_bed_depth == pytest.approx(10.0, rel=1e-3)
    # 1000 d x 10 d of discs at area fraction 0.82: about 10,300 grains
    assert 10000 < planar.n_grains < 10600
    assert periodic.n_grains > 2 * planar.n_grains


@pytest.mark.parametrize("field,value", [("max_time", 50.0), ("block_time", 100.0), ("segment_time", -1.0),
                                         ("nprocs", 1.5), ("snapshot_interval", 1e9),
                                         ("min_average_time", -1.0), ("min_average_time", float("inf"))])
def test_bad_run_control_is_named(field, value):
    with pytest.raises(SceneError, match=f"^{field} = "):
        dataclasses.replace(RunControl(), **{field: value}).validate()


@pytest.mark.parametrize("values,message", [
    ({"fluctuations": "yes"}, r"^fluctuations = 'yes' is out of range: must be true or false"),
    ({"fluctuations": True, "fluctuation_seed": -1}, r"^fluctuation_seed = -1 is out of range: must be a whole number"),
    ({"fluctuations": True, "fluctuation_seed": 2.5}, r"^fluctuation_seed = 2.5 is out of range"),
    ({"fluctuations": True, "fluctuation_seed": 2**64}, r"^fluctuation_seed = 18446744073709551616 is out of range"),
])
def test_bad_fluctuations_are_named(values, message):
    with pytest.raises(SceneError, match=message):
        Scene(density_ratio=2.0, shields=0.3, length=120.0).replace(**values).validate()


def test_no_minimum_averaging_time_is_allowed():
    assert dataclasses.replace(RunControl(), min_average_time=0.0).validate().min_average_time == 0.0
    with pytest.raises(SceneError, match=r"min_average_time = -1.*>= 0 \(0: no minimum\)"):
        dataclasses.replace(RunControl(), min_average_time=-1.0).validate()


def test_unknown_parameter_in_a_dict_is_refused():
    with pytest.raises(SceneError, match="unknown parameter shield = 0.3; known: bed_depth"):
        Scene.from_dict({"density_ratio": 2.0, "shield": 0.3})


def test_bed_key_ignores_the_fluid():
    a = Scene(density_ratio=2.0, shields=0.3)
    b = Scene(density_ratio=2.0, shields=0.1, reynolds=20.0)
    assert a.bed_key() == b.bed_key()
    assert a.key() != b.key()
    assert a.bed_key() != dataclasses.replace(a, seed=2).bed_key()


@pytest.mark.parametrize("name,value", [("fluid_forces_every", 10), ("fluid_follow", 1e-3), ("fluid_hold_order", 1),
                                        ("fluid_sample_offset", True), ("fluid_forces_every", None)])
def test_a_retired_parameter_is_refused_with_its_reason(name, value):
    """The held-fluid knobs the measurements ruled out are gone from every entry: the flat
    table (``--param``, sweep files), the constructor and replace name it, say it was
    retired and why; reading it off a scene says so too."""
    from sedtrans.scene import RETIRED
    scene = Scene(density_ratio=2.0, shields=0.3)
    calls = (lambda: Scene.from_dict({"density_ratio": 2.0, "shields": 0.3, name: value}),
             lambda: Scene(density_ratio=2.0, shields=0.3, **{name: value}),
             lambda: scene.replace(**{name: value}),
             lambda: dataclasses.replace(scene, **{name: value}))
    for call in calls:
        with pytest.raises(SceneError) as info:
            call()
        assert info.value.name == name
        assert str(info.value).startswith(f"{name} = {value!r}: the parameter {name} was retired ({RETIRED[name]})")
    with pytest.raises(AttributeError, match=rf"Scene.{name} was retired: "):
        getattr(scene, name)
    derived = {"fluid_forces_every": "forces_every", "fluid_hold_order": "hold_order",
               "fluid_sample_offset": "sample_offset"}
    if name in derived:
        with pytest.raises(AttributeError, match=rf"Scene.{derived[name]} was retired with {name}: "):
            getattr(scene, derived[name])


def test_a_held_fluid_force_is_sampled_on_its_evaluations_and_stays_short_against_the_drag():
    """fluid_hold N: the samples (and so the solves) fall on the evaluations of the force, so
    the default sample interval becomes the largest multiple of N dividing the solve
    interval; N dt must stay within FORCE_HOLD_FRACTION of the smallest grain's t_d."""
    from sedtrans.scene import FORCE_HOLD_FRACTION
    s = Scene(density_ratio=2.0, shields=0.3).replace(fluid_hold=1)
    assert (s.resolved.hold_every, s.resolved.sample_every) == (1, 10)
    for hold, sample in ((10, 10), (9, 9), (18, 18)):   # update 90
        assert s.replace(fluid_hold=hold).validate().resolved.sample_every == sample
    with pytest.raises(SceneError, match=r"^fluid_sample = 10 is out of range \(fix rans/column: sample = 10 must be "
                                         r"a multiple of hold = 4"):
        s.replace(fluid_hold=4, fluid_sample=10).validate()
    # no multiple of 4 divides the solve interval: the sample interval falls back to it, and the
    # rule names the hold given
    with pytest.raises(SceneError, match=r"^fluid_hold = 4 .*sample = 90 must be a multiple of hold = 4"):
        s.replace(fluid_hold=4).validate()
    # bed load: t_d = 0.49 sqrt(d/g) at dt = 0.0021: at most 23 steps
    limit = int(FORCE_HOLD_FRACTION * s.drag_relaxation_time / s.resolved.timestep)
    assert limit == 23
    with pytest.raises(SceneError, match=r"^fluid_hold = 30 .*a hold of 30 steps.*at most 23 steps"):
        s.replace(fluid_hold=30, fluid_update=90).validate()
    for bad, words in ((0, "hold = 0 is out of range: must be >= 1"), (-3, "hold = -3 is out of range: must be >= 1"),
                       (2.5, "must be None or a whole number")):
        with pytest.raises(SceneError, match=rf"^fluid_hold = {bad} .*{re.escape(words)}"):
            s.replace(fluid_hold=bad).validate()
    # the rule is the hold's: without one (hold 1) only the time step's own rule applies
    # (HOLD_FRACTION), so a fast-relaxing grain at the default dt is not refused by it
    fast = Scene(density_ratio=2.0, shields=0.3, reynolds=0.1)
    assert fast.resolved.timestep > FORCE_HOLD_FRACTION * fast.drag_relaxation_time
    assert fast.resolved.hold_every == 1
    fast.validate()
    with pytest.raises(SceneError, match=r"^fluid_hold = 2 .*a hold of 2 steps"):
        fast.replace(fluid_hold=2).validate()


@pytest.mark.parametrize("values,field,rule", [
    ({"fluid_update": 0}, "fluid_update", "update = 0 is out of range: must be >= 1"),
    ({"fluid_sample": 7}, "fluid_sample", "update = 90 must be a multiple of sample = 7"),
    ({"fluid_update": 95, "fluid_sample": 10}, "fluid_update", "update = 95 must be a multiple of sample = 10"),
    ({"fluid_hold": 3, "fluid_sample": 10}, "fluid_sample", "sample = 10 must be a multiple of hold = 3"),
    ({"fluid_window": 0.5}, "fluid_window", "window = 0.5 is out of range: must be >= 1"),
])
def test_the_fix_option_rules_are_the_solvers_and_name_the_scene_field(values, field, rule):
    """The rules between the fix's options are checked once, by the solver library
    (``rc_check_fix_options``, which the fix applies to its keywords too); the scene names
    its own field for the keyword the rule names, with the solver's message."""
    from sedtrans import column
    scene = Scene(density_ratio=2.0, shields=0.3).replace(**values)
    r = scene.resolved
    assert rule in column.check_fix_options(r.update_every, r.sample_every, r.hold_every, r.window)
    with pytest.raises(SceneError) as info:
        scene.validate()
    assert info.value.name == field and info.value.value == values.get(field)
    assert str(info.value).startswith(f"{field} = {values.get(field)!r} is out of range (fix rans/column: {rule}")
    assert column.check_fix_options(90, 30, 15, 1.0) == ""   # the default scene's


def test_the_default_hold_follows_the_drag_relaxation_time():
    """The default hold (AUTO_HOLD_FRACTION, AUTO_HOLD_MAX): the largest N <= 15 with
    N dt <= 0.065 t_d dividing the solve interval (and a given sample interval), the samples
    then on the evaluations, up to every 30 steps; every step where t_d is too short.  Every
    default passes validate."""
    from sedtrans import numerics
    cases = [({"density_ratio": 2.0, "shields": 0.3}, 15, 30),        # t_d = 235 dt
             ({"density_ratio": 2000.0, "shields": 0.1}, 15, 30),     # t_d = 5200 dt: capped
             ({"density_ratio": 2.65, "shields": 0.3, "reynolds": 1.0}, 2, 30),   # t_d = 33 dt
             ({"density_ratio": 1.1, "shields": 0.3, "reynolds": 0.5}, 1, 10),    # t_d = 29 dt
             ({"density_ratio": 2.0, "shields": 0.3, "fluid_sample": 10}, 10, 10),
             ({"density_ratio": 2.0, "shields": 0.3, "fluid_update": 400}, 10, 20),
             ({"density_ratio": 2.0, "shields": 0.3, "steps_per_contact": 50.0}, 10, 20)]  # update 100
    for kw, hold, sample in cases:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # the light scenes' solve-interval warning
            scene = Scene.from_dict(kw).validate()
        r = scene.resolved
        assert (r.hold_every, r.sample_every) == (hold, sample), kw
        assert numerics.auto_hold(scene) == hold
        assert r.hold_every == 1 or r.hold_every * r.timestep <= numerics.AUTO_HOLD_FRACTION * scene.drag_relaxation_time
    # a scene with no t_d has no default hold, and an identity, until validate names its bad value
    for bad in ({"density_ratio": 0.5}, {"density_ratio": 1.0}, {"reynolds": 0.0}):
        scene = Scene(**{"density_ratio": 2.0, "shields": 0.3, **bad})
        assert scene.resolved.hold_every == 1 and len(scene.key()) == 16
        with pytest.raises(SceneError, match=rf"^{next(iter(bad))} = "):
            scene.validate()


def test_a_whole_number_and_its_float_are_one_scene():
    # --param steps_per_contact=50 parses as an int: the same scene as 50.0, with the same
    # run identity and bed cache key (their JSON differs), so that resuming, start_from and
    # the bed cache recognise it
    a = Scene(density_ratio=2, shields=0.3, seed=np.int64(3), length=np.float32(200),
              numerics=Numerics(steps_per_contact=50, fluid_hold=np.int64(1)))
    b = Scene.from_dict({"density_ratio": 2.0, "shields": 0.3, "seed": 3, "steps_per_contact": 50.0, "length": 200.0,
                         "fluid_hold": 1.0})
    assert a == b and a.key() == b.key() and a.bed_key() == b.bed_key()
    assert type(a.numerics.steps_per_contact) is float and type(a.length) is float and type(a.seed) is int
    assert type(b.numerics.fluid_hold) is int
    assert Scene.from_dict({**b.to_dict(), "steps_per_contact": 50}).key() == b.key()
    assert RunControl(nprocs=2.0, max_time=400).to_dict() == RunControl(nprocs=2, max_time=400.0).to_dict()
    # a value that is not whole stays as given, for validate to name
    with pytest.raises(SceneError, match="seed"):
        Scene(density_ratio=2.0, shields=0.3, seed=2.5).validate()


@pytest.mark.parametrize("steps,update,sample", [(15.0, 90, 10), (25.0, 100, 10), (50.0, 100, 10), (12.0, 96, 8),
                                                 (35.0, 70, 10), (7.5, 100, 10), (150.0, 100, 10)])
def test_fluid_solves_span_whole_contact_times(steps, update, sample):
    """The default solve interval is the fix's 100 steps rounded down to whole contact times
    (a resting bed's jitter at the contact frequency then averages out in every block), the
    sample interval the largest divisor of it up to 10 (without a hold); a non-integer or a
    longer contact keeps 100.  Given values are kept."""
    s = Scene(density_ratio=2.0, shields=0.3, numerics=Numerics(steps_per_contact=steps, fluid_hold=1)).resolved
    assert (s.update_every, s.sample_every) == (update, sample)
    assert s.update_every % s.sample_every == 0
    given = Scene.from_dict({"density_ratio": 2.0, "shields": 0.3, "steps_per_contact": steps, "fluid_update": 40,
                             "fluid_sample": 4}).resolved
    assert (given.update_every, given.sample_every) == (40, 4)


#: The scene's parameters before the numerics had a class of their own (the retired ones aside):
#: every one is still a name of the flat table (``--param``, sweep files, result files).
NAMES_BEFORE = ("density_ratio", "shields", "reynolds", "stiffness", "damping", "friction", "tangential_stiffness",
                "tangential_damping", "polydispersity", "geometry", "length", "width", "height", "bed_depth",
                "bed_grains", "bed_unit", "column_depth", "steps_per_contact", "frozen_depth", "grid_fraction",
                "fluid_window", "fluid_hold", "neighbor_skin", "fluid_update", "fluid_sample", "seed")


def test_the_flat_table_keeps_every_name_and_goes_both_ways():
    scene = Scene(density_ratio=2.0, shields=0.3, length=120.0, numerics=Numerics(fluid_hold=1, frozen_depth=3.0))
    table = scene.to_dict()
    # (the unsteady forcing added two, the fluctuations two, the lid one)
    assert set(table) == set(NAMES_BEFORE) | {"forcing", "fluid_inertia", "fluctuations", "fluctuation_seed", "lid"}
    assert Scene.from_dict(table) == scene
    assert Scene.from_dict({**dataclasses.asdict(scene)}) == scene       # numerics nested: taken too
    assert scene.replace(seed=2, fluid_update=45) == Scene.from_dict({**table, "seed": 2, "fluid_update": 45})
    numerical = {f.name for f in dataclasses.fields(Numerics)}
    assert numerical == {"steps_per_contact", "column_depth", "grid_fraction", "fluid_update", "fluid_sample",
                         "fluid_hold", "fluid_window", "neighbor_skin", "frozen_depth", "bed_unit", "fluid_inertia"}
    assert all(v is None for k, v in dataclasses.asdict(Numerics()).items()
               if k not in ("steps_per_contact", "column_depth", "fluid_inertia"))   # every other one chosen from the scene


def test_a_moved_name_still_works_with_a_deprecation_warning_naming_its_new_place():
    new = Scene(density_ratio=2.0, shields=0.3, numerics=Numerics(fluid_hold=1, steps_per_contact=50.0))
    with pytest.warns(DeprecationWarning, match=r"Scene\(fluid_hold=\.\.\., steps_per_contact=\.\.\.\) is "
                                                r"deprecated: .* fields of Scene.numerics now"):
        old = Scene(density_ratio=2.0, shields=0.3, fluid_hold=1, steps_per_contact=50.0)
    assert old == new
    with pytest.warns(DeprecationWarning, match=r"Scene\(frozen_depth=\.\.\.\) is deprecated"):
        assert dataclasses.replace(new, frozen_depth=3.0) == new.replace(frozen_depth=3.0)
    for name, where, value in (("fluid_hold", "scene.numerics.fluid_hold", 1),
                               ("steps_per_contact", "scene.numerics.steps_per_contact", 50.0),
                               ("timestep", "scene.resolved.timestep", new.resolved.timestep),
                               ("update_every", "scene.resolved.update_every", 100),
                               ("sample_every", "scene.resolved.sample_every", 10),
                               ("hold_every", "scene.resolved.hold_every", 1),
                               ("skin", "scene.resolved.skin", 0.3),
                               ("auto_hold", "sedtrans.numerics.auto_hold(scene)", 10)):
        with pytest.warns(DeprecationWarning, match=rf"Scene.{name} is deprecated: read {re.escape(where)}"):
            assert getattr(new, name) == value
    import sedtrans.numerics
    import sedtrans.scene
    with pytest.warns(DeprecationWarning, match="sedtrans.scene.AUTO_HOLD_MAX is deprecated: it is "
                                                "sedtrans.numerics.AUTO_HOLD_MAX"):
        assert sedtrans.scene.AUTO_HOLD_MAX == sedtrans.numerics.AUTO_HOLD_MAX == 15
    with pytest.raises(AttributeError, match="has no attribute 'colour'"):
        new.colour


def test_a_forcing_that_drives_beyond_the_supported_range_is_warned_about():
    """The stress map's air_step_up: Theta 0.05 -> 0.5 at s = 2000 is u_* = 31.6 > 25, where
    grains overlap by 0.18-0.43 d; the steady scene at 0.05 is inside the range."""
    with pytest.warns(UserWarning, match=r"forcing = 'step 1 0.5' drives shear_velocity up to 31.61"):
        Scene(density_ratio=2000.0, shields=0.05, forcing="step 1 0.5").validate()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Scene(density_ratio=2000.0, shields=0.05, forcing="step 1 0.3").validate()
