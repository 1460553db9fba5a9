"""The linear tier: Biesel steady state, transients at the group velocity, FIR == FFT, cost."""
import math

import numpy as np
import pytest

from wavegym import theory
from wavegym.analysis import envelope, steady_amplitude, zero_crossing_waves
from wavegym.wavemodel import WaveModel
from wavegym.models.linear import LinearTank, impulse_response, linear_response
from wavegym.motion import ControlledMotion, RegularMotion, SpectrumMotion
from wavegym.records import kobe_record
from wavegym.probes import Probe

RHO, G = 1000.0, 9.81
X = 24.6


def _kobe_probes(z=0.0):
    return [Probe("gauge", "elevation", X), Probe("bottom", "pressure", X, z)]


def _run(tank, t_end):
    tank.advance(t_end)
    return tank.samples()


@pytest.mark.parametrize("T, A, h", [(1.95, 0.033, 0.4), (1.15, 0.0165, 1.1), (1.95, 0.0505, 0.75)])
def test_steady_amplitude_is_biesel_and_pressure_is_attenuated(T, A, h):
    ramp = 3 * T
    tank = LinearTank(_kobe_probes(), h, output_dt=0.02, motion=RegularMotion(T, A, ramp_time=ramp))
    t, v = _run(tank, 120.0)
    t0 = X / theory.group_velocity(T, h) + ramp + 5 * T
    a_biesel = theory.biesel_piston(T, h) * A
    eta = steady_amplitude(t, v[:, 0], t0)
    assert eta.amplitude == pytest.approx(a_biesel, rel=1e-3)
    assert eta.period == pytest.approx(T, rel=1e-4)
    # the ramp's dispersive tail (its high-frequency side lobes travel slowly) still passes: tiny
    assert abs(eta.mean_level) < 1e-3 * a_biesel
    assert eta.std < 0.01 * a_biesel
    p = steady_amplitude(t, v[:, 1], t0)
    assert p.amplitude == pytest.approx(RHO * G * a_biesel * theory.dynamic_pressure_factor(T, h, 0.0), rel=2e-3)
    assert p.mean_level == pytest.approx(RHO * G * h, rel=1e-7)  # hydrostatic part, as the SPH tank reports


def test_issue_hand_values_through_the_tank():
    # T = 1.95 s, h = 0.4 m, A = 33 mm gives 23.0 mm at the Kobe gauge (not the paper's 14.0 mm)
    tank = LinearTank(_kobe_probes()[:1], 0.4, motion=kobe_record(1.95, 0.033, 0.4, duration=90.0))
    t, v = _run(tank, 90.0)
    assert steady_amplitude(t, v[:, 0], 40.0).amplitude * 1e3 == pytest.approx(23.0, abs=0.05)


@pytest.mark.parametrize("T, h", [(1.95, 0.4), (1.15, 1.1)])
def test_front_arrives_at_the_group_velocity(T, h):
    ramp = 5 * T
    A = 0.02
    tank = LinearTank(_kobe_probes()[:1], h, motion=RegularMotion(T, A, ramp_time=ramp))
    t, v = _run(tank, 110.0)
    eta = v[:, 0]
    steady = theory.biesel_piston(T, h) * A
    predicted = ramp / 2 + X / theory.group_velocity(T, h)
    # envelope: half its steady value within a tenth of a period of ramp/2 + x/cg
    env = envelope(t, eta, level=0.0)
    t_half = t[np.flatnonzero(env > 0.5 * steady)[0]]
    assert abs(t_half - predicted) < 0.1 * T
    # the same from the individual wave heights
    w = zero_crossing_waves(t, eta, level=0.0)
    mid = 0.5 * (w.t_start + w.t_end)
    j = np.flatnonzero(w.amplitude > 0.5 * steady)[0]
    t_half_waves = np.interp(0.5 * steady, w.amplitude[j - 1 : j + 1], mid[j - 1 : j + 1])
    assert abs(t_half_waves - predicted) < 0.1 * T
    # causal: nothing before the fastest (shallow-water) waves could arrive
    early = t < X / math.sqrt(G * h) - 1.0
    assert np.max(np.abs(eta[early])) < 1e-4 * steady


def test_long_wave_limit_is_in_phase_with_piston_velocity():
    # kh << 1: the piston's volume flux is carried off by a long wave, eta = h/c0 dX/dt(t - x/c0)
    h, x = 0.4, 10.0
    c0 = math.sqrt(G * h)
    m = RegularMotion(20.0, 0.05, ramp_time=20.0)
    t = np.arange(0.0, 200.0, 0.02)
    eta = linear_response(t, m.position(t), x, h)
    ref = h / c0 * np.asarray(m.velocity(t - x / c0))
    assert np.max(np.abs(eta - ref)) < 0.005 * np.max(np.abs(ref))


