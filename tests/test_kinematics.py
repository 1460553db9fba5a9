"""Depth-resolved linear kinematics of the linear tier: against Airy and Stokes theory, the FFT
evaluation, the tank's probes, continuity; causality, the surface rules, the cost."""
import math

import numpy as np
import pytest

from wavegym import theory
from wavegym.models.kinematics import LinearKinematics, chebyshev_levels, window_stations
from wavegym.models.linear import LinearTank, TankLosses, linear_response
from wavegym.motion import RegularMotion, SpectrumMotion
from wavegym.probes import Probe


def _fit(t, y, omega, harmonic=1):
    """Complex amplitude of e^{i n omega t} (n = harmonic) by least squares with harmonics 1-3 and the mean."""
    cols = [np.ones_like(t)]
    for n in (1, 2, 3):
        cols += [np.cos(n * omega * t), np.sin(n * omega * t)]
    c, *_ = np.linalg.lstsq(np.stack(cols, axis=1), y, rcond=None)
    return c[2 * harmonic - 1] - 1j * c[2 * harmonic]


def _record(kin, motion, t0, t1, x, z, block=50, offset=0.3):
    """Step the source from t0 to t1 in blocks of samples and query (x, z) at every sample time
    minus ``offset`` dt (between samples: the time interpolation is exercised)."""
    kin.follow(motion, t0)
    ts, out = [], []
    while kin.time + kin.dt <= t1 + 1e-9:
        n0 = kin.n_samples
        kin.follow(motion, min(t1, kin.time + block * kin.dt))
        for n in range(n0, kin.n_samples):
            t = (n - offset) * kin.dt
            ts.append(t)
            out.append(kin.at(x, z, t))
    return np.asarray(ts), out


@pytest.mark.parametrize("T, h", [(1.15, 0.4), (1.95, 0.4), (1.15, 1.1)])
def test_regular_wave_u_w_eta_match_airy_theory(T, h):
    A, ramp = 0.02, 3 * T
    L = theory.wavelength(T, h)
    x0 = 8.0
    kin = LinearKinematics(h, window_stations(x0, x0 + 0.8 * L, L / 16), 10, 0.02, above_still_water="constant",
                           history=64)
    m = RegularMotion(T, A, ramp_time=ramp)
    xq = np.array([x0 + 0.13 * L, x0 + 0.41 * L, x0 + 0.77 * L])  # between stations
    zq = np.array([0.0, 0.23 * h, 0.61 * h, 0.93 * h, h])
    X, Z = np.meshgrid(xq, zq, indexing="ij")
    t_steady = x0 / theory.group_velocity(T, h) + ramp + 12 * T
    ts, out = _record(kin, m, t_steady, t_steady + 6 * T, X, Z)
    a = theory.biesel_piston(T, h) * A
    om = 2 * math.pi / T
    worst = 0.0
    for i, x in enumerate(xq):
        for j, z in enumerate(zq):
            ref = theory.linear_wave_kinematics(a, T, h, x, z, ts)
            for q, name in enumerate(("eta", "u", "w")):
                if name == "w" and z == 0.0:
                    assert np.max(np.abs([o.w[i, j] for o in out])) < 1e-12  # no flow through the bed
                    continue
                got = _fit(ts, np.array([getattr(o, name)[i, j] for o in out]), om)
                want = _fit(ts, ref[q], om)
                err = abs(got / want - 1.0)  # amplitude and phase (rad) together
                worst = max(worst, err)
                assert err < 0.01, (name, x, z, err)
    assert worst < 2e-3  # what it is: measured 6e-4 (the x interpolation at L/16)
    # w leads u by a quarter period, u is in phase with eta (a progressive wave)
    o_u = _fit(ts, np.array([o.u[1, 3] for o in out]), om)
    o_w = _fit(ts, np.array([o.w[1, 3] for o in out]), om)
    o_e = _fit(ts, np.array([o.eta[1, 3] for o in out]), om)
    assert abs(np.angle(o_u / o_e)) < 1e-3 and np.angle(o_w / o_e) == pytest.approx(math.pi / 2, abs=1e-3)


