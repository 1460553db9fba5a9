"""The planner: domain, resolution, duration, tier and cost against hand numbers."""
from __future__ import annotations

import dataclasses
import json
import math

import pytest

from wavegym import plan as planmod
from wavegym import theory
from wavegym.errors import SceneError
from wavegym.plan import build_model, estimate_particles, plan, read_throughput
from wavegym.scene import load_scene, parse_scene, with_numerics
from wavegym.sph.config import CPU_LIST_BELOW

G = 9.81


@pytest.fixture(autouse=True)
def no_user_benchmark(tmp_path, monkeypatch):
    """Plans must not depend on this machine's benchmark file."""
    monkeypatch.setenv("WAVEGYM_CACHE", str(tmp_path / "cache"))


def hand_k(T, h):
    """omega^2 = g k tanh(k h) by bisection (independent of wavegym.theory)."""
    w2 = (2 * math.pi / T) ** 2
    lo, hi = 1e-9, 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if G * mid * math.tanh(mid * h) < w2:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def hand_cg(T, h):
    k = hand_k(T, h)
    return 0.5 * (1 + 2 * k * h / math.sinh(2 * k * h)) * (2 * math.pi / T) / k


def hand_biesel_height(T, A, h):
    kh = hand_k(T, h) * h
    return 2 * A * 2 * math.sinh(kh) ** 2 / (kh + math.sinh(kh) * math.cosh(kh))


KOBE = "kobe_T1.95_A33.0_h0.40"


def test_kobe_domain_is_cut_half_a_wavelength_behind_the_probe_and_damped_over_a_wavelength():
    p = plan(load_scene(KOBE))
    L = 2 * math.pi / hand_k(1.95, 0.4)  # 3.59 m
    assert L == pytest.approx(3.59, abs=0.01)
    assert p.damping_length >= L * (1 - 1e-9)
    assert p.domain_length == pytest.approx(24.6 + 0.5 * L + p.damping_length, rel=1e-9)
    assert p.domain_length < 0.55 * 60.0  # instead of all 60 m
    cfg = p.sph_config
    assert cfg.length == p.domain_length and cfg.damping_length == p.damping_length
    assert cfg.length - cfg.damping_length == pytest.approx(24.6 + 0.5 * L)


def test_far_wall_reflections_keep_the_whole_tank_without_damping(tmp_path):
    text = load_scene_text(KOBE).replace("depth = 0.4", "depth = 0.4\nfar_wall_reflections = true")
    p = plan(parse_scene(text))
    assert (p.domain_length, p.damping_length) == (60.0, 0.0)


def test_short_tank_extends_the_domain_with_an_absorbing_zone():
    # probe at 2.75 m in a 3 m tank: no room for a wavelength of damping inside it
    text = load_scene_text("training").replace("length = 8.0", "length = 3.0")
    p = plan(parse_scene(text))
    L = 2 * math.pi / hand_k(1.0, 0.3)
    assert p.domain_length == pytest.approx(2.75 + 0.5 * L + L)
    assert any("shorter than" in w for w in p.warnings)


def test_obstacle_end_not_the_probe_sets_the_cut():
    p = plan(load_scene("kobe_obstacle_T1.15_A50.5_h0.60"))
    L = 2 * math.pi / hand_k(1.15, 0.6)
    assert p.domain_length == pytest.approx(24.85 + 0.5 * L + L)


