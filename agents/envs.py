"""Building WaveTank-v0 for the agents: keyword arguments from a config, and the wrappers.

* :class:`RandomTank` draws a new linear tank per episode (domain randomisation of
  the far gauge's gain over Biesel's and of the loss per wavelength).
* :class:`AmplitudeResidual` makes the action a correction to the amplitude of the
  inverse-Biesel stroke, decided once per period from the measured heights.
* :class:`ReferenceClock` appends the phase of a reference oscillator at the
  target period, (sin, cos), and the same two scaled by the target height
  (H* / H_max, the environment's own target scale): the reference wave the
  piston should make, evaluated at the end of the coming control interval
  (the moment the commanded piston position is reached).  The environment's
  observation (gauge history, piston state, target) says how big the waves
  are, but a memoryless policy also has to *make* a periodic motion, and the
  target enters it only as one input among ~40 that a network has to learn
  to multiply with everything else.  With the reference wave it has to learn
  the gain (and the phase) from target height to piston stroke, i.e. the
  inverse transfer function, plus whatever correction the gauge calls for.
  The baselines are given the same information (they are sines of the target
  period with an amplitude set from the target).  With the phase pair alone,
  PPO's policy used one amplitude for every target after 20,000 steps
  (docs/agents.md).  The wrapper changes neither the reward, the action nor
  the dynamics.

The environment draws a new target height per episode itself (its
``target_height_range``, with its ``np_random``), so nothing here does.

The environment is never re-implemented here: ``make_env`` calls
``gymnasium.make("WaveTank-v0", ...)`` with the keyword arguments the
environment accepts (others in the config are reported, not silently dropped).
"""
from __future__ import annotations

import inspect
import math
from typing import Any

import gymnasium as gym
import numpy as np

import wavegym  # noqa: F401  (registers WaveTank-v0)

ENV_ID = "WaveTank-v0"


def env_class():
    from wavegym.env.wave_tank import WaveTankEnv

    return WaveTankEnv


def env_parameters() -> dict[str, inspect.Parameter]:
    """The keyword arguments WaveTank-v0 accepts: ``task`` and every task's constructor's."""
    from wavegym.env.tasks import TASKS, make

    params = dict(inspect.signature(make).parameters)
    for cls in TASKS.values():
        params.update({k: p for k, p in inspect.signature(cls.__init__).parameters.items()
                       if p.kind != inspect.Parameter.VAR_KEYWORD})
    params.pop("kwargs", None)
    return params