def test_continuity_and_no_vorticity_inside_the_window():
    T, h, A = 1.5, 0.5, 0.02
    L = theory.wavelength(T, h)
    kin = LinearKinematics(h, window_stations(6.0, 6.0 + L, L / 16), 10, 0.02, above_still_water="constant")
    kin.follow(RegularMotion(T, A, ramp_time=3 * T), 30.0)
    k = theory.wavenumber(T, h)
    scale = k * theory.biesel_piston(T, h) * A * theory.velocity_factors_kz(2 * math.pi / T, k, h, h)[0]
    rng = np.random.default_rng(2)
    x = rng.uniform(6.1, 5.9 + L, 40)
    z = rng.uniform(0.05, 0.45, 40)
    d = 1e-4
    ux = (kin.at(x + d, z).u - kin.at(x - d, z).u) / (2 * d)
    wz = (kin.at(x, z + d).w - kin.at(x, z - d).w) / (2 * d)
    uz = (kin.at(x, z + d).u - kin.at(x, z - d).u) / (2 * d)
    wx = (kin.at(x + d, z).w - kin.at(x - d, z).w) / (2 * d)
    assert np.max(np.abs(ux + wz)) < 0.01 * scale
    assert np.max(np.abs(uz - wx)) < 0.01 * scale
    assert np.max(np.abs(ux)) > 0.2 * scale  # the field is not trivially zero there


def test_irregular_sea_matches_the_fft_evaluation():
    h, mp = 0.6, 0.6
    m = SpectrumMotion(hs=0.05, tp=1.4, depth=h, seed=11)
    kin = LinearKinematics(h, window_stations(10.0, 12.0, theory.wavelength(mp, h) / 8), 10, 0.04,
                           min_period=mp, above_still_water="constant", history=64)
    pts = [(10.37, 0.05), (11.5, 0.3), (11.81, 0.55), (11.1, 0.6)]
    x, z = np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
    ts, out = _record(kin, m, 15.0, 45.0, x, z, offset=0.5)
    tt = np.arange(0.0, 45.0 + 1e-9, 0.01)
    X = m.position(tt)
    for j, (xp, zp) in enumerate(pts):
        refs = [linear_response(tt, X, xp, h, min_period=mp)] + [
            linear_response(tt, X, xp, h, z=zp, quantity=q, min_period=mp) for q in ("u", "w")]
        for q, name in enumerate(("eta", "u", "w")):
            ref = np.interp(ts, tt, refs[q])
            got = np.array([getattr(o, name)[j] for o in out])
            assert np.sqrt(np.mean((got - ref) ** 2)) < 1e-3 * np.std(ref), (name, xp, zp)


def test_station_elevation_equals_the_linear_tank_probe_and_losses_carry_over():
    T, h, A = 1.95, 0.4, 0.03
    losses = TankLosses(transfer_gain=0.8, loss_per_wavelength=0.05)
    xs = window_stations(12.0, 14.0, 0.2)
    kin = LinearKinematics(h, xs, 6, 0.02, losses=losses)
    tank = LinearTank([Probe("g", "elevation", float(xs[3]))], h, output_dt=0.02,
                      motion=RegularMotion(T, A, ramp_time=3 * T), losses=losses)
    tank.advance(60.0)
    t, v = tank.samples()
    m = RegularMotion(T, A, ramp_time=3 * T)
    got = []
    for n in range(t.size):
        kin.push(m.position(n * 0.02))
        got.append(kin.elevation(xs[3]))
    assert np.max(np.abs(np.array(got) - v[:, 0])) < 1e-6 * np.max(np.abs(v[:, 0]))
    # steady amplitude gain * Biesel * (1 - d)^(x/L), in eta and in u
    L = theory.wavelength(T, h)
    late = t > 40.0
    om = 2 * math.pi / T
    expected = 0.8 * theory.biesel_piston(T, h) * A * 0.95 ** (xs[3] / L)
    assert abs(_fit(t[late], np.array(got)[late], om)) == pytest.approx(expected, rel=2e-3)
    u = kin.at(xs[3], 0.2, kin.time).u
    ref = theory.linear_wave_kinematics(expected, T, h, xs[3], 0.2, kin.time)[1]
    assert u == pytest.approx(ref, abs=0.01 * expected * theory.velocity_factors_kz(om, 2 * math.pi / L, h, 0.2)[0])


