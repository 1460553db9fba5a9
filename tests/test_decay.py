"""The decay benchmark's analysis on synthetic records whose decay, speed, level and pressure are known."""
import math

import numpy as np
import pytest

from wavegym import theory
from wavegym.validation import decay as D


def _record(case, lay, probes, gamma, r0, speed_factor, mean, p_factor, p_lag=0.0, dt=None):
    """eta = a(x) cos(omega t - k x) + mean, a(x) = r0 (H/2) exp(-gamma x / L); pressures p_factor times linear
    theory on the local amplitude, lagging the elevation by p_lag (rad)."""
    T, h, L = case.period, case.depth, case.wavelength
    k = 2 * math.pi / L / speed_factor
    om = 2 * math.pi / T
    t = np.arange(0.0, lay.duration, dt or T / 50)
    cols = []
    for p in probes:
        a = 0.5 * case.height * r0 * math.exp(-gamma * p.x / L)
        if p.kind == "elevation":
            cols.append(a * np.cos(om * t - k * p.x) + mean)
        else:
            kz = float(theory.dynamic_pressure_factor_kz(2 * math.pi / L, h, p.z))
            cols.append(1000 * theory.G * (h - p.z) + p_factor * 1000 * theory.G * a * kz * np.cos(om * t - k * p.x - p_lag))
    return t, np.array(cols).T


@pytest.mark.parametrize("gamma, r0, speed_factor", [(0.05, 0.93, 1.0), (0.01, 0.98, 1.03), (0.2, 0.8, 0.97)])
def test_analysis_recovers_decay_intercept_and_phase_speed(gamma, r0, speed_factor):
    case = D.CASES["kobe"]
    lay = D.layout(case, 8, 6)
    probes = D.probes_for(lay, case.depth, 0.02)
    t, v = _record(case, lay, probes, gamma, r0, speed_factor, mean=0.002, p_factor=1.0)
    r = D.analyse(t, v, probes, case, lay, None)
    assert r["decay_per_wavelength_pct"] == pytest.approx(100 * (1 - math.exp(-gamma)), abs=0.02)
    assert r["near_piston_loss_pct"] == pytest.approx(100 * (1 - r0), abs=0.05)
    # gauges one wavelength apart: the unwrapping must not slip a whole period
    assert r["phase_speed"]["error_pct"] == pytest.approx(100 * (speed_factor - 1), abs=0.05)
    assert r["max_abs_mean_level_over_H"] == pytest.approx(0.002 / case.height, rel=0.02)
    assert len([g for g in r["gauges"] if "ratio" in g]) == 8


def test_pressure_profile_against_the_local_amplitude():
    case = D.CASES["kobe"]
    lay = D.layout(case, 4, 6)
    probes = D.probes_for(lay, case.depth, 0.02)
    t, v = _record(case, lay, probes, 0.05, 0.9, 1.0, mean=0.0, p_factor=0.8, p_lag=math.radians(10))
    r = D.analyse(t, v, probes, case, lay, None)
    levels = {lv["name"]: lv for lv in r["pressure"]["levels"]}
    for name in ("p00", "p25", "p50", "p75", "pbed1p0dp"):
        assert levels[name]["ratio"] == pytest.approx(0.8, abs=2e-3), name
        assert levels[name]["phase_lag_deg"] == pytest.approx(10.0, abs=0.2), name
        assert levels[name]["mean_error_pct"] == pytest.approx(0.0, abs=1e-6)
        assert levels[name]["second_over_first"] < 1e-3


def test_first_harmonic_ignores_a_linear_drift():
    T = 1.15
    t = np.arange(0, 30, 0.02)
    y = 0.03 * np.cos(2 * math.pi / T * t + 0.4) + 0.001 * t + 0.2
    a, ph, mean = D.first_harmonic(t, y, T, 10.0, 20.0)
    assert a == pytest.approx(0.03, rel=1e-3)
    assert ph == pytest.approx(0.4, abs=1e-3)
    assert mean == pytest.approx(0.2 + 0.001 * 0.5 * (10.0 + 10.0 + 8 * T), abs=2e-3)