def split_env_kwargs(kwargs: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(accepted, unknown) for WaveTankEnv's constructor."""
    params = env_parameters()
    if any(p.kind == inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return dict(kwargs), {}
    ok = {k: v for k, v in kwargs.items() if k in params}
    bad = {k: v for k, v in kwargs.items() if k not in params}
    return ok, bad


def unwrapped_attr(env, *names, default=None):
    """The first of ``names`` that the unwrapped environment has."""
    base = env.unwrapped
    for n in names:
        if hasattr(base, n):
            return getattr(base, n)
    return default


def control_interval(env) -> float:
    dt = unwrapped_attr(env, "control_interval", "dt")
    if dt is None:
        raise AttributeError("WaveTank-v0 exposes neither control_interval nor dt")
    return float(dt)


class ReferenceClock(gym.Wrapper):
    """Observation + [sin(omega t'), cos(omega t'), r sin(omega t'), r cos(omega t')], t' = end of the
    coming control interval, omega = 2 pi / T* (the episode's target period unless ``period`` fixes
    it), r = H* / H_max (target height over the environment's height scale).  ``features`` picks the
    pairs: "phase" (sin, cos) and "reference" (r sin, r cos)."""

    FEATURES = ("phase", "reference")

    def __init__(self, env: gym.Env, period: float | None = None, features=("phase", "reference")):
        super().__init__(env)
        self.features = tuple(features)
        if not self.features or any(f not in self.FEATURES for f in self.features):
            raise ValueError(f"clock features must be a non-empty subset of {self.FEATURES}, got {features!r}")
        #: fixed period (s); None follows the environment's target period of each episode
        self.fixed_period = None if period is None else float(period)
        self.period = self.fixed_period or float(unwrapped_attr(env, "target_period", default=1.0))
        self.omega = 2.0 * math.pi / self.period
        self.dt = control_interval(env)
        box = env.observation_space
        n = 2 * len(self.features)
        low = np.concatenate([box.low.astype(np.float32), np.full(n, -1.0, np.float32)])
        high = np.concatenate([box.high.astype(np.float32), np.full(n, 1.0, np.float32)])
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self._k = 0

    def _clock(self, obs):
        ph = self.omega * (self._k + 1) * self.dt
        s, c = math.sin(ph), math.cos(ph)
        ref = []
        for f in self.features:
            if f == "phase":
                ref += [s, c]
            else:
                base = self.env.unwrapped
                r = min(1.0, float(base.target_height) / float(base.height_scale))
                ref += [r * s, r * c]
        return np.concatenate([np.asarray(obs, dtype=np.float32), np.float32(ref)])

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._k = 0
        if self.fixed_period is None:
            self.period = float(info.get("target_period", unwrapped_attr(self.env, "target_period", default=self.period)))
            self.omega = 2.0 * math.pi / self.period
        return self._clock(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._k += 1
        return self._clock(obs), reward, terminated, truncated, info


# --- domain randomisation of the linear tier -----------------------------------------------------
def _intervals(name: str, spec) -> list[tuple[float, float]]:
    """A number (fixed), [lo, hi] (uniform) or [[lo, hi], ...] (uniform over the union) -> intervals."""
    if isinstance(spec, bool):
        raise ValueError(f"{name} must be a number, [low, high] or a list of [low, high], got {spec!r}")
    if isinstance(spec, (int, float)):
        pairs = [(float(spec), float(spec))]
    else:
        spec = list(spec)
        if spec and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in spec):
            spec = [spec]
        try:
            pairs = [(float(lo), float(hi)) for lo, hi in spec]
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number, [low, high] or a list of [low, high], got {spec!r}") from None
    if not pairs or any(not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi) for lo, hi in pairs):
        raise ValueError(f"{name}: every interval needs finite low <= high, got {spec!r}")
    return pairs


def _draw(rng: np.random.Generator, pairs: list[tuple[float, float]]) -> float:
    """Uniform over the union of the intervals (a degenerate interval is a point mass of weight 1
    when all are points, else weight 0)."""
    widths = np.array([hi - lo for lo, hi in pairs])
    if widths.sum() == 0:
        lo, _ = pairs[int(rng.integers(len(pairs)))]
        return lo
    u = float(rng.uniform(0.0, widths.sum()))
    for (lo, hi), w in zip(pairs, widths):
        if u <= w:
            return lo + u
        u -= w
    return pairs[-1][1]


class RandomTank(gym.Wrapper):
    """A new linear tank at every reset: domain randomisation of the tier's losses.

    The far gauge sees ``gain`` x Biesel's height at the target period, split between a
    paddle gain and a per-wavelength loss over the distance to the gauge:
    ``gain = transfer_gain (1 - loss_per_wavelength)^(x / L)`` (L the wavelength of the
    scene's period).  Each reset draws ``gain`` and ``loss_per_wavelength`` (each a number,
    [low, high] or a list of [low, high] drawn uniformly over their union, so bands can be
    held out of training), sets ``transfer_gain`` from them and rebuilds the tank's filters
    (:meth:`wavegym.models.linear.LinearTank.set_losses`).  Reset options ``tank_gain`` and
    ``loss_per_wavelength`` fix them for that episode (a held-out tank).  The draws use the
    wrapper's own generator, seeded from ``reset(seed=...)``, so the environment's target
    draws are the same as without it.  ``info`` carries ``tank_gain``, ``transfer_gain``
    and ``loss_per_wavelength``.  Only the linear tier has these losses; the SPH tank has
    its own, so the wrapper refuses any other tier.
    """

    OPTIONS = ("tank_gain", "loss_per_wavelength")

    def __init__(self, env: gym.Env, gain=1.0, loss_per_wavelength=0.0):
        super().__init__(env)
        base = env.unwrapped
        if not hasattr(base.model, "set_losses"):
            raise ValueError(f"tank randomisation needs the linear tier (set_losses); this env's tier is {base.tier!r}")
        self.gain_spec = _intervals("gain", gain)
        self.loss_spec = _intervals("loss_per_wavelength", loss_per_wavelength)
        if any(lo <= 0 for lo, _ in self.gain_spec):
            raise ValueError(f"gain must be positive, got {gain!r}")
        if any(lo < 0 or hi >= 1 for lo, hi in self.loss_spec):
            raise ValueError(f"loss_per_wavelength must lie in [0, 1), got {loss_per_wavelength!r}")
        from wavegym import theory

        wavelength = 2 * math.pi / float(theory.wavenumber(base.target_period_default, base.depth))
        #: wavelengths from the piston to the far gauge at the scene's period
        self.wavelengths_to_gauge = float(base.gauge.x) / wavelength
        self._rng = np.random.default_rng()
        self.current: dict[str, float] = {}
        self._applied = None

    def transfer_gain(self, gain: float, loss: float) -> float:
        return float(gain) / (1.0 - float(loss)) ** self.wavelengths_to_gauge

    def reset(self, *, seed=None, options=None):
        from wavegym.models.linear import TankLosses

        options = dict(options or {})
        if seed is not None:
            self._rng = np.random.default_rng([int(seed), 0x7A4C])
        gain = options.pop("tank_gain", None)
        loss = options.pop("loss_per_wavelength", None)
        gain = _draw(self._rng, self.gain_spec) if gain is None else float(gain)
        loss = _draw(self._rng, self.loss_spec) if loss is None else float(loss)
        losses = TankLosses(transfer_gain=self.transfer_gain(gain, loss), loss_per_wavelength=loss)
        if losses != self._applied:
            self.env.unwrapped.model.set_losses(losses)
            self._applied = losses
        self.current = {"tank_gain": gain, "transfer_gain": losses.transfer_gain, "loss_per_wavelength": loss}
        obs, info = self.env.reset(seed=seed, options=options or None)
        return obs, {**info, **self.current}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, **self.current}