def test_the_wave_height_rule_holds_only_where_the_numerics_decay_has_no_measured_range(monkeypatch,
                                                                                     lossy_wave_decay):
    # the small T = 1.95 s wave under the plain numerics (a decay model without measured runs to bound
    # it): H/dp >= 10 asks for finer than the distance does
    scene = load_scene("kobe_T1.95_A16.5_h0.40")
    p = plan(with_numerics(scene, {"preset": "plain"}))
    H = hand_biesel_height(1.95, 0.0165, 0.4)  # 23.0 mm
    assert p.wave_height == pytest.approx(H, rel=1e-6)
    # the coarsest tidy dp with H/dp >= 10: 2.2 mm
    assert H / p.dp >= planmod.WAVE_HEIGHT_PER_DP
    assert p.dp >= 0.9 * H / planmod.WAVE_HEIGHT_PER_DP
    assert p.dp == pytest.approx(0.0022)
    assert "the coarsest that meets H/dp >= 10" in " ".join(p.reasons)
    # a decay model of the wave preset that covers the scene (kh 0.70, 6.9 L, H/dp 1.3) and loses enough
    # over 6.9 L to size dp (the figures of the velocity filter's former plane fit): it alone sizes dp,
    # eight times coarser, and the plan says so with the height it expects
    lossy = dataclasses.replace(lossy_wave_decay, measured=lossy_wave_decay.measured + (
        planmod.MeasuredDecay("H/dp 1.3", 1.95, 0.4, 0.026, 0.02, ((2.0, 0.98),)),))
    monkeypatch.setitem(planmod.DECAY_MODELS, (1.5, "fourtakas", True), lossy)
    wave = plan(scene)
    assert wave.dp > 7 * p.dp
    text = " ".join(wave.reasons)
    assert "the decay model of these numerics, inside its measured range" in text and "H/dp >= 10" not in text
    expect = planmod.travel_loss(wave.dp, 24.6, 1.95, 0.4, coefh=1.5, diffusion="fourtakas", alpha=0.0,
                                 coefsound=20.0, velocity_filter=30.0, H=H)
    assert expect.outside == ()
    # 6.9 wavelengths is past what the budget allows at any dp (the model's floor): dp is where the loss
    # stops falling, and the plan says so
    floor = planmod.least_loss(24.6, 1.95, 0.4, coefh=1.5, diffusion="fourtakas", alpha=0.0, coefsound=20.0,
                               velocity_filter=30.0)
    assert floor > planmod.DECAY_BUDGET and 1 - expect.ratio <= floor + planmod.FLOOR_MARGIN + 1e-9
    assert any(f"lose {floor:.1%} there at any dp" in w for w in wave.warnings)


def test_dp_from_the_depth_rule_when_there_is_no_wave():
    p = plan(load_scene("still_water"))
    assert p.dp == pytest.approx(0.4 / planmod.DEPTH_PER_DP)  # 2 cm
    assert (p.domain_length, p.damping_length) == (2.0, 0.0)


def test_obstacle_gap_can_set_dp():
    # a 0.55 m box in 0.6 m of water leaves 5 cm over it: 10 particles there need dp = 5 mm
    # (the box moved to 1 m from the piston: at 24.6 m the distance rule asks for finer)
    text = (load_scene_text("kobe_obstacle_T1.15_A50.5_h0.60").replace("height = 0.4", "height = 0.55")
            .replace("x0 = 24.35", "x0 = 1.0").replace("x = 24.6", "x = 1.25"))
    p = plan(parse_scene(text))
    assert p.dp == pytest.approx(0.005)


def test_explicit_dp_wins_but_a_coarse_one_is_warned_about():
    scene = load_scene(KOBE)
    coarse = plan(scene, dp=0.03)
    assert coarse.dp == 0.03
    assert any("coarser than the accuracy target" in w for w in coarse.warnings)
    fine = plan(scene, dp=0.003)
    assert fine.dp == 0.003 and not any("coarser" in w for w in fine.warnings)
    with pytest.raises(SceneError, match="coarser than depth/10"):
        plan(scene, dp=0.05)
    # the scene's own [numerics].dp counts as explicit
    training = plan(load_scene("training"))
    assert training.dp == 0.02 and any("coarser" in w for w in training.warnings)