def test_layout_puts_gauges_every_wavelength_before_the_damping_zone():
    case = D.CASES["kobe"]
    lay = D.layout(case, 8, 6)
    L = case.wavelength
    assert np.allclose(np.diff(lay.gauges_x), L)
    assert lay.gauges_x[-1] + 0.5 * L == pytest.approx(lay.length - lay.damping_length)
    # every window ends before the run does
    assert all(t1 <= lay.duration for _, t1 in lay.windows)


def test_bad_numerics_fail_before_any_particle():
    case = D.CASES["kobe_a50"]
    with pytest.raises(ValueError, match="'wall_model'"):
        D.sph_config(case, 0.04, D.layout(case, 4, 6), {"wall_model": "ghost"})
    with pytest.raises(ValueError,
                       match=r"^SPHConfig\.diffusion: must be one of 'molteni', 'fourtakas', 'none', got 'ghost'$"):
        D.sph_config(case, 0.04, D.layout(case, 4, 6), {"diffusion": "ghost"})
    with pytest.raises(ValueError, match="alpha"):
        D.sph_config(case, 0.04, D.layout(case, 4, 6), {"alpha": -1.0})
    with pytest.raises(ValueError, match="--case"):
        D.get_case("nope")


def test_cli_refuses_bad_input_before_any_run(tmp_path, capsys):
    from wavegym.cli import main

    out = tmp_path / "decay"
    assert main(["validate", "decay", "--numerics", "wall_model=ghost", "--out", str(out)]) == 2
    assert "'wall_model'" in capsys.readouterr().err
    assert main(["validate", "decay", "--numerics", "diffusion=ghost", "--out", str(out)]) == 2
    assert "SPHConfig.diffusion" in capsys.readouterr().err
    assert main(["validate", "decay", "--case", "nope", "--out", str(out)]) == 2
    assert main(["validate", "decay", "--numerics", "alpha=-1", "--out", str(out)]) == 2
    assert "alpha" in capsys.readouterr().err
    assert main(["validate", "decay", "--wavelengths", "1", "--out", str(out)]) == 2
    assert not out.exists()


def test_report_tabulates_every_result_in_the_folder(tmp_path):
    case = D.CASES["kobe"]
    lay = D.layout(case, 4, 6)
    probes = D.probes_for(lay, case.depth, 0.02)
    t, v = _record(case, lay, probes, 0.05, 0.95, 1.0, mean=0.0, p_factor=1.0)
    r = D.analyse(t, v, probes, case, lay, None)
    r.update(case="kobe", dp=0.02, H_over_dp=case.height / 0.02, numerics_tag="alpha0.0001", particles=1234,
             cpu_seconds=10.0, cpu_seconds_per_wavelength=2.5, max_density_variation=0.003)
    import json

    (tmp_path / "a.json").write_text(json.dumps({"format": D.FORMAT, "key": "k", "params": {}, "result": r}))
    (tmp_path / "broken.json").write_text("{")
    text = D.write_report(tmp_path).read_text()
    row = [ln for ln in text.splitlines() if ln.startswith("| kobe")]
    assert len(row) == 1
    cells = [c.strip() for c in row[0].strip("|").split("|")]
    assert cells[1] == "20" and cells[3] == "alpha0.0001"
    assert float(cells[5]) == pytest.approx(100 * (1 - math.exp(-0.05)), abs=0.02)
    assert cells[6] == "-"  # no viscosity prediction in this record
    assert float(cells[7]) == pytest.approx(5.0, abs=0.05)
    assert float(cells[8]) == pytest.approx(0.0, abs=0.01)  # at linear dispersion's speed
    nl = D.stokes_phase_speed(case.period, case.depth, 2 * np.mean([g["amplitude"] for g in r["gauges"]]))
    assert float(cells[9]) == pytest.approx(100 * (nl["c_linear"] / nl["c"] - 1), abs=0.01)


