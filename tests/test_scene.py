"""Scenes: the paper's defaults and one test per validation rule."""
from __future__ import annotations

import dataclasses
import warnings

import numpy as np

import pytest

from sedtrans.scene import RunControl, Scene, SceneError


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
    assert s.contact_time / s.timestep == pytest.approx(15.0)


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
    ("fluid_update", 0, ">= 1"),
    ("fluid_sample", 7, "dividing fluid_update"),
    ("seed", 0, ">= 1"),
])
def test_bad_scene_value_is_named_with_its_range(field, value, words):
    s = dataclasses.replace(Scene(density_ratio=2.0, shields=0.3, length=40.0), **{field: value})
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


def test_the_fluid_hold_gives_the_fix_its_forces_interval():
    """fluid_follow holds the fluid at a grain between solves, so the fix's ``forces``
    interval is the solve interval; off (the default), every step; fluid_forces_every wins."""
    s = dataclasses.replace(Scene(density_ratio=2.0, shields=0.3), fluid_follow=1e-3)
    assert Scene(density_ratio=2.0, shields=0.3).fluid_follow is None
    assert s.forces_every == s.update_every == 90  # six contact times at t_c/15
    assert dataclasses.replace(s, fluid_follow=None).forces_every == 1
    assert dataclasses.replace(s, fluid_forces_every=10).forces_every == 10
    assert dataclasses.replace(s, fluid_follow=None, fluid_update=40, fluid_sample=10).forces_every == 1
    for bad in (0.0, -1e-3, 0.5, float("nan")):
        with pytest.raises(SceneError, match=r"^fluid_follow = "):
            dataclasses.replace(s, fluid_follow=bad).validate()


def test_a_held_fluid_force_is_sampled_on_its_evaluations_and_stays_short_against_the_drag():
    """fluid_hold N: the samples (and so the solves) fall on the evaluations of the force, so
    the default sample interval becomes the largest multiple of N dividing the solve
    interval; N dt must stay within FORCE_HOLD_FRACTION of the smallest grain's t_d; the
    other holds exclude it."""
    from sedtrans.scene import FORCE_HOLD_FRACTION
    s = Scene(density_ratio=2.0, shields=0.3, fluid_hold=1)
    assert s.hold_every == 1 and s.sample_every == 10
    assert dataclasses.replace(s, fluid_hold=10).sample_every == 10
    assert dataclasses.replace(s, fluid_hold=9).sample_every == 9    # update 90
    assert dataclasses.replace(s, fluid_hold=18).sample_every == 18
    dataclasses.replace(s, fluid_hold=10).validate()
    with pytest.raises(SceneError, match=r"^fluid_sample = 10 .*multiple of fluid_hold = 4"):
        dataclasses.replace(s, fluid_hold=4, fluid_sample=10).validate()
    # bed load: t_d = 0.49 sqrt(d/g) at dt = 0.0021: at most 23 steps
    limit = int(FORCE_HOLD_FRACTION * s.drag_relaxation_time / s.timestep)
    assert limit == 23
    with pytest.raises(SceneError, match=r"^fluid_hold = 30 .*a hold of 30 steps.*at most 23 steps"):
        dataclasses.replace(s, fluid_hold=30, fluid_update=90).validate()
    with pytest.raises(SceneError, match=r"^fluid_hold = 10 .*choose one"):
        dataclasses.replace(s, fluid_hold=10, fluid_follow=1e-3).validate()
    for bad in (0, -3, 2.5):
        with pytest.raises(SceneError, match=rf"^fluid_hold = {bad} "):
            dataclasses.replace(s, fluid_hold=bad).validate()
    # the rule is the hold's: without one (hold 1) only the time step's own rule applies
    # (HOLD_FRACTION), so a fast-relaxing grain at the default dt is not refused by it (the
    # stress map's Re0.1 case, refused from bc3f2fb (session 21) to this fix: dt = 0.30 t_d)
    fast = Scene(density_ratio=2.0, shields=0.3, reynolds=0.1)
    assert fast.timestep > FORCE_HOLD_FRACTION * fast.drag_relaxation_time
    fast.validate()
    with pytest.raises(SceneError, match=r"^fluid_hold = 2 .*a hold of 2 steps"):
        dataclasses.replace(fast, fluid_hold=2).validate()