def test_duration_is_ramp_plus_front_arrival_plus_steady_cycles():
    p = plan(load_scene(KOBE))
    T = 1.95
    hand = 3 * T + 24.6 / hand_cg(T, 0.4) + 10 * T  # 5.85 + 15.4 + 19.5 = 40.7 s
    assert hand == pytest.approx(40.7, abs=0.1)
    assert hand <= p.duration <= hand + 0.02 + 1e-9  # rounded up to a whole output sample
    assert p.settle_time == p.sph_config.settle_time == 8.0  # reported on its own, not in duration
    (eta_window,) = [w for w in p.steady_windows if w.probe == "eta"]
    assert eta_window.t_start == pytest.approx(3 * T + 24.6 / hand_cg(T, 0.4) + 3 * T)  # 3 periods after the front
    assert eta_window.t_end == p.duration


def test_duration_override_and_still_water_duration():
    assert plan(load_scene(KOBE), duration=12.5).duration == 12.5
    assert plan(load_scene("still_water")).duration == 2.0


def test_auto_picks_linear_for_a_gentle_deep_case():
    p = plan(load_scene("kobe_T1.95_A16.5_h1.10"), model="auto")  # H/L = 0.008, Ursell 0.84
    assert p.tier == "linear"
    assert p.steepness < planmod.LINEAR_STEEPNESS_MAX and p.ursell < planmod.LINEAR_URSELL_MAX
    assert p.particles == 0 and p.sph_config is None and p.dp is None
    assert p.est_seconds < 1.0


@pytest.mark.parametrize("name, tier, why", [
    # the far field stays second order: linear theory carries the wave, SPH a window (test_coupled.py)
    ("kobe_obstacle_T1.15_A50.5_h0.60", "coupled", "obstacle"),
    ("kobe_T1.15_A50.5_h0.40", "coupled", "steepness"),  # H/L = 0.072
    ("kobe_T1.95_A50.5_h0.40", "sph", "Ursell"),  # H/L = 0.0196 but Ursell 14
])
def test_auto_leaves_the_linear_tier_for_obstacles_steep_and_shallow_waves(name, tier, why):
    p = plan(load_scene(name), model="auto")
    assert p.tier == tier
    assert any(why in r for r in p.reasons)


def test_breaking_wave_is_flagged_and_goes_to_sph():
    # A = 0.12 m at T = 1.15 s in 0.4 m: H = 0.31 m, H/L = 0.17 > 0.142 tanh(kh)
    text = load_scene_text("kobe_T1.15_A50.5_h0.40").replace("amplitude = 0.0505", "amplitude = 0.12")
    text = text.replace("velocity_limit = 0.6", "velocity_limit = 1.0").replace("acceleration_limit = 3.0",
                                                                               "acceleration_limit = 5.0")
    p = plan(parse_scene(text), model="auto")
    assert p.tier == "sph" and any("breaking" in r for r in p.reasons)
    forced = plan(parse_scene(text), model="linear")
    assert forced.tier == "linear" and any("breaking" in w for w in forced.warnings)


def test_cost_is_particles_times_steps_over_throughput():
    p = plan(load_scene(KOBE))
    cfg = p.sph_config
    dt = cfg.cfl * cfg.coefh * math.sqrt(2) * cfg.dp / (cfg.coefsound * math.sqrt(G * 0.4))
    assert p.dt == pytest.approx(dt)
    assert p.est_steps == math.ceil((p.duration + p.sph_config.settle_run_time) / dt)
    assert p.throughput == planmod.DEFAULT_CPU_THROUGHPUT
    # the benchmark measures a tank at coefh sqrt 2: a step's pairs grow as coefh^2; the filter adds 10 %
    # where it searches the cells (a tank too large for the CPU's neighbour list)
    assert cfg.velocity_filter > 0 and p.particles >= CPU_LIST_BELOW
    assert p.est_seconds == pytest.approx(p.particles * p.est_steps * (cfg.coefh / math.sqrt(2)) ** 2 * 1.1
                                          / p.throughput)
    fluid = (p.domain_length / p.dp) * (0.4 / p.dp)
    bed = 3 * p.domain_length / p.dp  # three boundary layers under the bed; the walls add a few hundred
    assert fluid + bed < p.particles < 1.02 * (fluid + bed)
    # days on the CPU: the warning points at the GPU
    assert p.est_seconds > 3600
    assert any("GPU" in w and "CPU" in w for w in p.warnings)