def test_viscous_prediction_is_4_pi_nu_k_over_cg_for_small_losses():
    case = D.CASES["kobe"]
    lay = D.layout(case, 4, 6)
    cfg = D.sph_config(case, 0.02, lay, {"alpha": 0.0, "laminar_nu": 1e-5})
    k = float(theory.wavenumber(case.period, case.depth))
    cg = float(theory.group_velocity(case.period, case.depth))
    v = D.viscous_prediction(case, cfg)
    assert v["nu_artificial"] == 0.0
    assert v["viscous_decay_per_wavelength_pct"] == pytest.approx(100 * 4 * math.pi * 1e-5 * k / cg, rel=1e-2)
    # the example: alpha 0.01, coefsound 20 at dp 27-40 mm loses 5-14 % per wavelength
    lo = D.viscous_prediction(case, D.sph_config(case, 0.027, lay, {"alpha": 0.01}))
    hi = D.viscous_prediction(case, D.sph_config(case, 0.04, lay, {"alpha": 0.01}))
    assert 5.0 < lo["viscous_decay_per_wavelength_pct"] < hi["viscous_decay_per_wavelength_pct"] < 14.0


def test_the_training_scene_keeps_the_numerics_its_decay_was_measured_with():
    """The numerics the slow test below measured on the training scene's wave (1.6 % per wavelength): coefsound
    14, alpha 0, laminar nu 1e-6, coefh 1.5 settled at 1.2, the velocity filter at 30/s.  Their viscosity alone
    predicts 0.006 % per wavelength at dp 30 mm; the solver's defaults (alpha 0.01, coefsound 20) 12.6 %."""
    from wavegym.scene import load_scene

    n = load_scene("training").numerics
    numerics = {k: n.value(k) for k in ("coefsound", "alpha", "laminar_nu", "coefh", "settle_coefh",
                                           "velocity_filter")}
    assert numerics == {"coefsound": 14.0, "alpha": 0.0, "laminar_nu": 1e-6, "coefh": 1.5, "settle_coefh": 1.2,
                        "velocity_filter": 30.0}
    case = D.training_case()
    lay = D.layout(case, 3, 3)
    ours = D.viscous_prediction(case, D.sph_config(case, 0.03, lay, numerics))
    defaults = D.viscous_prediction(case, D.sph_config(case, 0.03, lay, {"alpha": 0.01, "coefsound": 20.0}))
    assert ours["viscous_decay_per_wavelength_pct"] == pytest.approx(0.00619, rel=0.01)
    assert defaults["viscous_decay_per_wavelength_pct"] == pytest.approx(12.64, rel=0.01)


@pytest.mark.slow  # one SPH run of 12.7 s over three wavelengths, ~40 CPU-s (docs/notes/test-suite-time.md)
def test_training_numerics_carry_the_wave_further_than_the_solver_defaults():
    """The training scene's numerics (coefsound 14, alpha 0, laminar nu 1e-6, coefh 1.5 settled at 1.2, the
    velocity filter at 30/s) on its wave at coarse dp (30 mm, depth/dp 10, gauges at 1-3 L, one run of
    ~2,800 particles): measured 1.6 % per wavelength and 0.90 of the linear tier's height at 3 L.  Its
    former numerics (coefh 1.2, no filter) measured 7.1 % and 0.75; the solver's defaults (alpha 0.01,
    coefsound 20) 15.1 % and 0.60, their viscosity alone predicting 12.6 %.  Bounds halfway between the
    new and the former: the test fails if the scene loses its smoothing length or its filter."""
    from wavegym.scene import load_scene

    n = load_scene("training").numerics
    numerics = {k: n.value(k) for k in ("coefsound", "alpha", "laminar_nu", "coefh", "settle_coefh",
                                           "velocity_filter")}
    assert numerics["velocity_filter"] > 0 and numerics["coefh"] == 1.5
    r = D.run_case(D.training_case(), 0.03, wavelengths=3, steady_cycles=3, numerics=numerics, log=lambda *a: None,
                   cache_dir=False)
    assert r["viscous_decay_per_wavelength_pct"] < 0.1
    assert r["decay_per_wavelength_pct"] < 4.3, r["decay_per_wavelength_pct"]
    ratios = [g["ratio"] for g in r["gauges"] if "ratio" in g]
    assert len(ratios) == 3 and ratios[-1] > 0.82, ratios
    assert r["max_density_variation"] < 0.01 and r["leaked"] == 0


