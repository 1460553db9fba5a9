"""Linear wave theory and first-order wave-maker theory (Biesel).

All functions accept scalars or numpy arrays (broadcast), SI units.
"""
from __future__ import annotations

import numpy as np

G = 9.81


def _check_positive(name, v):
    a = np.asarray(v, dtype=float)
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{name} must be positive and finite, got {v!r}")
    return a


def wavenumber(T, h, g: float = G):
    """Wavenumber k (rad/m) solving omega^2 = g k tanh(k h) for period T (s), depth h (m).

    Newton iteration on f(kh) = kh tanh(kh) - omega^2 h / g from a start (Guo 2002's
    explicit approximation) that is within 1 % everywhere from shallow to deep water;
    converges to machine precision in a few steps.
    """
    T = _check_positive("T", T)
    h = _check_positive("h", h)
    omega = 2 * np.pi / T
    y = omega ** 2 * h / g  # = kh tanh(kh)
    # Guo (2002): kh ~ y (1 - exp(-y^(5/4)))^(-2/5)
    x = y * (1.0 - np.exp(-np.power(y, 1.25))) ** (-0.4)
    for _ in range(50):
        th = np.tanh(x)
        f = x * th - y
        df = th + x * (1.0 - th * th)
        dx = f / df
        x = x - dx
        if np.all(np.abs(dx) <= 1e-14 * np.maximum(x, 1.0)):
            break
    k = x / h
    return float(k) if np.ndim(k) == 0 else k


def wavelength(T, h, g: float = G):
    return 2 * np.pi / wavenumber(T, h, g)


def phase_velocity(T, h, g: float = G):
    return (2 * np.pi / np.asarray(T, dtype=float)) / wavenumber(T, h, g)


def group_velocity(T, h, g: float = G):
    k = wavenumber(T, h, g)
    kh = k * np.asarray(h, dtype=float)
    n = 0.5 * (1.0 + 2 * kh / np.sinh(2 * kh)) if np.ndim(kh) else 0.5 * (1.0 + (2 * kh / np.sinh(2 * kh) if kh < 350 else 0.0))
    return n * phase_velocity(T, h, g)


def biesel_piston(T, h, g: float = G):
    """Piston wave maker's height-to-stroke ratio H/S = 2 sinh^2(kh) / (kh + sinh kh cosh kh).

    With S = 2A the full stroke, the wave amplitude is H/2 = (H/S) * A.
    """
    kh = np.asarray(wavenumber(T, h, g)) * np.asarray(h, dtype=float)
    kh = np.minimum(kh, 350.0)  # deep-water limit H/S -> 2; avoids overflow
    r = 2 * np.sinh(kh) ** 2 / (kh + np.sinh(kh) * np.cosh(kh))
    return float(r) if np.ndim(r) == 0 else r


def biesel_flap(T, h, g: float = G):
    """Flap (hinged at the bottom) wave maker's H/S = 4 sinh(kh) (kh sinh kh - cosh kh + 1) / (kh (sinh 2kh + 2kh))."""
    kh = np.asarray(wavenumber(T, h, g)) * np.asarray(h, dtype=float)
    kh = np.minimum(kh, 350.0)
    r = 4 * np.sinh(kh) * (kh * np.sinh(kh) - np.cosh(kh) + 1) / (kh * (np.sinh(2 * kh) + 2 * kh))
    return float(r) if np.ndim(r) == 0 else r