# --- the residual policy's action: a correction to the inverse-Biesel stroke --------------------
class AmplitudeResidual(gym.Wrapper):
    """The policy corrects the amplitude of the classical stroke instead of moving the piston itself.

    The piston follows the open-loop inverse-Biesel sine (:class:`agents.baselines.InverseBieselController`:
    amplitude A0 = H* / (2 H/S), ramped in over ``ramp_periods``, within the actuator's limit)
    times a scale ``s = max_scale ** a``, a in [-1, 1] the action: a = 0 is the open-loop
    controller exactly, so an untrained policy (whose actions start near 0) starts as good as
    it.  One decision is held for ``decision_interval`` s (whole control intervals of the
    environment; the scale moves linearly from the last decision's to the new one over the
    interval, so the stroke has no jumps), and the reward is the mean of the environment's
    rewards over it (in [0, 1] like theirs, so the critic's targets stay of order
    1 / (1 - gamma) whatever the interval).  A wave height changes once per period and
    answers a change of stroke a transport delay later, so a decision per period loses
    nothing and shortens the credit-assignment horizon tenfold.

    Observation (float32): ``[H*/H_max, tau, m_1..m_M, c_1..c_M]`` (plus the environment's own
    observation when ``env_observation``): tau = min(t / t_ref, 1) the time since the start
    over the time by which steady waves can have been measured (t_ref = transport delay +
    ramp + the measuring window), m_j = clip(ln(H_measured / H*), -3, 1) the measured height
    (mean zero-up-crossing height of the last ``n_waves`` waves at the far gauge,
    :class:`agents.baselines.GaugeHeight`; -3 while there are none) at the last M decisions,
    c_j the last M actions (ln s / ln max_scale), oldest first, M covering ``history_seconds``.
    With the commands that made the measured waves in view, a policy can infer the tank's
    gain (measured over expected height) and correct for it; ``info["amplitude_scale"]`` and
    ``info["measured_height"]`` report the scale applied and the measurement.

    ``change_penalty`` (default 0) is subtracted from the reward times |a - a_prev|, the
    change of the correction from the last decision (the first decision's change is from 0,
    the open loop): a wave answers a change of stroke only a loop delay later, so a correction
    that keeps moving by a few per cent a period leaves the height wandering around the target
    where a held one would settle; an absolute (not squared) change makes small corrections
    cost as much per unit as large ones.  ``info["action_change"]`` reports |a - a_prev|.
    """

    LOG_FLOOR = -3.0
    LOG_CEIL = 1.0

    def __init__(self, env: gym.Env, decision_interval: float = 0.5, max_scale: float = 2.5,
                 history_seconds: float = 6.0, ramp_periods: float = 2.0, n_waves: int = 2,
                 env_observation: bool = False, change_penalty: float = 0.0):
        from agents.baselines import GaugeHeight, actuator_amplitude_limit

        super().__init__(env)
        base = env.unwrapped
        dt = control_interval(env)
        ratio = float(decision_interval) / dt
        if not (ratio >= 1 and abs(ratio - round(ratio)) < 1e-6):
            raise ValueError(f"decision_interval must be a whole number of control intervals ({dt:g} s), "
                             f"got {decision_interval!r}")
        if not (math.isfinite(max_scale) and max_scale > 1):
            raise ValueError(f"max_scale must be > 1, got {max_scale!r}")
        if not (math.isfinite(change_penalty) and change_penalty >= 0):
            raise ValueError(f"change_penalty must be >= 0, got {change_penalty!r}")
        self.change_penalty = float(change_penalty)
        self.n_inner = int(round(ratio))
        self.decision_interval = self.n_inner * dt
        self.dt = dt
        self.log_scale = math.log(float(max_scale))
        self.ramp_periods = float(ramp_periods)
        self.n_hist = max(1, int(math.ceil(float(history_seconds) / self.decision_interval - 1e-9)))
        self.env_observation = bool(env_observation)
        self._gauge_cls, self._limit = GaugeHeight, actuator_amplitude_limit
        self.n_waves = int(n_waves)
        low = np.concatenate([[0.0, 0.0], np.full(self.n_hist, self.LOG_FLOOR), np.full(self.n_hist, -1.0)])
        high = np.concatenate([[1.0, 1.0], np.full(self.n_hist, self.LOG_CEIL), np.full(self.n_hist, 1.0)])
        if self.env_observation:
            low = np.concatenate([low, env.observation_space.low])
            high = np.concatenate([high, env.observation_space.high])
        self.observation_space = gym.spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        p = base.scene.piston
        self._stroke = p.stroke_limit
        self._limits = (p.stroke_limit, p.velocity_limit, p.acceleration_limit)

    # the open-loop stroke this wrapper scales
    def _setup(self, info) -> None:
        from agents.baselines import biesel_amplitude

        base = self.env.unwrapped
        self.target = float(base.target_height)
        self.period = float(base.target_period)
        self.omega = 2 * math.pi / self.period
        self.a0 = biesel_amplitude(self.target, self.period, base.depth)
        self.a_max = self._limit(self.period, *self._limits)
        self.ramp_time = self.ramp_periods * self.period
        self.gauge = self._gauge_cls(self.period, self.n_waves)
        self.t_ref = float(base.delay) + self.ramp_time + (self.n_waves + 1) * self.period
        self._n_seen = 0
        self._k = 0
        self._a = 0.0
        self._meas = [self.LOG_FLOOR] * self.n_hist
        self._cmd = [0.0] * self.n_hist

    def piston_target(self, t: float, scale: float) -> float:
        """Where the scaled stroke puts the piston at t (m)."""
        from agents.baselines import half_cosine

        return min(scale * self.a0, self.a_max) * half_cosine(t, self.ramp_time) * math.sin(self.omega * t)

    def _measure(self) -> float:
        t, eta = self.env.unwrapped.gauge_series()
        if t.size > self._n_seen:
            self.gauge.append(t[self._n_seen:], eta[self._n_seen:])
            self._n_seen = t.size
        return self.gauge.height

    def _features(self, env_obs) -> np.ndarray:
        base = self.env.unwrapped
        t = self._k * self.decision_interval
        head = [min(1.0, self.target / float(base.height_scale)), min(1.0, t / self.t_ref)]
        out = np.asarray(head + self._meas + self._cmd, dtype=np.float32)
        if self.env_observation:
            out = np.concatenate([out, np.asarray(env_obs, dtype=np.float32)])
        return out

    def _push(self, height: float, a: float) -> None:
        m = math.log(height / self.target) if height > 0 else self.LOG_FLOOR
        self._meas = self._meas[1:] + [min(self.LOG_CEIL, max(self.LOG_FLOOR, m))]
        self._cmd = self._cmd[1:] + [a]

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._setup(info)
        self._measure()
        info = {**info, "amplitude_scale": 1.0, "measured_height": 0.0}
        return self._features(obs), info

    def step(self, action):
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        base = self.env.unwrapped
        s0, s1 = math.exp(self._a * self.log_scale), math.exp(a * self.log_scale)
        total, n, terminated, truncated, info, obs = 0.0, 0, False, False, {}, None
        for i in range(self.n_inner):
            t_next = base.next_step_end
            s = s0 + (s1 - s0) * (i + 1) / self.n_inner
            cmd = np.float32([np.clip(self.piston_target(t_next, s) / self._stroke, -1.0, 1.0)])
            obs, r, terminated, truncated, info = self.env.step(cmd)
            total += float(r)
            n += 1
            if terminated or truncated:
                break
        change = abs(a - self._a)
        self._a = a
        self._k += 1
        height = self._measure()
        self._push(height, a)
        info = {**info, "amplitude_scale": s1, "measured_height": height, "action_change": change}
        reward = total / max(n, 1) - self.change_penalty * change
        return self._features(obs), reward, terminated, truncated, info
