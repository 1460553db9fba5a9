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

import numpy as np

G = 9.81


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


def stokes_second_order_ratio(H, T, h, g: float = G):
    """a2 / a1 of a second-order Stokes wave of height H: the bound second harmonic
    (ka/4) cosh kh (2 + cosh 2kh) / sinh^3 kh, a = H/2.  The crest of the wave sits
    that fraction above the first-order amplitude, the trough that fraction above
    minus it; it grows like the Ursell number in shallow water."""
    k = np.asarray(wavenumber(T, h, g))
    h_arr = _check_positive("h", h)
    a = np.asarray(H, dtype=float) / 2.0
    kh = k * h_arr
    return _out(a * k / 4.0 * np.cosh(kh) * (2.0 + np.cosh(2.0 * kh)) / np.sinh(kh) ** 3)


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