def test_a_steps_cost_follows_its_pairs_and_the_velocity_filter():
    # the training scene runs coefh 1.5 with the filter: (1.5 / sqrt 2)^2 = 1.125 the pairs, +4 % the filter
    # over the CPU's neighbour list (its 4.5 k particles), +10 % where the filter searches the cells
    p = plan(load_scene("training"))
    cfg, n = p.sph_config, p.particles
    assert cfg.coefh == 1.5 and cfg.velocity_filter > 0 and n < CPU_LIST_BELOW
    assert planmod.step_cost_factor(cfg, n) == pytest.approx(1.125 * 1.04)
    assert planmod.step_cost_factor(cfg, n, "cuda") == pytest.approx(1.125 * 1.10)
    assert planmod.step_cost_factor(cfg, CPU_LIST_BELOW) == pytest.approx(1.125 * 1.10)
    assert planmod.step_cost_factor(dataclasses.replace(cfg, neighbour_skin=0.0), n) == pytest.approx(1.125 * 1.10)
    bare = dataclasses.replace(cfg, coefh=math.sqrt(2), velocity_filter=0.0)
    assert planmod.step_cost_factor(bare, n) == pytest.approx(1.0)
    assert p.est_seconds == pytest.approx(1.17 * n * p.est_steps / p.throughput)
    assert "x 1.17 at" in p.describe() and "coefh 1.5 against 1.41, the velocity filter" in " ".join(p.reasons)


def test_particle_estimate_matches_the_tanks_layout():
    geometry = pytest.importorskip("wavegym.sph.geometry")
    for name in ("tiny", "training", "still_water"):
        p = plan(load_scene(name))
        x, _, _ = geometry.build_particles(p.sph_config, getattr(p.sph_config, "piston_travel", 0.0))
        assert p.particles == pytest.approx(len(x), rel=0.02), name
    p = plan(load_scene("kobe_obstacle_T1.15_A50.5_h0.60"), dp=0.02)
    x, _, _ = geometry.build_particles(p.sph_config, getattr(p.sph_config, "piston_travel", 0.0))
    assert p.particles == pytest.approx(len(x), rel=0.02)


def test_throughput_from_the_benchmark_file_and_a_corrupt_one_ignored(tmp_path, monkeypatch):
    cache = tmp_path / "bench"
    monkeypatch.setenv("WAVEGYM_CACHE", str(cache))
    cache.mkdir()
    (cache / "throughput.json").write_text(json.dumps({"particle_steps_per_s": 2.5e6, "backend": "cpu"}))
    p = plan(load_scene("tiny"))
    assert p.throughput == 2.5e6 and "measured on this machine by wavegym bench" in p.throughput_source
    assert p.est_seconds == pytest.approx(p.particles * p.est_steps * planmod.step_cost_factor(p.sph_config, p.particles)
                                          / 2.5e6)
    (cache / "throughput.json").write_text("{not json")
    p = plan(load_scene("tiny"))
    assert p.throughput == planmod.DEFAULT_CPU_THROUGHPUT
    assert any("ignored the benchmark file" in w for w in p.warnings)
    (cache / "throughput.json").write_text(json.dumps({"particle_steps_per_s": -3}))
    assert read_throughput("cpu")[0] == planmod.DEFAULT_CPU_THROUGHPUT
    (cache / "throughput.json").write_text(json.dumps({"backends": {"cuda": {"particle_steps_per_s": 4e8}}}))
    assert read_throughput("cuda")[0] == 4e8
    assert read_throughput("cpu")[0] == planmod.DEFAULT_CPU_THROUGHPUT


