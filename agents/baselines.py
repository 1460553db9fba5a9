"""The two controllers a wave-tank engineer would use instead of a learned policy.

Both make a regular wave of period ``period`` and steer only its height:

* :class:`InverseBieselController` - open loop.  The piston amplitude comes
  from first-order wave-maker theory, A = H* / (2 (H/S)(kh)) (Biesel's piston
  transfer function, inverted by :func:`wavegym.theory.piston_stroke_for_height`),
  ramped in with a half-cosine.  Exact on the linear tier up to how closely the
  actuator follows the commanded sine; on the SPH tank it misses by whatever
  the tank does that linear theory leaves out (damping at coarse resolution,
  nonlinearity).
* :class:`IntegralHeightController` - feedback.  The same sine, but its
  amplitude is the state of an integrator on the measured height error,
  dA/dt = ki (H* - H_measured), with H_measured the mean zero-up-crossing height of
  the last ``n_waves`` complete waves at the far gauge.  It needs no transfer
  function, only a bound on the plant gain to set ki: the gauge answers a change
  of amplitude a transport delay d = x / cg (plus the measuring window) later,
  and an integrator closed around a pure delay d with loop gain K is stable for
  K d < pi / 2.  With ki = ``kappa`` / (g_max d), g_max = 4 the largest possible
  dH/dA (Biesel's H/S tends to 2 in deep water), K d <= kappa; the default
  kappa = 0.8 stays a factor 2 from the limit for any piston (on the compact
  training scene, H/S = 1.3, K d = 0.52: about 5 % overshoot, within ~1 % of the
  target some 25 s after the waves first reach the gauge).  The amplitude is clipped to
  [0, A_max] (anti-windup), A_max being what the actuator can follow.

Both are written against time and the gauge signal only, not against an
environment: ``target_position(t)`` is where the piston should be at t (m),
``observe(t, eta)`` feeds new gauge samples.  :class:`EnvController` wraps
either one into something that acts in ``WaveTank-v0`` (see ``agents/evaluate.py``).
"""
from __future__ import annotations

import math

import numpy as np

from wavegym import theory
from wavegym.analysis import zero_crossing_waves

#: Largest dH/dA a piston can have: H/S -> 2 in deep water, H = (H/S) 2 A.
PLANT_GAIN_BOUND = 4.0


def actuator_amplitude_limit(period: float, stroke_limit: float, velocity_limit: float | None = None,
                             acceleration_limit: float | None = None, margin: float = 0.95) -> float:
    """Largest sine amplitude (m) of the given period the piston can follow: min(stroke,
    vmax / omega, amax / omega^2), times ``margin``."""
    omega = 2.0 * math.pi / period
    a = float(stroke_limit)
    if velocity_limit is not None:
        a = min(a, velocity_limit / omega)
    if acceleration_limit is not None:
        a = min(a, acceleration_limit / omega ** 2)
    return margin * a


def biesel_amplitude(height: float, period: float, depth: float) -> float:
    """Piston amplitude A = S / 2 (m) that makes a first-order wave of height ``height`` (m)."""
    return 0.5 * float(theory.piston_stroke_for_height(height, period, depth))


def half_cosine(t: float, ramp_time: float) -> float:
    if ramp_time <= 0:
        return 1.0 if t >= 0 else 0.0
    s = min(max(t / ramp_time, 0.0), 1.0)
    return 0.5 * (1.0 - math.cos(math.pi * s))


class GaugeHeight:
    """Rolling wave height at one gauge: mean zero-up-crossing height of the last ``n_waves`` waves.

    Fed sample by sample (or block by block) with :meth:`append`; keeps only the
    last ``window`` seconds.  Reports 0 while the gauge holds fewer than one
    complete wave whose height exceeds ``noise`` (still water, or the waves have
    not arrived yet), so a controller starting from rest sees the true "no waves".
    """

    def __init__(self, period: float, n_waves: int = 2, noise: float = 1e-4):
        self.period = float(period)
        self.n_waves = int(n_waves)
        self.noise = float(noise)
        self.window = (self.n_waves + 2.5) * self.period
        self.reset()

    def reset(self) -> None:
        self._t: list[float] = []
        self._eta: list[float] = []
        self.height = 0.0
        self.n_waves_seen = 0

    def append(self, t, eta) -> float:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        eta = np.atleast_1d(np.asarray(eta, dtype=float))
        self._t.extend(t.tolist())
        self._eta.extend(eta.tolist())
        if not self._t:
            return self.height
        t_min = self._t[-1] - self.window
        k = 0
        while k < len(self._t) and self._t[k] < t_min:
            k += 1
        if k:
            del self._t[:k]
            del self._eta[:k]
        self.height = self._estimate()
        return self.height

    def _estimate(self) -> float:
        if len(self._t) < 4:
            return 0.0
        tt = np.asarray(self._t)
        ee = np.asarray(self._eta)
        if float(np.ptp(ee)) < self.noise:
            self.n_waves_seen = 0
            return 0.0
        waves = zero_crossing_waves(tt, ee, "up")
        # waves much shorter than the period are ripples riding on a wave, not waves
        ok = waves.period > 0.5 * self.period
        heights = waves.height[ok]
        self.n_waves_seen = int(heights.size)
        if heights.size == 0:
            return 0.0
        return float(np.mean(heights[-self.n_waves:]))


