"""Linear wave theory and first-order wave-maker theory (Biesel).

All functions accept scalars or numpy arrays (broadcast against each other),
SI units: periods T in s, depths h in m, wavenumbers k in rad/m, heights in m.
A scalar input gives a Python float back, an array input an ndarray.

Conventions used across the package:

* ``H`` is the wave height (crest to trough), ``a = H/2`` the amplitude;
* ``S`` is the piston's full stroke and ``A = S/2`` its amplitude, so the
  first-order wave amplitude is ``a = (H/S) * A``;
* ``z`` is measured upward from the tank bottom (``0 <= z <= h``).
"""
from __future__ import annotations

import math

import numpy as np

#: gravity (m/s^2), fresh water's density (kg/m^3) and kinematic viscosity (m^2/s) near 20 C: the
#: constants every tier, sensor and check uses
G = 9.81
RHO_WATER = 1000.0
NU_WATER = 1.0e-6


def _check_positive(name, v):
    a = np.asarray(v, dtype=float)
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{name} must be positive and finite, got {v!r}")
    return a


def _out(a):
    """A 0-d result as float, anything else as ndarray."""
    return float(a) if np.ndim(a) == 0 else a


# --- dispersion ---------------------------------------------------------------
def wavenumber_from_omega(omega, h, g: float = G):
    """Wavenumber k solving omega^2 = g k tanh(k h) for angular frequency omega >= 0.

    omega = 0 gives k = 0 (the limit of an infinitely long wave), which the
    linear tank's filter design needs at the DC bin.

    Newton iteration on f(kh) = kh tanh(kh) - omega^2 h / g from Guo's (2002)
    explicit approximation, which is within 1 % everywhere from shallow to deep
    water; it converges to machine precision in a few steps.
    """
    omega = np.asarray(omega, dtype=float)
    if not np.all(np.isfinite(omega)) or np.any(omega < 0):
        raise ValueError(f"omega must be finite and >= 0, got {omega!r}")
    h = _check_positive("h", h)
    omega, h = np.broadcast_arrays(omega, h)
    y = omega ** 2 * h / g  # = kh tanh(kh)
    x = np.zeros_like(y)
    wet = y > 0
    yw = y[wet]
    # Guo (2002): kh ~ y (1 - exp(-y^(5/4)))^(-2/5); -expm1 keeps it exact for tiny y
    xw = yw * (-np.expm1(-np.power(yw, 1.25))) ** (-0.4)
    for _ in range(50):
        th = np.tanh(xw)
        f = xw * th - yw
        df = th + xw * (1.0 - th * th)
        dx = f / df
        xw = xw - dx
        if np.all(np.abs(dx) <= 1e-15 * xw):
            break
    x[wet] = xw
    return _out(x / h)


def wavenumber(T, h, g: float = G):
    """Wavenumber k (rad/m) solving omega^2 = g k tanh(k h) for period T (s), depth h (m)."""
    T = _check_positive("T", T)
    return wavenumber_from_omega(2 * np.pi / T, h, g)


def deep_water_wavenumber(T, g: float = G):
    """k0 = omega^2 / g, the deep-water limit (kh >> 1) of the dispersion relation."""
    T = _check_positive("T", T)
    return _out((2 * np.pi / T) ** 2 / g)


def shallow_water_wavenumber(T, h, g: float = G):
    """omega / sqrt(g h), the shallow-water limit (kh << 1) of the dispersion relation."""
    T = _check_positive("T", T)
    h = _check_positive("h", h)
    return _out((2 * np.pi / T) / np.sqrt(g * h))


def wavelength(T, h, g: float = G):
    """Wave length L = 2 pi / k (m)."""
    return _out(2 * np.pi / np.asarray(wavenumber(T, h, g)))


def phase_velocity(T, h, g: float = G):
    """Phase velocity c = omega / k (m/s); sqrt(g h) in shallow, g T / (2 pi) in deep water."""
    T = _check_positive("T", T)
    return _out((2 * np.pi / T) / np.asarray(wavenumber(T, h, g)))