def test_plan_json_has_the_interface_keys():
    d = json.loads(json.dumps(plan(load_scene("tiny")).to_dict()))
    for key in ("tier", "dp", "domain_length", "damping_length", "duration", "particles", "est_seconds",
                "est_steps", "settle_time", "throughput", "reasons", "warnings", "sph_config"):
        assert key in d
    assert d["sph_config"]["length"] == d["domain_length"]


def test_describe_says_what_and_why():
    p = plan(load_scene(KOBE))
    text = p.describe()
    expect = planmod.travel_loss(p.dp, 24.6, 1.95, 0.4, coefh=1.5, diffusion="fourtakas", alpha=0.0,
                                 coefsound=20.0, velocity_filter=30.0, H=p.wave_height)
    rms = planmod.DECAY_MODELS[(1.5, "fourtakas", True)].rms_residual
    for needle in ("sph tier", f"dp = {p.dp * 1e3:.3g} mm",
                   f"expected SPH height at 24.6 m: {expect.ratio:.1%} +- {rms:.0%} (rms of its measured runs)",
                   "damping zone", "front at the farthest probe", "cost"):
        assert needle in text


def test_bad_arguments():
    scene = load_scene("tiny")
    with pytest.raises(SceneError, match="model must be one of"):
        plan(scene, model="cfd")
    with pytest.raises(SceneError, match="duration must be a positive"):
        plan(scene, duration=-1)


def test_build_model_makes_the_planned_linear_tank():
    pytest.importorskip("wavegym.models.linear")
    scene = load_scene("kobe_T1.95_A16.5_h1.10")
    p = plan(scene, model="linear")
    m = build_model(p, scene)
    assert m.tier == "linear" and [q.name for q in m.probes] == ["eta", "p_bottom"]
    assert m.output_dt == scene.output.dt and m.depth == 1.1


def test_estimate_particles_hand_count():
    # 1 m x 0.1 m at 1 cm: 1000 fluid; bottom 3 x ceil((1 + 0 + 0.06) / 0.01) = 318; walls 2 x 3 x 20 = 120
    assert estimate_particles(1.0, 0.1, 0.01, top=0.2, layers=3) == 1000 + 318 + 120


def load_scene_text(name: str) -> str:
    from wavegym.scene import shipped_scene_dir

    return (shipped_scene_dir() / f"{name}.toml").read_text()