def _advance_in_steps(tank, t_end, rng):
    t = 0.0
    while t < t_end:
        t = min(t_end, t + rng.uniform(0.01, 0.3))
        tank.advance(t)


@pytest.mark.parametrize("which", ["spectrum", "record"])
def test_step_by_step_fir_equals_fft_batch(which):
    h = 0.6
    if which == "spectrum":
        motion = SpectrumMotion(hs=0.05, tp=1.4, depth=h, seed=11)
    else:
        motion = kobe_record(1.15, 0.033, h, duration=60.0, noise=0.3e-3, seed=2)
    probes = [Probe("near", "elevation", 5.0), Probe("gauge", "elevation", X), Probe("p", "pressure", X, 0.3)]
    tank = LinearTank(probes, h, output_dt=0.02, motion=motion)
    _advance_in_steps(tank, 80.0, np.random.default_rng(0))
    t, v = tank.samples()
    assert t.size == 4001 and t[0] == 0.0 and t[-1] == pytest.approx(80.0)
    x_piston = np.asarray(motion.position(t))
    for j, p in enumerate(probes):
        batch = linear_response(t, x_piston, p.x, h, z=p.z if p.kind == "pressure" else None)
        scale = np.max(np.abs(batch - batch.mean()))
        # the FIR drops the response's acausal ringing and its tail after the truncation; the
        # relative difference is bounded by the rms of what it drops (~1e-4 near, ~1e-5 far)
        info = tank.kernel_info[j]
        dropped = math.sqrt(info["acausal"] + info["truncated"])
        assert dropped < 2e-4
        assert np.max(np.abs(v[:, j] - batch)) < max(dropped, 1e-6) * scale, p.name


def test_chunking_does_not_change_the_answer_and_reset_repeats():
    motion = SpectrumMotion(hs=0.04, tp=1.2, depth=0.5, seed=3)
    tank = LinearTank(_kobe_probes(0.2), 0.5, motion=motion)
    t1, v1 = _run(tank, 60.0)
    tank.reset()
    assert tank.time == 0.0 and tank.samples()[0].size == 0
    _advance_in_steps(tank, 60.0, np.random.default_rng(5))
    t2, v2 = tank.samples()
    assert np.array_equal(t1, t2)
    assert np.max(np.abs(v1 - v2)) < 1e-12 * np.max(np.abs(v1))


def test_controlled_motion_drives_the_tank_like_its_own_record():
    h = 0.75
    c = ControlledMotion(vmax=0.4, amax=2.0)
    tank = LinearTank(_kobe_probes()[:1], h, motion=c)
    rng = np.random.default_rng(9)
    for k in range(400):  # 40 s of random targets, 0.1 s env steps
        c.command(rng.uniform(-0.04, 0.04), 0.1 * k, 0.1 * (k + 1))
        tank.advance(0.1 * (k + 1))
    t, v = tank.samples()
    assert tank.piston_position == pytest.approx(c.applied_position, abs=1e-15)
    batch = linear_response(t, np.asarray(c.position(t)), X, h)
    assert np.max(np.abs(v[:, 0] - batch)) < 1e-5 * np.max(np.abs(batch))
    assert np.max(np.abs(v[:, 0])) > 1e-3  # the piston did make waves


def test_piston_offset_at_start_makes_no_wave():
    # a record that starts displaced: only motion relative to the start matters
    m = RegularMotion(1.5, 0.02, ramp_time=3.0)

    class Offset:
        def position(self, t):
            return 0.1 + np.asarray(m.position(t))

        def velocity(self, t):
            return m.velocity(t)

    a = LinearTank(_kobe_probes()[:1], 0.5, motion=m)
    b = LinearTank(_kobe_probes()[:1], 0.5, motion=Offset())
    _, va = _run(a, 50.0)
    _, vb = _run(b, 50.0)
    assert np.max(np.abs(va - vb)) < 1e-15
    assert b.piston_position == pytest.approx(0.1 + m.position(50.0))


def test_filter_diagnostics_and_contract():
    h_taps, info = impulse_response(X, 1.1, 0.02)
    assert info["truncated"] < 1e-8 and info["acausal"] < 1e-8
    assert info["taps"] == h_taps.size
    # the filter has decayed after the slowest admitted waves (group velocity at 1/min_period)
    assert info["duration"] > X / theory.group_velocity(0.4, 1.1)
    tank = LinearTank(_kobe_probes(), 1.1)
    assert isinstance(tank, WaveModel) and tank.tier == "linear"
    tank.advance(1.0)  # no motion: still water, hydrostatic pressure
    t, v = tank.samples()
    assert t.tolist() == pytest.approx(np.arange(51) * 0.02)
    assert np.all(v[:, 0] == 0.0) and np.allclose(v[:, 1], RHO * G * 1.1)
    with pytest.raises(ValueError, match="backwards"):
        tank.advance(0.5)