def group_velocity_ratio_kh(kh):
    """n = cg / c = (1 + 2kh / sinh 2kh) / 2 as a function of kh >= 0.

    Written as 2kh/sinh(2kh) = 4kh e^{-2kh} / (1 - e^{-4kh}) so that neither large
    kh (sinh overflows; n -> 1/2) nor small kh (n -> 1) needs a special case.
    """
    kh = np.asarray(kh, dtype=float)
    safe = np.where(kh > 0, kh, 1.0)  # kh = 0 is the limit 2kh/sinh 2kh = 1
    ratio = np.where(kh > 0, 4 * safe * np.exp(-2 * safe) / -np.expm1(-4 * safe), 1.0)
    return _out(0.5 * (1.0 + ratio))


def group_velocity(T, h, g: float = G):
    """Group velocity cg = n c (m/s): sqrt(g h) in shallow water, c/2 in deep water."""
    T = _check_positive("T", T)
    h = _check_positive("h", h)
    k = np.asarray(wavenumber(T, h, g))
    n = np.asarray(group_velocity_ratio_kh(k * h))
    return _out(n * (2 * np.pi / T) / k)


def dynamic_pressure_factor_kz(k, h, z):
    """cosh(k z) / cosh(k h), the linear pressure attenuation at height z above the bottom.

    Written with exponentials so that deep water (large k h) does not overflow;
    k = 0 gives 1 (hydrostatic long wave).
    """
    k = np.asarray(k, dtype=float)
    h = np.asarray(h, dtype=float)
    z = np.asarray(z, dtype=float)
    return _out(np.exp(k * (z - h)) * (1.0 + np.exp(-2 * k * z)) / (1.0 + np.exp(-2 * k * h)))


def dynamic_pressure_factor(T, h, z, g: float = G):
    """Kp(z) = cosh(k z) / cosh(k h) for period T, depth h, z up from the bottom (0 <= z <= h)."""
    z_arr = np.asarray(z, dtype=float)
    h_arr = _check_positive("h", h)
    if np.any(z_arr < 0) or np.any(z_arr > h_arr):
        raise ValueError(f"z must lie in [0, h] (measured up from the bottom), got z={z!r}, h={h!r}")
    return dynamic_pressure_factor_kz(wavenumber(T, h, g), h_arr, z_arr)


# --- wave makers ----------------------------------------------------------------
def piston_transfer_kh(kh):
    """Piston H/S = 2 sinh^2(kh) / (kh + sinh kh cosh kh) as a function of kh >= 0.

    Dividing by sinh kh cosh kh gives the overflow-free form tanh(kh) / n with
    n = cg / c: -> kh in shallow water, -> 2 in deep water.
    """
    kh = np.asarray(kh, dtype=float)
    return _out(np.tanh(kh) / np.asarray(group_velocity_ratio_kh(kh)))


def flap_transfer_kh(kh):
    """Bottom-hinged flap H/S = 4 sinh kh (kh sinh kh - cosh kh + 1) / (kh (sinh 2kh + 2kh)).

    Divided through by sinh 2kh: 2 (kh tanh kh - 1 + sech kh) / (kh (1 + 2kh/sinh 2kh)),
    which stays finite for any kh > 0 (-> kh/2 shallow, -> 2 deep).
    """
    kh = np.asarray(kh, dtype=float)
    safe = np.where(kh > 0, kh, 1.0)
    sech = 2 * np.exp(-safe) / (1.0 + np.exp(-2 * safe))
    n = np.asarray(group_velocity_ratio_kh(safe))
    r = 2 * (safe * np.tanh(safe) - 1.0 + sech) / (safe * 2 * n)
    return _out(np.where(kh > 0, r, 0.0))


def biesel_piston(T, h, g: float = G):
    """Piston wave maker's height-to-stroke ratio H/S = 2 sinh^2(kh) / (kh + sinh kh cosh kh).

    With S = 2A the full stroke, the wave amplitude is H/2 = (H/S) * A.
    k is the finite-depth wavenumber of :func:`wavenumber`.
    """
    k = np.asarray(wavenumber(T, h, g))
    return piston_transfer_kh(k * np.asarray(h, dtype=float))