def test_travel_loss_reproduces_the_measured_kobe_decay_and_the_viscous_damping():
    """The planner's height-loss model against what was measured on the Kobe
    T1.15 A50.5 h0.40 case at dp 40 mm, alpha 1e-4, SPH/linear at 24.6 m:
    coefh 1.2 + Fourtakas 26.3/67.5 mm = 0.39 (docs/validation/sph_fourtakas; 0.43 at
    dp 33 mm, 0.51 at 27 mm),
    the paper's coefh 2.0 + Molteni 7.8/66.0 = 0.12 (docs/validation/sph).  Its
    viscous part is the artificial viscosity's 2 nu k^2 damping, which the
    regular-wave check measured as -2.7 % over half a wavelength (-2.6 % predicted)."""
    kobe = dict(T=1.15, h=0.4, alpha=1e-4, coefsound=20.0)
    ours = planmod.travel_loss(0.04, 24.6, coefh=1.2, diffusion="fourtakas", **kobe)
    paper = planmod.travel_loss(0.04, 24.6, coefh=2.0, diffusion="molteni", **kobe)
    assert ours.ratio == pytest.approx(0.39, abs=0.03)
    assert paper.ratio == pytest.approx(0.12, abs=0.04)
    assert ours.viscous > 0.97 and ours.basis == "fitted at dp 40, 33, 27 mm"
    # alpha 0.01 over 0.5 L of the T = 0.9 s, h = 0.2 m wave at dp 1 cm
    L = theory.wavelength(0.9, 0.2)
    wave = planmod.travel_loss(0.01, 0.5 * L, T=0.9, h=0.2, coefh=1.2, diffusion="fourtakas", alpha=0.01,
                               coefsound=20.0)
    assert 1 - wave.viscous == pytest.approx(0.026, abs=0.002)
    # unmeasured numerics: the default's decay, and it says so
    assert planmod.travel_loss(0.04, 24.6, coefh=1.7, diffusion="fourtakas", **kobe).basis is None
    # the coefh screen (docs/notes/training-numerics.md) is labelled as such
    assert "training wave" in planmod.travel_loss(0.02, 2.75, 1.0, 0.3, coefh=1.35, diffusion="fourtakas",
                                                  alpha=0.0, coefsound=14.0).basis
    # coefh 1.5: the decay benchmark's two resolutions of the Kobe A = 33 mm wave, 2.30 %/L at dp 20 mm and
    # 0.65 %/L at dp 10 mm, and 2.4 / 2.7 % near the piston
    x3 = 3 * theory.wavelength(1.15, 0.4)
    for dp, per_l in ((0.02, 0.0230), (0.01, 0.0065)):
        wide = planmod.travel_loss(dp, x3, coefh=1.5, diffusion="fourtakas", T=1.15, h=0.4, alpha=0.0,
                                   coefsound=20.0)
        assert "Kobe" in wide.basis and wide.per_wavelength == pytest.approx(per_l, rel=0.01)
        assert wide.numerical == pytest.approx((1 - 0.0255) * (1 - per_l) ** 3, rel=0.002)
    # a second wavelength, not in the fit: T = 1.95 s (L = 3.6 m) at dp 40 mm, 0.760 measured
    t195 = planmod.travel_loss(0.04, 24.6, T=1.95, h=0.4, coefh=1.2, diffusion="fourtakas", alpha=1e-4, coefsound=20.0)
    assert t195.ratio == pytest.approx(0.76, abs=0.03)
    assert t195.per_wavelength == pytest.approx(0.0349, abs=0.003)
    # and at the other two resolutions run: 33 mm 0.430, 27 mm 0.510 measured
    assert planmod.travel_loss(0.033, 24.6, coefh=1.2, diffusion="fourtakas", **kobe).ratio == pytest.approx(0.43, abs=0.03)
    assert planmod.travel_loss(0.027, 24.6, coefh=1.2, diffusion="fourtakas", **kobe).ratio == pytest.approx(0.51, abs=0.03)


def test_dp_for_travel_meets_the_budget_and_refines_with_distance():
    num = dict(coefh=1.2, diffusion="fourtakas", alpha=1e-4, coefsound=20.0)
    dps = [planmod.dp_for_travel(x, 1.15, 0.4, **num) for x in (2.0, 8.0, 24.6)]
    assert dps[0] > dps[1] > dps[2]
    for x, dp in zip((2.0, 8.0, 24.6), dps):
        assert 1 - planmod.travel_loss(dp, x, 1.15, 0.4, **num).ratio == pytest.approx(planmod.DECAY_BUDGET, rel=1e-3)
    # the steep Kobe T = 1.15 s case: at 24.6 m (13.5 L) the decay model keeps 95 % from dp 26 mm; depth/dp
    # >= 20 asks for finer, and the plan says what the model expects there
    scene = load_scene("kobe_T1.15_A50.5_h0.40")
    p = plan(scene)
    own = {k: scene.numerics.value(k) for k in ("coefh", "diffusion", "alpha", "coefsound", "velocity_filter")}
    assert p.dp == pytest.approx(0.4 / planmod.DEPTH_PER_DP)
    assert p.dp < planmod.dp_for_travel(24.6, 1.15, 0.4, **own) < 0.03
    assert f"expected SPH height at 24.6 m: {planmod.travel_loss(p.dp, 24.6, 1.15, 0.4, **own).ratio:.1%}" in \
        " ".join(p.reasons)
    # an explicit coarse dp is told how much of the wave will arrive: the scene's numerics measured 0.699 of
    # the linear height at 24.6 m with dp 40 mm, the T = 1.95 s wave 0.808 (docs/validation/sph_filter_harmonic;
    # every measured gauge against the model: test_presets.py)
    coarse = plan(scene, dp=0.04)
    expect = planmod.travel_loss(0.04, 24.6, 1.15, 0.4, **own).ratio
    rms = planmod.DECAY_MODELS[(1.5, "fourtakas", True)].rms_residual
    assert expect == pytest.approx(0.699, abs=2 * rms)
    assert planmod.travel_loss(0.04, 24.6, 1.95, 0.4, **own).ratio == pytest.approx(0.808, abs=2 * rms)
    assert any(f"arrive at 24.6 m with {expect:.0%}" in w for w in coarse.warnings), coarse.warnings