def test_wheeler_keeps_the_surface_particles_on_the_surface():
    """At z = h + eta, Wheeler's w equals d eta/dt in crest and trough alike; the constant rule
    lags under the trough by sinh(k(h + eta)) / sinh(kh)."""
    T, h, A = 1.15, 0.4, 0.03
    L = theory.wavelength(T, h)
    x0 = 8.0
    m = RegularMotion(T, A, ramp_time=3 * T)
    k, om = theory.wavenumber(T, h), 2 * math.pi / T
    a = theory.biesel_piston(T, h) * A
    errors = {}
    for rule in ("wheeler", "constant"):
        kin = LinearKinematics(h, window_stations(x0, x0 + 0.5 * L, L / 16), 10, 0.01, above_still_water=rule)
        kin.follow(m, x0 / theory.group_velocity(T, h) + 20 * T)
        xq = x0 + 0.27 * L
        worst_trough = worst = 0.0
        for _ in range(int(T / kin.dt)):
            kin.push(m.position(kin.n_samples * kin.dt))
            t = kin.time - kin.dt
            e0, e1, e2 = (kin.elevation(xq, t + s * kin.dt) for s in (-1, 0, 1))
            detadt = (e2 - e0) / (2 * kin.dt)
            s = kin.at(xq, h + e1, t)
            err = abs(s.w - detadt) / (a * om)
            worst = max(worst, err)
            if e1 < -0.7 * a:
                worst_trough = max(worst_trough, err)
        errors[rule] = (worst, worst_trough)
    assert errors["wheeler"][0] < 0.005
    lag = 1.0 - math.sinh(k * (h - 0.7 * a)) / math.sinh(k * h)
    assert errors["constant"][1] > 0.5 * lag * 0.7 > 0.02


def test_extrapolation_above_the_still_water_level_is_the_taylor_expansion():
    T, h, A = 1.5, 0.5, 0.03
    L = theory.wavelength(T, h)
    kin = LinearKinematics(h, window_stations(6.0, 6.0 + 0.5 * L, L / 16), 10, 0.02,
                           above_still_water="extrapolate")
    m = RegularMotion(T, A, ramp_time=3 * T)
    t = 40.0
    kin.follow(m, t)
    a = theory.biesel_piston(T, h) * A
    k, om = theory.wavenumber(T, h), 2 * math.pi / T
    for x in np.linspace(6.1, 6.0 + 0.45 * L, 7):
        eta = kin.elevation(x, t)
        if eta < 0.3 * a:
            continue
        z = h + 0.8 * eta
        s = kin.at(x, z, t)
        # Taylor of Airy about z = h: du/dz = k tanh(kh) u(h), dw/dz = k coth(kh) w(h)
        _, uh, wh, _ = theory.linear_wave_kinematics(a, T, h, x, h, t)
        scale = a * om / math.tanh(k * h)
        assert s.u == pytest.approx(uh * (1 + k * math.tanh(k * h) * (z - h)), abs=0.01 * scale)
        assert s.w == pytest.approx(wh * (1 + k / math.tanh(k * h) * (z - h)), abs=0.01 * scale)


def test_second_order_bound_terms_and_the_pistons_free_harmonic():
    T, h, A = 1.95, 0.4, 0.02
    L, L2 = theory.wavelength(T, h), theory.wavelength(T / 2, h)
    x0, ramp = 10.0, 3 * T
    om, k, k2 = 2 * math.pi / T, theory.wavenumber(T, h), theory.second_harmonic_wavenumber(T, h)
    a = theory.biesel_piston(T, h) * A
    xq = np.array([x0 + 0.21 * L2, x0 + 0.6 * L, x0 + 1.1 * L])
    zq = np.array([0.05, 0.2, 0.39])
    X, Z = np.meshgrid(xq, zq, indexing="ij")
    stations = window_stations(x0, x0 + 1.2 * L, L2 / 16)
    t_steady = stations[-1] / theory.group_velocity(T / 2, h) + ramp + 8 * T
    b = theory.spurious_second_harmonic(2 * a, T, h)
    a2 = theory.stokes_second_order_ratio(2 * a, T, h) * a
    for free in (False, True):
        kin = LinearKinematics(h, stations, 8, 0.02, above_still_water="constant", second_order_period=T,
                               piston_free_wave=free, history=64)
        ts, out = _record(kin, RegularMotion(T, A, ramp_time=ramp), t_steady, t_steady + 6 * T, X, Z)
        for i, x in enumerate(xq):
            e = np.array([o.eta[i, 0] for o in out])
            c1 = _fit(ts, e, om)
            assert abs(c1) == pytest.approx(a, rel=2e-3)
            # bound: a2 e^{2i phase1}; free: b e^{-i k2 x} with the piston's phase, 2 (phase1 + kx)
            bound = np.exp(2j * np.angle(c1))
            freew = (b if free else 0.0) * np.exp(2j * (np.angle(c1) + k * x) - 1j * k2 * x)
            want = a2 * bound + freew
            got = _fit(ts, e, om, 2)
            assert abs(got / want - 1) < (2e-3 if not free else 0.02), (free, x)
            if free:
                assert abs(got) == pytest.approx(theory.second_harmonic_amplitude(x, 2 * a, T, h), rel=0.02)
            for j, z in enumerate(zq):
                U2, W2 = theory.stokes_bound_velocity_factors_kz(om, k, h, z)
                Uf, Wf = theory.velocity_factors_kz(2 * om, k2, h, z)
                want_u = U2 * a ** 2 * bound + Uf * freew
                want_w = 1j * (W2 * a ** 2 * bound + Wf * freew)
                for name, want_q in (("u", want_u), ("w", want_w)):
                    got_q = _fit(ts, np.array([getattr(o, name)[i, j] for o in out]), om, 2)
                    assert abs(got_q / want_q - 1) < (3e-3 if not free else 0.03), (free, name, x, z)
    # the free harmonic makes the second harmonic beat along the tank, the bound one alone does not
    assert abs(b) > 0.4 * a2