def biesel_flap(T, h, g: float = G):
    """Flap (hinged at the bottom) wave maker's H/S = 4 sinh(kh) (kh sinh kh - cosh kh + 1) / (kh (sinh 2kh + 2kh))."""
    k = np.asarray(wavenumber(T, h, g))
    return flap_transfer_kh(k * np.asarray(h, dtype=float))


def biesel_piston_deep_water_k(T, h, g: float = G):
    """Piston H/S of Eq. (8) evaluated with the deep-water wavenumber omega^2/g instead of k(T, h).

    This is *not* correct wave-maker theory outside deep water.  It exists to
    document the reference paper's Table 5: its Biesel column for T = 1.95 s
    (e.g. 14.0 mm for A = 33 mm, h = 0.4 m) is reproduced by this function, while
    :func:`biesel_piston` gives 23.0 mm with the finite-depth k of the paper's own Table 2.
    """
    k0 = np.asarray(deep_water_wavenumber(T, g))
    h = _check_positive("h", h)
    return piston_transfer_kh(k0 * h)


def piston_stroke_for_height(H, T, h, g: float = G):
    """Full piston stroke S (m) that makes a first-order wave of height H (inverse Biesel)."""
    H = np.asarray(H, dtype=float)
    if not np.all(np.isfinite(H)) or np.any(H < 0):
        raise ValueError(f"H must be finite and >= 0, got {H!r}")
    return _out(H / np.asarray(biesel_piston(T, h, g)))


def piston_amplitude_for_amplitude(a, T, h, g: float = G):
    """Piston amplitude A = S/2 (m) that makes a first-order wave of amplitude a = H/2."""
    return piston_stroke_for_height(a, T, h, g)


def viscous_decay_rate(T, h, nu, g: float = G):
    """Amplitude decay rate 2 nu k^2 (1/s) of a linear wave in a fluid of kinematic
    viscosity nu, from the bulk dissipation of its irrotational motion (Lamb); the
    same at any depth, since the strain of cosh/sinh profiles sums to the energy's.
    Divided by the group velocity it is the decay per metre travelled."""
    nu = np.asarray(nu, dtype=float)
    if np.any(nu < 0) or not np.all(np.isfinite(nu)):
        raise ValueError(f"nu must be finite and >= 0, got {nu!r}")
    k = np.asarray(wavenumber(T, h, g))
    return _out(2.0 * nu * k ** 2)


def stokes_bound_harmonic_kh(kh):
    """cosh kh (2 + cosh 2kh) / (4 sinh^3 kh) = coth(kh) (2 + 3 / sinh^2 kh) / 4, the bound
    second harmonic of a Stokes wave per k a^2 (a2 = k a^2 times this); written in the second
    form it does not overflow (-> 1/2 in deep water, -> 3 / (4 (kh)^3) in shallow water)."""
    kh = _check_positive("kh", kh)
    e = np.exp(-2.0 * kh)
    inv_sinh2 = 4.0 * e / (-np.expm1(-2.0 * kh)) ** 2
    return _out((2.0 + 3.0 * inv_sinh2) / (4.0 * np.tanh(kh)))


def stokes_second_order_ratio(H, T, h, g: float = G):
    """a2 / a1 of a second-order Stokes wave of height H: the bound second harmonic
    (ka/4) cosh kh (2 + cosh 2kh) / sinh^3 kh, a = H/2.  The crest of the wave sits
    that fraction above the first-order amplitude, the trough that fraction above
    minus it; it grows like the Ursell number in shallow water."""
    k = np.asarray(wavenumber(T, h, g))
    h_arr = _check_positive("h", h)
    a = np.asarray(H, dtype=float) / 2.0
    return _out(a * k * np.asarray(stokes_bound_harmonic_kh(k * h_arr)))


def wave_steepness(H, T, h, g: float = G):
    """Steepness H / L (the breaking limit is about 1/7 in deep water)."""
    return _out(np.asarray(H, dtype=float) / np.asarray(wavelength(T, h, g)))


def ursell_number(H, T, h, g: float = G):
    """Ursell number H L^2 / h^3: well below ~25 linear/Stokes theory applies, above it cnoidal."""
    h_arr = _check_positive("h", h)
    L = np.asarray(wavelength(T, h, g))
    return _out(np.asarray(H, dtype=float) * L ** 2 / h_arr ** 3)


