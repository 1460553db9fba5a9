"""Wave analysis of probe time series: zero-crossing waves, steady amplitude, spectra,
celerity, incident/reflected separation, and the error of a series against a reference.

Conventions
-----------
* Series are 1-D arrays eta(t) with t strictly increasing (s).  NaN or inf in
  any input raises ``ValueError`` naming the input and the first bad index.
* Zero crossings are taken about a ``level``; ``level=None`` means the mean of
  the series analysed (so a mean shift of the whole record - the "average
  shift" the reference paper discusses - does not change the waves found).
  Crossing times are found by linear interpolation between samples.
* A zero-up-crossing wave runs from one up-crossing to the next (crest first,
  then trough); a zero-down-crossing wave from one down-crossing to the next.
  Crest height is the maximum above the level, trough depth the (positive)
  depth of the minimum below it, both refined by a parabola through the
  extreme sample and its neighbours; the wave height is their sum.
* Not enough waves: :func:`zero_crossing_waves` returns the waves there are (an
  empty :class:`WaveSet` if none), and every function that reduces them to a
  statistic - :func:`steady_amplitude`, :func:`celerity`, :func:`compare`,
  :func:`steady_window` - raises :class:`NotEnoughWaves` (a ``ValueError``) whose
  ``.reason`` says what was missing.  None of them returns a silent NaN.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .theory import G, group_velocity, wavenumber


class NotEnoughWaves(ValueError):
    """Too few complete waves (or crossings) for the statistic asked for."""

    def __init__(self, reason: str, n_waves: int = 0):
        self.reason = reason
        self.n_waves = int(n_waves)
        super().__init__(reason)


# --- input checks -------------------------------------------------------------
def _series(name: str, values) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D series, got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ValueError(f"{name} contains {'NaN' if np.isnan(a[bad[0]]) else 'inf'} at index {bad[0]} "
                         f"({bad.size} non-finite values)")
    return a


def _pair(t, eta, t_name: str = "t", eta_name: str = "eta") -> tuple[np.ndarray, np.ndarray]:
    t = _series(t_name, t)
    eta = _series(eta_name, eta)
    if t.shape != eta.shape:
        raise ValueError(f"{t_name} and {eta_name} must have the same length, got {t.size} and {eta.size}")
    if t.size >= 2 and np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise ValueError(f"{t_name} must be strictly increasing ({t_name}[{i}] = {t[i]} after {t[i - 1]})")
    return t, eta


def _window(t, eta, t_start, t_end):
    lo = -np.inf if t_start is None else float(t_start)
    hi = np.inf if t_end is None else float(t_end)
    if hi <= lo:
        raise ValueError(f"t_end ({t_end}) must be after t_start ({t_start})")
    keep = (t >= lo) & (t <= hi)
    return t[keep], eta[keep]


def _uniform_dt(t: np.ndarray, name: str = "t") -> float:
    if t.size < 2:
        raise ValueError(f"{name} needs at least 2 samples")
    d = np.diff(t)
    dt = float(np.median(d))
    if np.max(np.abs(d - dt)) > 1e-6 * dt + 1e-12:
        raise ValueError(f"{name} must be uniformly sampled for a spectral estimate (resample it first)")
    return dt


# --- zero crossings ----------------------------------------------------------------
def zero_crossings(t, eta, direction: str = "up", level: float | None = 0.0) -> np.ndarray:
    """Times where eta crosses ``level`` upward ("up") or downward ("down"), linearly interpolated.

    A sample exactly at the level counts as above it, so a series touching the
    level without crossing it gives no crossing.
    """
    t, eta = _pair(t, eta)
    if direction not in ("up", "down"):
        raise ValueError(f"direction must be 'up' or 'down', got {direction!r}")
    lev = float(np.mean(eta)) if level is None else float(level)
    s = eta - lev
    above = s >= 0
    if direction == "up":
        idx = np.flatnonzero(~above[:-1] & above[1:])
    else:
        idx = np.flatnonzero(above[:-1] & ~above[1:])
    s0, s1 = s[idx], s[idx + 1]
    frac = s0 / (s0 - s1)
    return t[idx] + frac * (t[idx + 1] - t[idx])


def _vertex(t: np.ndarray, y: np.ndarray, i: int) -> float:
    """Extreme value of the parabola through samples i-1, i, i+1 (y[i] itself at the ends)."""
    if i <= 0 or i >= y.size - 1:
        return float(y[i])
    d0, d2 = t[i - 1] - t[i], t[i + 1] - t[i]
    g0, g2 = (y[i - 1] - y[i]) / d0, (y[i + 1] - y[i]) / d2
    c = (g2 - g0) / (d2 - d0)
    if c == 0:
        return float(y[i])
    b = g2 - c * d2
    tv = -b / (2 * c)
    if not d0 <= tv <= d2:
        return float(y[i])
    return float(y[i] - b * b / (4 * c))


@dataclass(frozen=True)
class WaveSet:
    """Individual zero-crossing waves: start/end crossing times, period, height, crest, trough (m)."""

    kind: str
    level: float
    t_start: np.ndarray
    t_end: np.ndarray
    period: np.ndarray
    height: np.ndarray
    crest: np.ndarray
    trough: np.ndarray

    @property
    def n(self) -> int:
        return int(self.period.size)

    def __len__(self) -> int:
        return self.n

    @property
    def amplitude(self) -> np.ndarray:
        """H/2 of every wave."""
        return 0.5 * self.height

    def significant_height(self) -> float:
        """H1/3, the mean of the highest third of the waves."""
        if self.n == 0:
            raise NotEnoughWaves("no complete waves for H1/3", 0)
        h = np.sort(self.height)[::-1]
        return float(np.mean(h[: max(1, self.n // 3)]))


def _time_mean(t: np.ndarray, y: np.ndarray) -> float:
    if t.size < 2:
        return float(np.mean(y))
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)) / (t[-1] - t[0]))


def _mean_level(t: np.ndarray, eta: np.ndarray, kind: str) -> float:
    """Mean water level over the complete waves: the record's mean decides the crossings, then
    the time mean between the first and last crossing (a whole number of waves) is the level."""
    lev = _time_mean(t, eta)
    tc = zero_crossings(t, eta, kind, lev)
    if tc.size < 2:
        return lev
    inside = (t > tc[0]) & (t < tc[-1])
    tt = np.concatenate(([tc[0]], t[inside], [tc[-1]]))
    yy = np.concatenate(([lev], eta[inside], [lev]))
    return _time_mean(tt, yy)


def zero_crossing_waves(t, eta, kind: str = "up", level: float | None = None) -> WaveSet:
    """Split eta(t) into complete zero-up- (kind="up") or zero-down-crossing waves about ``level``.

    ``level=None`` uses the mean water level over the complete waves (the series'
    mean picks the crossings, then the time mean between the first and last
    crossing is taken, so a window that is not a whole number of waves does not
    bias crest and trough).  Returns a possibly empty :class:`WaveSet`.
    """
    t, eta = _pair(t, eta)
    if kind not in ("up", "down"):
        raise ValueError(f"kind must be 'up' or 'down', got {kind!r}")
    if level is None:
        lev = _mean_level(t, eta, kind)
    else:
        lev = float(level)
    tc = zero_crossings(t, eta, kind, lev)
    s = eta - lev
    n = max(tc.size - 1, 0)
    crest = np.empty(n)
    trough = np.empty(n)
    # samples strictly between consecutive crossings (there is at least one: the sign changed)
    first = np.searchsorted(t, tc, side="right")
    last = np.searchsorted(t, tc, side="left")
    for j in range(n):
        i0, i1 = int(first[j]), int(last[j + 1])
        i_max = i0 + int(np.argmax(s[i0:i1]))
        i_min = i0 + int(np.argmin(s[i0:i1]))
        crest[j] = max(_vertex(t, s, i_max), 0.0)
        trough[j] = max(-_vertex(t, s, i_min), 0.0)
    return WaveSet(
        kind=kind,
        level=lev,
        t_start=tc[:-1].copy() if n else np.empty(0),
        t_end=tc[1:].copy() if n else np.empty(0),
        period=np.diff(tc) if n else np.empty(0),
        height=crest + trough,
        crest=crest,
        trough=trough,
    )


# --- steady amplitude ----------------------------------------------------------------
@dataclass(frozen=True)
class SteadyAmplitude:
    """Mean H/2 over the complete zero-crossing waves in a window (the paper's Table 5 amplitude)."""

    amplitude: float      # mean H/2 (m)
    std: float            # standard deviation of H/2 over the waves (m)
    n_waves: int
    period: float         # mean zero-crossing period (s)
    mean_level: float     # mean water level over the complete waves (m)
    crest: float          # mean crest height above the level (m)
    trough: float         # mean trough depth below the level (m)
    t_start: float        # first and last crossing used (s)
    t_end: float
    waves: WaveSet


def steady_amplitude(
    t,
    eta,
    t_start: float,
    t_end: float | None = None,
    kind: str = "up",
    level: float | None = None,
    min_waves: int = 2,
) -> SteadyAmplitude:
    """Steady-state amplitude as the reference paper's Table 5 defines it: mean H/2 over the
    complete zero-crossing waves between ``t_start`` and ``t_end`` (end of record if None).

    Crossings are about ``level`` (the mean water level over the complete
    waves in the window if None, see :func:`zero_crossing_waves`).  Raises
    :class:`NotEnoughWaves` when the window holds fewer than ``min_waves``
    complete waves (including a window that never crosses the level).
    """
    t, eta = _pair(t, eta)
    tw, ew = _window(t, eta, t_start, t_end)
    if tw.size < 3:
        raise NotEnoughWaves(f"only {tw.size} samples in the window [{t_start}, {t_end}]", 0)
    waves = zero_crossing_waves(tw, ew, kind, level)
    if waves.n < min_waves:
        if waves.n == 0 and zero_crossings(tw, ew, kind, waves.level).size == 0:
            reason = f"the signal never crosses its level {waves.level:.6g} in the window [{t_start}, {t_end}]"
        else:
            reason = (f"only {waves.n} complete zero-{kind}-crossing waves in the window "
                      f"[{t_start}, {t_end}], at least {min_waves} needed")
        raise NotEnoughWaves(reason, waves.n)
    a = waves.amplitude
    return SteadyAmplitude(
        amplitude=float(np.mean(a)),
        std=float(np.std(a)),
        n_waves=waves.n,
        period=float(np.mean(waves.period)),
        mean_level=waves.level,
        crest=float(np.mean(waves.crest)),
        trough=float(np.mean(waves.trough)),
        t_start=float(waves.t_start[0]),
        t_end=float(waves.t_end[-1]),
        waves=waves,
    )


def front_arrival_time(x: float, period: float, depth: float, g: float = G) -> float:
    """Time (s) the front of a wave train started at t = 0 needs to reach x: x / cg(T, h)."""
    return float(x) / float(group_velocity(period, depth, g))


def reflection_arrival_time(x: float, tank_length: float, period: float, depth: float, g: float = G) -> float:
    """Time (s) a reflection off the tank's far end (at ``tank_length``) is back at x: (2 L - x) / cg."""
    return (2.0 * float(tank_length) - float(x)) / float(group_velocity(period, depth, g))


def steady_window(
    arrival_time: float,
    period: float,
    n_cycles: float = 10.0,
    ramp_time: float = 0.0,
    settle_cycles: float = 2.0,
    t_max: float | None = None,
    min_cycles: float = 2.0,
) -> tuple[float, float]:
    """The (t_start, t_end) window of steady waves at a probe.

    The wave front reaches the probe at ``arrival_time`` (e.g.
    :func:`front_arrival_time`); the waves there grow over the piston's
    ``ramp_time`` and settle for ``settle_cycles`` more periods, after which
    ``n_cycles`` periods are analysed.  ``t_max`` (end of the record, arrival of a
    reflection) cuts the window short; fewer than ``min_cycles`` periods left
    raises :class:`NotEnoughWaves`.
    """
    if period <= 0 or n_cycles <= 0:
        raise ValueError(f"period and n_cycles must be > 0, got {period}, {n_cycles}")
    t_start = float(arrival_time) + float(ramp_time) + float(settle_cycles) * float(period)
    t_end = t_start + float(n_cycles) * float(period)
    if t_max is not None and t_end > t_max:
        t_end = float(t_max)
    if t_end - t_start < min_cycles * period:
        raise NotEnoughWaves(
            f"steady window [{t_start:.3f}, {t_end:.3f}] s holds fewer than {min_cycles:g} periods of {period:g} s "
            f"(t_max = {t_max})",
            0,
        )
    return t_start, t_end


# --- spectra ---------------------------------------------------------------------
@dataclass(frozen=True)
class Spectrum:
    """One-sided variance density spectrum and its moments."""

    f: np.ndarray        # Hz
    psd: np.ndarray      # m^2/Hz (or unit^2/Hz)
    df: float
    m0: float            # integral of psd = variance
    hm0: float           # 4 sqrt(m0)
    fp: float            # peak frequency (refined between bins)
    tp: float            # 1 / fp
    n_averages: int


def _log_parabola_peak(f: np.ndarray, p: np.ndarray) -> float:
    i = int(np.argmax(p))
    if 0 < i < p.size - 1 and np.all(p[i - 1 : i + 2] > 0):
        y0, y1, y2 = np.log(p[i - 1 : i + 2])
        denom = y0 - 2 * y1 + y2
        if denom < 0:
            return float(f[i] + 0.5 * (y0 - y2) / denom * (f[1] - f[0]))
    return float(f[i])


def spectrum(t, eta, n_segments: int = 4, overlap: float = 0.5) -> Spectrum:
    """Welch estimate (:func:`scipy.signal.welch`) of the one-sided variance density of eta(t)
    (uniformly sampled).

    The record is cut into ``n_segments`` Hann-windowed segments overlapping by
    ``overlap``, each with its mean removed, and the periodograms averaged
    (density scaling: sum(psd) * df is the variance).  Hm0 = 4 sqrt(m0); the
    peak frequency is refined with a parabola through log psd at the three bins
    around the maximum.
    """
    from scipy import signal

    t, eta = _pair(t, eta)
    dt = _uniform_dt(t)
    if int(n_segments) != n_segments or n_segments < 1:
        raise ValueError(f"n_segments must be a positive integer, got {n_segments!r}")
    if not 0 <= overlap < 1:
        raise ValueError(f"overlap must be in [0, 1), got {overlap!r}")
    n = eta.size
    nseg = int(n / (1 + (n_segments - 1) * (1 - overlap)))
    if nseg < 8:
        raise ValueError(f"record of {n} samples is too short for {n_segments} segments")
    step = max(1, int(round(nseg * (1 - overlap))))
    n_averages = len(range(0, n - nseg + 1, step))
    f, psd = signal.welch(eta, fs=1.0 / dt, window="hann", nperseg=nseg, noverlap=nseg - step,
                          detrend="constant", scaling="density", return_onesided=True)
    df = float(f[1] - f[0])
    m0 = float(np.sum(psd) * df)
    fp = _log_parabola_peak(f, psd) if m0 > 0 else 0.0
    return Spectrum(f=f, psd=psd, df=df, m0=m0, hm0=4.0 * np.sqrt(m0), fp=fp,
                    tp=(1.0 / fp if fp > 0 else float("inf")), n_averages=n_averages)


def envelope(t, eta, level: float | None = None) -> np.ndarray:
    """|analytic signal| of eta - level (uniformly sampled), by :func:`scipy.signal.hilbert`.

    The record is zero-padded to twice its length, so a record that starts
    from rest has a clean start; its end carries the usual end effect of a
    finite record over about one period.
    """
    from scipy import signal

    t, eta = _pair(t, eta)
    _uniform_dt(t)
    lev = float(np.mean(eta)) if level is None else float(level)
    n = eta.size
    return np.abs(signal.hilbert(eta - lev, N=2 * n)[:n])  # padded: the end does not wrap onto the start


# --- wave shape ---------------------------------------------------------------------
@dataclass(frozen=True)
class WaveShape:
    """Nonlinear shape of the steady waves in a window (complete up-crossing waves only).

    ``skewness`` <eta'^3>/sigma^3 (crests sharper and higher than troughs: > 0);
    ``asymmetry`` <H(eta')^3>/sigma^3 with H the Hilbert transform (a wave pitched
    forward, steep front and gentle back, as before breaking: < 0); eta' = eta -
    mean over the waves.  ``profile``: the mean wave, eta' against the phase in
    [0, 1) from the up-crossing.
    """

    skewness: float
    asymmetry: float
    crest: float            # mean crest height above the level (m)
    trough: float           # mean trough depth below it (m)
    height: float           # mean crest-to-trough height (m)
    n_waves: int
    phase: np.ndarray
    profile: np.ndarray

    @property
    def crest_to_trough(self) -> float:
        return self.crest / self.trough if self.trough > 0 else float("inf")


def wave_shape(t, eta, t_start: float, t_end: float | None = None, n_phase: int = 64,
               min_waves: int = 2) -> WaveShape:
    """Skewness, asymmetry and the mean wave profile over the complete waves in a window.

    The moments are taken over a whole number of waves (first to last
    up-crossing), so the FFT Hilbert transform sees a periodic record.
    """
    t, eta = _pair(t, eta)
    _uniform_dt(t)
    tw, ew = _window(t, eta, t_start, t_end)
    if tw.size < 3:
        raise NotEnoughWaves(f"only {tw.size} samples in the window [{t_start}, {t_end}]", 0)
    waves = zero_crossing_waves(tw, ew, "up", None)
    if waves.n < min_waves:
        raise NotEnoughWaves(f"only {waves.n} complete zero-up-crossing waves in the window "
                             f"[{t_start}, {t_end}], at least {min_waves} needed", waves.n)
    keep = (tw >= waves.t_start[0]) & (tw < waves.t_end[-1])
    e = ew[keep] - waves.level
    e = e - e.mean()
    sigma = float(np.sqrt(np.mean(e ** 2)))
    if sigma == 0.0:
        raise NotEnoughWaves("the waves in the window have no variance", waves.n)
    from scipy import signal

    hil = np.imag(signal.hilbert(e))  # the Hilbert transform of the whole waves (periodic)
    # the mean wave: each wave's eta on a common phase grid
    phase = (np.arange(n_phase) + 0.5) / n_phase
    rows = []
    for a, b in zip(waves.t_start, waves.t_end):
        rows.append(np.interp(a + phase * (b - a), tw, ew) - waves.level)
    return WaveShape(
        skewness=float(np.mean(e ** 3) / sigma ** 3),
        asymmetry=float(np.mean(hil ** 3) / sigma ** 3),
        crest=float(np.mean(waves.crest)), trough=float(np.mean(waves.trough)),
        height=float(np.mean(waves.height)), n_waves=waves.n,
        phase=phase, profile=np.mean(rows, axis=0),
    )


# --- celerity ---------------------------------------------------------------------
@dataclass(frozen=True)
class Celerity:
    """Wave speed between two probes dx apart: c = dx / lag."""

    c: float        # m/s
    lag: float      # s, probe b after probe a
    lag_std: float  # s, scatter of the per-wave lags (0 for the cross-correlation)
    dx: float
    method: str
    n: int          # waves (crossings) or samples used


def celerity(
    t,
    eta_a,
    eta_b,
    dx: float,
    method: str = "crossings",
    t_start: float | None = None,
    t_end: float | None = None,
    c_guess: float | None = None,
    level: float | None = None,
) -> Celerity:
    """Celerity of waves running from probe a to probe b, ``dx`` (m) downstream, sampled at common t.

    ``method="crossings"``: the time from each zero-up-crossing at a to the
    matching one at b (mean over the window; phase celerity of regular waves).
    ``method="xcorr"``: the lag of the maximum of the unbiased cross-correlation
    (each lag normalised by its overlap, refined by a parabola).

    A periodic signal only fixes the lag modulo a period: with ``c_guess`` the
    lag within half a period of dx / c_guess is taken, without it the smallest
    non-negative lag, within one period (correct when the probes are less than
    a wavelength apart).
    """
    t, a = _pair(t, eta_a, "t", "eta_a")
    _, b = _pair(t, eta_b, "t", "eta_b")
    dx = float(dx)
    if not np.isfinite(dx) or dx == 0:
        raise ValueError(f"dx must be finite and non-zero, got {dx!r}")
    tw, aw = _window(t, a, t_start, t_end)
    _, bw = _window(t, b, t_start, t_end)
    lag_guess = None if c_guess is None else dx / float(c_guess)
    ta = zero_crossings(tw, aw, "up", level if level is not None else _mean_level(tw, aw, "up"))
    tb = zero_crossings(tw, bw, "up", level if level is not None else _mean_level(tw, bw, "up"))
    if ta.size < 2 or tb.size < 2:
        raise NotEnoughWaves(f"celerity needs at least 2 up-crossings at each probe, got {ta.size} and {tb.size}",
                             max(min(ta.size, tb.size) - 1, 0))
    period = float(np.mean(np.diff(ta)))
    if method == "crossings":
        lags = []
        for tai in ta:
            if lag_guess is None:
                later = tb[tb >= tai]
                if later.size:
                    lags.append(later[0] - tai)
            else:
                j = int(np.argmin(np.abs(tb - tai - lag_guess)))
                if abs(tb[j] - tai - lag_guess) <= 0.5 * period:
                    lags.append(tb[j] - tai)
        if len(lags) < 2:
            raise NotEnoughWaves(f"only {len(lags)} crossings at probe a have a partner at probe b", len(lags))
        lags = np.asarray(lags)
        lag, lag_std, n = float(np.mean(lags)), float(np.std(lags)), lags.size
    elif method == "xcorr":
        dt = _uniform_dt(tw)
        aa, bb = aw - np.mean(aw), bw - np.mean(bw)
        m = aa.size
        nfft = 1 << int(np.ceil(np.log2(2 * m)))
        r = np.fft.irfft(np.conj(np.fft.rfft(aa, nfft)) * np.fft.rfft(bb, nfft), nfft)[:m]  # r[k] = sum a[i] b[i+k]
        r = r / (m - np.arange(m))  # unbiased: the overlap shrinks with the lag
        lags_all = np.arange(m) * dt
        if lag_guess is None:
            ok = lags_all <= period
        else:
            ok = np.abs(lags_all - lag_guess) <= 0.5 * period
        if not np.any(ok):
            raise NotEnoughWaves("no admissible lag inside the record for the cross-correlation", 0)
        idx = np.flatnonzero(ok)
        k = int(idx[np.argmax(r[idx])])
        frac = 0.0
        if 0 < k < m - 1:
            denom = r[k - 1] - 2 * r[k] + r[k + 1]
            if denom < 0:
                frac = 0.5 * (r[k - 1] - r[k + 1]) / denom
        lag, lag_std, n = float((k + frac) * dt), 0.0, int(m)
    else:
        raise ValueError(f"method must be 'crossings' or 'xcorr', got {method!r}")
    if lag <= 0:
        raise NotEnoughWaves(f"the lag from probe a to probe b is {lag} s; cannot form a celerity", 0)
    return Celerity(c=dx / lag, lag=lag, lag_std=lag_std, dx=dx, method=method, n=n)


# --- comparison ---------------------------------------------------------------------
@dataclass(frozen=True)
class Comparison:
    """Error of a series against a reference over their common window.

    Phase errors are positive when the series lags the reference (its waves
    arrive later): phase_error_rad = 2 pi f phase_error_s, wrapped to (-pi, pi].
    """

    amplitude: float             # series' steady amplitude (mean H/2, m)
    amplitude_ref: float
    amplitude_error_pct: float   # 100 (amplitude - amplitude_ref) / amplitude_ref
    frequency: float             # dominant frequency of the reference (Hz)
    phase_error_rad: float
    phase_error_s: float
    rmse: float                  # root mean square of series - ref on the reference's samples
    n_waves: int
    n_waves_ref: int
    t_start: float
    t_end: float


def _dominant_frequency(t: np.ndarray, y: np.ndarray) -> float:
    dt = float(np.median(np.diff(t)))
    n = y.size
    w = np.hanning(n + 2)[1:-1]
    nfft = 8 * (1 << int(np.ceil(np.log2(n))))
    p = np.abs(np.fft.rfft(w * (y - np.mean(y)), nfft)) ** 2
    f = np.fft.rfftfreq(nfft, dt)
    return _log_parabola_peak(f, p)


def _fourier_coefficient(t: np.ndarray, y: np.ndarray, f: float) -> complex:
    w = np.hanning(y.size + 2)[1:-1]
    return complex(np.sum(w * (y - np.mean(y)) * np.exp(-2j * np.pi * f * (t - t[0]))))


def compare(
    t,
    series,
    t_ref,
    ref,
    t_start: float | None = None,
    t_end: float | None = None,
    kind: str = "up",
    min_waves: int = 2,
) -> Comparison:
    """Amplitude, phase and RMS error of ``series``(t) against ``ref``(t_ref) on their common window.

    The window is the overlap of both records, cut to [t_start, t_end] if given.
    Amplitudes are steady amplitudes (mean H/2 of the complete zero-crossing
    waves, :func:`steady_amplitude`) of each series in the window.  The phase
    error is taken from the cross-spectrum at the reference's dominant
    frequency (Hann-windowed Fourier coefficients of both, the series linearly
    interpolated onto the reference's samples); the RMSE is computed on those
    samples too.  Raises :class:`NotEnoughWaves` if either holds fewer than
    ``min_waves`` waves in the window.
    """
    t, series = _pair(t, series, "t", "series")
    t_ref, ref = _pair(t_ref, ref, "t_ref", "ref")
    lo = max(t[0], t_ref[0], -np.inf if t_start is None else float(t_start))
    hi = min(t[-1], t_ref[-1], np.inf if t_end is None else float(t_end))
    if hi <= lo:
        raise ValueError(f"series and ref have no common time window (series {t[0]}..{t[-1]}, "
                         f"ref {t_ref[0]}..{t_ref[-1]}, requested {t_start}..{t_end})")
    amp = steady_amplitude(t, series, lo, hi, kind=kind, min_waves=min_waves)
    amp_ref = steady_amplitude(t_ref, ref, lo, hi, kind=kind, min_waves=min_waves)
    tr, rr = _window(t_ref, ref, lo, hi)
    sr = np.interp(tr, t, series)
    # uniform grid for the spectral part (the reference may be unevenly sampled)
    dt = float(np.median(np.diff(tr)))
    tu = np.arange(tr[0], tr[-1] + 0.5 * dt, dt)
    tu = tu[tu <= tr[-1]]
    ru, su = np.interp(tu, tr, rr), np.interp(tu, tr, sr)
    f0 = _dominant_frequency(tu, ru)
    dphi = np.angle(_fourier_coefficient(tu, ru, f0) * np.conj(_fourier_coefficient(tu, su, f0)))
    err_pct = 100.0 * (amp.amplitude - amp_ref.amplitude) / amp_ref.amplitude if amp_ref.amplitude > 0 else np.inf
    return Comparison(
        amplitude=amp.amplitude,
        amplitude_ref=amp_ref.amplitude,
        amplitude_error_pct=float(err_pct),
        frequency=f0,
        phase_error_rad=float(dphi),
        phase_error_s=float(dphi / (2 * np.pi * f0)) if f0 > 0 else 0.0,
        rmse=float(np.sqrt(np.mean((sr - rr) ** 2))),
        n_waves=amp.n_waves,
        n_waves_ref=amp_ref.n_waves,
        t_start=float(lo),
        t_end=float(hi),
    )


# --- incident and reflected waves ---------------------------------------------------
@dataclass(frozen=True)
class Reflection:
    """Incident and reflected regular waves separated from gauges along the tank.

    At gauge p (x_p from the first gauge) eta_p = a_I cos(omega t - k x_p + phase_I)
    + a_R cos(omega t + k x_p + phase_R) + what does not fit (other harmonics, noise).
    """

    incident: float          # a_I (m)
    reflected: float         # a_R (m)
    kr: float                # a_R / a_I
    incident_phase: float    # rad, at the first gauge
    reflected_phase: float
    period: float            # s
    wavenumber: float        # rad/m
    method: str
    n_gauges: int
    residual: float          # rms misfit of the gauges' complex amplitudes (m; 0 with two gauges)
    t_start: float
    t_end: float


def harmonic_amplitudes(t, y, omega: float, n_harmonics: int = 3) -> np.ndarray:
    """Complex amplitudes Z_n, n = 1..n_harmonics, of y ~ mean + sum Re(Z_n e^{i n omega t}), by least
    squares over the samples given (whole periods keep the harmonics apart)."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    cols = [np.ones_like(t)]
    for n in range(1, n_harmonics + 1):
        cols += [np.cos(n * omega * t), np.sin(n * omega * t)]
    c, *_ = np.linalg.lstsq(np.stack(cols, axis=1), y, rcond=None)
    return c[1::2] - 1j * c[2::2]


def _harmonic_amplitude(t: np.ndarray, y: np.ndarray, omega: float, n_harmonics: int = 3) -> complex:
    """Complex amplitude Z of y ~ Re(Z e^{i omega t}), least squares with the mean and harmonics
    2..n_harmonics beside it (a steep wave's harmonics then do not leak into the first)."""
    return complex(harmonic_amplitudes(t, y, omega, n_harmonics)[0])


def reflection_analysis(
    t,
    etas,
    x,
    depth: float,
    period: float | None = None,
    t_start: float | None = None,
    t_end: float | None = None,
    min_spacing: float = 0.05,
    g: float = G,
) -> Reflection:
    """Separate a regular wave into incident and reflected parts from two or more gauges.

    ``etas``: one series per gauge, sampled at the common times t; ``x``: the gauges'
    positions (m, along the wave's direction of travel).  Each gauge's complex
    amplitude Z_p at omega = 2 pi / period (the dominant frequency of the first gauge
    if None) is taken over a whole number of periods of the window, then

        Z_p = A_I e^{-i k x_p} + A_R e^{+i k x_p}

    is solved for A_I, A_R: exactly with two gauges (Goda & Suzuki 1976), by least
    squares with three or more (Mansard & Funke 1980), k from the dispersion
    relation at ``depth``.  The separation is singular when every gauge spacing is a
    multiple of L/2; gauges whose spacings all lie within ``min_spacing`` L of such
    a multiple (Goda & Suzuki's 0.05 < dx/L < 0.45 for two) are refused.
    """
    t = _series("t", t)
    if len(etas) != len(x):
        raise ValueError(f"got {len(etas)} gauge series for {len(x)} gauge positions")
    if len(etas) < 2:
        raise ValueError("the separation needs at least two gauges")
    series = [_pair(t, e, "t", f"etas[{p}]")[1] for p, e in enumerate(etas)]
    x = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(x)):
        raise ValueError(f"gauge positions must be finite, got {x.tolist()}")
    if not 0 < min_spacing < 0.25:
        raise ValueError(f"min_spacing must be in (0, 0.25) wavelengths, got {min_spacing!r}")
    lo = t[0] if t_start is None else max(float(t_start), t[0])
    hi = t[-1] if t_end is None else min(float(t_end), t[-1])
    if hi <= lo:
        raise ValueError(f"t_end ({t_end}) must be after t_start ({t_start}) inside the record")
    keep = (t >= lo) & (t <= hi)
    tw = t[keep]
    if period is None:
        if tw.size < 8:
            raise NotEnoughWaves(f"only {tw.size} samples in the window [{lo}, {hi}]", 0)
        f0 = _dominant_frequency(tw, series[0][keep])
        if not f0 > 0:
            raise NotEnoughWaves("the first gauge has no dominant frequency in the window", 0)
        period = 1.0 / f0
    period = float(period)
    if not (np.isfinite(period) and period > 0):
        raise ValueError(f"period must be positive and finite, got {period!r}")
    n_periods = int(np.floor((tw[-1] - tw[0]) / period + 1e-9)) if tw.size else 0
    if n_periods < 2:
        raise NotEnoughWaves(f"the window [{lo:.3f}, {hi:.3f}] s holds fewer than 2 periods of {period:g} s",
                             n_periods)
    whole = tw <= tw[0] + n_periods * period + 1e-9 * period
    tw = tw[whole]
    k = float(wavenumber(period, depth, g))
    L = 2 * np.pi / k
    xr = x - x[0]
    s = np.abs(np.sum(np.exp(2j * k * xr)))
    if 1.0 - s / x.size < 1.0 - np.cos(2 * np.pi * min_spacing):
        raise ValueError(
            f"gauges at x = {np.round(x, 6).tolist()} m cannot separate incident and reflected waves of "
            f"L = {L:.4g} m: their spacings {np.round(np.diff(x), 6).tolist()} m are within {min_spacing:g} L "
            f"of a multiple of L/2 (two gauges need {min_spacing:g} < dx/L mod 0.5 < {0.5 - min_spacing:g})")
    omega = 2 * np.pi / period
    Z = np.array([_harmonic_amplitude(tw - tw[0], e[keep][whole], omega) for e in series])
    M = np.stack([np.exp(-1j * k * xr), np.exp(1j * k * xr)], axis=1)
    (a_i, a_r), *_ = np.linalg.lstsq(M, Z, rcond=None)
    residual = float(np.sqrt(np.mean(np.abs(Z - M @ np.array([a_i, a_r])) ** 2)))
    # phases referred to t = 0 of the record, not of the window
    shift = np.exp(-1j * omega * tw[0])
    a_i, a_r = a_i * shift, a_r * shift
    return Reflection(
        incident=float(abs(a_i)), reflected=float(abs(a_r)),
        kr=float(abs(a_r) / abs(a_i)) if abs(a_i) > 0 else float("inf"),
        incident_phase=float(np.angle(a_i)), reflected_phase=float(np.angle(a_r)),
        period=period, wavenumber=k,
        method="Goda & Suzuki (1976)" if x.size == 2 else "Mansard & Funke (1980)",
        n_gauges=int(x.size), residual=residual if x.size > 2 else 0.0,
        t_start=float(tw[0]), t_end=float(tw[-1]),
    )


def two_gauge_reflection(t, eta1, eta2, dx: float, depth: float, period: float | None = None,
                         t_start: float | None = None, t_end: float | None = None, g: float = G) -> Reflection:
    """Goda & Suzuki (1976): incident and reflected waves from two gauges ``dx`` apart
    (gauge 2 downstream); see :func:`reflection_analysis`."""
    return reflection_analysis(t, [eta1, eta2], [0.0, float(dx)], depth, period, t_start, t_end, g=g)


def three_gauge_reflection(t, eta1, eta2, eta3, x12: float, x13: float, depth: float,
                           period: float | None = None, t_start: float | None = None,
                           t_end: float | None = None, g: float = G) -> Reflection:
    """Mansard & Funke (1980): least-squares separation from three gauges at 0, x12, x13
    (they suggest x12 ~ L/10 and L/6 < x13 < L/3, away from L/5 and 3L/10); see
    :func:`reflection_analysis`."""
    return reflection_analysis(t, [eta1, eta2, eta3], [0.0, float(x12), float(x13)], depth, period,
                               t_start, t_end, g=g)