@pytest.mark.parametrize("rule", ["constant", "wheeler"])
def test_return_current_cancels_the_mean_volume_flux(rule):
    T, h, A = 1.15, 0.4, 0.02
    L = theory.wavelength(T, h)
    m = RegularMotion(T, A, ramp_time=3 * T)
    xq = 8.0 + 0.3 * L
    a = theory.biesel_piston(T, h) * A
    stokes = theory.stokes_drift_transport(a, T, h)
    k = theory.wavenumber(T, h)
    gz, gw = np.polynomial.legendre.leggauss(24)
    means = {}
    for current in (False, True):
        kin = LinearKinematics(h, window_stations(8.0, 8.0 + 0.6 * L, L / 16), 10, 0.02, above_still_water=rule,
                               second_order_period=T, piston_free_wave=False, return_current=current, history=64)
        kin.follow(m, 40.0)
        fluxes = []
        ts = kin.time + 0.02 + np.arange(200) * (4 * T / 200)  # four whole periods
        for t in ts:
            kin.follow(m, t + kin.dt)
            eta = float(kin.elevation(xq, t))
            zz = 0.5 * (h + eta) * (gz + 1)
            fluxes.append(0.5 * (h + eta) * np.sum(gw * kin.at(np.full_like(zz, xq), zz, t).u))
        means[current] = np.mean(fluxes)
    expected = stokes * (1.0 if rule == "constant" else math.tanh(k * h) / (k * h))
    assert means[False] == pytest.approx(expected, rel=0.05)
    assert abs(means[True]) < 0.05 * expected


def test_step_by_step_equals_batch_and_no_look_ahead():
    T, h = 1.5, 0.5
    L = theory.wavelength(T, h)
    xs = window_stations(5.0, 5.0 + 0.5 * L, L / 12)
    m = SpectrumMotion(hs=0.04, tp=1.5, depth=h, seed=5)
    a = LinearKinematics(h, xs, 6, 0.02, second_order_period=T)
    b = LinearKinematics(h, xs, 6, 0.02, second_order_period=T)
    a.follow(m, 30.0)
    rng = np.random.default_rng(4)
    while b.time < 30.0 - 1e-9:
        b.follow(m, min(30.0, b.time + rng.uniform(0.0, 0.3)))
    assert a.n_samples == b.n_samples == 1501 and a.time == pytest.approx(30.0)
    x, z = np.linspace(5.1, 5.0 + 0.45 * L, 5), np.linspace(0.05, 0.5, 5)
    for t in (None, 30.0, 29.99, 29.9):
        sa, sb = a.at(x, z, t), b.at(x, z, t)
        for q in ("eta", "u", "w"):
            assert np.max(np.abs(getattr(sa, q) - getattr(sb, q))) < 1e-12 * np.max(np.abs(getattr(sa, q)))
    with pytest.raises(ValueError, match="no look-ahead"):
        a.at(x, z, 30.001)
    with pytest.raises(ValueError, match="older than the 16 samples held"):
        a.at(x, z, 29.6)
    first = a.at(x, z).u
    a.reset()
    assert a.n_samples == 0
    with pytest.raises(ValueError, match="no piston samples"):
        a.at(x, z)
    a.follow(m, 30.0)
    assert np.array_equal(a.at(x, z).u, first)
    # before the fastest waves arrive the window is still water
    c = LinearKinematics(h, xs, 6, 0.02)
    c.follow(m, 0.5 * xs[0] / math.sqrt(theory.G * h))
    early = c.at(x, z)
    c.follow(m, 30.0)
    late = c.at(x, z)
    assert np.max(np.abs(early.u)) < 1e-4 * np.max(np.abs(late.u))
    assert np.max(np.abs(early.eta)) < 1e-4 * np.max(np.abs(late.eta))


