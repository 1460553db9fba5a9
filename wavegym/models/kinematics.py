"""Depth-resolved linear kinematics over a window of the tank, causal and step by step.

The linear tier (:mod:`wavegym.models.linear`) gives, per angular frequency
omega > 0 and unit piston displacement X(omega) (e^{+i omega t} convention, z up
from the bottom, k the finite-depth wavenumber),

    eta(x, omega)    = i (H/S)(kh) e^{-ikx} L(omega, x) X(omega)
    u(x, z, omega)   = omega cosh(kz) / sinh(kh)        eta(x, omega)
    w(x, z, omega)   = i omega sinh(kz) / sinh(kh)      eta(x, omega)
    p(x, z, omega)   = rho g cosh(kz) / cosh(kh)        eta(x, omega)

with L the optional losses (:class:`~wavegym.models.linear.TankLosses`).
:class:`LinearKinematics` turns each of these, on a grid of stations x_i (uniform,
about L/16 apart) and heights z_j (Chebyshev-Lobatto levels over [0, h] by
default), into a causal FIR filter of the piston history - the same design as the
linear tier's probes (:func:`~wavegym.models.linear.design_filters`) - and
evaluates the bank each time a piston sample arrives.  Between the nodes it
interpolates: cubic Lagrange in x (error ~(k dx)^4 / 40, 6e-4 at dx = L/16),
barycentric polynomial in z (spectral on Chebyshev levels), cubic Lagrange in
time over the last four samples (no look-ahead: a query at t needs the piston
only up to the first sample at or after t).

Above the still water level linear theory has no answer; three choices:

* ``"wheeler"`` (default; Wheeler 1970): the profile is stretched over the
  actual depth, z_s = h z / (h + eta).  Bounded, and at the linear surface
  z = h + eta in crest and trough alike w equals d eta / dt, so particles there
  follow the surface to first order.  Its mean volume flux is tanh(kh)/(kh) of
  the Stokes drift (a second-order deficit; see ``return_current``).
* ``"constant"``: u, w above z = h are their values at z = h; below, the profile
  at the true z.  Carries the full Stokes-drift flux, but under a trough w at the
  surface lags d eta / dt by a factor 1 - O(k eta).
* ``"extrapolate"``: first-order Taylor expansion above z = h,
  u(h) + (z - h) dw/dx, w(h) - (z - h) du/dx (irrotational, divergence-free).

Second order for regular waves (``second_order_period=T``), narrow-band about the
carrier omega = 2 pi / T: with zeta = eta1 + i H[eta1] the analytic first-order
elevation (a causal FIR pair per station; zeta = a e^{i(omega t - kx)} for a steady
wave, its slowly varying envelope on a ramp),

    eta2 = k cosh kh (2 + cosh 2kh) / (4 sinh^3 kh)  Re zeta^2      (Stokes bound)
    u2   = (3/4) omega k cosh(2kz) / sinh^4 kh        Re zeta^2
    w2   = -(3/4) omega k sinh(2kz) / sinh^4 kh       Im zeta^2

plus, with ``piston_free_wave`` (default), the free second harmonic an
uncorrected sinusoidal piston also emits (Madsen 1971,
:func:`~wavegym.theory.spurious_second_harmonic`): the linear wave of minus
Madsen's correction stroke, X2(t) = C 2 X V / omega = (C / omega) d(X^2)/dt with
C = X2 / A^2, i.e. a causal FIR of the squared piston history with the transfer
-(C / omega) i omega' eta(x, omega') (high-passed below omega), which travels at
the group velocity of 2 omega, k2 with (2 omega)^2 = g k2 tanh(k2 h).  With a
corrected piston the stroke's own X2 wave cancels it, as in the tank.
``return_current`` adds the depth-uniform Eulerian current that cancels the mean
volume flux of the imposed field (for a closed window: no set-up); with
``bound_terms=False`` the carrier only sizes that current and the field stays
first order.
"""
from __future__ import annotations

import math
import time as _time
import warnings
from typing import NamedTuple, Sequence

import numpy as np