def relative_depth(T, h, g: float = G):
    """h / L, the ratio the reference paper's Table 2 lists (0.5 and more is deep water)."""
    h_arr = _check_positive("h", h)
    return _out(h_arr / np.asarray(wavelength(T, h, g)))


# --- linear kinematics -------------------------------------------------------------
def velocity_factors_kz(omega, k, h, z):
    """(U, W) = (omega cosh kz / sinh kh, omega sinh kz / sinh kh): the horizontal and
    vertical velocity amplitudes per unit surface amplitude of a progressive linear
    wave at height z above the bottom (0 <= z <= h).  For eta = a cos(omega t - k x):
    u = a U cos(omega t - k x), w = -a W sin(omega t - k x); at z = h, W = omega
    (the surface moves with the water).  Exponential forms: no overflow in deep water;
    k = 0 (omega = 0) gives U = W = 0."""
    omega = np.asarray(omega, dtype=float)
    k = np.asarray(k, dtype=float)
    h = np.asarray(h, dtype=float)
    z = np.asarray(z, dtype=float)
    safe = np.where(k > 0, k, 1.0)
    # omega / sinh kh = 2 omega e^{-kh} / (1 - e^{-2kh}), times cosh / sinh kz in e^{kz} form
    base = np.where(k > 0, 2.0 * omega / -np.expm1(-2.0 * safe * h), 0.0)
    up = np.exp(safe * (z - h))
    down = np.exp(-safe * (z + h))
    return _out(base * 0.5 * (up + down)), _out(base * 0.5 * (up - down))


def linear_wave_kinematics(a, T, h, x, z, t, phase: float = 0.0, rho: float = RHO_WATER, g: float = G):
    """Closed-form progressive linear (Airy) wave eta = a cos(omega t - k x + phase):
    (eta, u, w, p) at (x, z, t), z up from the bottom (0 <= z <= h), with
    u = a omega cosh kz / sinh kh cos(.), w = -a omega sinh kz / sinh kh sin(.) and the
    dynamic pressure p = rho g cosh kz / cosh kh eta.  The reference the linear tier's
    kinematics are checked against."""
    T = _check_positive("T", T)
    h = _check_positive("h", h)
    omega = 2 * np.pi / T
    k = np.asarray(wavenumber(T, h, g))
    theta = omega * np.asarray(t, dtype=float) - k * np.asarray(x, dtype=float) + phase
    U, W = velocity_factors_kz(omega, k, h, z)
    eta = np.asarray(a, dtype=float) * np.cos(theta)
    u = np.asarray(a, dtype=float) * np.asarray(U) * np.cos(theta)
    w = -np.asarray(a, dtype=float) * np.asarray(W) * np.sin(theta)
    p = rho * g * np.asarray(dynamic_pressure_factor_kz(k, h, z)) * eta
    return _out(eta), _out(u), _out(w), _out(p)


# --- second order ------------------------------------------------------------------
def stokes_bound_velocity_factors_kz(omega, k, h, z):
    """(U2, W2) = (3/4) omega k (cosh 2kz, sinh 2kz) / sinh^4 kh: the second-order Stokes
    velocities per a^2, u2 = a^2 U2 cos 2(omega t - kx), w2 = -a^2 W2 sin 2(omega t - kx),
    from the potential (3/8) a^2 omega cosh 2kz / sinh^4 kh sin 2(kx - omega t)
    (Dean & Dalrymple 1991, z up from the bottom).  Exponential forms, no overflow."""
    omega = np.asarray(omega, dtype=float)
    k = _check_positive("k", k)
    h = np.asarray(h, dtype=float)
    z = np.asarray(z, dtype=float)
    # cosh 2kz / sinh^4 kh = 8 (e^{2k(z - 2h)} + e^{-2k(z + 2h)}) / (1 - e^{-2kh})^4
    c = 0.75 * omega * k * 8.0 / (-np.expm1(-2.0 * k * h)) ** 4
    up = np.exp(2.0 * k * (z - 2.0 * h))
    down = np.exp(-2.0 * k * (z + 2.0 * h))
    return _out(c * (up + down)), _out(c * (up - down))


