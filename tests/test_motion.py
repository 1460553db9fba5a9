"""Piston motion sources: regular with ramp, spectrum, records replayed, controller-driven."""
import math

import numpy as np
import pytest

from wavegym import theory
from wavegym.motion import (
    DEFAULT_RAMP_PERIODS,
    ControlledMotion,
    RecordMotion,
    RegularMotion,
    SpectrumMotion,
    half_cosine_ramp,
)


def _derivative_error(motion, t):
    """max |central difference of position - velocity| / max |velocity|."""
    d = 1e-6
    fd = (np.asarray(motion.position(t + d)) - np.asarray(motion.position(t - d))) / (2 * d)
    v = np.asarray(motion.velocity(t))
    return np.max(np.abs(fd - v)) / np.max(np.abs(v))


# --- regular -----------------------------------------------------------------
def test_regular_ramp_and_steady_values():
    T, A, ramp = 1.95, 0.033, 5.0
    m = RegularMotion(T, A, ramp_time=ramp)
    omega = 2 * math.pi / T
    t = np.linspace(ramp, 40.0, 2001)
    assert np.max(np.abs(m.position(t) - A * np.sin(omega * t))) < 1e-15
    assert np.max(np.abs(m.velocity(t) - A * omega * np.cos(omega * t))) < 1e-14
    # half way up the ramp the envelope is one half
    assert m.position(ramp / 2) == pytest.approx(0.5 * A * math.sin(omega * ramp / 2), rel=1e-14)
    # zero before the start, starts from rest
    assert m.position(-0.3) == 0.0 and m.velocity(-0.3) == 0.0
    assert m.position(0.0) == 0.0 and m.velocity(0.0) == 0.0


def test_regular_velocity_is_the_derivative_of_position():
    for phase in (0.0, 1.0):
        m = RegularMotion(1.15, 0.05, ramp_time=3.0, phase=phase)
        t = np.linspace(0.001, 10.0, 5001)
        assert _derivative_error(m, t) < 1e-7


def test_regular_velocity_continuous_at_ramp_ends():
    m = RegularMotion(1.15, 0.05, ramp_time=3.0, phase=0.7)
    for tk in (0.0, 3.0):
        assert m.velocity(tk - 1e-9) == pytest.approx(m.velocity(tk + 1e-9), abs=1e-8)


def test_regular_default_ramp_and_vectorisation():
    m = RegularMotion(1.15, 0.02)
    assert m.ramp_time == pytest.approx(DEFAULT_RAMP_PERIODS * 1.15)
    assert isinstance(m.position(1.0), float)
    assert m.position(np.zeros((3, 2))).shape == (3, 2)
    assert m.t_end == math.inf


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(period=0.0, amplitude=0.01), "period"),
        (dict(period=-1.0, amplitude=0.01), "period"),
        (dict(period=1.0, amplitude=float("nan")), "amplitude"),
        (dict(period=1.0, amplitude=0.01, ramp_time=-1.0), "ramp_time"),
        (dict(period=1.0, amplitude=0.01, phase=float("inf")), "phase"),
    ],
)
def test_regular_validation_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        RegularMotion(**kwargs)


def test_half_cosine_ramp_values():
    r, dr = half_cosine_ramp(np.array([-1.0, 0.0, 1.0, 2.0, 3.0]), 2.0)
    assert r.tolist() == pytest.approx([0.0, 0.0, 0.5, 1.0, 1.0])
    assert dr[2] == pytest.approx(math.pi / 4)
    assert dr[0] == dr[1] == dr[3] == dr[4] == 0.0


# --- spectrum ----------------------------------------------------------------
def test_spectrum_discretisation_hits_hs_and_inverse_biesel():
    m = SpectrumMotion(hs=0.05, tp=1.5, depth=0.6, seed=3, n_components=96)
    # sum of component variances = (Hs / 4)^2
    assert np.sum(m.wave_amplitudes ** 2) / 2 == pytest.approx((0.05 / 4) ** 2, rel=1e-12)
    # piston amplitudes are the wave amplitudes through inverse Biesel
    assert np.allclose(m.piston_amplitudes * theory.biesel_piston(1.0 / m.frequencies, 0.6), m.wave_amplitudes, rtol=1e-12)
    # peak of the discretised spectrum at Tp (within a bin)
    assert abs(m.frequencies[np.argmax(m.variance_density)] - 1 / 1.5) <= m.df
    # the PM spectrum is broader: lower peak share
    pm = SpectrumMotion(hs=0.05, tp=1.5, depth=0.6, spectrum="pm", seed=3, n_components=96)
    assert pm.variance_density.max() < 0.6 * m.variance_density.max()