from ..theory import (
    G,
    RHO_WATER,
    dynamic_pressure_factor_kz,
    madsen_piston_correction,
    piston_transfer_kh,
    stokes_bound_harmonic_kh,
    stokes_bound_velocity_factors_kz,
    velocity_factors_kz,
    wavenumber,
)
from .linear import (
    DEFAULT_MIN_PERIOD,
    DEFAULT_TAPER,
    FilterHistory,
    TankLosses,
    _effective_cutoff,
    _losses,
    design_filters,
    response_duration,
    transfer_on_grid,
)
from ..wavemodel import Motion

#: How the profiles continue above the still water level.
ABOVE_STILL_WATER = ("wheeler", "constant", "extrapolate")
#: Leading filter lags whose cumulative energy stays below this fraction in every filter are dropped.
LEADING_ENERGY = 1e-12


class KinematicsSample(NamedTuple):
    """Linear-theory fields at query points: eta (m) at x, u, w (m/s) at (x, z),
    p the first-order dynamic pressure (Pa, None unless the source was built with pressure=True)."""

    eta: np.ndarray
    u: np.ndarray
    w: np.ndarray
    p: np.ndarray | None


def chebyshev_levels(depth: float, n: int) -> np.ndarray:
    """n Chebyshev-Lobatto heights over [0, depth], bed and still water level included,
    denser near both ends (where cosh kz curves most and the bed layer sits)."""
    if int(n) != n or n < 2:
        raise ValueError(f"the number of z levels must be an integer >= 2, got {n!r}")
    j = np.arange(int(n))
    return 0.5 * depth * (1.0 - np.cos(np.pi * j / (n - 1)))


def window_stations(x_in: float, x_out: float, spacing: float) -> np.ndarray:
    """Uniform stations covering [x_in, x_out] at most ``spacing`` apart (at least 4)."""
    if not (math.isfinite(x_in) and math.isfinite(x_out) and x_out > x_in >= 0):
        raise ValueError(f"the window must satisfy 0 <= x_in < x_out, got [{x_in!r}, {x_out!r}]")
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be positive and finite, got {spacing!r}")
    n = max(4, int(math.ceil((x_out - x_in) / spacing - 1e-9)) + 1)
    return np.linspace(x_in, x_out, n)


def _barycentric_weights(nodes: np.ndarray) -> np.ndarray:
    diff = nodes[:, None] - nodes[None, :]
    np.fill_diagonal(diff, 1.0)
    w = 1.0 / np.prod(diff, axis=1)
    return w / np.max(np.abs(w))


