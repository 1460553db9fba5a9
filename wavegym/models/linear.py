"""The "linear" model tier: first-order wave-maker theory plus linear propagation.

For a piston displacement X(t) the free surface at a distance x from the
piston's rest position and the pressure at height z above the bottom are, per
angular frequency omega > 0 (numpy's e^{+i omega t} convention),

    eta(x, omega) = i (H/S)(kh) e^{-i k x} X(omega)
    p(x, z, omega) = rho g cosh(kz)/cosh(kh) eta(x, omega)
    u(x, z, omega) = omega cosh(kz)/sinh(kh) eta(x, omega)
    w(x, z, omega) = i omega sinh(kz)/sinh(kh) eta(x, omega)

with k the finite-depth wavenumber of omega and (H/S) Biesel's piston transfer
function.  The factor i puts the progressive wave in phase with the piston
*velocity* (in shallow water eta = (h / sqrt(gh)) dX/dt: the volume the piston
pushes in is carried away by the long wave).  Each frequency travels at its
own group velocity, so the model reproduces transients: the gradual start
given by the piston ramp and the front reaching x at t ~ x / cg.

Limitations, stated once:

* The evanescent (standing, exponentially decaying) modes near the piston are
  ignored: the answer is valid a few depths away from it (x > 2-3 h).
* First order only: no bound harmonics, no Stokes drift return current, no
  mean set-down, no reflection (a perfectly absorbing beach).  Losses are
  optional (:class:`TankLosses`): a gain on Biesel's transfer and an amplitude
  decay exp(-D(omega) x) per frequency, for a real tank's or the SPH tier's
  losses and for randomising the tank an agent trains on.
* Frequencies above ``1 / min_period`` are removed by a raised-cosine taper
  (they are short waves a tank like the SPH one does not resolve either, and
  their slow group velocity would make the filter arbitrarily long).

Pressure probes report the total gauge pressure as the SPH tank does:
rho g (depth - z) hydrostatic plus the linear dynamic part above, z measured
up from the bottom.  Elevation probes report eta (m) about the still water level.

Two equivalent evaluations:

* :class:`LinearTank` - a causal FIR filter per probe (its impulse response
  computed once by inverse FFT of the transfer function, truncated where it
  has decayed: after the slowest admitted waves, group velocity at the
  cut-off, have passed), applied step by step as the piston history arrives;
  this is what runs inside an environment.
* :func:`linear_response` - the same transfer function applied to a whole
  record by FFT, for validation and plots.

:mod:`wavegym.models.kinematics` evaluates u, w, eta over a window of the tank
with the same filters (the inflow of a coupled SPH window).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numba as nb
import numpy as np

from ..probes import ELEVATION, PRESSURE, Probe
from ..theory import (
    G,
    RHO_WATER,
    boundary_layer_decay_rate,
    dynamic_pressure_factor_kz,
    group_velocity,
    loss_decay_rate,
    piston_transfer_kh,
    velocity_factors_kz,
    wavenumber_from_omega,
)
from ..wavemodel import Motion, WaveModel

#: Default shortest wave period kept (s).
DEFAULT_MIN_PERIOD = 0.4
#: Fraction of the band below the cut-off over which the raised-cosine taper falls to zero.
DEFAULT_TAPER = 0.3
#: What the transfer function can give per unit piston displacement.
QUANTITIES = ("elevation", "pressure", "u", "w")


@dataclass(frozen=True)
class TankLosses:
    """How a tank falls short of lossless first-order theory, per frequency omega:

        eta(x, omega) = gain * eta_Biesel(x, omega) * exp(-D(omega) x)
        D(omega) = -ln(1 - loss_per_wavelength) k / (2 pi) + decay_per_metre + D_bl(omega)

    ``transfer_gain`` multiplies Biesel's H/S (a paddle that makes less wave than
    theory: leakage past the paddle, the SPH tier's boundary); ``loss_per_wavelength``
    is the fraction of amplitude lost over each wavelength travelled at that
    frequency's own wavelength (so a regular wave keeps (1 - d)^(x/L)); the laminar
    boundary layers of a flume (Hunt 1952, :func:`wavegym.theory.boundary_layer_decay_rate`)
    are added when ``viscosity`` > 0, with the side walls if ``flume_width`` is given.
    The defaults are lossless and leave every result bit for bit as without losses.
    """

    transfer_gain: float = 1.0
    loss_per_wavelength: float = 0.0
    decay_per_metre: float = 0.0
    viscosity: float = 0.0
    flume_width: float | None = None

    def __post_init__(self):
        if not (math.isfinite(self.transfer_gain) and self.transfer_gain > 0):
            raise ValueError(f"transfer_gain must be positive and finite, got {self.transfer_gain!r}")
        loss_decay_rate(0.0, self.loss_per_wavelength, self.decay_per_metre)  # checks both
        if not (math.isfinite(self.viscosity) and self.viscosity >= 0):
            raise ValueError(f"viscosity must be finite and >= 0, got {self.viscosity!r}")
        if self.flume_width is not None and not (math.isfinite(self.flume_width) and self.flume_width > 0):
            raise ValueError(f"flume_width must be positive and finite, got {self.flume_width!r}")

    @property
    def lossless(self) -> bool:
        return (self.transfer_gain == 1.0 and self.loss_per_wavelength == 0.0 and self.decay_per_metre == 0.0
                and self.viscosity == 0.0)

    def decay_rate(self, omega, k, depth: float, g: float = G) -> np.ndarray:
        """D(omega) in 1/m on a frequency grid (k its wavenumbers)."""
        d = np.asarray(loss_decay_rate(k, self.loss_per_wavelength, self.decay_per_metre), dtype=float)
        if self.viscosity > 0:
            omega = np.asarray(omega, dtype=float)
            wet = omega > 0
            bl = np.zeros_like(d)
            bl[wet] = boundary_layer_decay_rate(2 * np.pi / omega[wet], depth, self.viscosity, self.flume_width, g)
            d = d + bl
        return d

    def factor(self, omega, k, x: float, depth: float, g: float = G) -> np.ndarray:
        """gain * exp(-D(omega) x), the real factor on the lossless transfer function."""
        return self.transfer_gain * np.exp(-self.decay_rate(omega, k, depth, g) * float(x))


def _losses(losses: "TankLosses | None") -> "TankLosses | None":
    if losses is None:
        return None
    if not isinstance(losses, TankLosses):
        raise TypeError(f"losses must be a TankLosses, got {type(losses).__name__}")
    return None if losses.lossless else losses


def _band_taper(f: np.ndarray, f_cut: float, taper: float, max_period: float | None) -> np.ndarray:
    """1 in the pass band, raised-cosine roll-off from (1 - taper) f_cut to f_cut, 0 above;
    with max_period, also a roll-off from 1/max_period down to 0 at 1/(2 max_period)."""
    w = np.ones_like(f)
    f_pass = (1.0 - taper) * f_cut
    roll = (f > f_pass) & (f < f_cut)
    w[roll] = 0.5 * (1.0 + np.cos(np.pi * (f[roll] - f_pass) / (f_cut - f_pass)))
    w[f >= f_cut] = 0.0
    if max_period is not None:
        f_hi = 1.0 / max_period
        f_lo = 0.5 * f_hi
        low = (f > f_lo) & (f < f_hi)
        w[low] *= 0.5 * (1.0 - np.cos(np.pi * (f[low] - f_lo) / (f_hi - f_lo)))
        w[f <= f_lo] = 0.0
    return w


def _quantity(quantity: str | None, z: float | None) -> str:
    if quantity is None:
        return "elevation" if z is None else "pressure"
    if quantity not in QUANTITIES:
        raise ValueError(f"quantity must be one of {QUANTITIES}, got {quantity!r}")
    if (quantity == "elevation") != (z is None):
        raise ValueError(f"quantity {quantity!r} {'takes no' if quantity == 'elevation' else 'needs a'} height z")
    return quantity


def transfer_on_grid(f, k, x: float, depth: float, z: float | None = None, rho: float = RHO_WATER, g: float = G,
                     quantity: str | None = None, losses: TankLosses | None = None) -> np.ndarray:
    """:func:`transfer_function` on a frequency grid f (Hz) whose wavenumbers k are known."""
    quantity = _quantity(quantity, z)
    f = np.asarray(f, dtype=float)
    omega = 2 * np.pi * f
    resp = 1j * np.asarray(piston_transfer_kh(k * depth)) * np.exp(-1j * k * x)
    losses = _losses(losses)
    if losses is not None:
        resp = resp * losses.factor(omega, k, x, depth, g)
    if quantity == "pressure":
        resp = resp * rho * g * np.asarray(dynamic_pressure_factor_kz(k, depth, z))
    elif quantity in ("u", "w"):
        U, W = velocity_factors_kz(omega, k, depth, z)
        resp = resp * (np.asarray(U) if quantity == "u" else 1j * np.asarray(W))
    return resp


def transfer_function(f, x: float, depth: float, z: float | None = None, rho: float = RHO_WATER, g: float = G,
                      quantity: str | None = None, losses: TankLosses | None = None):
    """Complex response per unit piston displacement at frequencies f >= 0 (Hz), untapered.

    ``quantity`` "elevation" (m/m, z None), "pressure" (dynamic, Pa/m, at height z
    above the bottom), "u" or "w" (m/s per m, at z); None picks elevation without z
    and pressure with it.  ``losses``: see :class:`TankLosses`.  Zero at f = 0.
    """
    f = np.asarray(f, dtype=float)
    k = np.asarray(wavenumber_from_omega(2 * np.pi * f, depth, g))
    return transfer_on_grid(f, k, x, depth, z, rho, g, quantity, losses)


def _effective_cutoff(dt: float, min_period: float) -> float:
    """The cut-off frequency: 1/min_period, but never above 0.8 of the Nyquist frequency of dt."""
    return min(1.0 / min_period, 0.8 * 0.5 / dt)


def response_duration(x: float, depth: float, f_cut: float, max_period: float | None = None, g: float = G) -> float:
    """How long (s) the impulse response at x lasts: until the slowest admitted waves
    (group velocity at f_cut) have passed, plus a margin for the taper's own ringing."""
    cg_slow = float(group_velocity(1.0 / f_cut, depth, g))
    t = 1.15 * abs(x) / cg_slow + 12.0 / f_cut
    if max_period is not None:
        t += 6.0 * max_period
    return t