def stokes_second_order(a, T, h, x, z, t, phase: float = 0.0, g: float = G):
    """The second-order bound terms of a Stokes wave whose first order is
    eta1 = a cos(theta), theta = omega t - k x + phase: (eta2, u2, w2) at (x, z, t),
    eta2 = a2 cos 2 theta with a2 = k a^2 cosh kh (2 + cosh 2kh) / (4 sinh^3 kh)
    (:func:`stokes_bound_harmonic_kh`), u2, w2 from :func:`stokes_bound_velocity_factors_kz`.
    No mean terms: the mean flow depends on the tank (return current, see
    :func:`stokes_drift_transport`)."""
    T = _check_positive("T", T)
    h = _check_positive("h", h)
    omega = 2 * np.pi / T
    k = np.asarray(wavenumber(T, h, g))
    theta = 2.0 * (omega * np.asarray(t, dtype=float) - k * np.asarray(x, dtype=float) + phase)
    a2 = np.asarray(a, dtype=float) ** 2
    U2, W2 = stokes_bound_velocity_factors_kz(omega, k, h, z)
    eta2 = a2 * k * np.asarray(stokes_bound_harmonic_kh(k * h)) * np.cos(theta)
    return _out(eta2), _out(a2 * np.asarray(U2) * np.cos(theta)), _out(-a2 * np.asarray(W2) * np.sin(theta))


def stokes_drift_transport(a, T, h, g: float = G):
    """Mean volume flux per unit width of a progressive wave of amplitude a, to second
    order: a^2 omega coth(kh) / 2 = E / (rho c) (m^2/s).  In a closed flume an Eulerian
    return current of this flux over the depth, -a^2 omega coth(kh) / (2 h), balances it."""
    T = _check_positive("T", T)
    h = _check_positive("h", h)
    omega = 2 * np.pi / T
    k = np.asarray(wavenumber(T, h, g))
    return _out(np.asarray(a, dtype=float) ** 2 * omega / np.tanh(k * h) / 2.0)


def second_harmonic_wavenumber(T, h, g: float = G):
    """k2 of the free second harmonic, (2 omega)^2 = g k2 tanh(k2 h)."""
    T = _check_positive("T", T)
    return wavenumber(T / 2.0, h, g)


def second_harmonic_beat_length(T, h, g: float = G):
    """2 pi / |2k - k2|: the distance over which the bound (2k) and the free (k2) second
    harmonics of a regular wave go in and out of phase."""
    k = np.asarray(wavenumber(T, h, g))
    k2 = np.asarray(second_harmonic_wavenumber(T, h, g))
    return _out(2 * np.pi / np.abs(2.0 * k - k2))


def madsen_piston_correction(H, T, h, g: float = G):
    """Amplitude X2 (m) of Madsen's (1971) second-order piston correction: the piston
    A sin(omega t + phi) (A from inverse Biesel for height H) plus
    X2 sin(2 omega t + 2 phi) makes the Stokes wave without the spurious free second
    harmonic, with

        X2 = H^2 / (32 h) (3 cosh kh / sinh^3 kh - 2 / m1),   m1 = H/S (Biesel).

    Madsen derived it for long waves (a depth-uniform second-order flux at the paddle,
    the evanescent modes left out); Schaeffer (1996) gives the full second-order
    wave-maker theory, which differs from it for kh above about 1.  May be negative."""
    h_arr = _check_positive("h", h)
    k = np.asarray(wavenumber(T, h, g))
    kh = k * h_arr
    m1 = np.asarray(piston_transfer_kh(kh))
    H = np.asarray(H, dtype=float)
    bound = 4.0 * np.asarray(stokes_bound_harmonic_kh(kh)) - 2.0 / np.tanh(kh)  # 3 cosh/sinh^3 by identity
    return _out(H ** 2 / (32.0 * h_arr) * (bound - 2.0 / m1))