class _SineController:
    """A sine of fixed period whose amplitude a subclass decides, ramped in over ``ramp_time``."""

    name = "sine"

    def __init__(self, period: float, depth: float, stroke_limit: float, velocity_limit: float | None = None,
                 acceleration_limit: float | None = None, ramp_periods: float = 2.0):
        self.period = float(period)
        self.depth = float(depth)
        self.omega = 2.0 * math.pi / self.period
        self.ramp_time = float(ramp_periods) * self.period
        self.a_max = actuator_amplitude_limit(self.period, stroke_limit, velocity_limit, acceleration_limit)
        self.target_height = 0.0

    def reset(self, target_height: float) -> None:
        if not (math.isfinite(target_height) and target_height >= 0):
            raise ValueError(f"target height must be finite and >= 0, got {target_height!r}")
        self.target_height = float(target_height)

    @property
    def amplitude(self) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def target_position(self, t: float) -> float:
        """Where the piston should be at time t (m)."""
        return self.amplitude * half_cosine(t, self.ramp_time) * math.sin(self.omega * t)

    def observe(self, t, eta) -> None:
        """New gauge samples (times in s, elevation in m); the open-loop controller ignores them."""


class InverseBieselController(_SineController):
    """Open-loop: A = H* / (2 H/S), the inverse of Biesel's piston transfer function."""

    name = "inverse_biesel"

    def reset(self, target_height: float) -> None:
        super().reset(target_height)
        a = biesel_amplitude(self.target_height, self.period, self.depth)
        self.saturated = a > self.a_max
        self._amplitude = min(a, self.a_max)

    @property
    def amplitude(self) -> float:
        return self._amplitude


class IntegralHeightController(_SineController):
    """Feedback: integral action on the measured far-gauge height, dA/dt = ki (H* - H_measured)."""

    name = "integral_feedback"

    def __init__(self, period: float, depth: float, stroke_limit: float, probe_x: float,
                 velocity_limit: float | None = None, acceleration_limit: float | None = None,
                 ramp_periods: float = 2.0, kappa: float = 0.8, n_waves: int = 2, ki: float | None = None,
                 a_start: float = 0.0):
        super().__init__(period, depth, stroke_limit, velocity_limit, acceleration_limit, ramp_periods)
        cg = float(theory.group_velocity(self.period, self.depth))
        # the loop delay: transport to the gauge plus the half-width of the measuring window
        self.delay = float(probe_x) / cg + 0.5 * (n_waves + 1) * self.period
        self.ki = float(ki) if ki is not None else float(kappa) / (PLANT_GAIN_BOUND * self.delay)
        self.a_start = float(a_start)
        self.gauge = GaugeHeight(self.period, n_waves)
        self._t_last: float | None = None
        self._amplitude = self.a_start

    def reset(self, target_height: float) -> None:
        super().reset(target_height)
        self.gauge.reset()
        self._t_last = None
        self._amplitude = min(self.a_start, self.a_max)

    @property
    def amplitude(self) -> float:
        return self._amplitude

    @property
    def measured_height(self) -> float:
        return self.gauge.height

    def observe(self, t, eta) -> None:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.size == 0:
            return
        self.gauge.append(t, eta)
        t_now = float(t[-1])
        if self._t_last is not None and t_now > self._t_last:
            err = self.target_height - self.gauge.height
            self._amplitude = min(max(self._amplitude + self.ki * err * (t_now - self._t_last), 0.0), self.a_max)
        self._t_last = t_now


def make_baseline(name: str, scene, period: float, **kwargs):
    """Build a baseline controller by name ("inverse_biesel" or "integral_feedback") for a scene
    (a :class:`wavegym.scene.Scene`); the far gauge is the scene's elevation probe farthest from the piston."""
    p = scene.piston
    common = dict(period=period, depth=scene.depth, stroke_limit=p.stroke_limit,
                  velocity_limit=p.velocity_limit, acceleration_limit=p.acceleration_limit)
    if name == InverseBieselController.name:
        return InverseBieselController(**common, **kwargs)
    if name == IntegralHeightController.name:
        return IntegralHeightController(**common, probe_x=far_gauge(scene).x, **kwargs)
    raise ValueError(f"unknown baseline {name!r}; choose inverse_biesel or integral_feedback")


