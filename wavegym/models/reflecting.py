"""A linear tank with a reflecting far end, and the AWAS absorber that keeps its paddle from re-reflecting.

The linear tier's tank is open at its far end.  Here a wall at x = L reflects a fraction R of what
reaches it (R = 1: a vertical wall; less: a structure or a beach), and the piston, for the waves that
come back to it, is a wall too (linear theory: the field its motion makes is the generated wave, what
arrives is reflected as from a fixed face).  By images, each probe at x reads

    eta(x, t) = sum_n R^n (F_{2nL + x} + R F_{2(n+1)L - x}) [xi](t),

with F_d the linear tier's causal response at distance d to the piston's history xi, as long as the
last image's wave can have arrived (n up to c0 t_end / 2L, c0 = sqrt(g h) the fastest linear wave).
What arrives back at the paddle is eta_arr(t) = sum_{n >= 1} R^n F_{2nL}[xi](t).

AWAS (after Didier et al. 2012, the absorber of DualSPHysics): the paddle's velocity is the target's
plus a correction from the elevation at its face,

    u = u_target + K (eta_target - eta_face) - (xi - xi_target) / tau,

K = sqrt(g / h) (shallow-water theory: a piston moving at u raises the water at its face by
u sqrt(h / g)); the last term pulls the paddle back toward its target path over tau (a leaky integral
in place of DualSPHysics' threshold-and-ramp drift correction), so a mean error cannot walk it off.
The linear tier has no evanescent near field, so the face gauge is modelled: it reads the paddle's own
rise and the arriving wave doubled by the face, eta_face = u sqrt(h / g) + 2 eta_arr, and the target's
face elevation is u_target sqrt(h / g).  The gauge sees the paddle's velocity at once, so u solves
u_c (1 + K sqrt(h / g)) = -2 K eta_arr - (xi - xi_target) / tau: with K = sqrt(g / h) the paddle
moves at -sqrt(g / h) eta_arr, the velocity of a long wave that cancels the arriving one.  What arrives
is measured one control step late (the servo's delay).  In shallow water that cancels it; at kh = 1
about 1/8 of it is re-reflected (Biesel's H/S over omega sqrt(h/g) is 1.12 there), which frequency-domain
designs (Schaffer & Klopman 2000) remove.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..motion import PistonMotion
from ..probes import PRESSURE, Probe
from ..theory import G, RHO_WATER
from ..wavemodel import Motion, WaveModel
from .linear import DEFAULT_MIN_PERIOD, LinearTank


#: images whose wave the reflections have taken below this fraction are left out
IMAGE_WEIGHT_FLOOR = 1e-6


def image_distances(probes: Sequence[Probe], depth: float, length: float, max_time: float,
                    reflection: float = 1.0, g: float = G) -> list[tuple[int, float, float]]:
    """The images a reflecting tank sums: (probe index, or -1 for the wave arriving back at the paddle,
    distance from the piston (m), weight R^n), each kept while its wave can arrive within ``max_time`` at
    the fastest linear speed sqrt(g h) and the reflections leave it more than IMAGE_WEIGHT_FLOOR."""
    c0 = math.sqrt(g * depth)
    n_max = int(math.ceil(c0 * max_time / (2.0 * length))) + 1
    out = []
    for j, p in enumerate(probes):
        for n in range(n_max + 1):
            for d, power in ((2 * n * length + p.x, n), (2 * (n + 1) * length - p.x, n + 1)):
                if (d / c0 <= max_time + 1e-9 and reflection ** power >= IMAGE_WEIGHT_FLOOR) or n == 0:
                    out.append((j, d, reflection ** power))
    for n in range(1, n_max + 1):
        d = 2 * n * length
        if d / c0 <= max_time + 1e-9 and reflection ** n >= IMAGE_WEIGHT_FLOOR:
            out.append((-1, d, reflection ** n))
    return out


class ReflectingTank(WaveModel):
    """The linear tier with a wall at x = ``length`` reflecting ``reflection`` of the wave (0 to 1).

    ``max_time``: the longest the tank will run (s); it sets how many images are kept.
    ``paddle_arrival`` gives the wave arriving back at the paddle (what an absorber must cancel).
    """

    tier = "linear"

    def __init__(self, probes: Sequence[Probe], depth: float, length: float, max_time: float,
                 reflection: float = 1.0, output_dt: float = 0.02, motion: Optional[Motion] = None,
                 rho: float = RHO_WATER, g: float = G, min_period: float = DEFAULT_MIN_PERIOD):
        super().__init__(probes, depth, output_dt)
        if not (math.isfinite(length) and length > 0):
            raise ValueError(f"length must be positive and finite, got {length!r}")
        if not (math.isfinite(reflection) and 0.0 <= reflection <= 1.0):
            raise ValueError(f"reflection must be in [0, 1], got {reflection!r}")
        if not (math.isfinite(max_time) and max_time > 0):
            raise ValueError(f"max_time must be positive and finite, got {max_time!r}")
        for p in self.probes:
            if not 0.0 < p.x < length:
                raise ValueError(f"probe {p.name!r} at x = {p.x:g} m is outside the tank (0, {length:g}) m")
        self.length, self.reflection, self.max_time = float(length), float(reflection), float(max_time)
        self.g = float(g)
        inner, weights = [], []  # (probe index or -1 for the paddle arrival, weight)
        for j, d, w in image_distances(self.probes, self.depth, self.length, self.max_time, self.reflection, self.g):
            p = self.probes[j] if j >= 0 else None
            name = f"{p.name}_image{len(inner)}" if p is not None else f"paddle_image{len(inner)}"
            inner.append(Probe(name, p.kind, d, p.z) if p is not None else Probe(name, "elevation", d))
            weights.append((j, w))
        n_out = len(self.probes) + 1
        self._weights = np.zeros((len(inner), n_out))
        for i, (j, w) in enumerate(weights):
            self._weights[i, j if j >= 0 else n_out - 1] = w
        with warnings.catch_warnings():  # every image is far from the piston; the warning is for probes near it
            warnings.simplefilter("ignore")
            self._tank = LinearTank(inner, self.depth, output_dt=self.output_dt, motion=motion, rho=rho, g=g,
                                    min_period=min_period)
        # each image of a pressure probe carries the static rho g (h - z); the sum keeps one
        static = np.asarray([rho * g * (self.depth - q.z) if q.kind == PRESSURE else 0.0 for q in inner])
        self._static_out = np.concatenate([[rho * g * (self.depth - p.z) if p.kind == PRESSURE else 0.0
                                            for p in self.probes], [0.0]])
        self._static_in = static
        self.n_images = len(inner)
        self._out = np.empty((1024, n_out))  # the probes' and the paddle's combined readings so far
        self._n_combined = 0

    # --- contract ------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._tank.time

    @property
    def steps(self) -> int:
        return self._tank.steps

    @property
    def piston_position(self) -> float:
        return self._tank.piston_position

    def set_motion(self, motion: Motion) -> None:
        self._tank.set_motion(motion)

    def reset(self) -> None:
        self._tank.reset()
        self._n_combined = 0

    def advance(self, t_end: float) -> None:
        self._tank.advance(t_end)

    def _combined(self) -> tuple[np.ndarray, np.ndarray]:
        """The images summed into the probes' readings, each sample once: a control loop reads the
        record every step, and re-summing all of it would make an episode quadratic in its length."""
        t, v = self._tank.samples()
        n, done = len(t), min(self._n_combined, len(t))
        if self._out.shape[0] < n:
            grown = np.empty((max(n, 2 * self._out.shape[0]), self._out.shape[1]))
            grown[:done] = self._out[:done]
            self._out = grown
        if done < n:
            self._out[done:n] = (v[done:n] - self._static_in) @ self._weights + self._static_out
        self._n_combined = n
        return t, self._out[:n].copy()

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        t, v = self._combined()
        return t, v[:, :-1]

    def paddle_arrival(self) -> tuple[np.ndarray, np.ndarray]:
        """(t, the elevation of the wave arriving back at the paddle): every wall reflection that reached it."""
        t, v = self._combined()
        return t, v[:, -1]

    def last_paddle_arrival(self) -> float:
        """The arriving wave at the last recorded sample (read in place: a control loop asks every step)."""
        rec = self._tank.recorder
        if rec.n == 0:
            return 0.0
        return float((rec.last() - self._static_in) @ self._weights[:, -1])


class StepwisePiston(PistonMotion):
    """A piston whose path is written one control step ahead: position linear between knots."""

    name = "stepwise"

    def __init__(self, dt: float, n_max: int):
        self.dt = float(dt)
        self.x = np.zeros(int(n_max) + 2)
        self.n = 1  # knots 0..n-1 are set; x[0] = 0 at t = 0
        self.t_end = 0.0

    def append(self, x_next: float) -> None:
        self.x[self.n] = x_next
        self.n += 1
        self.t_end = (self.n - 1) * self.dt

    def position(self, t):
        t = np.asarray(t, dtype=float)
        knots = np.arange(self.n) * self.dt
        out = np.interp(t, knots, self.x[: self.n], left=0.0, right=self.x[self.n - 1])
        return out if out.ndim else float(out)

    def velocity(self, t):
        t = np.asarray(t, dtype=float)
        i = np.clip(np.floor(t / self.dt).astype(int), 0, max(self.n - 2, 0))
        v = np.where((t >= 0) & (t < (self.n - 1) * self.dt), (self.x[i + 1] - self.x[i]) / self.dt, 0.0)
        return v if v.ndim else float(v)


@dataclass
class AbsorberRun:
    """What an absorbing (or plain) run of a reflecting tank recorded."""

    t: np.ndarray            # control times (s)
    piston: np.ndarray       # the paddle's position (m)
    target: np.ndarray       # the target path (m)
    face: np.ndarray         # the face gauge's elevation (m), as the module docstring models it
    arrival: np.ndarray      # the wave arriving back at the paddle (m)
    probes_t: np.ndarray
    probes: np.ndarray       # the tank's probes
    saturated: int           # control steps the stroke or speed limit clipped


def face_gauge(depth: float, u: float, arrival: float, g: float = G) -> float:
    """The paddle-face gauge of the linear tier (module docstring): the paddle's own rise u sqrt(h/g)
    and the arriving wave doubled by the face."""
    return u * math.sqrt(depth / g) + 2.0 * arrival


class AWAS:
    """The elevation-feedback absorber: u = u_t + K (eta_t - eta_face) - (xi - xi_t) / tau."""

    def __init__(self, depth: float, gain: Optional[float] = None, drift_time: Optional[float] = 10.0,
                 g: float = G):
        self.depth, self.g = float(depth), float(g)
        self.gain = math.sqrt(self.g / self.depth) if gain is None else float(gain)
        if drift_time is not None and not (math.isfinite(drift_time) and drift_time > 0):
            raise ValueError(f"drift_time must be positive, got {drift_time!r}")
        self.drift_time = drift_time

    def correction(self, arrival: float, xi: float, xi_target: float) -> float:
        """u_c from K (eta_t - eta_face) - (xi - xi_t) / tau, solved with the face seeing u_c at once."""
        pull = 0.0 if self.drift_time is None else (xi - xi_target) / self.drift_time
        return (-2.0 * self.gain * arrival - pull) / (1.0 + self.gain * math.sqrt(self.depth / self.g))


def run_reflecting(tank: ReflectingTank, target: PistonMotion, t_end: float, absorber: Optional[AWAS] = None,
                   control_dt: float = 0.02, stroke_limit: float = math.inf,
                   velocity_limit: float = math.inf) -> AbsorberRun:
    """Drive ``tank`` toward the ``target`` path for ``t_end`` s, with the absorber's correction (none: the
    target path as it is), each control step acting on what was measured at its start."""
    n = int(math.ceil(t_end / control_dt - 1e-9))
    piston = StepwisePiston(control_dt, n)
    tank.set_motion(piston)
    tank.reset()
    ts = np.arange(n + 1) * control_dt
    xi_t = np.asarray(target.position(ts), dtype=float)
    u_t = np.asarray(target.velocity(ts), dtype=float)
    face, arrival = np.zeros(n + 1), np.zeros(n + 1)
    xi, saturated = 0.0, 0
    for k in range(n):
        tank.advance(ts[k])
        arr = tank.last_paddle_arrival()
        arrival[k] = arr
        if absorber is None:
            nxt = float(xi_t[k + 1])  # the target path as it is
        else:
            u = u_t[k] + absorber.correction(arr, xi, xi_t[k])
            if abs(u) > velocity_limit:
                u, saturated = math.copysign(velocity_limit, u), saturated + 1
            nxt = xi + u * control_dt
            if abs(nxt) > stroke_limit:
                nxt, saturated = math.copysign(stroke_limit, nxt), saturated + 1
        face[k] = face_gauge(tank.depth, (nxt - xi) / control_dt, arr, tank.g)
        piston.append(nxt)
        xi = nxt
    tank.advance(ts[n])
    arrival[n] = tank.last_paddle_arrival()
    pt, pv = tank.samples()
    return AbsorberRun(t=ts, piston=piston.x[: n + 1].copy(), target=xi_t, face=face, arrival=arrival,
                       probes_t=pt, probes=pv, saturated=saturated)


@dataclass(frozen=True)
class PaddleReflection:
    """What the paddle sends back of what reaches it, from two or more gauges (Goda & Suzuki; Mansard & Funke)."""

    incident: float          # the incident wave's amplitude at the gauges (m)
    reflected: float         # the wave going back to the paddle (m)
    target: float            # the incident wave the target path alone makes (m)
    incident_error: float    # |incident - target| / target, complex amplitudes
    re_reflection: float     # |incident - target| / |reflected|: 0 a perfect absorber, 1 a fixed wall


def paddle_reflection(run: AbsorberRun, tank: ReflectingTank, target: PistonMotion, gauges: Sequence[int],
                      period: float, t_start: float, t_end: Optional[float] = None) -> PaddleReflection:
    """Separate the gauges' regular wave over [t_start, t_end] and compare its incident part with the
    target's (the open linear tank's response to the target path at the first gauge)."""
    from ..analysis import harmonic_amplitudes, reflection_analysis

    t, v = run.probes_t, run.probes
    xs = [tank.probes[j].x for j in gauges]
    sep = reflection_analysis(t, [v[:, j] for j in gauges], xs, tank.depth, period=period, t_start=t_start,
                              t_end=t_end)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        open_tank = LinearTank([Probe("first", "elevation", xs[0])], tank.depth, output_dt=tank.output_dt,
                               motion=target)
    open_tank.advance(t[-1])
    to, vo = open_tank.samples()
    lo, hi = t_start, (t[-1] if t_end is None else t_end)
    n_periods = int(math.floor((hi - lo) / period + 1e-9))
    keep = (to >= lo) & (to <= lo + n_periods * period + 1e-9)
    z_t = complex(harmonic_amplitudes(to[keep], vo[keep, 0], 2 * math.pi / period, 3)[0])
    z_i = sep.incident * np.exp(1j * sep.incident_phase)
    z_r = sep.reflected * np.exp(1j * sep.reflected_phase)
    return PaddleReflection(incident=sep.incident, reflected=sep.reflected, target=abs(z_t),
                            incident_error=float(abs(z_i - z_t) / abs(z_t)),
                            re_reflection=float(abs(z_i - z_t) / abs(z_r)) if abs(z_r) > 0 else 0.0)
