"""The coupled tier: the linear tier over the tank, SPH in a window driven by a generation zone.

Small windows (0.1 m deep, dp 1 cm, T = 0.8 s) run the whole chain: the window reproduces the
linear tier's regular wave and an irregular record downstream of its generation zone, an obstacle
window runs through the environment; the planner's placement, the refusals, the inflow piston, the
relaxation stage (CPU and the CUDA twin) and the first-order kinematics with a return current are
checked against hand numbers and theory.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import compile_solver
from wavegym import theory
from wavegym.errors import SceneError
from wavegym.plan import build_model, plan
from wavegym.scene import load_scene, parse_scene

ROOT = Path(__file__).resolve().parents[1]
T_SMALL, H_SMALL = 0.8, 0.1
L_SMALL = float(theory.wavelength(T_SMALL, H_SMALL))  # 0.709 m

SMALL = """
[scene]
name = "coupled_small"
description = "a short coupled window, 0.1 m deep"
[tank]
length = 4.0
depth = 0.1
[piston]
stroke_limit = 0.05
velocity_limit = 0.3
acceleration_limit = 3.0
{probes}
{obstacle}
[waves]
{waves}
[output]
dt = 0.02
steady_cycles = {cycles}
[numerics]
dp = 0.01
coefsound = 10.0
alpha = 0.001
settle_time = 0.2
settle_free_fraction = 0.0
lattice_jitter = 0.0
"""
REGULAR = 'type = "regular"\nperiod = 0.8\namplitude = 0.01\nramp_periods = 1.0'


def _probes(*pairs):
    return "".join(f'[[probes]]\nname = "{n}"\nkind = "elevation"\nx = {x}\n' for n, x in pairs)


def small_scene(probes=(("eta", 1.1),), waves=REGULAR, obstacle="", cycles=5):
    return parse_scene(SMALL.format(probes=_probes(*probes), waves=waves, obstacle=obstacle, cycles=cycles))


#: the window of the small runs: from 3 depths, the zone (1 L) ends at 1.009 m, a probe 0.13 L past it
WINDOW = (0.3, 2.2)


def _run(scene, window=WINDOW, duration=None, second_order=None):
    """(plan, coupled model, linear reference, fluid volume sum(1/rho) before and after SPH, fluid count)."""
    from wavegym.sph.state import FLUID

    p = plan(scene, model="coupled", window=window, duration=duration, second_order=second_order)
    model = build_model(p, scene)
    model.advance(0.0)  # the settled still water
    before = model.particles()
    model.advance(p.duration)
    after = model.particles()
    fluid = before["kind"] == FLUID
    volumes = tuple(float(np.sum(1.0 / q["rho"][q["kind"] == FLUID])) for q in (before, after))
    ref = build_model(plan(scene, model="linear", duration=p.duration), scene)
    ref.advance(p.duration)
    return p, model, ref, volumes, int(fluid.sum())


def _harmonics(t, y, period, t0):
    """Complex amplitudes of e^{i omega t} and e^{2 i omega t} over the whole periods from t0 on."""
    n = int((t[-1] - t0) / period + 1e-9)
    sel = (t >= t0 - 1e-9) & (t < t0 + n * period - 1e-9)
    ph = np.exp(-2j * math.pi * t[sel] / period)
    return 2.0 * np.mean(y[sel] * ph), 2.0 * np.mean(y[sel] * ph ** 2)


def _harmonic(t, y, period, t0):
    return _harmonics(t, y, period, t0)[0]


#: the regular run's gauges: 0.04-0.34 L past the generation zone (ends at 1.009 m), before the damping
#: zone (from 1.491 m); spacings 0.07-0.42 L for the separation of incident and reflected waves
GAUGES = (("eta", 1.1), ("g105", 1.05), ("g120", 1.2), ("g135", 1.35))


def _stokes_error(model, p):
    """Per gauge, |z2 - z2_ref| / |B z1^2|: the measured second harmonic against what the inflow carries,
    Stokes' bound harmonic locked to the measured first (B = a2 / a^2 of the Biesel amplitude) plus the
    uncorrected piston's free one (Madsen 1971: b cos(2 omega t - k2 x) beside a cos(omega t - k x), its
    phase locked to the measured first harmonic's), over the last gauge's window."""
    a1 = float(theory.biesel_piston(T_SMALL, H_SMALL)) * 0.01
    B = float(theory.stokes_second_order_ratio(2 * a1, T_SMALL, H_SMALL)) / a1
    b = float(theory.spurious_second_harmonic(2 * a1, T_SMALL, H_SMALL))
    k = float(theory.wavenumber(T_SMALL, H_SMALL))
    k2 = float(theory.second_harmonic_wavenumber(T_SMALL, H_SMALL))
    t, v = model.samples()
    t0 = p.steady_window(GAUGES[-1][0]).t_start
    out = []
    for j, (_, x) in enumerate(GAUGES):
        z1, z2 = _harmonics(t, v[:, j], T_SMALL, t0)
        piston_phase = z1 * np.exp(1j * k * x) / abs(z1)
        ref = B * z1 ** 2 + b * np.exp(-1j * k2 * x) * piston_phase ** 2
        out.append(abs(z2 - ref) / abs(B * z1 ** 2))
    return np.array(out)


@pytest.fixture(scope="module")
def regular():
    return _run(small_scene(probes=GAUGES, cycles=7))


def test_window_reproduces_the_linear_regular_wave(regular):
    """Past the generation zone, over each gauge's steady window: first-harmonic amplitude within 5 % of
    the linear tier's on average over the gauges and within 7 % at each, phase within 5 % of a period, mean
    level within 0.1 H (measured at H/dp = 1.75: amplitude 0.96-1.04 per gauge, 1.00 on average, phase
    <= 0.013 T, mean level <= 0.03 H)."""
    from wavegym.analysis import steady_amplitude

    p, model, ref, _, _ = regular
    assert model.tier == "coupled" and set(model.probe_models.values()) == {"sph"}
    assert model.started and 0.2 < model.sph_start < 1.0  # the wave reaches x_in = 0.3 m after ~0.3 s
    t, v = model.samples()
    tl, vl = ref.samples()
    assert np.allclose(t, tl)
    ratios = []
    for j, (name, _) in enumerate(GAUGES):
        w = p.steady_window(name)
        za, zb = _harmonic(t, v[:, j], T_SMALL, w.t_start), _harmonic(tl, vl[:, j], T_SMALL, w.t_start)
        ratios.append(abs(za) / abs(zb))
        # one gauge moves by ~1.5 % between pair loops that differ only in summation order (H/dp = 1.75)
        assert abs(za) == pytest.approx(abs(zb), rel=0.07), name
        assert abs(np.angle(za / zb)) / (2 * math.pi) < 0.05, name
        b = steady_amplitude(tl, vl[:, j], w.t_start, w.t_end)
        a = steady_amplitude(t, v[:, j], w.t_start, w.t_end)
        assert abs(a.mean_level) < 0.1 * 2 * b.amplitude, name
    # docs/coupled.md: each within 7 %, the mean within 5 % (measured 1.044, 1.004, 0.988, 0.956: mean 0.998)
    assert np.mean(ratios) == pytest.approx(1.0, abs=0.05), ratios
    # before SPH starts the window is still water (its settled state)
    before = t < model.sph_start
    assert np.all(np.abs(v[before, 0]) < 2e-3)


def test_window_reflects_little_and_keeps_its_water(regular):
    """Mansard-Funke on the four gauges: what comes back from the damping zone and the window's ends,
    after the generation zone absorbed it, is under 7 % of the incident wave (measured 5.0 % at
    H/dp = 1.75); the window's water volume sum(m/rho) moves by under 0.1 % (measured 6e-5) and no
    particle leaks."""
    from wavegym.analysis import reflection_analysis

    p, model, ref, (v0, v1), n_fluid = regular
    t, v = model.samples()
    w = p.steady_window(GAUGES[-1][0])
    r = reflection_analysis(t, [v[:, j] for j in range(len(GAUGES))], [x for _, x in GAUGES], H_SMALL,
                            period=T_SMALL, t_start=w.t_start, t_end=w.t_end)
    assert r.n_gauges == 4 and r.kr < 0.07, r
    assert r.incident == pytest.approx(float(theory.biesel_piston(T_SMALL, H_SMALL)) * 0.01, rel=0.05)
    assert abs(v1 / v0 - 1.0) < 1e-3
    assert model.sph.leaked == 0 and n_fluid > 1500


def test_second_order_inflow_gives_the_stokes_second_harmonic(regular):
    """With the bound terms and the piston's free harmonic in the inflow (the planner's choice here:
    a2/a = 13.6 %), the gauges' second harmonic is within 30 % (complex, of the bound harmonic) of what
    the inflow carries: Stokes' bound harmonic of the measured first one plus the uncorrected piston's
    free one (measured rms 0.17 at the zone's 32 omega; against the bound harmonic alone 0.34)."""
    p, model, _, _, _ = regular
    assert p.window.second_order
    err = _stokes_error(model, p)
    assert np.sqrt(np.mean(err ** 2)) < 0.3, err


@pytest.mark.slow
def test_first_order_inflow_is_farther_from_stokes(regular):
    """The same window with a first-order inflow: the window makes a free second harmonic of its own and
    the gauges' second harmonic is farther from Stokes theory than with the second-order inflow."""
    p1, m1, _, _, _ = regular
    p0, m0, _, _, _ = _run(small_scene(probes=GAUGES, cycles=7), second_order=False)
    assert not p0.window.second_order
    e1, e0 = (float(np.sqrt(np.mean(_stokes_error(m, p) ** 2))) for m, p in ((m1, p1), (m0, p0)))
    assert e1 < 0.7 * e0, (e1, e0)


@pytest.mark.slow
def test_window_reproduces_an_irregular_record(tmp_path):
    """A piston record of four incommensurate components: past the zone, the window's elevation
    correlates with the linear tier's at >= 0.95 once the waves are there."""
    from wavegym.records import write_record

    t = np.arange(0, 6.0, 0.005)
    ramp = np.minimum(t / 0.8, 1.0)
    x = ramp * sum(a * np.sin(2 * math.pi * t / T + ph)
                   for a, T, ph in ((0.004, 0.8, 0.0), (0.003, 1.05, 1.3), (0.002, 0.67, 2.1), (0.0015, 1.4, 0.4)))
    write_record(tmp_path / "irregular.txt", (t, x))
    scene = small_scene(waves=f'type = "record"\nfile = "{tmp_path / "irregular.txt"}"')
    p, model, ref, _, _ = _run(scene, duration=5.0)
    tm, v = model.samples()
    tl, vl = ref.samples()
    on = tm >= 1.1 / math.sqrt(9.81 * H_SMALL) + 1.5  # past the first arrivals and the zone's start
    r = np.corrcoef(v[on, 0], vl[on, 0])[0, 1]
    assert r >= 0.95, r
    assert np.std(v[on, 0]) == pytest.approx(np.std(vl[on, 0]), rel=0.15)


def test_obstacle_window_runs_through_the_environment():
    """A box inside the window: the env drives the real piston, the gauge past the box reads SPH,
    a gauge before the window the linear tier; info says which, and the window starts on time."""
    import gymnasium as gym

    import wavegym  # noqa: F401

    box = "[obstacle]\nx0 = 1.3\nlength = 0.2\nheight = 0.04"
    scene = small_scene(probes=(("eta_far", 0.15), ("eta", 1.6)), obstacle=box)
    env = gym.make("WaveTank-v0", scene=scene, model="coupled", control_interval=0.1, episode_seconds=1.5)
    base = env.unwrapped
    assert base.tier == "coupled"
    obs, info = env.reset(seed=0)
    assert info["probe_models"] == {"eta_far": "linear", "eta": "sph"}
    assert info["particles"] > 1000
    for k in range(15):
        a = np.float32([0.2 * math.sin(2 * math.pi * 0.1 * (k + 1) / T_SMALL)])
        obs, r, term, trunc, info = env.step(a)
        assert np.all(np.isfinite(obs)) and not term
    assert trunc and "diverged" not in info
    model = base.model
    assert model.started and model.sph_start < 1.0 and model.steps > 100
    t, v = model.samples()
    assert np.all(np.isfinite(v)) and abs(info["piston_position"]) > 0
    # the gauge before the window is the linear tier's, sample for sample
    ref = build_model(plan(scene, model="linear", duration=1.5), scene)
    ref.set_motion(base.motion)
    ref.advance(1.5)
    assert np.allclose(v[:, 0], ref.samples()[1][:, 0])
    # an advance may end between the inflow's samples (wavegym run's chunks do): the window's piston is
    # interpolated there from the sample after it
    steps = model.steps
    model.advance(model.time + 0.0137)
    assert model.steps > steps and model.time == pytest.approx(1.5137)
    env.close()


# --- the planner ---------------------------------------------------------------------------
def test_planner_places_the_window_one_wavelength_past_its_zone():
    scene = load_scene("kobe_T1.15_A50.5_h0.40")
    p = plan(scene, model="coupled", dp=0.02)
    L, cg = float(theory.wavelength(1.15, 0.4)), float(theory.group_velocity(1.15, 0.4))
    w = p.window
    assert w.relaxation_length == pytest.approx(L) and w.damping_length == pytest.approx(L)
    assert w.x_in == pytest.approx(24.6 - 2 * L) and w.zone_end == pytest.approx(24.6 - L)
    assert w.x_out == pytest.approx(24.6 + 0.5 * L + L)
    assert w.sph_probes == ("eta", "p_bottom") and w.linear_probes == ()
    assert w.second_order  # a2/a = 18 % at A = 50.5 mm
    assert not plan(load_scene("kobe_T1.15_A16.5_h1.10"), model="coupled", dp=0.02).window.second_order
    # SPH starts between the fastest linear wave's arrival and the group's
    assert w.x_in / math.sqrt(9.81 * 0.4) < w.planned_start < w.x_in / cg + scene.ramp_time
    cfg = p.sph_config
    assert cfg.length == pytest.approx(w.length) and cfg.relaxation_length == pytest.approx(L)
    assert [q.x for q in cfg.probes] == pytest.approx([24.6 - w.x_in] * 2)
    dt = cfg.cfl * cfg.h / cfg.c0
    assert p.est_steps == math.ceil((p.duration - w.planned_start + cfg.settle_run_time) / dt)
    full = p.full_sph
    assert full["domain_length"] == pytest.approx(24.6 + 1.5 * L) and full["dp"] == 0.02
    assert p.particles < 0.3 * full["particles"] and p.est_seconds < 0.25 * full["est_seconds"]
    text = p.describe()
    for needle in ("coupled tier", "window: [", "full SPH tank at the same dp", "SPH starts at t =",
                   "inflow: second order", "generation zone"):
        assert needle in text
    assert p.to_dict()["window"]["x_in"] == pytest.approx(w.x_in)
    assert p.probe_models == {"eta": "sph", "p_bottom": "sph"}


def test_auto_takes_the_coupled_tier_where_the_window_pays():
    obstacle = plan(load_scene("kobe_obstacle_T1.15_A50.5_h0.60"), model="auto")
    assert obstacle.tier == "coupled" and "tier coupled (auto): an obstacle" in obstacle.reasons[1]
    steep = plan(load_scene("kobe_T1.15_A50.5_h0.40"), model="auto")
    assert steep.tier == "coupled"
    # the shallow T = 1.95 s case: the far field is cnoidal, not Stokes-like
    shallow = plan(load_scene("kobe_T1.95_A50.5_h0.40"), model="auto")
    assert shallow.tier == "sph" and "Ursell" in shallow.reasons[1]
    # the box 2.5 wavelengths from the piston: a window would be most of the tank
    near = plan(load_scene(str(ROOT / "docs/validation/obstacle/near_box.toml")), model="auto")
    assert near.tier == "sph" and "not the coupled tier: its window would cost" in near.reasons[1]
    assert plan(load_scene("kobe_T1.95_A16.5_h1.10"), model="auto").tier == "linear"


def test_a_probe_under_the_zone_moves_the_window_upstream():
    scene = small_scene(probes=(("eta_mid", 2.0), ("eta", 3.0)))
    w = plan(scene, model="coupled").window
    # 3.0 - 2 L = 1.58 would put the zone over 2.0 m: the window starts a zone and 0.25 L before it
    assert w.x_in == pytest.approx(2.0 - L_SMALL - 0.25 * L_SMALL)
    assert w.sph_probes == ("eta_mid", "eta")


@pytest.mark.parametrize("window, match", [
    ((-0.5, 2.0), r"window \[-0.5, 2\] m lies outside the 4 m tank"),
    ((1.0, 5.0), r"window \[1, 5\] m lies outside the 4 m tank"),
    ((0.3, 1.5), r"relaxation zone \(0.709 m\) and the damping zone \(0.709 m\) are longer than the window"),
    ((0.6, 2.5), r"probe 'eta' at x = 1.1 m lies inside the window's relaxation zone \[0.6, 1.309\] m"),
])
def test_bad_window_placements_are_refused(window, match):
    with pytest.raises(SceneError, match=match) as info:
        plan(small_scene(), model="coupled", window=window)
    assert "\n" not in str(info.value)


def test_more_refusals():
    box = "[obstacle]\nx0 = 0.8\nlength = 0.2\nheight = 0.04"
    with pytest.raises(SceneError, match=r"obstacle \[0.8, 1\] m is not wholly inside the window"):
        plan(small_scene(probes=(("eta", 1.2),), obstacle=box), model="coupled", window=WINDOW)
    with pytest.raises(SceneError, match="a window is for the coupled tier"):
        plan(small_scene(), model="sph", window=WINDOW)
    with pytest.raises(SceneError, match="no window fits"):  # the gauge too near the piston for a zone
        plan(small_scene(probes=(("eta", 0.5),)), model="coupled")
    with pytest.raises(SceneError, match="still water"):
        plan(load_scene("still_water"), model="coupled")


# --- the inflow ------------------------------------------------------------------------------
def test_inflow_piston_is_the_depth_averaged_displacement():
    """Steady regular wave: X_in = eta / (i k h), i.e. |X_in| = a / (kh), a quarter period behind eta;
    a long wave moves the inflow piston as the real one, delayed by x / sqrt(g h)."""
    from wavegym.models.coupled import InflowPiston
    from wavegym.models.linear import linear_response
    from wavegym.motion import RegularMotion

    for T, h, x in ((1.15, 0.4, 6.0), (6.0, 0.1, 3.0)):
        A, dt = 0.02, 0.01
        inflow = InflowPiston(h, x, dt, 0.4)
        m = RegularMotion(T, A, ramp_time=2 * T)
        t = np.arange(0, x / theory.group_velocity(T, h) + 16 * T, dt)
        X, U = [], []
        for k in range(t.size):
            inflow.push(m.position(t[k:k + 1]))
            X.append(inflow.at(t[k] - 0.4 * dt))
        X = np.array(X)
        t0 = t[-1] - 8 * T
        tq = t - 0.4 * dt
        zx = _harmonic(tq, X[:, 0], T, t0)
        zu = _harmonic(tq, X[:, 1], T, t0)
        eta = linear_response(t, m.position(t), x, h)
        ze = _harmonic(t, eta, T, t0)
        kh = float(theory.wavenumber(T, h)) * h
        assert zx == pytest.approx(ze / (1j * kh), rel=2e-3)
        assert zu == pytest.approx(2j * math.pi / T * zx, rel=2e-3)
        if kh < 0.2:
            delay = x / math.sqrt(9.81 * h)
            assert abs(zx) == pytest.approx(A, rel=0.01)
            assert np.angle(zx / _harmonic(t, m.position(t - delay), T, t0)) == pytest.approx(0.0, abs=0.05)


def test_return_current_without_the_bound_terms():
    """bound_terms=False: the elevation is first order (that of the source without a carrier), the
    velocity that minus the uniform current a^2 omega / (2 kh h) cancelling Wheeler's mean flux."""
    from wavegym.models.kinematics import LinearKinematics, window_stations
    from wavegym.motion import RegularMotion

    T, h, A = 1.15, 0.4, 0.03
    L = float(theory.wavelength(T, h))
    st = window_stations(3.0, 3.0 + 0.3 * L, L / 16)
    first = LinearKinematics(h, st, 8, 0.02, history=8)
    carrier = LinearKinematics(h, st, 8, 0.02, history=8, second_order_period=T, bound_terms=False,
                               return_current=True)
    m = RegularMotion(T, A, ramp_time=2 * T)
    t_end = round((3.0 / theory.group_velocity(T, h) + 14 * T) / 0.02) * 0.02
    first.follow(m, t_end)
    carrier.follow(m, t_end)
    xq, zq = np.array([3.05, 3.2]), np.array([0.1, 0.35])
    a, b = first.at(xq, zq, t_end - 0.3 * 0.02), carrier.at(xq, zq, t_end - 0.3 * 0.02)
    assert np.array_equal(a.eta, b.eta)
    amp = theory.biesel_piston(T, h) * A
    kh = float(theory.wavenumber(T, h)) * h
    assert a.u - b.u == pytest.approx(np.full(2, amp ** 2 * 2 * math.pi / T / (2 * kh * h)), rel=0.01)
    assert np.array_equal(a.w, b.w)


def test_relaxation_stage_follows_the_particle_ids():
    """One call of the stage on a tank sorted by cell: each fluid particle of the zone moves toward its
    own id's target by c = 1 - exp(-dt rate beta(s)); particles past the zone and walls are untouched."""
    from wavegym.sph.config import SPHConfig
    from wavegym.sph.state import FLUID
    from wavegym.sph.tank import SPHTank

    cfg = SPHConfig(length=0.6, depth=0.1, dp=0.01, settle_time=0.0, relaxation_length=0.2, relaxation_rate=40.0)
    tank = SPHTank(cfg, cache_dir=False)
    rng = np.random.default_rng(5)
    s = tank._snapshot()
    s["x"] = s["x"] + np.where(s["kind"] == FLUID, 0.003 * rng.uniform(-1, 1, s["x"].size), 0.0)
    s["u"], s["w"] = rng.standard_normal(s["x"].size), rng.standard_normal(s["x"].size)
    tank._restore(s)  # sorted by cell: the arrays' order is not the ids'
    before = tank._snapshot()
    assert not np.array_equal(before["pid"], np.arange(before["pid"].size))
    ids, x, z = tank.solver.zone_particles(0.2)
    target_u, target_w = 0.3 + x, -0.2 + z  # a field of the position, written by id
    tank.solver.set_targets(ids, target_u, target_w)
    dt = 1e-3
    tank.solver.relax(0.2, 40.0, dt)
    after = tank._snapshot()
    sv = np.clip((0.2 - before["x"]) / 0.2, 0.0, 1.0)
    c = 1.0 - np.exp(-dt * 40.0 * (np.exp(sv ** 3.5) - 1.0) / (math.e - 1.0))
    zone = (before["kind"] == FLUID) & (before["x"] < 0.2)
    by_id = np.zeros((2, before["x"].size))
    by_id[0, ids], by_id[1, ids] = target_u, target_w
    tu, tw = by_id[0, before["pid"]], by_id[1, before["pid"]]
    assert np.allclose(after["u"][zone], before["u"][zone] + c[zone] * (tu[zone] - before["u"][zone]), atol=1e-14)
    assert np.allclose(after["w"][zone], before["w"][zone] + c[zone] * (tw[zone] - before["w"][zone]), atol=1e-14)
    assert np.array_equal(after["u"][~zone], before["u"][~zone])
    assert c[zone].max() > 0.03 and c[zone].min() < 1e-4  # full weight at the piston, none at the edge


def test_zone_at_full_weight_tracks_the_linear_wave():
    """The planner's relaxation rate r near the piston: a particle velocity relaxed toward u_t = cos(omega t)
    (targets refreshed every step, no other force) follows it with gain r beta / sqrt((r beta)^2 + omega^2)
    and lag atan(omega / (r beta)) / (2 pi) T.  At 0.1 of the zone from the piston (beta = 0.58) the planner's
    r = 32 omega keeps the gain within 0.5 % and the lag under 0.01 T (0.9986, 0.009 T); r = 4 omega gives
    0.918 and 0.065 T, and left the Kobe windows' first harmonic 3-4 % low at the zone's end
    (docs/notes/coupled-inflow.md)."""
    from wavegym.sph.config import SPHConfig
    from wavegym.sph.state import FLUID
    from wavegym.sph.tank import SPHTank

    win = plan(small_scene(), model="coupled", window=WINDOW).window
    omega = 2 * math.pi / win.period
    rate = win.relaxation_rate
    cfg = SPHConfig(length=0.6, depth=0.1, dp=0.01, settle_time=0.0, relaxation_length=0.2, relaxation_rate=rate)
    tank = SPHTank(cfg, cache_dir=False)
    ids, x, z = tank.solver.zone_particles(0.2)
    s0 = tank._snapshot()
    s0["u"][:], s0["w"][:] = 0.0, 0.0
    tank._restore(s0)
    dt = win.period / 1000
    n = 3000
    u_pid = np.zeros((n, s0["x"].size))
    for k in range(n):
        t = (k + 1) * dt
        tank.solver.set_targets(ids, np.full(ids.size, math.cos(omega * t)), np.zeros(ids.size))
        tank.solver.relax(0.2, rate, dt)
        snap = tank._snapshot()
        u_pid[k, snap["pid"]] = snap["u"]
    snap = tank._snapshot()
    x_pid = np.zeros(snap["x"].size)
    x_pid[snap["pid"]] = snap["x"]
    kind = np.zeros(snap["x"].size, dtype=snap["kind"].dtype)
    kind[snap["pid"]] = snap["kind"]
    near = np.flatnonzero((kind == FLUID) & (np.abs(x_pid - 0.02) < 0.006))
    assert near.size > 3
    t = (np.arange(n) + 1) * dt
    last = t > t[-1] - win.period + 1e-12
    ph = np.exp(-1j * omega * t[last])
    for j in near[:4]:
        z1 = 2 * np.mean(u_pid[last, j] * ph)
        beta = (math.exp(((0.2 - x_pid[j]) / 0.2) ** 3.5) - 1) / (math.e - 1)
        assert abs(z1) == pytest.approx(rate * beta / math.hypot(rate * beta, omega), rel=2e-3)
        assert abs(z1) > 0.995 and abs(np.angle(z1)) / (2 * math.pi) < 0.01, (abs(z1), np.angle(z1))


def test_relaxation_stage_of_the_cuda_twin_is_the_cpus():
    """The stage in Numba's CUDA simulator against the CPU on the same state (a subprocess: the
    simulator must be switched on before numba.cuda is imported)."""
    code = r"""
import numpy as np, sys
from wavegym.sph.config import SPHConfig
from wavegym.sph.tank import SPHTank
cfg = SPHConfig(length=0.12, depth=0.1, dp=0.01, boundary_layers=2, wall_height=0.1, piston_travel=0.02,
                settle_time=0.0, relaxation_length=0.05, relaxation_rate=60.0)
out = []
for backend in ("cpu", "cuda"):
    tank = SPHTank(cfg, backend=backend, cache_dir=False)
    s = tank._snapshot()
    rng = np.random.default_rng(2)
    s["u"], s["w"] = rng.standard_normal(s["x"].size), rng.standard_normal(s["x"].size)
    tank._restore(s)
    ids, x, z = tank.solver.zone_particles(0.05)
    tank.solver.set_targets(ids, np.sin(40 * x), np.cos(30 * z))
    tank.solver.relax(0.05, 60.0, 2e-3)
    p = tank.particles()
    out.append(np.stack([p["u"], p["w"]]))
print(len(ids), float(np.max(np.abs(out[0] - out[1]))), float(np.max(np.abs(out[0] - np.stack([s["u"], s["w"]])[:, np.argsort(s["pid"])]))))
"""
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    compile_solver.wait()
    r = subprocess.run([sys.executable, "-c", code], env=env, cwd=str(ROOT), capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    n, diff, moved = (float(v) for v in r.stdout.split())
    assert n > 10 and diff < 1e-12 and moved > 0.01


@pytest.mark.slow
def test_a_kobe_window_reflects_under_five_per_cent_by_every_pair(tmp_path):
    """docs/coupled.md: on the Kobe T = 1.95 s, A = 50.5 mm, h = 0.4 m case at dp 27 mm the window's ends
    reflect under 5 % by every Goda & Suzuki pair and by Mansard & Funke over the five gauges (the
    committed record reads 1.8-3.3 %), and the incident wave is within 7 % of the linear tier's.
    About 10 CPU-minutes."""
    import json

    from wavegym.cli import main

    assert main(["validate", "window", "--case", "kobe_T1.95_A50.5_h0.40", "--dp", "0.027",
                 "--out", str(tmp_path)]) == 0
    (record,) = tmp_path.glob("kobe_T1.95_A50.5_h0.40_dp27mm.json")
    r = json.loads(record.read_text())["result"]
    assert len(r["reflection"]) == 3
    for sep in r["reflection"]:
        assert sep["kr"] < 0.05, sep["method"]
        assert sep["kr_linear"] < 1e-3  # the linear tier has no far end: what is left is the method's own
        assert sep["incident_ratio"] == pytest.approx(1.0, abs=0.07)