def far_gauge(scene):
    """The scene's elevation probe farthest from the piston."""
    gauges = [q for q in scene.probes if q.kind == "elevation"]
    if not gauges:
        raise ValueError(f"scene {scene.name!r} has no elevation probe")
    return max(gauges, key=lambda q: q.x)


# --- the basin tasks' classical baselines (task="sea_state", task="absorb") ---------------------------
class SeaStateCalibration:
    """The lab's loop for ``task="sea_state"``, one episode per run: play the drive, measure the far
    probe's spectrum over one repeat period once every component has arrived, correct the gains
    (:mod:`wavegym.calibration`), play the corrected drive in the next episode.

    Use an episode of at least :attr:`episode_seconds` (the arrival plus one repeat period).
    """

    name = "calibration"

    def __init__(self, target, depth: float, probe_x: float, dt: float, components: int = 60, seed: int = 0,
                 relax: float = 1.0, min_period: float | None = None):
        from wavegym.calibration import CalibrationDrive, arrival_time, band_top, repeat_period_for
        from wavegym.models.linear import DEFAULT_MIN_PERIOD

        repeat = repeat_period_for(target.tp, dt, components)
        self.drive = CalibrationDrive(target, depth, repeat, ramp_time=3.0 * target.tp, seed=seed,
                                      f_max=band_top(target, DEFAULT_MIN_PERIOD if min_period is None else min_period))
        self.relax = float(relax)
        self.t_measure = arrival_time(self.drive, probe_x)
        self.episode_seconds = self.t_measure + repeat
        self.runs: list = []

    def action(self, env) -> np.ndarray:
        """The drive's position where the next step ends, as a fraction of the stroke."""
        u = env.unwrapped
        return np.array([float(self.drive.position(u.next_step_end)) / u.stroke], dtype=np.float32)

    def correct(self, env):
        """After an episode: measure it and correct the drive for the next; returns the measurement."""
        from wavegym.calibration import corrected_gains, measure

        t, eta = env.unwrapped.gauge_series()
        m = measure(t, eta, self.drive, self.t_measure)
        self.runs.append(m)
        self.drive = self.drive.with_gains(corrected_gains(self.drive, m, self.relax))
        return m


class AWASController:
    """The elevation-feedback absorber for ``task="absorb"``, written against the observation only.

    The paddle follows the target path plus the correction of :class:`wavegym.models.reflecting.AWAS`
    (u_c = -sqrt(g/h) eta_arriving, pulled back to the target path over ``drift_time``), with the
    arriving wave read from the face gauge less the paddle's own rise: (eta_face - u sqrt(h/g)) / 2.
    ``gain`` scales the correction and ``lead`` extrapolates the arriving wave that many control steps
    ahead (both as AWAS at 1 and 0; :class:`agents.absorb.AbsorberTuning` learns them per tank).
    ``absorb=False`` plays the target path alone (the unabsorbed reference).
    """

    name = "awas"

    def __init__(self, env, drift_time: float | None = 10.0, absorb: bool = True, gain: float = 1.0,
                 lead: float = 0.0):
        from wavegym.models.reflecting import AWAS

        u = env.unwrapped
        self.index = u.observation_index
        self.stroke, self.vmax = u.stroke, u.vmax
        self.eta_scale = 0.5 * u.height_scale
        self.dt = u.control_interval
        self.rise = math.sqrt(u.depth / theory.G)
        self.awas = AWAS(u.depth, drift_time=drift_time)
        self.absorb = bool(absorb)
        self.gain, self.lead = float(gain), float(lead)
        self._last_arriving = None

    def action(self, obs) -> np.ndarray:
        i = self.index
        xi_now, xi_next = float(obs[i["target_now"]]) * self.stroke, float(obs[i["target_next"]]) * self.stroke
        if not self.absorb:
            return np.array([xi_next / self.stroke], dtype=np.float32)
        x, u = float(obs[i["piston_position"]]) * self.stroke, float(obs[i["piston_velocity"]]) * self.vmax
        face = float(obs[i["face"]][-1]) * self.eta_scale
        arriving = 0.5 * (face - u * self.rise)
        ahead = arriving if self._last_arriving is None else arriving + self.lead * (arriving - self._last_arriving)
        self._last_arriving = arriving
        target = x + (xi_next - xi_now) + self.gain * self.awas.correction(ahead, x, xi_now) * self.dt
        return np.array([min(1.0, max(-1.0, target / self.stroke))], dtype=np.float32)