def test_chebyshev_levels_and_user_levels():
    z = chebyshev_levels(0.4, 5)
    assert z[0] == 0.0 and z[-1] == pytest.approx(0.4) and np.all(np.diff(z) > 0)
    assert z[2] == pytest.approx(0.2)
    xs = window_stations(4.0, 5.0, 0.1)
    assert xs.size == 11 and xs[-1] == 5.0
    kin = LinearKinematics(0.4, xs, [0.0, 0.1, 0.2, 0.3, 0.4], 0.02)
    assert kin.z_levels.tolist() == [0.0, 0.1, 0.2, 0.3, 0.4]


@pytest.mark.parametrize("kwargs, match", [
    ({"x_stations": [4.0, 4.1, 4.3, 4.4]}, "uniformly spaced"),
    ({"x_stations": [4.0, 4.1, 4.2]}, "at least 4"),
    ({"z_levels": [0.0, 0.2, 0.3]}, "from the bottom 0 to the still water level"),
    ({"z_levels": 1}, "integer >= 2"),
    ({"second_order_period": 0.7}, "second harmonic of T = 0.7 s"),
    ({"return_current": True}, "needs second_order_period"),
    ({"above_still_water": "linear"}, "above_still_water must be one of"),
    ({"history": 2}, "history must be"),
    ({"dt": 0.0}, "dt must be positive"),
])
def test_bad_configurations_are_refused(kwargs, match):
    args = {"depth": 0.4, "x_stations": window_stations(4.0, 5.0, 0.1), "z_levels": 6, "dt": 0.02}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        LinearKinematics(**args)


def test_bad_queries_are_refused():
    kin = LinearKinematics(0.4, window_stations(4.0, 5.0, 0.1), 6, 0.02)
    kin.push([0.0, 0.001, 0.002])
    with pytest.raises(ValueError, match=r"x = 5.5 lies outside the kinematics window \[4, 5\]"):
        kin.at(5.5, 0.2)
    with pytest.raises(ValueError, match="below the bottom"):
        kin.at(4.5, -0.01)
    with pytest.raises(ValueError, match="sample 4 is not finite"):
        kin.push([0.0, np.nan])
    with pytest.warns(UserWarning, match="evanescent"):
        LinearKinematics(0.4, window_stations(0.2, 1.0, 0.1), 6, 0.02)


def test_a_relaxation_zone_keeps_a_filter_per_station_and_level_and_answers_2000_queries():
    # a one-wavelength zone at L/16, 10 levels, 0.02 s filters 24 m from the piston
    T, h = 1.15, 0.4
    L = theory.wavelength(T, h)
    kin = LinearKinematics(h, window_stations(22.0, 22.0 + L, L / 16), 10, 0.02)
    m = RegularMotion(T, 0.02)
    kin.follow(m, 100.0)
    pts = np.random.default_rng(0).uniform([22.0, 0.0], [22.0 + L, 0.4], (2000, 2))
    for _ in range(50):
        kin.follow(m, kin.time + kin.dt)
    s = kin.at(pts[:, 0], pts[:, 1])
    u, w = s.u, s.w
    # 17 stations x 21 levels of filters (the cost: benchmarks/kinematics_accuracy.py cost, ~1 ms each)
    assert kin.filter_info["nodes"] == 17 * 21
    assert u.shape == w.shape == (2000,) and np.all(np.isfinite(u)) and np.all(np.isfinite(w))
    # the velocities of the steady Biesel wave: no point beyond the linear theory's largest, at the crest
    a = 0.02 * float(theory.biesel_piston(T, h))  # H/2 = (H/S) A
    k, omega = theory.wavenumber(T, h), 2 * np.pi / T
    u_max = omega * a * np.cosh(k * pts[:, 1]) / np.sinh(k * h)
    w_max = omega * a * np.sinh(k * pts[:, 1]) / np.sinh(k * h)
    # (between its 10 levels the interpolant overshoots cosh(kz) by up to 7.8 % a point: measured, seed 0)
    assert np.all(np.abs(u) <= 1.10 * u_max) and np.all(np.abs(w) <= 1.03 * w_max + 1e-4)
    assert np.abs(u).max() == pytest.approx(u_max.max(), rel=0.01)  # the crest's, near the surface (0.9998)
