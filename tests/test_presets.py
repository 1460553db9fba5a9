"""Numerics presets: every scene gets the validated wave numerics unless it names another preset, a
scene's keys go on top of its preset, and the planner sizes dp from the preset's measured decay model
(coarser than the particles-per-height rule) inside that model's measured range and says when it is
outside it."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from wavegym import numerics, theory
from wavegym.numerics import parse_numerics
from wavegym import plan as planmod
from wavegym.errors import SceneError
from wavegym.plan import plan
from wavegym.scene import load_scene, parse_scene, with_numerics
from wavegym.throughput import record, record_from_run

HELDOUT = Path(__file__).resolve().parent.parent / "configs" / "heldout"

#: a user's first scene: no [numerics] table at all
USER = """
[scene]
name = "mine"
[tank]
length = 20.0
depth = 0.6
[piston]
stroke_limit = 0.2
velocity_limit = 0.5
acceleration_limit = 3.0
[[probes]]
name = "g1"
kind = "elevation"
x = 3.0
[[probes]]
name = "g2"
kind = "elevation"
x = 4.5
[[probes]]
name = "p"
kind = "pressure"
x = 4.5
z = 0.0
[waves]
type = "regular"
period = 1.5
amplitude = 0.025
"""


def _values(preset: str) -> dict:
    return {f.name: numerics.preset_value(preset, f.name) for f in numerics.FIELDS if not f.planned}


def test_a_scene_without_numerics_gets_the_wave_preset_and_its_plan_runs_it():
    scene = parse_scene(USER)
    assert scene.numerics.preset_name == numerics.DEFAULT_PRESET == "wave"
    assert scene.numerics.sph_overrides() == _values("wave")
    planned = plan(scene, model="sph")
    assert "numerics: the 'wave' preset (the default)" in planned.describe()
    cfg = planned.sph_config
    # the validated set: coefh 1.5 settled at 1.2, the filter, no artificial viscosity, laminar water
    assert (cfg.coefh, cfg.settle_coefh, cfg.velocity_filter, cfg.alpha, cfg.laminar_nu, cfg.diffusion, cfg.cfl) == \
        (1.5, 1.2, 30.0, 0.0, 1e-6, "fourtakas", 0.3)
    record = scene.to_dict()["numerics"]
    assert record["preset"] == "wave" and record["pinned"] == {} and record["values"]["velocity_filter"] == 30.0


def test_the_paper_preset_is_the_papers_table_3_and_keys_go_on_top_of_a_preset():
    paper = parse_scene(USER + '[numerics]\npreset = "paper"\n')
    cfg = plan(paper, model="sph").sph_config
    # Wendland, symplectic (the solver's only scheme), alpha 1e-4, coefsound 20, coefh 2, CFL 0.3,
    # delta-SPH 0.1 (Molteni-Colagrossi)
    assert (cfg.coefh, cfg.diffusion, cfg.alpha, cfg.coefsound, cfg.cfl, cfg.delta) == \
        (2.0, "molteni", 1e-4, 20.0, 0.3, 0.1)
    assert (cfg.velocity_filter, cfg.laminar_nu, cfg.settle_coefh) == (0.0, 0.0, 0.0)
    over = parse_scene(USER + '[numerics]\npreset = "paper"\ncoefh = 1.8\n')
    assert "numerics: the 'paper' preset; set on top: coefh 1.8" in plan(over, model="sph").describe()
    assert over.numerics.value("coefh") == 1.8 and over.numerics.value("diffusion") == "molteni"
    assert over.to_dict()["numerics"]["pinned"] == {"coefh": 1.8}
    # --numerics: a preset over a shipped scene's, with a key on top
    kobe = with_numerics(load_scene("kobe_T1.15_A16.5_h0.40"), dict(parse_numerics("preset=paper,alpha=0.001")))
    assert kobe.numerics.sph_overrides() == {**_values("paper"), "alpha": 0.001}
    # a preset's settle at coefh 1.2 is no settle where a scene's own coefh is smaller: the run's coefh
    small = parse_scene(USER + "[numerics]\ncoefh = 1.0\n")
    assert small.numerics.value("settle_coefh") == 0.0


def test_a_misspelt_preset_is_one_line_with_a_did_you_mean():
    with pytest.raises(SceneError) as e:
        parse_scene(USER + '[numerics]\npreset = "wav"\n', source="mine.toml")
    msg = str(e.value)
    assert msg.startswith("mine.toml: [numerics].preset must be one of 'wave', 'paper', 'plain'")
    assert "did you mean 'wave'?" in msg and "\n" not in msg
    with pytest.raises(SceneError, match="did you mean 'paper'"):
        with_numerics(parse_scene(USER), {"preset": "papr"})


def test_the_shipped_scenes_name_a_preset_and_keep_the_values_their_records_were_made_with():
    for name in ("kobe_T1.15_A50.5_h0.40", "kobe_obstacle_T1.15_A50.5_h0.60"):
        n = load_scene(name).numerics
        assert n.preset == "wave" and n.pinned() == {}
    train, default = load_scene("training").numerics, load_scene("default").numerics
    assert train.pinned() == default.pinned() == {"dp": 0.02, "coefsound": 14.0, "cfl": 0.25}
    assert load_scene("tiny").numerics.preset == "plain"


def test_the_planner_takes_the_coarser_dp_its_decay_model_allows_for_a_users_scene(tmp_path, monkeypatch):
    """The user's scene: the H/dp >= 10 rule asked for 6 mm (155,000 particles, hours); the wave preset's
    decay model, inside its measured range (kh 1.26, H/dp 2, 1.5 L), lets depth/dp >= 20 set 30 mm and
    expects at least 95 % of the linear height at both gauges, in minutes at the shipped throughput."""
    monkeypatch.setenv("WAVEGYM_CACHE", str(tmp_path))
    p = plan(parse_scene(USER), model="sph")
    assert 0.015 <= p.dp == pytest.approx(0.03)
    assert p.throughput == planmod.DEFAULT_CPU_THROUGHPUT and p.est_seconds <= 1800
    text = p.describe()
    assert "depth/dp >= 20" in text and "H/dp >= 10" not in text
    expected = []
    for x in (3.0, 4.5):
        loss = planmod.travel_loss(p.dp, x, 1.5, 0.6, coefh=1.5, diffusion="fourtakas", alpha=0.0, coefsound=20.0,
                                   velocity_filter=30.0, H=p.wave_height)
        assert loss.ratio >= 0.95 and loss.outside == ()
        expected.append(loss.ratio)
    assert "+- 2% (rms of its measured runs)" in text
    assert f"expected SPH height at each gauge: g1 (3 m) {expected[0]:.1%}, g2 (4.5 m) {expected[1]:.1%}" in text
    # without a measured range (the plain numerics) the particles-per-height rule holds: six times finer
    plain = plan(parse_scene(USER + '[numerics]\npreset = "plain"\n'), model="sph")
    assert plain.dp == pytest.approx(0.006) and "H/dp >= 10" in plain.describe()


def _without_pressure_probes(path):
    """The scene at ``path`` less its pressure probes (each a [[probes]] block up to the next table)."""
    import re

    blocks = re.split(r"(?m)^(?=\[)", path.read_text())
    kept = [b for b in blocks if not (b.startswith("[[probes]]") and 'kind = "pressure"' in b)]
    return parse_scene("".join(kept), source=str(path))


def test_outside_the_measured_range_the_planner_halves_the_budget_and_says_so(lossy_wave_decay):
    # the deep scene's gauges alone (its bed sensor asks for more particles per wavelength: the next test),
    # with a decay model whose loss binds there
    deep = _without_pressure_probes(HELDOUT / "deep_T0.7_h0.35.toml")
    p = plan(deep, model="sph")
    text = p.describe()
    kh_measured = planmod.DECAY_MODELS[(1.5, "fourtakas", True)].ranges()["kh"][1]
    assert "half the 5% budget" in text and f"kh 2.89 > {kh_measured:.3g} measured" in text
    assert any("its prediction is an extrapolation" in w for w in p.warnings)
    # and quotes the largest miss on the held-out scenes as its uncertainty there, not the fit's rms
    miss = max(lossy_wave_decay.outside_uncertainty, lossy_wave_decay.rms_residual)
    assert f"+- {miss:.0%} (its largest miss on the held-out scenes; outside its measured runs: " in text
    # the same scene in water of a depth the model has seen plans with the whole budget
    model = planmod.DECAY_MODELS[(1.5, "fourtakas", True)]
    assert model.outside(0.02, 1.5, 1.15, 0.05, 0.4) == []


def test_a_pressure_probe_deep_under_the_wave_asks_for_particles_per_wavelength():
    """The deep scene's bed sensor (k h = 2.89) read 0.874 of its wave at L/dp 48 and 0.967 at 76
    (docs/notes/bed-sensor-standoff.md): where a pressure probe lies k (h - z) >= 2 under the surface the
    planner takes dp <= L / 75, and says why; its gauges alone plan coarser."""
    path = HELDOUT / "deep_T0.7_h0.35.toml"
    p = plan(load_scene(str(path)), model="sph")
    L = float(theory.wavelength(0.7, 0.35))
    assert p.dp <= L / planmod.DEEP_SENSOR_WAVELENGTH_PER_DP < 1.05 * p.dp
    assert "L/dp >= 75 (pressure probe 'p_bed' lies k (h - z) = 2.89 under the surface" in p.describe()
    gauges_only = plan(_without_pressure_probes(path), model="sph")
    assert gauges_only.dp > 1.5 * p.dp
    # a probe in the same tank 5 cm under the surface (k (h - z) = 0.41) does not ask for it
    text = path.read_text().replace("z = 0.0", "z = 0.3")
    assert plan(parse_scene(text, source=str(path)), model="sph").dp == gauges_only.dp
    # a coupled window asks for it only for the probes inside it: the Kobe bed sensor at 24.6 m, kh 3.36
    kobe = plan(load_scene("kobe_T1.15_A33.0_h1.10"), model="coupled")
    assert kobe.dp <= float(theory.wavelength(1.15, 1.1)) / planmod.DEEP_SENSOR_WAVELENGTH_PER_DP
    assert "pressure probe 'p_bottom' lies k (h - z) = 3.36" in kobe.describe()


def test_the_decay_model_meets_its_stated_uncertainty_on_its_measured_runs():
    model = planmod.DECAY_MODELS[(1.5, "fourtakas", True)]
    residuals = [e for *_, e in model.residuals()]
    assert len(residuals) >= 30
    assert model.rms_residual <= 0.021 and max(abs(e) for e in residuals) <= 0.045
    lo, hi = model.ranges()["kh"]
    assert (round(lo, 2), round(hi, 2)) == (0.70, 1.53)  # the Kobe T = 1.95 s wave to the steep scene


def test_a_run_measured_throughput_prices_the_next_plan_but_never_replaces_the_benchmarks(tmp_path, monkeypatch):
    monkeypatch.setenv("WAVEGYM_CACHE", str(tmp_path))
    assert record_from_run("cpu", 3.0e6, 2, "mine")
    p = plan(parse_scene(USER), model="sph")
    assert p.throughput == 3.0e6 and "measured on this machine by the run of scene 'mine'" in p.throughput_source
    record("cpu", 5.0e6, 2)
    assert not record_from_run("cpu", 1.0e6, 2, "mine")
    data = json.loads((tmp_path / "throughput.json").read_text())
    assert data["particle_steps_per_s"] == 5.0e6 and data["source"] == "wavegym bench"


def test_the_committed_held_out_runs_meet_the_uncertainty_the_plan_quotes():
    """Every committed run of docs/validation/heldout (scenes of our own, run as planned): the measured
    height at each gauge within two rms of the fit where the model's runs cover the scene, and within the
    uncertainty quoted outside them; the user's first scene at least 95 % of linear at both gauges and
    within 2 % of the prediction; every bed sensor within 5 % of its own wave."""
    from wavegym.validation import heldout

    records = Path(__file__).resolve().parent.parent / "docs" / "validation" / "heldout"
    model = planmod.DECAY_MODELS[(1.5, "fourtakas", True)]
    seen = 0
    for scene_file in sorted(HELDOUT.glob("*.toml")):
        folder = records / scene_file.stem
        if heldout.completed_run(folder) is None:
            continue
        r = heldout.analyse(scene_file, folder)
        for g in r["gauges"]:
            bound = model.outside_uncertainty if g["outside"] else 2 * model.rms_residual
            assert abs(g["measured"] - g["predicted"]) <= bound, (r["scene"], g)
            seen += 1
        if r["scene"] == "user_T1.5_h0.6":
            assert r["dp"] >= 0.015 and all(g["measured"] >= 0.95 for g in r["gauges"])
            assert all(abs(g["measured"] - g["predicted"]) <= 0.02 for g in r["gauges"])
        if r["scene"] == "deep_T0.7_h0.35":
            # planned for its bed sensor (L/dp >= 75): within 5 % of its own wave (0.965; 0.874 at L/dp 48)
            assert r["dp"] <= 0.765 / planmod.DEEP_SENSOR_WAVELENGTH_PER_DP
        # every bed sensor within 5 % of its own wave: 0.953 (steep) to 0.999 (shallow)
        assert all(abs(sensor["ratio"] - 1.0) < 0.05 for sensor in r["sensors"]), (r["scene"], r["sensors"])
    assert seen >= 11


def test_a_held_out_run_of_other_solver_code_is_run_again(tmp_path):
    """The study keeps a completed run only for the same dp and the same sources, which the run engine's
    summary names (versions.sources)."""
    import json

    from wavegym.fingerprint import source_fingerprint
    from wavegym.outputs import RUN_ENTRY, versions
    from wavegym.validation import heldout

    code = source_fingerprint(RUN_ENTRY)
    assert versions()["sources"] == code
    summary = {"status": "completed", "plan": {"dp": 0.02}, "versions": versions()}
    (tmp_path / heldout.SUMMARY).write_text(json.dumps(summary))
    assert heldout.completed_run(tmp_path, 0.02, code) == summary
    assert heldout.completed_run(tmp_path, 0.02, "other code") is None
    assert heldout.completed_run(tmp_path, 0.03, code) is None
    assert heldout.completed_run(tmp_path) == summary  # the report reads any completed run
    summary["versions"].pop("sources")  # a run made before the key: run again
    (tmp_path / heldout.SUMMARY).write_text(json.dumps(summary))
    assert heldout.completed_run(tmp_path, 0.02, code) is None