@pytest.mark.parametrize(
    "probes, match",
    [([Probe("a", "elevation", -1.0)], "x must be"), ([Probe("a", "pressure", 10.0, 2.0)], "z must lie")],
)
def test_bad_probes_are_refused(probes, match):
    with pytest.raises(ValueError, match=match):
        LinearTank(probes, 1.0)


def test_probe_near_the_piston_warns_about_evanescent_modes():
    with pytest.warns(UserWarning, match="evanescent"):
        LinearTank([Probe("a", "elevation", 0.5)], 1.0)


def test_env_steps_sample_every_output_interval_once():
    """Command + advance per 0.1 s interval, as the env drives it: five samples per interval, none
    twice, at the output times (the cost is benchmarks/linear_step.py's: ~0.2 ms per interval)."""
    c = ControlledMotion(vmax=0.5, amax=2.0)
    probes = [Probe("g1", "elevation", 10.0), Probe("g2", "elevation", X), Probe("p", "pressure", X, 0.0)]
    tank = LinearTank(probes, 1.1, output_dt=0.02, motion=c)
    n = 300
    for k in range(n):
        c.command(0.03 * math.sin(0.2 * k), 0.1 * k, 0.1 * (k + 1))
        tank.advance(0.1 * (k + 1))
    t, v = tank.samples()
    assert t.size == 5 * n + 1 and np.allclose(np.diff(t), 0.02) and np.all(np.isfinite(v))


def test_max_period_removes_a_slow_piston_drift_only():
    t = np.arange(0.0, 200.0, 0.02)
    wave = 0.02 * np.sin(2 * np.pi * t / 2.0) * np.clip(t / 10.0, 0.0, 1.0)
    drift = 0.2 * np.sin(np.pi * t / 100.0) ** 2  # a measured record's slow wander, from rest
    h = 0.5
    long_wave = h / math.sqrt(G * h) * 0.1 * 2 * np.pi / 100.0  # its long-wave amplitude, 1.4 mm
    clean = linear_response(t, wave, X, h)
    kept = linear_response(t, wave + drift, X, h)
    cut = linear_response(t, wave + drift, X, h, max_period=10.0)
    late = t > 80.0
    assert np.max(np.abs(kept - clean)[late]) == pytest.approx(long_wave, rel=0.05)
    assert np.max(np.abs(cut - clean)[late]) < 0.02 * long_wave
    assert steady_amplitude(t, cut, 80.0).amplitude == pytest.approx(theory.biesel_piston(2.0, h) * 0.02, rel=1e-3)


# --- losses --------------------------------------------------------------------------
@pytest.mark.parametrize("gain, d, T, h", [(0.8, 0.05, 1.15, 0.4), (1.0, 0.02, 1.95, 0.4), (0.6, 0.0, 1.15, 1.1),
                                           (0.9, 0.10, 1.95, 0.75)])
def test_lossy_tank_steady_amplitude_is_gain_biesel_and_per_wavelength_decay(gain, d, T, h):
    from wavegym.models.linear import TankLosses

    A, ramp = 0.02, 3 * T
    L = theory.wavelength(T, h)
    probes = [Probe("near", "elevation", 8.0), Probe("gauge", "elevation", X)]
    tank = LinearTank(probes, h, motion=RegularMotion(T, A, ramp_time=ramp),
                      losses=TankLosses(transfer_gain=gain, loss_per_wavelength=d))
    t, v = _run(tank, 110.0)
    for j, p in enumerate(probes):
        t0 = p.x / theory.group_velocity(T, h) + ramp + 5 * T
        expected = gain * theory.biesel_piston(T, h) * A * (1 - d) ** (p.x / L)
        assert steady_amplitude(t, v[:, j], t0).amplitude == pytest.approx(expected, rel=5e-3), p.name
        # a real decay factor exp(-D x) without its Kramers-Kronig phase leaks a little before t = 0
        assert tank.kernel_info[j]["acausal"] < 1e-7


