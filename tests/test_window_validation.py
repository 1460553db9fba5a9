"""``wavegym validate window``: the coupled window's gauges, windows and analysis, without a run.

The analysis is checked on synthetic records of a known height error, phase shift, set-up and
reflection; the layout on the Kobe case as the planner places its window.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from wavegym import theory
from wavegym.models.window import CoupledWindow
from wavegym.validation import window as W

T, H_DEPTH, A = 1.15, 0.4, 0.06


def _records(ratio, lag_T, set_up, kr, phase_r=0.7):
    """Linear: an incident wave of amplitude A at the gauges; "SPH": ratio A, lagging lag_T periods, with
    a mean set-up and a reflected wave kr ratio A travelling back."""
    k, om = float(theory.wavenumber(T, H_DEPTH)), 2 * math.pi / T
    L = 2 * math.pi / k
    xs = [20.0 + f * L for f in W.GAUGES_L]
    names = [W.gauge_name(f) for f in W.GAUGES_L]
    t = np.arange(0.0, 60.0, 0.02)
    lin = np.stack([A * np.cos(om * t - k * (x - 20.0)) for x in xs], axis=1)
    sph = np.stack([ratio * A * np.cos(om * (t - lag_T * T) - k * (x - 20.0))
                    + kr * ratio * A * np.cos(om * t + k * (x - 20.0) + phase_r) + set_up for x in xs], axis=1)
    steady = {n: (10.0, 40.0) for n in names}
    pairs = [tuple(W.gauge_name(f) for f in p) for p in W.PAIRS_L]
    return t, sph, lin, names, xs, steady, pairs


def test_analysis_recovers_height_phase_and_mean_level():
    t, sph, lin, names, xs, steady, pairs = _records(0.96, 0.02, 0.01 * 2 * A, 0.0)
    r = W.analyse(t, sph, t, lin, names, xs, T, H_DEPTH, steady, (40.0, 60.0), "w100", pairs)
    assert [g["name"] for g in r["gauges"]] == names
    for g in r["gauges"]:
        assert g["height_error_pct"] == pytest.approx(-4.0, abs=0.1)
        assert g["phase_error_T"] == pytest.approx(0.02, abs=0.002)  # positive: the window's wave lags
        assert g["mean_level_over_H"] == pytest.approx(0.01, abs=0.001)
        assert g["first_harmonic_ratio"] == pytest.approx(0.96, rel=1e-6) and g["second_harmonic"] < 1e-9
    assert r["checks"] == {"height": False, "phase": True, "mean_level": True, "reflection": True}
    assert r["max_kr"] < 1e-3


@pytest.mark.parametrize("kr", [0.02, 0.08])
def test_analysis_separates_the_reflected_wave(kr):
    t, sph, lin, names, xs, steady, pairs = _records(0.98, 0.0, 0.0, kr)
    r = W.analyse(t, sph, t, lin, names, xs, T, H_DEPTH, steady, (40.0, 60.0), "w100", pairs)
    assert len(r["reflection"]) == 3
    for s in r["reflection"]:
        assert s["kr"] == pytest.approx(kr, abs=1e-3)
        assert s["kr_linear"] < 1e-4
        assert s["incident_ratio"] == pytest.approx(0.98, rel=1e-3)
        assert s["t_start"] >= 40.0 - 1e-9
    assert [s["method"][:4] for s in r["reflection"]] == ["Goda", "Goda", "Mans"]
    assert r["checks"]["reflection"] is (kr < 0.05)


def test_gauges_sit_past_the_zone_and_the_run_covers_the_reflection():
    scene, p, base, gauges, (r0, r1) = W.setup("kobe_T1.15_A50.5_h0.40", 0.027)
    L = float(theory.wavelength(T, H_DEPTH))
    w = p.window
    assert (w.x_in, w.x_out) == (base.window.x_in, base.window.x_out)  # the extra gauges do not move it
    assert [g.x for g in gauges] == pytest.approx([w.zone_end + f * L for f in W.GAUGES_L])
    assert dict((g.name, g.x) for g in gauges)["w100"] == pytest.approx(24.6)  # 1 L past the zone: the Kobe gauge
    assert max(g.x for g in gauges) < w.damping_start
    assert set(g.name for g in gauges) <= set(w.sph_probes)
    # the wall's reflection is back at the first gauge (group velocity) before the reflection window opens
    cg = float(theory.group_velocity(T, H_DEPTH))
    assert r0 > scene.ramp_time + (2 * w.x_out - min(g.x for g in gauges)) / cg
    assert r1 == p.duration and r1 - r0 >= W.REFLECTION_PERIODS * T - 1e-9 and p.duration >= base.duration
    for a, b in W.PAIRS_L:
        assert 0.05 < (b - a) % 0.5 < 0.45  # Goda & Suzuki's range, away from L/2


def test_a_window_without_room_for_the_gauges_is_refused():
    w = CoupledWindow(x_in=10.0, x_out=16.0, relaxation_length=1.8, damping_length=1.8, period=T,
                      second_order=False, relaxation_rate=20.0, start_level=1e-4, planned_start=5.0)
    with pytest.raises(ValueError, match=r"gauge w140 at 1.4 L .* lies within 0.05 L of the damping zone") as e:
        W.window_gauges(w, 1.82)
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="needs regular waves"):
        W.setup("still_water", 0.027)


def test_harmonic_amplitudes_recover_a_stokes_like_record():
    from wavegym.analysis import harmonic_amplitudes

    om = 2 * math.pi / T
    t = np.arange(0.0, 8 * T, T / 50)
    y = 0.003 + 0.05 * np.cos(om * t - 0.4) + 0.009 * np.cos(2 * om * t - 0.8) + 0.001 * np.sin(3 * om * t)
    z = harmonic_amplitudes(t, y, om)
    assert z == pytest.approx([0.05 * np.exp(-0.4j), 0.009 * np.exp(-0.8j), -0.001j], abs=1e-12)


def test_a_record_is_analysed_again_without_a_run(tmp_path, monkeypatch):
    """The JSON is read while its key holds; without it, the npz record of the same parameters and solver
    code is analysed again; a record of another key is run again."""
    from wavegym.plan import build_model, plan

    calls = []

    def fake_simulate(case, dp, numerics=None, log=print):  # the linear tier as the "window"
        calls.append(case)
        scene, p, base, gauges, _ = W.setup(case, dp, numerics)
        ref = build_model(plan(scene, model="linear", duration=p.duration), scene)
        ref.advance(p.duration)
        t, v = ref.samples()
        j = [[q.name for q in scene.probes].index(g.name) for g in gauges]
        meta = {k: 0 for k in ("sph_start", "particles", "steps", "cpu_seconds", "wall_seconds",
                               "settle_cpu_seconds", "settle_steps", "threads", "leaked", "planned_seconds")}
        return {"t": t, "values": 0.97 * v[:, j], "t_linear": t, "values_linear": v[:, j],
                "names": [g.name for g in gauges], "x": [g.x for g in gauges], "meta": meta}

    monkeypatch.setattr(W, "simulate", fake_simulate)
    case, dp = "kobe_T1.95_A50.5_h0.40", 0.04
    r = W.run_cached(case, dp, tmp_path, log=lambda m: None, command="test")
    assert len(calls) == 1 and r["command"] == "test"
    g = next(g for g in r["gauges"] if g["name"] == "w100")
    assert g["first_harmonic_ratio"] == pytest.approx(0.97, rel=1e-9) and r["max_kr"] < 0.01
    assert W.run_cached(case, dp, tmp_path, log=lambda m: None) == r and len(calls) == 1
    W.result_path(tmp_path, case, dp, {}).unlink()
    assert W.run_cached(case, dp, tmp_path, log=lambda m: None)["gauges"] == r["gauges"] and len(calls) == 1
    W.result_path(tmp_path, case, dp, {}).unlink()
    monkeypatch.setattr(W, "FORMAT", W.FORMAT + 1)  # another record key
    W.run_cached(case, dp, tmp_path, log=lambda m: None)
    assert len(calls) == 2
    assert "w100" in W.write_report(tmp_path).read_text()