def test_the_scene_identity_follows_its_hold():
    """fluid_hold came after runs and sweeps existed, and the default hold after that: a
    scene whose fluid force is evaluated every step (fluid_hold 1, or the default where t_d
    allows no hold, or with fluid_follow) keeps the key it had before either (these keys are
    those of 35fd325), so its run directory and sweep rows are found again.  The default
    hold is another scene (a run at the defaults made before it is not resumed with it), and
    so is a hold given."""
    every_step = Scene(density_ratio=2.0, shields=0.3, fluid_hold=1)
    assert every_step.key() == "b428d9e2fa751210"
    assert Scene(density_ratio=2000.0, shields=0.1, fluid_follow=1e-3, length=200.0).key() == "32e29d0a26fd50ea"
    default = Scene(density_ratio=2.0, shields=0.3)
    assert (default.hold_every, default.sample_every) == (15, 30)
    assert default.key() != every_step.key()
    assert Scene(density_ratio=2.0, shields=0.3, fluid_hold=15, fluid_sample=30).key() != default.key()
    assert Scene(density_ratio=2.0, shields=0.3, fluid_hold=10).key() not in (default.key(), every_step.key())
    light = Scene(density_ratio=1.1, shields=0.3, reynolds=0.5)
    assert light.hold_every == 1 and light.key() == dataclasses.replace(light, fluid_hold=1).key()


def test_the_default_hold_takes_its_samples_offset():
    """fluid_sample_offset: on with the default hold wherever the sample interval is longer
    than the hold (the samples then fall hold steps before its multiples, all on
    evaluations), off with a hold given (which keeps the scheme and the identity it had) and
    at every step; given, it is checked and named in the identity, and the deck gets it."""
    from types import SimpleNamespace
    from sedtrans import records
    from sedtrans.deckvalues import transport_values
    default = Scene(density_ratio=2.0, shields=0.3)
    assert default.sample_offset
    assert dataclasses.replace(default, fluid_sample_offset=False).key() != default.key()
    assert dataclasses.replace(default, fluid_sample_offset=True).key() == default.key()
    given = Scene(density_ratio=2.0, shields=0.3, fluid_hold=15, fluid_sample=30)
    assert not given.sample_offset
    assert dataclasses.replace(given, fluid_sample_offset=False).key() == given.key()
    offset = dataclasses.replace(given, fluid_sample_offset=True).validate()
    assert offset.sample_offset and offset.key() not in (given.key(), default.key())
    assert not Scene(density_ratio=2.0, shields=0.3, fluid_hold=1).sample_offset
    assert not Scene(density_ratio=2.0, shields=0.3, fluid_sample=10).sample_offset  # hold 10 = sample
    assert not Scene(density_ratio=1.1, shields=0.3, reynolds=0.5).sample_offset    # every step
    with pytest.raises(SceneError, match=r"^fluid_sample_offset = True .*fluid_hold = 1, fluid_sample = 10"):
        Scene(density_ratio=2.0, shields=0.3, fluid_hold=1, fluid_sample_offset=True).validate()
    with pytest.raises(SceneError, match=r"^fluid_sample_offset = 'yes' .*must be None, True or False"):
        Scene(density_ratio=2.0, shields=0.3, fluid_sample_offset="yes").validate()
    # --param fluid_sample_offset=false (the command line's text) is the boolean
    from sedtrans.cli import _value
    assert _value("false") is False and _value("True") is True and _value("none") is None
    bed = SimpleNamespace(surface=10.0, info={"base_top": 1.0})
    iv = records.Intervals(dt=1e-3, timeseries=160, profile=1600, snapshot=3200, segment=32000)
    assert transport_values(default, bed, iv, "bed.restart", 100)["fluid_sample_offset"] == "on"
    assert transport_values(given, bed, iv, "bed.restart", 100)["fluid_sample_offset"] == "off"


