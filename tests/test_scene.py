"""Scenes: every shipped scene loads with the physics the paper gives; every
mistake in a scene file is an error naming the file and the key."""
from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from wavegym import numerics as numerics_schema
from wavegym import theory
from wavegym.errors import SceneError
from wavegym.scene import (NoWaves, RecordWaves, RegularWaves, SpectrumWaves, list_scenes,
                           load_scene, shipped_scene_dir)

BASE = textwrap.dedent("""\
    [scene]
    name = "t"

    [tank]
    length = 10.0
    depth = 0.5

    [piston]
    stroke_limit = 0.2
    velocity_limit = 0.5
    acceleration_limit = 4.0

    [[probes]]
    name = "eta"
    kind = "elevation"
    x = 3.0

    [[probes]]
    name = "p"
    kind = "pressure"
    x = 3.0
    z = 0.1

    [waves]
    type = "regular"
    period = 1.2
    amplitude = 0.02
    """)

KOBE_T = (1.95, 1.15)
KOBE_A = (16.5, 33.0, 50.5)
KOBE_H = (1.1, 0.75, 0.4)


def write(tmp_path, text, name="scene.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(tmp_path, text, name="bad.toml") -> str:
    path = write(tmp_path, text, name)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    return str(info.value)


# --- shipped scenes ------------------------------------------------------------------------
def test_every_shipped_scene_loads_and_the_kobe_matrix_is_complete():
    names = list_scenes()
    scenes = {n: load_scene(n) for n in names}
    kobe = {n: s for n, s in scenes.items() if n.startswith("kobe_T")}
    assert len(kobe) == 18
    cases = set()
    for s in kobe.values():
        assert s.tank.length == 60.0
        assert isinstance(s.waves, RegularWaves)
        assert {(p.kind, p.x, p.z) for p in s.probes} == {("elevation", 24.6, 0.0), ("pressure", 24.6, 0.0)}
        # the ramp stands in for the records' gradual start: a few periods
        assert 2 <= s.waves.ramp_time / s.waves.period <= 5
        # the wave preset as it is: the paper's Table 3 (CFL 0.3, coefsound 20) with the numerics the decay
        # benchmark measured, the training scene's: coefh 1.5 settled at 1.2, the filter, laminar viscosity
        n, tr = s.numerics, scenes["training"].numerics
        assert n.preset_name == "wave" and n.pinned() == {}
        assert (n.value("cfl"), n.value("coefsound")) == (0.3, 20.0)
        for key in ("coefh", "settle_coefh", "velocity_filter", "alpha", "laminar_nu", "diffusion"):
            assert n.value(key) == tr.value(key), key
        assert (n.value("coefh"), n.value("velocity_filter"), n.value("alpha"), n.value("diffusion")) == \
            (1.5, 30.0, 0.0, "fourtakas")
        cases.add((s.waves.period, round(s.waves.amplitude * 1e3, 1), s.tank.depth))
    assert cases == {(T, A, h) for T in KOBE_T for A in KOBE_A for h in KOBE_H}
    for name in ("still_water", "training", "tiny", "default", "kobe_obstacle_T1.15_A50.5_h0.60"):
        assert name in scenes


def test_kobe_file_name_matches_its_case():
    s = load_scene("kobe_T1.95_A33.0_h0.40")
    assert (s.waves.period, s.waves.amplitude, s.tank.depth) == (1.95, 0.033, 0.4)
    assert s.name == "kobe_T1.95_A33.0_h0.40"


def test_obstacle_case_is_the_papers_box_with_the_gauge_at_its_centre():
    s = load_scene("kobe_obstacle_T1.15_A50.5_h0.60")
    ob = s.obstacle
    assert (ob.x0, ob.length, ob.height) == (24.35, 0.5, 0.4)
    assert s.tank.depth == 0.6
    assert (s.waves.period, s.waves.amplitude) == (1.15, 0.0505)
    (probe,) = s.probes
    assert probe.kind == "elevation"
    assert probe.x == pytest.approx(0.5 * (ob.x0 + ob.x1)) == pytest.approx(24.6)


def test_still_water_scene_has_no_waves_and_a_bottom_pressure_probe():
    s = load_scene("still_water")
    assert isinstance(s.waves, NoWaves)
    assert (s.tank.length, s.tank.depth) == (2.0, 0.4)
    assert any(p.kind == "pressure" and p.z == 0.0 for p in s.probes)
    m = s.motion()
    assert m.position(3.0) == 0.0 and np.all(m.velocity(np.linspace(0, 5, 11)) == 0.0)


def test_training_scene_puts_the_probe_two_to_three_wavelengths_out_in_shallow_water():
    s = load_scene("training")
    L = theory.wavelength(s.waves.period, s.tank.depth)
    (eta,) = [p for p in s.probes if p.kind == "elevation"]
    assert 2.0 <= eta.x / L <= 3.0
    assert s.tank.depth <= 0.35 and 0.8 <= s.waves.period <= 1.2


def test_default_scene_is_the_training_scene_under_another_name():
    default, training = load_scene(), load_scene("training")
    a, b = default.to_dict(), training.to_dict()
    for d in (a, b):
        for key in ("name", "description", "source"):
            d.pop(key)
    assert a == b
    assert load_scene("default").name == "default"
    assert default.probes == training.probes and default.source == "<embedded default scene>"


def test_shipped_scenes_are_reachable_from_the_package():
    d = shipped_scene_dir()
    assert d is not None and (d / "tiny.toml").is_file()


def test_regular_motion_built_from_the_scene():
    s = load_scene("kobe_T1.15_A50.5_h0.40")
    m = s.motion()
    t = np.linspace(s.waves.ramp_time, s.waves.ramp_time + 2 * s.waves.period, 400)
    assert np.max(np.abs(m.position(t))) == pytest.approx(0.0505, rel=1e-3)
    assert m.position(0.0) == 0.0


def test_to_dict_holds_depth_and_probes():
    d = load_scene("tiny").to_dict()
    assert d["depth"] == 0.1
    assert d["probes"][0] == {"name": "eta", "kind": "elevation", "x": 0.8, "z": 0.0}


# --- waves of other types ----------------------------------------------------------------------
def test_spectrum_scene_builds_a_spectrum_motion_of_the_asked_sea_state(tmp_path):
    text = BASE.replace('type = "regular"\nperiod = 1.2\namplitude = 0.02\n',
                        'type = "spectrum"\nhs = 0.04\ntp = 1.2\nseed = 7\n')
    s = load_scene(write(tmp_path, text))
    assert isinstance(s.waves, SpectrumWaves)
    assert (s.waves.spectrum, s.waves.gamma, s.waves.seed) == ("jonswap", 3.3, 7)
    m = s.motion()
    assert m.hs == 0.04 and m.tp == 1.2 and m.depth == 0.5
    w = s.wave_character()
    assert (w.period, w.height) == (1.2, 0.04)


def test_record_scene_reads_the_record_relative_to_the_scene_file(tmp_path):
    T, A, h = 1.2, 0.02, 0.5
    t = np.arange(0, 20, 0.01)
    x_mm = 1e3 * A * np.sin(2 * np.pi * t / T) * np.clip(t / (2 * T), 0, 1)
    (tmp_path / "rec").mkdir()
    np.savetxt(tmp_path / "rec" / "piston.txt", np.column_stack([t, x_mm]), fmt="%.6f")
    text = BASE.replace('type = "regular"\nperiod = 1.2\namplitude = 0.02\n',
                        'type = "record"\nfile = "rec/piston.txt"\nunits = "mm"\n')
    s = load_scene(write(tmp_path, text))
    assert isinstance(s.waves, RecordWaves) and s.waves.file == tmp_path / "rec" / "piston.txt"
    assert s.motion().position(10.0) == pytest.approx(A * math.sin(2 * math.pi * 10.0 / T), abs=1e-6)
    w = s.wave_character()
    assert w.period == pytest.approx(T, rel=0.01)
    assert w.height == pytest.approx(2 * A * theory.biesel_piston(T, h), rel=0.01)


# --- errors name the file and the key ------------------------------------------------------
def test_negative_stroke_limit_message_names_file_and_key(tmp_path):
    msg = error_of(tmp_path, BASE.replace("stroke_limit = 0.2", "stroke_limit = -1"), "x.toml")
    assert msg.endswith("x.toml: [piston].stroke_limit must be > 0, got -1")


@pytest.mark.parametrize("old, new, expected", [
    ("length = 10.0", "lenght = 10.0", "[tank].lenght is not a known key (did you mean 'length'?)"),
    ("depth = 0.5", 'depth = "deep"', "[tank].depth must be a number, got str 'deep'"),
    ("depth = 0.5", "depth = -0.5", "[tank].depth must be > 0, got -0.5"),
    ("depth = 0.5", "depth = true", "[tank].depth must be a number, got bool"),
    ("x = 3.0\n\n[[probes]]", "x = 12.0\n\n[[probes]]", "[[probes]][0].x must be inside the tank (0, 10) m, got 12"),
    ("z = 0.1", "z = 0.7", "[[probes]][1].z must lie in the water [0, 0.5] m"),
    ('kind = "elevation"', 'kind = "height"', "[[probes]][0].kind must be one of 'elevation', 'pressure'"),
    ('kind = "elevation"\nx = 3.0', 'kind = "elevation"\nx = 3.0\nz = 0.2', "[[probes]][0].z is only for pressure"),
    ('name = "p"', 'name = "eta"', "[[probes]][1].name 'eta' is used by another probe"),
    ("amplitude = 0.02", "amplitude = 0.3", "[waves].amplitude = 0.3 m exceeds [piston].stroke_limit = 0.2 m"),
    ("velocity_limit = 0.5", "velocity_limit = 0.05", "above [piston].velocity_limit = 0.05 m/s"),
    ("acceleration_limit = 4.0", "acceleration_limit = 0.1", "above [piston].acceleration_limit = 0.1 m/s^2"),
    ("amplitude = 0.02", "amplitude = 0.02\nhs = 0.1", "[waves].hs is not a key of type = 'regular' waves; "
                                                      "it belongs to type = 'spectrum'"),
    ("amplitude = 0.02", "amplitude = 0.02\nramp_time = 2.0\nramp_periods = 2.0", "[waves].ramp_periods cannot"),
    ('type = "regular"', 'type = "solitary"', "[waves].type must be one of 'regular', 'spectrum', 'record', 'none'"),
    ("period = 1.2\n", "", "[waves].period is required (a number)"),
    ('name = "t"', 'name = "t"\nauthor = "me"', "[scene].author is not a known key"),
])
def test_bad_key_is_an_error_naming_file_and_key(tmp_path, old, new, expected):
    assert old in BASE
    msg = error_of(tmp_path, BASE.replace(old, new, 1))
    assert "bad.toml: " in msg
    assert expected in msg


def test_unknown_table_is_an_error_with_a_suggestion(tmp_path):
    msg = error_of(tmp_path, BASE + "\n[numeric]\ndp = 0.01\n")
    assert "bad.toml: [numeric] is not a known table (did you mean [numerics]?)" in msg


def test_missing_table_and_invalid_toml(tmp_path):
    assert "bad.toml: [pistons] is not a known table (did you mean [piston]?)" in \
        error_of(tmp_path, BASE.replace("[piston]", "[pistons]"))
    no_piston = BASE.split("[piston]")[0] + "[[probes]]" + BASE.split("[[probes]]", 1)[1]
    assert "bad.toml: [piston] is required" in error_of(tmp_path, no_piston)
    assert "bad.toml: not valid TOML" in error_of(tmp_path, BASE + "\n[tank\n")


@pytest.mark.parametrize("numerics, expected", [
    ("dp = 0.1", "[numerics].dp must be at most depth/10 = 0.05 m"),
    ('diffusion = "fancy"', "[numerics].diffusion must be one of 'molteni', 'fourtakas', 'none'"),
    ("cfl = 1.5", "[numerics].cfl must be <= 1, got 1.5"),
    ("coefh = 0.1", "[numerics].coefh must be >= 0.5, got 0.1"),
    ("damping_length = 11.0", "[numerics].damping_length must be shorter than the tank"),
    ("viscosity = 0.1", "[numerics].viscosity is not a known key"),
    ("settle_free_fraction = 1.0", "[numerics].settle_free_fraction must be < 1, got 1"),
    ("lattice_jitter = 0.5", "[numerics].lattice_jitter must be <= 0.25, got 0.5"),
])
def test_numerics_are_checked_against_the_solvers_ranges(tmp_path, numerics, expected):
    assert expected in error_of(tmp_path, BASE + f"\n[numerics]\n{numerics}\n")


@pytest.mark.parametrize("obstacle, expected", [
    ("x0 = 9.8\nlength = 0.5\nheight = 0.2", "[obstacle].length puts the box's end x0 + length = 10.3 m outside"),
    ("x0 = 5.0\nlength = 0.5\nheight = 0.6", "[obstacle].height must be below the water depth 0.5 m"),
    ("x0 = -1.0\nlength = 0.5\nheight = 0.2", "[obstacle].x0 must be > 0, got -1"),
])
def test_obstacle_must_be_a_submerged_box_inside_the_tank(tmp_path, obstacle, expected):
    assert expected in error_of(tmp_path, BASE + f"\n[obstacle]\n{obstacle}\n")


def test_pressure_probe_on_an_obstacle_must_be_above_its_top(tmp_path):
    text = BASE + "\n[obstacle]\nx0 = 2.8\nlength = 0.5\nheight = 0.2\n"
    assert "[[probes]][1].z must lie in the water [0.2, 0.5] m" in error_of(tmp_path, text)


def test_record_file_must_exist(tmp_path):
    text = BASE.replace('type = "regular"\nperiod = 1.2\namplitude = 0.02\n',
                        'type = "record"\nfile = "nowhere.txt"\nunits = "mm"\n')
    assert "[waves].file names a piston record that does not exist" in error_of(tmp_path, text)


def test_spectrum_beyond_the_pistons_reach_is_refused(tmp_path):
    text = BASE.replace('type = "regular"\nperiod = 1.2\namplitude = 0.02\n',
                        'type = "spectrum"\nhs = 0.3\ntp = 1.2\n')
    assert "[waves].hs = 0.3 m needs a piston" in error_of(tmp_path, text)


def test_unknown_scene_name_suggests_close_ones():
    with pytest.raises(SceneError, match="did you mean.*kobe_T1.95_A33.0_h0.40"):
        load_scene("kobe_T1.95_A33_h0.40")
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene("missing/nowhere.toml")