def test_default_scene_expected_height_against_its_measured_run():
    """The default scene (dp 20 mm, no artificial viscosity, laminar nu 1e-6, coefsound 14, coefh 1.5
    settled at 1.2, the velocity filter at 30/s; gauge at 2 L): its decay benchmark record keeps 1.006 of
    the linear tier's height there (docs/validation/decay, the README's figure).  The planner's model of
    the wave preset expects 0.99, within two rms of its fit (the scene is not among its runs), all of it numerical, none viscous.  With the former
    coefh 1.2 and no filter it expected 0.85 (measured 0.86), with alpha 0.01 besides 0.71 (measured 0.77),
    most of that the viscosity's."""
    p = plan(load_scene("default"))
    scene = load_scene("default")
    num = scene.numerics
    assert tuple(num.value(k) for k in ("alpha", "laminar_nu", "coefsound", "coefh", "velocity_filter")) == \
        (0.0, 1e-6, 14.0, 1.5, 30.0)
    loss = planmod.travel_loss(0.02, 2.75, 1.0, 0.3, coefh=1.5, diffusion="fourtakas", alpha=0.0, coefsound=14.0,
                               velocity_filter=30.0)
    assert abs(loss.ratio - 1.006) <= 2 * planmod.DECAY_MODELS[(1.5, "fourtakas", True)].rms_residual
    assert loss.viscous == 1.0 and loss.basis is not None
    assert f"expected SPH height at 2.75 m: {loss.ratio:.1%}" in " ".join(p.reasons)
    assert not any("artificial viscosity alone" in w for w in p.warnings)
    unfiltered = planmod.travel_loss(0.02, 2.75, 1.0, 0.3, coefh=1.2, diffusion="fourtakas", alpha=0.0,
                                     coefsound=14.0)
    assert 0.80 < unfiltered.ratio <= 0.90
    old = planmod.travel_loss(0.02, 2.75, 1.0, 0.3, coefh=1.2, diffusion="fourtakas", alpha=0.01, coefsound=20.0)
    assert 0.65 < old.ratio < 0.75 and old.viscous < old.numerical
    assert scene.numerics.dp == 0.02