def test_lossless_defaults_are_bit_for_bit_and_set_losses_rebuilds():
    from wavegym.models.linear import TankLosses

    m = SpectrumMotion(hs=0.04, tp=1.3, depth=0.5, seed=4)
    plain = LinearTank(_kobe_probes(0.2), 0.5, motion=m)
    explicit = LinearTank(_kobe_probes(0.2), 0.5, motion=m, losses=TankLosses())
    _, v0 = _run(plain, 40.0)
    _, v1 = _run(explicit, 40.0)
    assert np.array_equal(v0, v1)
    t = np.arange(0.0, 40.0, 0.02)
    assert np.array_equal(linear_response(t, m.position(t), X, 0.5),
                          linear_response(t, m.position(t), X, 0.5, losses=TankLosses()))
    # a randomised tank per episode: the filters change, the clock restarts
    plain.set_losses(TankLosses(transfer_gain=0.7))
    assert plain.time == 0.0 and plain.samples()[0].size == 0
    _, v2 = _run(plain, 40.0)
    assert np.allclose(v2[:, 0], 0.7 * v0[:, 0], rtol=0, atol=1e-12)
    assert np.allclose(v2[:, 1] - RHO * G * 0.3, 0.7 * (v0[:, 1] - RHO * G * 0.3), rtol=0, atol=1e-8)
    plain.set_losses(None)
    _, v3 = _run(plain, 40.0)
    assert np.array_equal(v3, v0)


def test_lossy_fir_equals_lossy_fft_and_per_metre_and_boundary_layer_decay():
    from wavegym.models.linear import TankLosses

    T, A, h = 1.5, 0.02, 0.5
    losses = TankLosses(transfer_gain=0.9, loss_per_wavelength=0.03, decay_per_metre=0.004, viscosity=1e-6,
                        flume_width=1.0)
    m = RegularMotion(T, A, ramp_time=3 * T)
    probes = [Probe("a", "elevation", 6.0), Probe("b", "elevation", 18.0)]
    tank = LinearTank(probes, h, motion=m, losses=losses)
    t, v = _run(tank, 90.0)
    for j, p in enumerate(probes):
        batch = linear_response(t, m.position(t), p.x, h, losses=losses)
        info = tank.kernel_info[j]
        dropped = math.sqrt(info["acausal"] + info["truncated"])
        assert dropped < 1e-4
        assert np.max(np.abs(v[:, j] - batch)) < dropped * np.max(np.abs(batch))
    # between the probes: exp(-D dx) with D = -ln(1 - d)/L + D0 + Hunt's boundary layers
    D = -math.log(0.97) / theory.wavelength(T, h) + 0.004 + theory.boundary_layer_decay_rate(T, h, 1e-6, 1.0)
    ta = 18.0 / theory.group_velocity(T, h) + 3 * T + 5 * T
    ratio = steady_amplitude(t, v[:, 1], ta).amplitude / steady_amplitude(t, v[:, 0], ta).amplitude
    assert ratio == pytest.approx(math.exp(-D * 12.0), rel=2e-3)


@pytest.mark.parametrize("kwargs, match", [({"transfer_gain": 0.0}, "transfer_gain"),
                                           ({"loss_per_wavelength": 1.0}, "loss_per_wavelength"),
                                           ({"decay_per_metre": -1.0}, "decay_per_metre"),
                                           ({"viscosity": float("nan")}, "viscosity"),
                                           ({"flume_width": 0.0}, "flume_width")])
def test_bad_losses_are_refused(kwargs, match):
    from wavegym.models.linear import TankLosses

    with pytest.raises(ValueError, match=match):
        TankLosses(**kwargs)
    with pytest.raises(TypeError, match="TankLosses"):
        LinearTank(_kobe_probes(), 0.4, losses={"transfer_gain": 0.5})


# --- velocities ------------------------------------------------------------------
def test_long_wave_velocity_is_the_piston_velocity_delayed():
    # kh << 1: the piston's displacement travels as a depth-uniform flow, u(x, z, t) = dX/dt(t - x/c0)
    h, x = 0.4, 10.0
    c0 = math.sqrt(G * h)
    m = RegularMotion(20.0, 0.05, ramp_time=20.0)
    t = np.arange(0.0, 200.0, 0.02)
    ref = np.asarray(m.velocity(t - x / c0))
    for z in (0.0, 0.2, 0.4):
        u = linear_response(t, m.position(t), x, h, z=z, quantity="u")
        assert np.max(np.abs(u - ref)) < 0.005 * np.max(np.abs(ref))
    w = linear_response(t, m.position(t), x, h, z=h, quantity="w")
    eta = linear_response(t, m.position(t), x, h)
    assert np.max(np.abs(w - np.gradient(eta, t))) < 0.005 * np.max(np.abs(w))  # w at the surface = d eta/dt
    with pytest.raises(ValueError, match="quantity"):
        linear_response(t, m.position(t), x, h, z=0.1, quantity="v")
    with pytest.raises(ValueError, match="needs a height"):
        linear_response(t, m.position(t), x, h, quantity="u")