def test_the_default_hold_follows_the_drag_relaxation_time():
    """The default hold (AUTO_HOLD_FRACTION, AUTO_HOLD_MAX): the largest N <= 15 with
    N dt <= 0.065 t_d dividing the solve interval (and a given sample interval), the samples
    then on the evaluations, up to every 30 steps; every step where t_d is too short or the
    fluid at the grains is held otherwise.  Every default passes validate."""
    cases = [({"density_ratio": 2.0, "shields": 0.3}, 15, 30),        # t_d = 235 dt
             ({"density_ratio": 2000.0, "shields": 0.1}, 15, 30),     # t_d = 5200 dt: capped
             ({"density_ratio": 2.65, "shields": 0.3, "reynolds": 1.0}, 2, 30),   # t_d = 33 dt
             ({"density_ratio": 1.1, "shields": 0.3, "reynolds": 0.5}, 1, 10),    # t_d = 29 dt
             ({"density_ratio": 2.0, "shields": 0.3, "fluid_sample": 10}, 10, 10),
             ({"density_ratio": 2.0, "shields": 0.3, "fluid_update": 400}, 10, 20),
             ({"density_ratio": 2.0, "shields": 0.3, "steps_per_contact": 50.0}, 10, 20),  # update 100
             ({"density_ratio": 2.0, "shields": 0.3, "fluid_follow": 1e-3}, 1, 10),
             ({"density_ratio": 2.0, "shields": 0.3, "fluid_forces_every": 10}, 1, 10)]
    for kw, hold, sample in cases:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the light scenes' solve-interval warning
            scene = Scene(**kw).validate()
        assert (scene.hold_every, scene.sample_every) == (hold, sample), kw
        assert scene.hold_every == 1 or scene.hold_every * scene.timestep <= 0.065 * scene.drag_relaxation_time
    # a scene with no t_d has no default hold, and an identity, until validate names its bad value
    for bad in ({"density_ratio": 0.5}, {"density_ratio": 1.0}, {"reynolds": 0.0}):
        scene = Scene(**{"density_ratio": 2.0, "shields": 0.3, **bad})
        assert scene.hold_every == 1 and len(scene.key()) == 16
        with pytest.raises(SceneError, match=rf"^{next(iter(bad))} = "):
            scene.validate()


def test_a_held_scene_names_its_hold_order():
    """fluid_hold_order came after held runs existed: the zero-order hold (the default, the
    only scheme of 3a31cf2) keeps the keys it had then (these), given or not, so its runs
    are found again; a run held to first order is another scene; at hold 1 the order is no
    part of the scene (the key of before)."""
    held = Scene(density_ratio=2.0, shields=0.3, fluid_hold=10)
    assert held.hold_order == 0
    zero, first = held.key(), dataclasses.replace(held, fluid_hold_order=1).key()
    assert zero == dataclasses.replace(held, fluid_hold_order=0).key() == "955d564f403ff13c"
    assert first != zero
    assert Scene(density_ratio=2.0, shields=0.3, fluid_hold=5, length=200.0).key() == "889552d4f052ff69"
    assert Scene(density_ratio=2.0, shields=0.3, fluid_hold=1).key() == "b428d9e2fa751210"
    with pytest.raises(SceneError, match=r"^fluid_hold_order = 0 .*without fluid_hold > 1"):
        Scene(density_ratio=2.0, shields=0.3, fluid_hold=1, fluid_hold_order=0).validate()
    for bad in (2, -1, 0.5):
        with pytest.raises(SceneError, match=rf"^fluid_hold_order = {bad} .*must be None, 0 or 1"):
            dataclasses.replace(held, fluid_hold_order=bad).validate()
    # what the deck gets (inputs/transport.in, fix keyword holdlinear)
    from types import SimpleNamespace
    from sedtrans import records
    from sedtrans.deckvalues import transport_values
    bed = SimpleNamespace(surface=10.0, info={"base_top": 1.0})
    iv = records.Intervals(dt=1e-3, timeseries=160, profile=1600, snapshot=3200, segment=32000)
    for scene, hold, linear in ((held, 10, "off"), (dataclasses.replace(held, fluid_hold_order=1), 10, "on"),
                                (Scene(density_ratio=2.0, shields=0.3, fluid_hold=1), 1, "off"),
                                (Scene(density_ratio=2.0, shields=0.3), 15, "off")):
        vals = transport_values(scene, bed, iv, "bed.restart", 100)
        assert (vals["fluid_hold"], vals["fluid_hold_linear"]) == (hold, linear)


def test_a_whole_number_and_its_float_are_one_scene():
    # --param steps_per_contact=50 parses as an int: the same scene as 50.0, with the same
    # run identity and bed cache key (their JSON differs), so that resuming, start_from and
    # the bed cache recognise it
    a = Scene(density_ratio=2, shields=0.3, seed=np.int64(3), steps_per_contact=50, length=np.float32(200))
    b = Scene(density_ratio=2.0, shields=0.3, seed=3, steps_per_contact=50.0, length=200.0)
    assert a.key() == b.key() and a.bed_key() == b.bed_key()
    assert type(a.steps_per_contact) is float and type(a.length) is float and type(a.seed) is int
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
    s = Scene(density_ratio=2.0, shields=0.3, steps_per_contact=steps, fluid_hold=1)
    assert (s.update_every, s.sample_every) == (update, sample)
    assert s.update_every % s.sample_every == 0
    given = Scene(density_ratio=2.0, shields=0.3, steps_per_contact=steps, fluid_update=40, fluid_sample=4)
    assert (given.update_every, given.sample_every) == (40, 4)