def design_filters(
    transfer: Callable[[np.ndarray, np.ndarray], np.ndarray],
    depth: float,
    dt: float,
    duration: float,
    f_cut: float,
    taper: float = DEFAULT_TAPER,
    max_period: float | None = None,
    g: float = G,
) -> tuple[np.ndarray, dict]:
    """Causal FIR taps for a bank of transfer functions sharing one frequency grid.

    ``transfer(f, k)`` returns the complex responses, shape (n, len(f)), on the
    grid f (Hz) with wavenumbers k.  Each row is tapered (:func:`_band_taper`),
    inverted by FFT on a grid at least four ``duration`` long, and truncated
    after ``duration`` with a short half-Hann fade.  Returns (taps (n, m),
    diagnostics) with per-row arrays "acausal" and "truncated": the fractions of
    each response's energy dropped at negative times and after the truncation.
    """
    m = int(math.ceil(duration / dt)) + 1
    nfft = 1 << int(math.ceil(math.log2(4 * m)))
    f = np.fft.rfftfreq(nfft, dt)
    k = np.asarray(wavenumber_from_omega(2 * np.pi * f, depth, g))
    resp = np.atleast_2d(transfer(f, k)) * _band_taper(f, f_cut, taper, max_period)
    if nfft % 2 == 0:
        resp[:, -1] = resp[:, -1].real  # the Nyquist bin of a real signal is real
    full = np.fft.irfft(resp, nfft, axis=-1)
    energy = np.sum(full ** 2, axis=-1)
    energy[energy == 0] = 1.0
    taps = full[:, :m].copy()
    fade = max(4, m // 20)
    taps[:, -fade:] *= 0.5 * (1.0 + np.cos(np.pi * np.arange(1, fade + 1) / fade))
    diagnostics = {
        "acausal": np.sum(full[:, nfft // 2 :] ** 2, axis=-1) / energy,
        "truncated": np.sum(full[:, m : nfft // 2] ** 2, axis=-1) / energy,
        "duration": duration,
        "f_cut": f_cut,
        "taps": m,
    }
    return taps, diagnostics


def impulse_response(
    x: float,
    depth: float,
    dt: float,
    z: float | None = None,
    min_period: float = DEFAULT_MIN_PERIOD,
    max_period: float | None = None,
    taper: float = DEFAULT_TAPER,
    rho: float = RHO_WATER,
    g: float = G,
    quantity: str | None = None,
    losses: TankLosses | None = None,
) -> tuple[np.ndarray, dict]:
    """Causal FIR taps h[m] (response at m dt to a unit piston displacement pulse at 0).

    Computed by inverse FFT of the tapered transfer function on a grid at least
    four response durations long, then truncated after one duration with a short
    half-Hann fade (:func:`design_filters`).  Returns (h, diagnostics): the
    fraction of the response's energy dropped at negative times ("acausal") and
    after the truncation ("truncated"): about 1e-8 or less a few depths from the
    piston, up to ~1e-6 with a ``max_period`` low cut (whose roll-off rings for a
    few max_periods).  ``quantity`` and ``losses`` as in :func:`transfer_function`.
    """
    _quantity(quantity, z)
    f_cut = _effective_cutoff(dt, min_period)
    duration = response_duration(x, depth, f_cut, max_period, g)
    taps, diag = design_filters(lambda f, k: transfer_on_grid(f, k, x, depth, z, rho, g, quantity, losses),
                                depth, dt, duration, f_cut, taper, max_period, g)
    diag["acausal"] = float(diag["acausal"][0])
    diag["truncated"] = float(diag["truncated"][0])
    return taps[0], diag


def linear_response(
    t,
    X,
    x: float,
    depth: float,
    z: float | None = None,
    rho: float = RHO_WATER,
    g: float = G,
    min_period: float = DEFAULT_MIN_PERIOD,
    max_period: float | None = None,
    taper: float = DEFAULT_TAPER,
    quantity: str | None = None,
    losses: TankLosses | None = None,
) -> np.ndarray:
    """Linear response to a whole piston record X(t) (uniform t) by FFT.

    Returns eta(x, t) (m) if z is None, else the total gauge pressure
    rho g (depth - z) + dynamic part (Pa) at (x, z); with ``quantity`` "u" or
    "w" the velocity (m/s) at (x, z).  The piston is taken to
    rest at X[0] before the record (only displacements relative to the start
    matter: the transfer function vanishes at zero frequency); the record is
    zero-padded by one response duration so nothing wraps around.
    ``losses``: see :class:`TankLosses`.
    """
    quantity = _quantity(quantity, z)
    t = np.asarray(t, dtype=float)
    X = np.asarray(X, dtype=float)
    if t.ndim != 1 or t.shape != X.shape:
        raise ValueError(f"t and X must be 1-D of the same length, got {t.shape} and {X.shape}")
    if t.size < 4:
        raise ValueError("t and X need at least 4 samples")
    for name, arr in (("t", t), ("X", X)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains NaN or inf")
    steps = np.diff(t)
    dt = float(np.median(steps))
    if np.any(steps <= 0) or np.max(np.abs(steps - dt)) > 1e-6 * dt:
        raise ValueError("t must be uniformly sampled and increasing")
    _check_geometry(x, depth, z)
    f_cut = _effective_cutoff(dt, min_period)
    pad = int(math.ceil(response_duration(x, depth, f_cut, max_period, g) / dt)) + 1
    nfft = 1 << int(math.ceil(math.log2(X.size + pad)))
    f = np.fft.rfftfreq(nfft, dt)
    resp = transfer_function(f, x, depth, z, rho, g, quantity, losses) * _band_taper(f, f_cut, taper, max_period)
    if nfft % 2 == 0:
        resp[-1] = resp[-1].real
    y = np.fft.irfft(np.fft.rfft(X - X[0], nfft) * resp, nfft)[: X.size]
    if quantity == "pressure":
        y = y + rho * g * (depth - z)
    return y


def _check_geometry(x: float, depth: float, z: float | None) -> None:
    if not (math.isfinite(depth) and depth > 0):
        raise ValueError(f"depth must be positive and finite, got {depth!r}")
    if not (math.isfinite(x) and x >= 0):
        raise ValueError(f"probe x must be finite and >= 0 (downstream of the piston), got {x!r}")
    if z is not None and not (0.0 <= z <= depth):
        raise ValueError(f"z must lie in [0, depth] = [0, {depth}] (up from the bottom), got {z!r}")


@nb.njit(cache=True)
def _fir_serial(buf, starts, taps_rev, out):
    """out[r] = buf[starts[r] : starts[r] + n_taps] @ taps_rev, one pass over the taps for all rows,
    on one thread (a BLAS product spawns threads that fight the SPH solver's for the cores)."""
    n_taps, n_out = taps_rev.shape
    out[:, :] = 0.0
    for w in range(n_taps):
        row = taps_rev[w]
        for r in range(starts.size):
            xv = buf[starts[r] + w]
            if xv != 0.0:
                o = out[r]
                for j in range(n_out):
                    o[j] += xv * row[j]


class FilterHistory:
    """The input history of a bank of causal FIR filters, y_j[n] = sum_m h_j[m] x[n - m].

    ``taps`` is (n_lags, n_out): taps[m, j] = h_j[first_lag + m] (lags below
    ``first_lag`` are zero: the response has not arrived yet).  Samples are
    appended with :meth:`extend` (x[n] = 0 for n < 0: the input rested before);
    :meth:`outputs` evaluates y at any sample index whose window is still held,
    by a BLAS product (``serial=False``) or by a single-threaded loop (``serial=True``,
    for banks evaluated a sample at a time beside a multi-threaded solver).
    """

    def __init__(self, taps: np.ndarray, first_lag: int = 0, serial: bool = False):
        taps = np.asarray(taps, dtype=float)
        if taps.ndim != 2:
            raise ValueError(f"taps must be (n_lags, n_out), got shape {taps.shape}")
        self.n_taps = taps.shape[0]
        self.first_lag = int(first_lag)
        self.serial = bool(serial)
        # reversed: window sample w (oldest first) pairs with lag first_lag + n_taps - 1 - w
        self._taps_rev = np.ascontiguousarray(taps[::-1])
        self.reset()

    @property
    def n_out(self) -> int:
        return self._taps_rev.shape[1]

    @property
    def n_samples(self) -> int:
        return self._n

    def reset(self) -> None:
        self._n = 0
        self._pre = self.n_taps - 1 + self.first_lag  # zeros standing for the rest before n = 0
        self._buf = np.zeros(self._pre + 4096)
        self._used = self._pre
        self._base = 0  # buffer index of input sample n is n + pre - base

    def extend(self, values) -> None:
        values = np.asarray(values, dtype=float).reshape(-1)
        n_new = values.size
        if self._used + n_new > self._buf.size:
            keep = self.n_taps - 1 + self.first_lag  # all that future outputs can reach back to
            tail = self._buf[self._used - keep : self._used].copy()
            self._base += self._used - keep
            cap = max(self._buf.size, keep + n_new + 4096)
            if cap > self._buf.size:
                self._buf = np.zeros(cap)
            self._buf[:keep] = tail
            self._used = keep
        self._buf[self._used : self._used + n_new] = values
        self._used += n_new
        self._n += n_new

    def outputs(self, indices) -> np.ndarray:
        """y[n] for the sample indices n (each < n_samples), shape (len, n_out)."""
        indices = np.asarray(indices, dtype=np.int64)
        if indices.size and (indices.max() >= self._n or indices.min() - self._base < 0):
            raise ValueError(f"outputs for samples {indices.min()}..{indices.max()} are not available "
                             f"(held: {self._base}..{self._n - 1})")
        if self.serial:
            out = np.empty((indices.size, self.n_out))
            _fir_serial(self._buf, indices - self._base, self._taps_rev, out)
            return out
        view = np.lib.stride_tricks.sliding_window_view(self._buf[: self._used], self.n_taps)
        # the window of y[n] ends at input n - first_lag, i.e. starts at buffer index n - base
        rows = max(1, (1 << 20) // self.n_taps)  # bound the gathered windows to ~8 MB
        out = np.empty((indices.size, self.n_out))
        for r0 in range(0, indices.size, rows):
            sel = indices[r0 : r0 + rows]
            out[r0 : r0 + sel.size] = view[sel - self._base] @ self._taps_rev
        return out


class LinearTank(WaveModel):
    """Linear wave-maker tank: Biesel transfer function plus dispersive propagation, as a causal filter.

    ``LinearTank(probes, depth, output_dt=0.02, motion=None)`` then
    ``set_motion`` / ``advance(t_end)`` / ``samples()`` exactly as the SPH tank.
    The piston is sampled every ``output_dt / oversample`` s (oversampled so that
    the Nyquist frequency is at least twice the cut-off 1/min_period), its history
    is convolved with each probe's impulse response, and the probes are recorded
    every ``output_dt``.  The piston is taken to have rested at its t = 0 position
    before t = 0.  The band kept: periods down to ``min_period`` (default 0.4 s;
    a raised-cosine taper over the top ``taper`` fraction of the band removes
    shorter ones) and, if ``max_period`` is given, up to it (longer ones, such
    as a slow drift of a measured record, roll off to zero at 2 max_period);
    see :func:`impulse_response`.  ``kernel_info`` reports each probe's filter
    length and its truncation diagnostics.  An environment step of 0.1 s with a
    few probes costs about 0.1 ms.

    ``losses`` (:class:`TankLosses`) makes a lossy tank: a gain on Biesel's transfer
    and a per-frequency amplitude decay; :meth:`set_losses` changes them (a new
    randomised tank per episode) and resets.
    """

    tier = "linear"

    def __init__(
        self,
        probes: Sequence[Probe],
        depth: float,
        output_dt: float = 0.02,
        motion: Motion | None = None,
        rho: float = RHO_WATER,
        g: float = G,
        max_period: float | None = None,
        min_period: float = DEFAULT_MIN_PERIOD,
        taper: float = DEFAULT_TAPER,
        losses: TankLosses | None = None,
    ):
        super().__init__(probes, depth, output_dt)
        if not (math.isfinite(self.depth) and self.depth > 0):
            raise ValueError(f"depth must be positive and finite, got {depth!r}")
        for name, v in (("rho", rho), ("g", g), ("min_period", min_period)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v!r}")
        if max_period is not None and not (math.isfinite(max_period) and max_period > 2 * min_period):
            raise ValueError(f"max_period must be finite and above 2 min_period, got {max_period!r}")
        if not 0 < taper < 1:
            raise ValueError(f"taper must be in (0, 1), got {taper!r}")
        self.rho = float(rho)
        self.g = float(g)
        self.min_period = float(min_period)
        self.max_period = None if max_period is None else float(max_period)
        self.taper = float(taper)
        self.oversample = max(1, int(math.ceil(4.0 * self.output_dt / self.min_period - 1e-9)))
        self.dt = self.output_dt / self.oversample

        for p in self.probes:
            _check_geometry(p.x, self.depth, p.z if p.kind == PRESSURE else None)
            if p.x < 2 * self.depth:
                warnings.warn(
                    f"probe {p.name!r} at x = {p.x} m is within two depths of the piston, where the evanescent "
                    f"modes the linear tier ignores still matter",
                    stacklevel=2,
                )
        self._static = np.asarray([self.rho * self.g * (self.depth - p.z) if p.kind == PRESSURE else 0.0
                                   for p in self.probes], dtype=float)
        self.motion = None
        if motion is not None:
            self.set_motion(motion)
        self.set_losses(losses)

    def set_losses(self, losses: TankLosses | None) -> None:
        """Rebuild the probes' filters for ``losses`` (None: lossless) and reset the tank."""
        _losses(losses)
        self.losses = losses
        kernels, self.kernel_info = [], []
        for p in self.probes:
            z = p.z if p.kind == PRESSURE else None
            h, info = impulse_response(p.x, self.depth, self.dt, z, self.min_period, self.max_period,
                                       self.taper, self.rho, self.g, losses=losses)
            info["probe"] = p.name
            kernels.append(h)
            self.kernel_info.append(info)
        self.n_taps = max((k.size for k in kernels), default=1)
        taps = np.zeros((self.n_taps, len(self.probes)))  # zero-padded to the longest filter
        for j, h in enumerate(kernels):
            taps[: h.size, j] = h
        self._history = FilterHistory(taps)
        self.reset()

    # --- contract ------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._time

    @property
    def steps(self) -> int:
        return self._history.n_samples

    @property
    def piston_position(self) -> float:
        return self._x_last

    def set_motion(self, motion: Motion) -> None:
        if not (hasattr(motion, "position") and hasattr(motion, "velocity")):
            raise TypeError(f"motion must have position(t) and velocity(t), got {type(motion).__name__}")
        self.motion = motion

    def reset(self) -> None:
        self._time = 0.0
        self._x_ref = None   # piston position at t = 0
        self._x_last = 0.0
        self._history.reset()
        self.recorder.clear()

    def advance(self, t_end: float) -> None:
        t_end = float(t_end)
        if not math.isfinite(t_end):
            raise ValueError(f"t_end must be finite, got {t_end!r}")
        if t_end < self._time - 1e-12:
            raise ValueError(f"cannot advance backwards: t_end = {t_end} < time = {self._time}")
        j_first = self.recorder.n
        j_last = int(math.floor(t_end / self.output_dt + 1e-9))
        if j_last >= j_first:
            n_need = j_last * self.oversample  # last internal sample needed
            self._sample_piston(n_need)
            self._record(j_first, j_last)
        self._time = max(self._time, t_end)

    # --- internals -------------------------------------------------------------
    def _sample_piston(self, n_need: int) -> None:
        n_have = self._history.n_samples
        n_new = n_need + 1 - n_have
        if n_new <= 0:
            return
        times = (n_have + np.arange(n_new)) * self.dt
        if self.motion is None:
            xs = np.full(n_new, self._x_last)
        else:
            xs = np.asarray(self.motion.position(times), dtype=float).reshape(n_new)
            if not np.all(np.isfinite(xs)):
                raise ValueError(f"the piston motion returned a non-finite position near t = {times[0]:.4f} s")
        if self._x_ref is None:
            self._x_ref = float(xs[0])
        self._history.extend(xs - self._x_ref)
        self._x_last = float(xs[-1])

    def _record(self, j_first: int, j_last: int) -> None:
        js = np.arange(j_first, j_last + 1)
        values = self._history.outputs(js * self.oversample) + self._static
        for j, row in zip(js, values):
            self.recorder.append(j * self.output_dt, row)
