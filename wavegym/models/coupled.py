"""The "coupled" model tier: linear theory carries the wave, SPH resolves only a window.

The linear tier (:class:`~wavegym.models.linear.LinearTank`) runs the whole tank
from the real piston, causally, step by step.  An SPH tank
(:class:`~wavegym.sph.tank.SPHTank`) covers the window [x_in, x_out] of a
:class:`~wavegym.models.window.CoupledWindow`, in its own x (x - x_in):

* **Inflow end: a piston moved by the linear tier's depth-averaged displacement**
  at x_in, X_in(omega) = eta(x_in, omega) / (i k h) (volume flux q = omega eta / k
  of each frequency, divided by h and integrated; X_in -> the real piston's X for
  long waves).  It puts into the window exactly the volume the linear wave carries
  past x_in, so the zone behind it only has to shape the profile, not to make or
  swallow water; a fixed wall would leave the zone to draw each crest's volume from
  its own water, and its forced velocities would push against the wall.
* **Generation zone** [x_in, x_in + relaxation_length] behind it (about one
  wavelength): each fluid particle's velocity is relaxed toward the linear tier's
  depth-resolved u(x, z, t), w(x, z, t) (:class:`~wavegym.models.kinematics.LinearKinematics`,
  Wheeler-stretched above the still water level) at the rate r beta(s),
  beta(s) = (e^(s^3.5) - 1)/(e - 1) rising from 0 at the zone's inner edge to 1 at
  the piston (the weight of Jacobsen et al. 2012, used by Altomare et al. 2018 in
  DualSPHysics): the piston's depth-uniform push becomes the cosh kz profile
  within the zone, and whatever the window reflects back (the obstacle, the
  damping zone) is relaxed away, as the target carries only the incident wave.
  Velocity only: the particles carry the mass, and continuity with the imposed
  velocities gives the elevation; positions and densities are left to SPH.  The
  target carries the return current that cancels its mean volume flux (the
  window is closed, as the tank is), and, where the planner's steepness rule says
  so, the bound second-order terms (Stokes) and the free second harmonic of the
  uncorrected piston (Madsen 1971).
* **Outflow end**: the SPH tank's damping zone and far wall.

SPH starts only at the first output sample at which the linear elevation anywhere
in the generation zone reaches the window's ``start_level``; until then the window
is still water (the settled state, from the cache), and its probes read it.
Probes inside the window read SPH, the others the linear tier
(:attr:`CoupledTank.probe_models`).
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from ..probes import Probe
from ..sph.config import SPHConfig
from ..sph.tank import SPHTank
from ..theory import G, RHO_WATER
from ..wavemodel import Motion, WaveModel
from .kinematics import LinearKinematics, window_stations
from .linear import (DEFAULT_TAPER, FilterHistory, LinearTank, TankLosses, _effective_cutoff, design_filters,
                     response_duration, transfer_on_grid)
from .window import CoupledWindow

#: kinematics samples held (an advance is fed to the SPH window in pieces of at most this many minus 4)
HISTORY = 64
#: leading filter lags carrying less than this fraction of every filter's energy are dropped
LEADING_ENERGY = 1e-12


def _lagrange4(s: float) -> np.ndarray:
    """Cubic Lagrange weights on the nodes 0, 1, 2, 3 at s."""
    s0, s1, s2, s3 = s, s - 1.0, s - 2.0, s - 3.0
    return np.array([-s1 * s2 * s3 / 6.0, s0 * s2 * s3 / 2.0, -s0 * s1 * s3 / 2.0, s0 * s1 * s2 / 6.0])


class InflowPiston:
    """The window's piston: the linear tier's depth-averaged displacement X_in and velocity at x,
    a causal FIR pair of the real piston's history, sampled every ``dt`` (cubic in time between)."""

    def __init__(self, depth: float, x: float, dt: float, min_period: float, taper: float = DEFAULT_TAPER,
                 losses: Optional[TankLosses] = None, history: int = HISTORY, g: float = G):
        self.depth, self.x, self.dt, self.history = float(depth), float(x), float(dt), int(history)
        f_cut = _effective_cutoff(self.dt, min_period)
        gain = 1.0 if losses is None else losses.transfer_gain

        def transfer(f, k):
            eta = transfer_on_grid(f, k, self.x, self.depth, None, RHO_WATER, g, "elevation", losses)
            disp = np.full_like(eta, gain)  # long waves: the real piston's displacement, delayed
            wet = k > 0
            disp[wet] = eta[wet] / (1j * k[wet] * self.depth)
            return np.stack([disp, 2j * np.pi * f * disp])

        taps, _ = design_filters(transfer, self.depth, self.dt, response_duration(self.x, self.depth, f_cut),
                                 f_cut, taper)
        first = _leading_lags(taps.T)
        self._fir = FilterHistory(taps.T[first:], first_lag=first, serial=True)
        self.reset()

    def reset(self) -> None:
        self._fir.reset()
        self._x_ref = None
        self._ring = np.zeros((self.history, 2))

    @property
    def n_samples(self) -> int:
        return self._fir.n_samples

    def push(self, positions: np.ndarray) -> None:
        xs = np.asarray(positions, dtype=float).reshape(-1)
        if xs.size == 0:
            return
        if self._x_ref is None:
            self._x_ref = float(xs[0])
        n0 = self.n_samples
        self._fir.extend(xs - self._x_ref)
        n1 = self.n_samples
        new = self._fir.outputs(np.arange(max(n0, n1 - self.history), n1))
        self._ring = new[-self.history:].copy() if new.shape[0] >= self.history else \
            np.concatenate([self._ring[new.shape[0]:], new])

    def at(self, t: float) -> tuple[float, float]:
        """(X_in, dX_in/dt) at time t (s), from the four held samples about t."""
        newest = self.n_samples - 1
        s = float(t) / self.dt
        j0 = min(int(math.floor(s + 1e-9)) - 1, newest - 3)  # the ring's rows before the first sample are rest
        if newest < 0 or s > newest + 1e-9 or j0 < newest - self.history + 1:
            raise ValueError(f"the inflow piston is not known at t = {t:.6g} s (samples up to "
                             f"{newest * self.dt:.6g} s, {self.history} held)")
        w = _lagrange4(s - j0)
        rows = np.arange(j0, j0 + 4) - (newest - self.history + 1)
        v = w @ self._ring[rows]
        return float(v[0]), float(v[1])