def _barycentric(z: np.ndarray, nodes: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(N, n) interpolation weights of the polynomial through ``nodes`` at the points z."""
    diff = z[:, None] - nodes[None, :]
    hit = diff == 0.0
    diff[hit] = 1.0
    b = weights[None, :] / diff
    rows = np.any(hit, axis=1)
    b[rows] = hit[rows].astype(float)
    return b / np.sum(b, axis=1, keepdims=True)


def _lagrange4(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Lagrange weights (N, 4) on nodes 0, 1, 2, 3 at s, and their derivatives d/ds."""
    s0, s1, s2, s3 = s, s - 1.0, s - 2.0, s - 3.0
    w = np.stack([-s1 * s2 * s3 / 6.0, s0 * s2 * s3 / 2.0, -s0 * s1 * s3 / 2.0, s0 * s1 * s2 / 6.0], axis=-1)
    dw = np.stack([
        -(s2 * s3 + s1 * s3 + s1 * s2) / 6.0,
        (s2 * s3 + s0 * s3 + s0 * s2) / 2.0,
        -(s1 * s3 + s0 * s3 + s0 * s1) / 2.0,
        (s1 * s2 + s0 * s2 + s0 * s1) / 6.0,
    ], axis=-1)
    return w, dw


class LinearKinematics:
    """Linear eta(x, t), u(x, z, t), w(x, z, t) (and p) over a window, from the piston history.

    ``LinearKinematics(depth, x_stations, z_levels, dt)`` then :meth:`push` the
    piston displacement sampled every ``dt`` from t = 0 (or :meth:`follow` a
    :class:`~wavegym.wavemodel.Motion`), and :meth:`at` (x, z, t) for any points
    inside the window and any t back to ``history`` samples before the newest
    (keep ``history`` above the samples of one environment step plus 4).

    * ``x_stations``: uniform, increasing, at least 4 (:func:`window_stations`).
      Cubic interpolation keeps a wave of length L within 6e-4 at L/16: use L(T)/16
      for a regular wave (L(T/2)/16 with second order), L(min_period)/8 for a sea
      (the taper starts at 0.7 / min_period), with ``min_period`` the shortest
      period the SPH window resolves.
    * ``z_levels``: a number of Chebyshev-Lobatto levels (:func:`chebyshev_levels`)
      or increasing heights from 0 to ``depth``.
    * ``dt``: the filters' sample step; the time interpolation is cubic, within
      ~1e-4 of the amplitude for dt <= T/40 (0.03 s at T = 1.15 s).
    * ``min_period``, ``max_period``, ``taper``, ``losses``: as in
      :class:`~wavegym.models.linear.LinearTank` (the same band and losses give the
      same eta as its probes).
    * ``above_still_water``: "wheeler", "constant" or "extrapolate" (module docstring).
    * ``second_order_period``: the period of a regular wave whose second-order
      bound terms are added; ``piston_free_wave``: with it, the free second harmonic
      of an uncorrected piston; ``return_current``: the mean current cancelling the
      field's mean volume flux; ``bound_terms=False``: the period is only the
      carrier of that current (no second-order terms, no free harmonic).
    * ``pressure``: also filter the dynamic pressure.

    The cost of an update is one product of the last n_taps piston samples with an
    (n_taps, n_nodes) matrix, n_nodes = n_x (1 + 2 n_z [+ n_z]) [+ n_x] [+ 2 n_x];
    ``filter_info`` has the sizes and the design diagnostics.
    """

    def __init__(
        self,
        depth: float,
        x_stations: Sequence[float],
        z_levels: int | Sequence[float] = 10,
        dt: float = 0.02,
        *,
        min_period: float = DEFAULT_MIN_PERIOD,
        max_period: float | None = None,
        taper: float = DEFAULT_TAPER,
        losses: TankLosses | None = None,
        above_still_water: str = "wheeler",
        second_order_period: float | None = None,
        piston_free_wave: bool = True,
        return_current: bool = False,
        bound_terms: bool = True,
        pressure: bool = False,
        history: int = 16,
        rho: float = RHO_WATER,
        g: float = G,
    ):
        t_start = _time.perf_counter()
        self.depth = float(depth)
        if not (math.isfinite(self.depth) and self.depth > 0):
            raise ValueError(f"depth must be positive and finite, got {depth!r}")
        for name, v in (("dt", dt), ("min_period", min_period), ("rho", rho), ("g", g)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v!r}")
        if max_period is not None and not (math.isfinite(max_period) and max_period > 2 * min_period):
            raise ValueError(f"max_period must be finite and above 2 min_period, got {max_period!r}")
        if not 0 < taper < 1:
            raise ValueError(f"taper must be in (0, 1), got {taper!r}")
        if above_still_water not in ABOVE_STILL_WATER:
            raise ValueError(f"above_still_water must be one of {ABOVE_STILL_WATER}, got {above_still_water!r}")
        if int(history) != history or history < 4:
            raise ValueError(f"history must be an integer >= 4 samples, got {history!r}")
        _losses(losses)
        self.dt, self.min_period, self.max_period, self.taper = float(dt), float(min_period), max_period, float(taper)
        self.losses, self.above_still_water, self.pressure = losses, above_still_water, bool(pressure)
        self.rho, self.g, self.history = float(rho), float(g), int(history)

        x = np.asarray(x_stations, dtype=float)
        if x.ndim != 1 or x.size < 4 or not np.all(np.isfinite(x)):
            raise ValueError(f"x_stations must be at least 4 finite positions, got {x_stations!r}")
        dx = float(x[1] - x[0])
        if dx <= 0 or np.max(np.abs(np.diff(x) - dx)) > 1e-9 * max(dx, 1.0):
            raise ValueError("x_stations must be uniformly spaced and increasing")
        if x[0] < 0:
            raise ValueError(f"x_stations must lie downstream of the piston (x >= 0), got x = {x[0]!r}")
        if x[0] < 2 * self.depth:
            warnings.warn(f"the window starts at x = {x[0]:g} m, within two depths of the piston, where the "
                          f"evanescent modes the linear tier ignores still matter", stacklevel=2)
        self.x_stations, self.dx = x, dx

        if np.ndim(z_levels) == 0:
            zl = chebyshev_levels(self.depth, z_levels)
        else:
            zl = np.asarray(z_levels, dtype=float)
            if zl.ndim != 1 or zl.size < 2 or np.any(np.diff(zl) <= 0):
                raise ValueError(f"z_levels must be increasing heights, got {z_levels!r}")
            if abs(zl[0]) > 1e-12 * self.depth or abs(zl[-1] - self.depth) > 1e-12 * self.depth:
                raise ValueError(f"z_levels must run from the bottom 0 to the still water level {self.depth}, "
                                 f"got {zl[0]!r} .. {zl[-1]!r}")
            zl = zl.copy()
            zl[0], zl[-1] = 0.0, self.depth
        self.z_levels = zl
        self._bary = _barycentric_weights(zl)

        f_cut = _effective_cutoff(self.dt, self.min_period)
        self.f_cut = f_cut
        self.second_order_period = None if second_order_period is None else float(second_order_period)
        self.bound_terms = bool(bound_terms) and self.second_order_period is not None
        self.piston_free_wave = bool(piston_free_wave) and self.bound_terms
        self.return_current = bool(return_current)
        if self.return_current and self.second_order_period is None:
            raise ValueError("return_current needs second_order_period (the carrier of the regular wave)")
        if self.second_order_period is not None:
            Tc = self.second_order_period
            if not (math.isfinite(Tc) and Tc > 0):
                raise ValueError(f"second_order_period must be positive and finite, got {second_order_period!r}")
            if self.bound_terms and 2.0 / Tc > (1.0 - self.taper) * f_cut:
                raise ValueError(f"the second harmonic of T = {Tc:g} s (period {Tc / 2:g} s) lies above the band "
                                 f"kept (flat up to {(1 - self.taper) * f_cut:.3g} Hz): lower min_period or dt")
            self._omega_c = 2 * math.pi / Tc
            self._k_c = float(wavenumber(Tc, self.depth, self.g))
            kh = self._k_c * self.depth
            self._b_eta = self._k_c * float(stokes_bound_harmonic_kh(kh))
            self._k2 = float(wavenumber(Tc / 2.0, self.depth, self.g))

        nx, nz = x.size, zl.size
        self._slices = {}
        layout = [("eta", nx)]
        if self.second_order_period is not None:
            layout.append(("eta_q", nx))
        layout += [("u", nx * nz), ("w", nx * nz)]
        if self.pressure:
            layout.append(("p", nx * nz))
        start = 0
        for name, n in layout:
            self._slices[name] = slice(start, start + n)
            start += n
        self.n_nodes = start

        duration = response_duration(float(x[-1]), self.depth, f_cut, self.max_period, self.g)
        U_rows = None

        def station_rows(f, k, xi):
            nonlocal U_rows
            if U_rows is None:
                omega = 2 * np.pi * f
                U, W = velocity_factors_kz(omega, k[None, :], self.depth, zl[:, None])
                U_rows = [np.asarray(U), 1j * np.asarray(W)]
                if self.pressure:
                    U_rows.append(self.rho * self.g * np.asarray(dynamic_pressure_factor_kz(k[None, :], self.depth,
                                                                                           zl[:, None])))
            eta = transfer_on_grid(f, k, xi, self.depth, None, self.rho, self.g, "elevation", losses)
            rows = [eta[None, :]]
            if self.second_order_period is not None:
                rows.append(-1j * eta[None, :])
            rows += [r * eta[None, :] for r in U_rows]
            return np.concatenate(rows, axis=0)

        per_station, diags = [], []
        for xi in x:
            taps, diag = design_filters(lambda f, k: station_rows(f, k, xi), self.depth, self.dt, duration, f_cut,
                                        self.taper, self.max_period, self.g)
            per_station.append(taps)
            diags.append(diag)
        m = per_station[0].shape[1]
        taps = np.empty((m, self.n_nodes))
        cols = self._columns(nx, nz)
        for i, block in enumerate(per_station):
            taps[:, cols[i]] = block.T
        first = self._leading_lags(taps)
        self._fir = FilterHistory(taps[first:], first_lag=first, serial=True)
        info = {
            "stations": nx, "levels": nz, "nodes": self.n_nodes, "taps": m - first, "first_lag": first,
            "duration": duration, "f_cut": f_cut,
            "acausal": float(max(np.max(d["acausal"]) for d in diags)),
            "truncated": float(max(np.max(d["truncated"]) for d in diags)),
        }

        self._free = None
        if self.piston_free_wave:
            self._free = self._design_free_wave(duration)
            info["free_wave_taps"] = self._free.n_taps
            info["free_wave_nodes"] = self._free.n_out
        info["design_s"] = _time.perf_counter() - t_start
        self.filter_info = info
        self.reset()

    # --- design -------------------------------------------------------------------
    def _columns(self, nx: int, nz: int) -> list[np.ndarray]:
        """Node columns of station i in the order station_rows builds them."""
        out = []
        for i in range(nx):
            c = [np.array([self._slices["eta"].start + i])]
            if "eta_q" in self._slices:
                c.append(np.array([self._slices["eta_q"].start + i]))
            for name in ("u", "w", "p"):
                if name in self._slices:
                    c.append(self._slices[name].start + i * nz + np.arange(nz))
            out.append(np.concatenate(c))
        return out

    @staticmethod
    def _leading_lags(taps: np.ndarray) -> int:
        """Lags before the fastest waves arrive carry nothing; drop those no filter needs."""
        e = taps ** 2
        total = np.sum(e, axis=0)
        total[total == 0] = 1.0
        frac = np.cumsum(e, axis=0) / total
        keep = np.any(frac > LEADING_ENERGY, axis=1)
        return int(np.argmax(keep)) if np.any(keep) else 0

    def _design_free_wave(self, duration: float) -> FilterHistory:
        Tc, omega = self.second_order_period, self._omega_c
        kh = self._k_c * self.depth
        a_per_A = float(piston_transfer_kh(kh))
        # C = X2 / A^2 from Madsen with H = 2 m1 A; the free wave is minus the X2 stroke's wave
        c_madsen = float(madsen_piston_correction(2.0 * a_per_A, Tc, self.depth, self.g))
        scale = -c_madsen / omega

        def rows(f, k, xi):
            eta = transfer_on_grid(f, k, xi, self.depth, None, self.rho, self.g, "elevation", self.losses)
            r = scale * 1j * 2 * np.pi * f * eta
            return np.stack([r, -1j * r])

        nx = self.x_stations.size
        blocks = []
        for xi in self.x_stations:
            taps, _ = design_filters(lambda f, k: rows(f, k, xi), self.depth, self.dt,
                                     duration + 6.0 * Tc, self.f_cut, self.taper, Tc, self.g)
            blocks.append(taps)
        m = blocks[0].shape[1]
        taps = np.empty((m, 2 * nx))
        for i, b in enumerate(blocks):
            taps[:, i] = b[0]
            taps[:, nx + i] = b[1]
        first = self._leading_lags(taps)
        return FilterHistory(taps[first:], first_lag=first, serial=True)

    # --- feeding the piston --------------------------------------------------------
    def reset(self) -> None:
        """Back to still water before t = 0: no samples."""
        self._fir.reset()
        if self._free is not None:
            self._free.reset()
        self._x_ref = None
        self._ring = np.zeros((self.history, self.n_nodes))
        self._ring_free = None if self._free is None else np.zeros((self.history, self._free.n_out))
        self.update_seconds = 0.0
        self.updates = 0

    @property
    def n_samples(self) -> int:
        """Piston samples pushed (the newest is at t = (n_samples - 1) dt)."""
        return self._fir.n_samples

    @property
    def time(self) -> float:
        """Time of the newest sample (s); -dt before any."""
        return (self.n_samples - 1) * self.dt

    def push(self, positions) -> None:
        """Append piston displacements sampled at the next sample times n dt, n = n_samples, ...

        The first sample is the rest position: only motion relative to it makes waves.
        """
        t0 = _time.perf_counter()
        xs = np.asarray(positions, dtype=float).reshape(-1)
        if xs.size == 0:
            return
        if not np.all(np.isfinite(xs)):
            bad = int(np.flatnonzero(~np.isfinite(xs))[0])
            raise ValueError(f"piston position at sample {self.n_samples + bad} is not finite: {float(xs[bad])!r}")
        if self._x_ref is None:
            self._x_ref = float(xs[0])
        rel = xs - self._x_ref
        n0 = self.n_samples
        self._fir.extend(rel)
        n1 = self.n_samples
        idx = np.arange(max(n0, n1 - self.history), n1)  # older outputs would leave the ring unread
        self._ring = self._roll_in(self._ring, self._fir.outputs(idx), n1 - n0)
        if self._free is not None:
            self._free.extend(rel * rel)
            self._ring_free = self._roll_in(self._ring_free, self._free.outputs(idx), n1 - n0)
        self.update_seconds += _time.perf_counter() - t0
        self.updates += 1

    @staticmethod
    def _roll_in(ring: np.ndarray, new: np.ndarray, n_new: int) -> np.ndarray:
        if n_new >= ring.shape[0]:
            return new[-ring.shape[0]:].copy()
        return np.concatenate([ring[n_new:], new])

    def follow(self, motion: Motion, t_end: float) -> None:
        """Push ``motion``'s positions at every sample time up to t_end (s)."""
        n_need = int(math.floor(float(t_end) / self.dt + 1e-9)) + 1
        if n_need > self.n_samples:
            times = np.arange(self.n_samples, n_need) * self.dt
            self.push(np.asarray(motion.position(times), dtype=float).reshape(times.size))

    # --- evaluation -----------------------------------------------------------------
    def _time_weights(self, t: float | None) -> tuple[np.ndarray, np.ndarray]:
        """Ring rows and cubic Lagrange weights for time t (None: the newest sample)."""
        n = self.n_samples
        if n == 0:
            raise ValueError("no piston samples yet: push() or follow() first")
        newest = n - 1
        if t is None:
            return np.array([self.history - 1]), np.ones(1)
        s = float(t) / self.dt
        if not math.isfinite(s):
            raise ValueError(f"t must be finite, got {t!r}")
        if s > newest + 1e-9:
            raise ValueError(f"t = {t} s is after the newest piston sample ({newest * self.dt:.6g} s): "
                             f"push the piston up to t first (no look-ahead)")
        j = min(int(math.floor(s + 1e-9)), newest)
        j0 = min(j - 1, newest - 3)  # centred stencil j-1..j+2 where held, else the newest four
        if j0 < newest - self.history + 1:
            raise ValueError(f"t = {t} s is older than the {self.history} samples held "
                             f"(back to {(newest - self.history + 1) * self.dt:.6g} s)")
        w, _ = _lagrange4(np.array([s - j0]))
        rows = np.arange(j0, j0 + 4) - (newest - self.history + 1)
        return rows, w[0]

    def nodes(self, t: float | None = None) -> dict:
        """The node values at time t: eta (n_x,), u, w (and p) (n_x, n_z), first order."""
        rows, w = self._time_weights(t)
        v = w @ self._ring[rows]
        nx, nz = self.x_stations.size, self.z_levels.size
        out = {"eta": v[self._slices["eta"]].copy()}
        for name in ("u", "w", "p"):
            if name in self._slices:
                out[name] = v[self._slices[name]].reshape(nx, nz)
        if "eta_q" in self._slices:
            out["eta_q"] = v[self._slices["eta_q"]].copy()
        if self._free is not None:
            vf = w @ self._ring_free[rows]
            out["eta_free"], out["eta_free_q"] = vf[:nx], vf[nx:]
        return out

    def _x_weights(self, x: np.ndarray):
        xs = self.x_stations
        lo, hi = xs[0], xs[-1]
        tol = 1e-9 * max(1.0, abs(hi))
        if np.any(x < lo - tol) or np.any(x > hi + tol):
            bad = float(x[(x < lo - tol) | (x > hi + tol)][0])
            raise ValueError(f"x = {bad!r} lies outside the kinematics window [{lo:g}, {hi:g}] m")
        q = (np.clip(x, lo, hi) - lo) / self.dx
        i0 = np.clip(np.floor(q).astype(np.int64) - 1, 0, xs.size - 4)
        w, dw = _lagrange4(q - i0)
        return i0[:, None] + np.arange(4)[None, :], w, dw / self.dx

    def elevation(self, x, t: float | None = None) -> np.ndarray:
        """eta (m) at x (any shape) and time t (None: the newest sample)."""
        return self.at(x, np.zeros_like(np.asarray(x, dtype=float)), t).eta

    def at(self, x, z, t: float | None = None) -> KinematicsSample:
        """eta at x and u, w (p) at (x, z), z up from the bottom, at time t (None: the newest sample).

        x and z broadcast; every x inside the window; z >= 0; z above the linear
        surface is treated as at it (the ``above_still_water`` rule).
        """
        x, z = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(z, dtype=float))
        shape = x.shape
        x, z = x.reshape(-1), z.reshape(-1)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
            raise ValueError("x and z must be finite")
        if np.any(z < 0):
            raise ValueError(f"z = {float(z[z < 0][0])!r} lies below the bottom (z is measured up from it)")
        node = self.nodes(t)
        h = self.depth
        cols, wx, dwx = self._x_weights(x)
        eta1 = np.sum(node["eta"][cols] * wx, axis=1)
        eta = eta1.copy()
        zeta = z2 = None
        if self.second_order_period is not None:
            zeta = eta1 + 1j * np.sum(node["eta_q"][cols] * wx, axis=1)  # analytic first order
            z2 = zeta * zeta
            if self.bound_terms:
                eta += self._b_eta * z2.real
            if self._free is not None:
                eta_f = np.sum(node["eta_free"][cols] * wx, axis=1)
                eta_fq = np.sum(node["eta_free_q"][cols] * wx, axis=1)
                eta += eta_f

        above = z > h
        if self.above_still_water == "wheeler":
            zs = np.clip(h * z / np.maximum(h + eta, 1e-6 * h), 0.0, h)
        else:
            zs = np.minimum(z, h)
        bz = _barycentric(zs, self.z_levels, self._bary)
        uz = np.einsum("nqj,nq->nj", node["u"][cols], wx)
        wz = np.einsum("nqj,nq->nj", node["w"][cols], wx)
        u = np.sum(uz * bz, axis=1)
        w = np.sum(wz * bz, axis=1)
        p = None
        if self.pressure:
            p = np.sum(np.einsum("nqj,nq->nj", node["p"][cols], wx) * bz, axis=1)
        if self.above_still_water == "extrapolate" and np.any(above):
            dz = z[above] - h
            top = cols[above]
            u[above] += dz * np.sum(node["w"][top, -1] * dwx[above], axis=1)
            w[above] -= dz * np.sum(node["u"][top, -1] * dwx[above], axis=1)

        if zeta is not None:
            if self.bound_terms:
                U2, W2 = stokes_bound_velocity_factors_kz(self._omega_c, self._k_c, h, zs)
                u += U2 * z2.real
                w -= W2 * z2.imag
            if self._free is not None:
                Uf, Wf = velocity_factors_kz(2 * self._omega_c, self._k2, h, zs)
                u += Uf * eta_f
                w -= Wf * eta_fq
            if self.return_current:
                a2 = np.abs(zeta) ** 2
                kh = self._k_c * h
                per_a2 = self._omega_c / (kh if self.above_still_water == "wheeler" else math.tanh(kh))
                u -= 0.5 * a2 * per_a2 / h
        if p is not None:
            p = p.reshape(shape)
        return KinematicsSample(eta.reshape(shape), u.reshape(shape), w.reshape(shape), p)