def test_spectrum_motion_repeats_and_has_the_component_variance():
    m = SpectrumMotion(hs=0.05, tp=1.5, depth=0.6, seed=1)
    P = m.repeat_period
    t = 20.0 + np.arange(7680) * (P / 7680)
    x = m.position(t)
    assert np.max(np.abs(m.position(t + P) - x)) < 1e-12
    # sampled over exactly one repeat period, the variance is the sum of the component variances
    assert np.std(x) == pytest.approx(math.sqrt(np.sum(m.piston_amplitudes ** 2) / 2), rel=1e-9)
    assert _derivative_error(m, np.linspace(0.01, 30, 3001)) < 1e-6
    assert m.position(0.0) == 0.0 and m.velocity(0.0) == 0.0 and m.position(-1.0) == 0.0


def test_spectrum_seeding():
    a = SpectrumMotion(0.04, 1.2, 0.5, seed=7)
    b = SpectrumMotion(0.04, 1.2, 0.5, seed=7)
    c = SpectrumMotion(0.04, 1.2, 0.5, seed=8)
    t = np.linspace(0, 30, 301)
    assert np.array_equal(a.position(t), b.position(t))
    assert np.max(np.abs(a.position(t) - c.position(t))) > 1e-3


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(hs=0.0, tp=1.0, depth=1.0), "hs"),
        (dict(hs=0.1, tp=-1.0, depth=1.0), "tp"),
        (dict(hs=0.1, tp=1.0, depth=0.0), "depth"),
        (dict(hs=0.1, tp=1.0, depth=1.0, gamma=0.5), "gamma"),
        (dict(hs=0.1, tp=1.0, depth=1.0, n_components=0), "n_components"),
        (dict(hs=0.1, tp=1.0, depth=1.0, f_min=2.0, f_max=1.0), "f_max"),
        (dict(hs=0.1, tp=1.0, depth=1.0, spectrum="bretschneider-ish"), "spectrum"),
    ],
)
def test_spectrum_validation(kwargs, name):
    with pytest.raises(ValueError, match=name):
        SpectrumMotion(**kwargs)


# --- records -----------------------------------------------------------------
def test_record_interpolation_accuracy_and_continuity():
    T, A = 1.95, 0.033
    omega = 2 * math.pi / T
    ts = np.arange(0.0, 20.0 + 1e-9, 0.01)
    rec = RecordMotion(ts, A * np.sin(omega * ts), name="sine")
    tq = np.linspace(0.5, 19.5, 50001)
    assert np.max(np.abs(rec.position(tq) - A * np.sin(omega * tq))) < 1e-6 * A
    assert np.max(np.abs(rec.velocity(tq) - A * omega * np.cos(omega * tq))) < 5e-4 * A * omega
    # velocity continuous across the samples, and exactly the derivative of position
    knots = ts[10:-10]
    assert np.max(np.abs(rec.velocity(knots - 1e-9) - rec.velocity(knots + 1e-9))) < 1e-8
    assert _derivative_error(rec, tq) < 1e-6
    # the exact max speed of the interpolant is the sinusoid's within 0.1 %
    assert rec.max_abs_velocity() == pytest.approx(A * omega, rel=1e-3)


def test_record_holds_outside_with_zero_velocity_and_attributes():
    t = np.array([1.0, 1.5, 2.0, 2.5, 3.0])
    x = np.array([0.01, 0.02, 0.04, 0.03, 0.05])
    rec = RecordMotion(t, x)
    assert rec.position(0.0) == 0.01 and rec.velocity(0.0) == 0.0
    assert rec.position(10.0) == 0.05 and rec.velocity(10.0) == 0.0
    assert np.allclose(rec.position(t), x, atol=1e-15)  # passes through its samples
    assert (rec.t0, rec.t_end, rec.duration, rec.sample_rate, rec.start_position) == (1.0, 3.0, 2.0, 2.0, 0.01)
    assert rec.relative_to_start().position(1.0) == 0.0
    assert rec.shifted(0.5).t0 == 1.5


def test_record_uneven_sampling_reproduces_a_cubic_closely():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0, 1, 60))
    x = 0.3 * t ** 2 - 0.2 * t
    rec = RecordMotion(t, x)
    tq = np.linspace(t[1], t[-2], 1001)
    assert np.max(np.abs(rec.position(tq) - (0.3 * tq ** 2 - 0.2 * tq))) < 1e-12  # quadratics are exact
    assert np.max(np.abs(rec.velocity(tq) - (0.6 * tq - 0.2))) < 1e-10