def test_the_neighbour_list_skin_outlasts_twenty_steps_at_the_piston_velocity_limit():
    """skin = 2 x 20 steps x v cfl / c0 (in h), within [0.1, 0.3]: the training scene's 0.5 m/s piston at
    c0 = 14 sqrt(g 0.3) = 24.0 m/s and cfl 0.25 gives 0.208; a slow piston keeps the 0.1 floor, a fast one
    the 0.3 cap; the planned tank carries it."""
    from wavegym.plan import neighbour_skin
    from wavegym.sph.config import SPHConfig

    cfg = SPHConfig(length=4.0, depth=0.3, dp=0.02, coefsound=14.0)
    assert cfg.c0 == pytest.approx(24.02, abs=0.01) and cfg.cfl == 0.25
    assert neighbour_skin(cfg, 0.5) == pytest.approx(2 * 20 * 0.5 * 0.25 / cfg.c0, rel=1e-12)
    assert neighbour_skin(cfg, 0.5) == pytest.approx(0.208, abs=5e-4)
    assert neighbour_skin(cfg, 0.05) == 0.1
    assert neighbour_skin(cfg, 5.0) == 0.3
    p = plan(load_scene("training"), model="sph")
    assert p.sph_config.neighbour_skin == pytest.approx(neighbour_skin(p.sph_config, 0.5), rel=1e-12)


def test_the_decay_models_are_data_and_a_bad_table_is_named_in_one_line():
    from importlib import resources

    text = resources.files("wavegym").joinpath(planmod.DECAY_MODELS_FILE).read_text(encoding="utf-8")
    assert planmod.read_decay_models(text) == planmod.DECAY_MODELS
    wave = planmod.DECAY_MODELS[(1.5, "fourtakas", True)]
    assert wave.scale == "depth" and len(wave.measured) >= 6 and wave.outside_uncertainty > wave.rms_residual
    with pytest.raises(ValueError, match=r"decay_models.toml: model 1: missing field 'd_ref'"):
        planmod.read_decay_models(text.replace("d_ref = 0.0612\n", "", 1))
    with pytest.raises(ValueError, match=r"model 1: field 'p' = 'fast' is not a float"):
        planmod.read_decay_models(text.replace("p = 0.75\n", 'p = "fast"\n', 1))
    with pytest.raises(ValueError, match=r"model 1: unknown field 'dref'"):
        planmod.read_decay_models(text.replace("d_ref = 0.0612\n", "d_ref = 0.0612\ndref = 1\n", 1))
    with pytest.raises(ValueError, match=r"measured run 1: points must be \[x, ratio\] pairs"):
        planmod.read_decay_models(text.replace("points = [[", "points = [[1, 2, ", 1))


def test_a_refit_that_moves_a_cases_dp_moves_its_record_key_and_no_code_fingerprint(monkeypatch):
    """The decay models choose dp and nothing of a run at that dp: a case the planner sizes is keyed by
    the tier and dp it picks, so a refit re-runs exactly the cases whose dp it moves."""
    from wavegym.fingerprint import source_fingerprint
    from wavegym.outputs import RUN_ENTRY
    from wavegym.validation import cache as vcache
    from wavegym.validation import table5 as T

    spec = T.CaseSpec("kobe_T1.15_A50.5_h0.40", "sph")
    key, version, params = T.spec_key(spec)
    code = source_fingerprint(RUN_ENTRY)
    assert params["planned"]["tier"] == "sph" and params["planned"]["dp"] == plan(load_scene(spec.scene),
                                                                                  model="sph").dp
    wave = planmod.DECAY_MODELS[(1.5, "fourtakas", True)]
    # a model twenty times as lossy per wavelength above its floor: the planner sizes the 24.6 m probe finer
    lossy = dataclasses.replace(wave, d_ref=20 * wave.d_ref)
    monkeypatch.setitem(planmod.DECAY_MODELS, (1.5, "fourtakas", True), lossy)
    key2, version2, params2 = T.spec_key(spec)
    assert params2["planned"]["dp"] < params["planned"]["dp"] and key2 != key
    assert version2 == version == vcache.code_version("sph") and source_fingerprint(RUN_ENTRY) == code
    # a case whose dp is given keeps its key
    fixed = T.CaseSpec("kobe_T1.15_A50.5_h0.40", "sph", 0.04)
    fixed_key = T.spec_key(fixed)[0]
    monkeypatch.undo()
    assert T.spec_key(fixed)[0] == fixed_key