def spurious_second_harmonic(H, T, h, g: float = G):
    """Signed amplitude b of the free second harmonic an uncorrected sinusoidal piston
    emits (Madsen 1971): with the first order eta1 = a cos(omega t - k x),
    eta_free = b cos(2 omega t - k2 x), b = -m1(k2 h) X2 with X2 from
    :func:`madsen_piston_correction` and m1(k2 h) Biesel's H/S at 2 omega (the wave the
    correction stroke would make cancels it)."""
    h_arr = _check_positive("h", h)
    k2 = np.asarray(second_harmonic_wavenumber(T, h, g))
    return _out(-np.asarray(piston_transfer_kh(k2 * h_arr)) * np.asarray(madsen_piston_correction(H, T, h, g)))


def second_harmonic_amplitude(x, H, T, h, corrected: bool = False, g: float = G):
    """Steady amplitude (m) of the second harmonic at x of a regular wave of height H made
    by a piston: |a2 e^{-2ikx} + b e^{-i k2 x}| with a2 the Stokes bound harmonic and b the
    spurious free one (:func:`spurious_second_harmonic`; 0 if the piston is ``corrected``
    with :func:`madsen_piston_correction`).  It beats between |a2 - |b|| and a2 + |b| over
    :func:`second_harmonic_beat_length`."""
    k = np.asarray(wavenumber(T, h, g))
    k2 = np.asarray(second_harmonic_wavenumber(T, h, g))
    x = np.asarray(x, dtype=float)
    a2 = np.asarray(stokes_second_order_ratio(H, T, h, g)) * np.asarray(H, dtype=float) / 2.0
    b = 0.0 if corrected else np.asarray(spurious_second_harmonic(H, T, h, g))
    return _out(np.abs(a2 * np.exp(-2j * k * x) + b * np.exp(-1j * k2 * x)))


# --- losses ------------------------------------------------------------------------
def loss_decay_rate(k, loss_per_wavelength: float = 0.0, decay_per_metre: float = 0.0):
    """Amplitude decay rate D (1/m), amplitude ~ exp(-D x), of waves of wavenumber k that lose
    the fraction ``loss_per_wavelength`` of their amplitude over each wavelength travelled,
    plus a frequency-independent ``decay_per_metre``: D = -ln(1 - d) k / (2 pi) + D0, so that
    exp(-D x) = (1 - d)^(x / L) exp(-D0 x)."""
    if not (0.0 <= loss_per_wavelength < 1.0):
        raise ValueError(f"loss_per_wavelength must be in [0, 1), got {loss_per_wavelength!r}")
    if not (math.isfinite(decay_per_metre) and decay_per_metre >= 0.0):
        raise ValueError(f"decay_per_metre must be finite and >= 0, got {decay_per_metre!r}")
    k = np.asarray(k, dtype=float)
    return _out(-math.log1p(-loss_per_wavelength) * k / (2 * math.pi) + decay_per_metre)


def boundary_layer_decay_rate(T, h, nu: float = 1.0e-6, width: float | None = None, g: float = G):
    """Amplitude decay rate D (1/m) of a linear wave from the laminar boundary layers of a
    flume (Hunt 1952): with the side walls of a flume ``width`` b apart,
    D = (2k / b) sqrt(nu / (2 omega)) (k b + sinh 2kh) / (2kh + sinh 2kh); the bottom alone
    (width None: a wide basin) D = 2 k^2 sqrt(nu / (2 omega)) / (2kh + sinh 2kh)."""
    T = _check_positive("T", T)
    h = _check_positive("h", h)
    if not (math.isfinite(nu) and nu >= 0):
        raise ValueError(f"nu must be finite and >= 0, got {nu!r}")
    omega = 2 * np.pi / T
    k = np.asarray(wavenumber(T, h, g))
    s = np.sqrt(nu / (2.0 * omega))
    # divided through by sinh 2kh: 2kh / sinh 2kh = (2n - 1) of the group velocity ratio
    ratio = 2.0 * np.asarray(group_velocity_ratio_kh(k * h)) - 1.0
    if width is None:
        return _out(2.0 * k ** 2 * s * 2.0 * np.exp(-2 * k * h) / -np.expm1(-4 * k * h) / (ratio + 1.0))
    b = _check_positive("width", width)
    return _out(2.0 * k / b * s * (k * b * 2.0 * np.exp(-2 * k * h) / -np.expm1(-4 * k * h) + 1.0) / (ratio + 1.0))