@pytest.mark.parametrize(
    "t, x, match",
    [
        ([0, 1, 2], [0, 0, 0], "at least 4"),
        ([0, 1, 1, 2], [0, 0, 0, 0], "strictly increasing"),
        ([0, 1, 2, 3], [0, np.nan, 0, 0], "x is not finite at index 1"),
        ([0, 1, 2], [0, 1], "same length"),
    ],
)
def test_record_validation(t, x, match):
    with pytest.raises(ValueError, match=match):
        RecordMotion(t, x)


# --- controlled ----------------------------------------------------------------
def test_controlled_step_respects_limits_and_arrives_without_overshoot():
    vmax, amax = 0.5, 2.0
    c = ControlledMotion(vmax, amax, dt_fine=0.002)
    reached = c.command(0.2, 0.0, 2.0)
    assert reached == pytest.approx(0.2, abs=1e-12)
    t, x, v = c.history()
    assert x.max() <= 0.2 + 1e-12  # no overshoot
    assert np.abs(v).max() <= vmax + 1e-12
    assert np.max(np.abs(np.diff(v) / np.diff(t))) <= amax + 1e-9
    # time: accelerate at amax (0.25 s), cruise, brake along the amax/2 curve (0.5 s): 0.775 s
    assert 0.2 - c.position(0.775) < 1e-5
    assert 0.2 - c.position(0.7) > 1e-3
    tq = np.linspace(0.001, 1.999, 4001)
    assert _derivative_error(c, tq) < 1e-6


def test_controlled_segments_are_contiguous_and_history_is_fixed():
    c = ControlledMotion(0.4, 3.0)
    c.command(0.1, 0.0, 0.1)
    before = c.position(np.linspace(0, 0.1, 11))
    for k in range(1, 20):
        c.command(0.1 * math.sin(k), 0.1 * k, 0.1 * (k + 1))
    assert np.array_equal(c.position(np.linspace(0, 0.1, 11)), before)
    # position continuous across segment boundaries
    b = 0.1 * np.arange(1, 20)
    assert np.max(np.abs(c.position(b - 1e-9) - c.position(b + 1e-9))) < 1e-9
    assert np.max(np.abs(c.velocity(b - 1e-9) - c.velocity(b + 1e-9))) < 1e-8
    # hold beyond the commanded horizon
    assert c.position(10.0) == c.applied_position and c.velocity(10.0) == 0.0
    assert c.t_end == pytest.approx(2.0)
    with pytest.raises(ValueError, match="before the end"):
        c.command(0.0, 1.0, 1.1)
    with pytest.raises(ValueError, match="t_end"):
        c.command(0.0, 2.0, 2.0)


def test_controlled_gap_keeps_tracking_and_saturation_and_reset():
    c = ControlledMotion(1.0, 5.0, stroke_limit=0.3)
    assert c.position(0.5) == 0.0  # nothing commanded yet
    c.command(1.0, 0.0, 0.1)
    assert c.last_command_saturated and c.n_saturated == 1 and c.target == 0.3
    c.command(0.3, 1.0, 1.1)  # gap 0.1..1.0 keeps tracking 0.3
    assert c.position(1.0) == pytest.approx(0.3, abs=1e-9)
    assert np.abs(c.history()[1]).max() <= 0.3 + 1e-12
    c.reset()
    assert c.applied_position == 0.0 and c.t_end == 0.0 and c.n_saturated == 0
    assert c.position(0.05) == 0.0


@pytest.mark.parametrize(
    "kwargs, name",
    [(dict(vmax=0.0, amax=1.0), "vmax"), (dict(vmax=1.0, amax=-1.0), "amax"),
     (dict(vmax=1.0, amax=1.0, dt_fine=0.0), "dt_fine"),
     (dict(vmax=1.0, amax=1.0, stroke_limit=0.1, initial_position=0.2), "initial_position")],
)
def test_controlled_validation(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ControlledMotion(**kwargs)


def test_controlled_commands_keep_the_piston_within_its_limits():
    """500 commands of a swinging target (the cost is benchmarks/linear_step.py's: ~0.05-0.1 ms each):
    the piston's speed and acceleration never exceed the limits, its position is continuous."""
    c = ControlledMotion(0.5, 2.0, dt_fine=0.002)
    n = 500
    for k in range(n):
        c.command(0.05 * math.sin(0.3 * k), 0.1 * k, 0.1 * (k + 1))
    t = np.linspace(0.0, 0.1 * n, 20 * n + 1)
    v = np.array([c.velocity(s) for s in t])
    x = np.array([c.position(s) for s in t])
    assert np.max(np.abs(v)) <= 0.5 + 1e-9
    assert np.max(np.abs(np.diff(v))) / (t[1] - t[0]) <= 2.0 * (1 + 1e-6)
    assert np.max(np.abs(np.diff(x))) <= 0.5 * (t[1] - t[0]) + 1e-12