# --- the nonlinear phase-speed reference ----------------------------------------------------------
@pytest.mark.parametrize("T, h", [(1.15, 0.4), (2.0, 0.5), (0.8, 3.0)])
def test_stokes_celerity_tends_to_linear_dispersion(T, h):
    for flow in D.MEAN_FLOWS:
        r = D.stokes_phase_speed(T, h, 1e-7, flow)
        assert r["c"] == pytest.approx(theory.phase_velocity(T, h), rel=1e-10), flow
        assert r["k"] == pytest.approx(theory.wavenumber(T, h), rel=1e-10), flow


def test_stokes_celerity_deep_water_limit():
    """Deep water (kh 60), no mean current: c = sqrt(g/k) (1 + (ka)^2 / 2 + (ka)^4 / 8), a = H/2."""
    k = 10.0
    for ka in (0.02, 0.05, 0.1):
        c = D.stokes_celerity_k(k, 6.0, 2 * ka / k, "eulerian")
        c0 = math.sqrt(theory.G / k)
        assert c / c0 - 1 == pytest.approx(ka ** 2 / 2, rel=ka ** 2 / 2), ka
        assert c / c0 - 1 == pytest.approx(ka ** 2 / 2 + ka ** 4 / 8, rel=1e-9), ka


@pytest.mark.parametrize("kh", [0.8, 1.0, 1.37, 2.0])
def test_stokes_celerity_third_order_in_finite_depth(kh):
    """No mean current: c = c0 (1 + (ka)^2 (9 - 10 s^2 + 9 s^4) / (16 s^4)), s = tanh kh (Stokes' third
    order); zero mean mass flux: slower by the Stokes drift's return current, transport / h
    (theory.stokes_drift_transport), to the same order."""
    h = 0.4
    k = kh / h
    s = math.tanh(kh)
    c0 = math.sqrt(theory.G / k * s)
    T = 2 * math.pi / (k * c0)
    ka = 0.01
    c_e = D.stokes_celerity_k(k, h, 2 * ka / k, "eulerian")
    c_m = D.stokes_celerity_k(k, h, 2 * ka / k, "mass")
    assert c_e / c0 - 1 == pytest.approx(ka ** 2 * (9 - 10 * s ** 2 + 9 * s ** 4) / (16 * s ** 4), rel=1e-3)
    assert c_e - c_m == pytest.approx(theory.stokes_drift_transport(ka / k, T, h) / h, rel=1e-3)


def test_stokes_celerity_matches_the_stream_function_solution():
    """Against Fenton's stream-function wave (raschii, 20 Fourier modes) at the Kobe case's period and
    H = 66 mm: its mean speed in the wave's frame (no mean current) and its flux over the depth (zero mean
    mass flux) at the wavelength the fifth-order theory gives."""
    raschii = pytest.importorskip("raschii")
    T, h, H = 1.15, 0.4, 0.066
    for flow in D.MEAN_FLOWS:
        r = D.stokes_phase_speed(T, h, H, flow)
        w = raschii.FentonWave(H, h, 2 * math.pi / r["k"], N=20, g=theory.G)
        c_ref = w.data["Q"] / h if flow == "mass" else w.c
        assert r["c"] == pytest.approx(c_ref, rel=2e-5), flow


def test_phase_speed_against_the_nonlinear_wave():
    """A synthetic wave of H = 66 mm that travels at the closed flume's Stokes celerity: 0 % against it and
    +0.55 % against linear dispersion (the stream-function solution's 1.5910 against 1.5822 m/s)."""
    case = D.CASES["kobe"]
    lay = D.layout(case, 4, 6)
    probes = D.probes_for(lay, case.depth, 0.02)
    H = 0.066
    nl = D.stokes_phase_speed(case.period, case.depth, H)
    t, v = _record(case, lay, probes, 0.0, H / case.height, nl["c"] / nl["c_linear"], mean=0.0, p_factor=1.0)
    ps = D.analyse(t, v, probes, case, lay, None)["phase_speed"]
    assert ps["nonlinear_height"] == pytest.approx(H, rel=1e-3)
    assert ps["error_nonlinear_pct"] == pytest.approx(0.0, abs=0.01)
    assert ps["error_pct"] == pytest.approx(0.55, abs=0.01)
    assert ps["c_nonlinear_eulerian"] > ps["c_nonlinear"] > ps["c_linear"]