def _leading_lags(taps: np.ndarray) -> int:
    """Lags before the fastest waves arrive carry nothing: the first one any filter needs."""
    e = taps ** 2
    total = np.sum(e, axis=0)
    total[total == 0] = 1.0
    keep = np.any(np.cumsum(e, axis=0) / total > LEADING_ENERGY, axis=1)
    return int(np.argmax(keep)) if np.any(keep) else 0


class _WindowPiston:
    """The SPH window's piston motion on the window's clock (t = 0 when SPH starts)."""

    def __init__(self, tank: "CoupledTank"):
        self.tank = tank

    def position(self, t):
        return self.tank.inflow.at(self.tank.sph_start + float(t))[0] - self.tank._x_in_start

    def velocity(self, t):
        return self.tank.inflow.at(self.tank.sph_start + float(t))[1]


class CoupledTank(WaveModel):
    """The coupled tier: the linear tier over the whole tank, SPH over the window.

    ``CoupledTank(config, window, probes, depth)`` with ``config`` the window's SPH tank (its own x,
    the probes of ``window.sph_probes`` in that order, a generation zone of ``window.relaxation_length``)
    and ``probes`` all the scene's probes (tank x); then ``set_motion`` / ``advance`` / ``samples`` as
    every tier.  ``backend`` and ``cache_dir`` go to the SPH tank; ``losses`` to the linear tier and the
    inflow alike.
    """

    tier = "coupled"

    def __init__(self, config: SPHConfig, window: CoupledWindow, probes: Sequence[Probe], depth: float,
                 motion: Optional[Motion] = None, backend: str = "cpu", cache_dir=None,
                 losses: Optional[TankLosses] = None, g: float = G):
        super().__init__(probes, depth, config.output_dt)
        self.window = w = window
        names = [p.name for p in self.probes]
        local = [p.name for p in config.probes]
        if tuple(local) != tuple(w.sph_probes):
            raise ValueError(f"the window tank's probes {local} are not the window's SPH probes {list(w.sph_probes)}")
        if abs(config.length - w.length) > 1e-9 * w.length or abs(config.relaxation_length - w.relaxation_length) > 1e-9:
            raise ValueError("the window tank's length or generation zone is not the window's")
        ratio = self.output_dt / w.kinematics_dt
        if abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(f"kinematics_dt {w.kinematics_dt:g} s must divide output_dt {self.output_dt:g} s")
        self._j_sph = np.array([names.index(n) for n in w.sph_probes], dtype=np.int64)
        #: per probe, the tier it reads
        self.probe_models = {n: ("sph" if n in w.sph_probes else "linear") for n in names}
        self.linear = LinearTank(self.probes, depth, output_dt=self.output_dt, motion=motion, losses=losses, g=g)
        spacing = min(w.station_spacing, w.relaxation_length / 3.0)
        self.kinematics = LinearKinematics(
            depth, window_stations(w.x_in, w.zone_end, spacing), w.z_levels, w.kinematics_dt,
            min_period=w.min_period, losses=losses, second_order_period=w.period, bound_terms=w.second_order,
            return_current=True, history=HISTORY, g=g)
        self.inflow = InflowPiston(depth, w.x_in, w.kinematics_dt, w.min_period, losses=losses, g=g)
        self.sph = SPHTank(config, motion=_WindowPiston(self), backend=backend, cache_dir=cache_dir)
        self.sph.relaxation_source = self._targets
        self.config = config
        self.backend = self.sph.backend
        self.motion = motion
        self._feed_step = (HISTORY - 8) * w.kinematics_dt
        self._still = None
        self.reset_clock()

    # --- the contract -------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._time

    @property
    def steps(self) -> int:
        return self.sph.steps

    @property
    def n_particles(self) -> int:
        return self.sph.n_particles

    @property
    def piston_position(self) -> float:
        return self.linear.piston_position

    @property
    def settled(self) -> bool:
        return self.sph.settled

    @property
    def started(self) -> bool:
        """Whether the SPH window has started (the wave has reached its generation zone)."""
        return self.sph_start is not None

    def settle(self) -> None:
        self.sph.settle()

    def set_motion(self, motion: Motion) -> None:
        self.linear.set_motion(motion)
        self.motion = motion

    def reset_clock(self) -> None:
        self._time = 0.0
        self.sph_start: Optional[float] = None
        self._x_in_start = 0.0
        self._j_next = 0  # next output sample to check for the start
        self.recorder.clear()

    def reset(self) -> None:
        self.linear.reset()
        self.kinematics.reset()
        self.inflow.reset()
        self.sph.reset()
        self._still = self.sph.read_probes()
        self.reset_clock()

    def advance(self, t_end: float) -> None:
        t_end = float(t_end)
        if not math.isfinite(t_end):
            raise ValueError(f"t_end must be finite, got {t_end!r}")
        if t_end < self._time - 1e-12:
            raise ValueError(f"cannot advance backwards: t_end = {t_end} < time = {self._time}")
        if self._still is None:
            self.sph.reset()  # settles (or loads the settled state) the first time
            self._still = self.sph.read_probes()
        self.linear.advance(t_end)
        while self._time < t_end - 1e-12:
            t_sub = min(t_end, self._time + self._feed_step)
            self._feed(t_sub)
            if self.sph_start is None:
                self._check_start(t_sub)
            if self.sph_start is not None:
                self.sph.advance(t_sub - self.sph_start)
            self._time = t_sub
        self._time = max(self._time, t_end)
        self._record()

    # --- internals ------------------------------------------------------------------
    def _feed(self, t: float) -> None:
        """The real piston's positions up to t (and the sample at or after it: an advance may end between
        samples, and the window's piston is interpolated there) into the kinematics and the inflow piston."""
        dt = self.window.kinematics_dt
        n_need = int(math.ceil(t / dt - 1e-9)) + 1
        n_have = self.kinematics.n_samples
        if n_need <= n_have:
            return
        times = np.arange(n_have, n_need) * dt
        if self.motion is None:
            xs = np.full(times.size, self.linear.piston_position)
        else:
            xs = np.asarray(self.motion.position(times), dtype=float).reshape(times.size)
            if not np.all(np.isfinite(xs)):
                raise ValueError(f"the piston motion returned a non-finite position near t = {times[0]:.4f} s")
        self.kinematics.push(xs)
        self.inflow.push(xs)

    def _check_start(self, t: float) -> None:
        """Start SPH at the first output sample up to t at which the zone's linear elevation reaches start_level."""
        last = int(math.floor(t / self.output_dt + 1e-9))
        for j in range(self._j_next, last + 1):
            tj = j * self.output_dt
            if np.max(np.abs(self.kinematics.nodes(tj)["eta"])) >= self.window.start_level:
                self.sph_start = tj
                self._x_in_start = self.inflow.at(tj)[0]
                return
        self._j_next = last + 1

    def _targets(self, x: np.ndarray, z: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The generation zone's target velocities at window positions (x, z) and window time t."""
        w = self.window
        tk = min(self.sph_start + t, self.kinematics.time)
        s = self.kinematics.at(w.x_in + np.clip(x, 0.0, w.relaxation_length), np.maximum(z, 0.0), tk)
        return s.u, s.w

    def _record(self) -> None:
        """The samples both tiers have: the linear tier's row with the window's probes from SPH."""
        t_lin, v_lin = self.linear.recorder.times(), self.linear.recorder.values()
        j_start = None if self.sph_start is None else int(round(self.sph_start / self.output_dt))
        n_sph = self.sph.recorder.n
        v_sph = self.sph.recorder.values() if n_sph else None
        for j in range(self.recorder.n, t_lin.size):
            row = v_lin[j].copy()
            if j_start is None or j < j_start:
                row[self._j_sph] = self._still
            elif j - j_start < n_sph:
                row[self._j_sph] = v_sph[j - j_start]
            else:
                break
            self.recorder.append(t_lin[j], row)

    # --- inspection -------------------------------------------------------------------
    def particles(self) -> dict:
        """The window's particles (tank x), ordered by id."""
        p = self.sph.particles()
        p["x"] = p["x"] + self.window.x_in
        return p

    @property
    def warnings(self) -> list:
        return self.sph.warnings

    def memory_bytes(self) -> int:
        return self.sph.memory_bytes()

    def synchronize(self) -> None:
        self.sph.synchronize()
