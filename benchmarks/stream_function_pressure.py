"""What a steep wave's dynamic pressure is under nonlinear theory, against the linear formula the bed
sensor is checked with (rho g a1 cosh(k z) / cosh(k h), a1 the elevation's first harmonic).

    pip install raschii   # Fenton's stream-function waves (the `reference` extra)
    PYTHONPATH=. python benchmarks/stream_function_pressure.py --height 0.099 --depth 0.5 --period 1.2 --z 0 0.1 0.2 0.3 0.4

The wave is Fenton's steady stream-function solution (raschii, N Fourier modes). Its pressure comes from
Bernoulli's equation in the frame moving with the crest, p / rho = R + c u - (u^2 + w^2) / 2 - g z, R
fixed by p = 0 on the surface (its spread over the surface is printed: the solution's own error). Each
height's first harmonic over one wavelength is divided by the linear formula with the wave's own k and
with linear theory's k at the same period.
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from wavegym import theory


def first_harmonic(y: np.ndarray) -> float:
    return float(2.0 * abs(np.fft.rfft(y)[1]) / y.size)


def pressure_profile(height: float, depth: float, period: float, heights, modes: int = 16, samples: int = 256):
    import raschii

    wave = raschii.FentonWave(height, depth, period=period, N=modes, g=theory.G)
    c = wave.length / period
    k_own = 2.0 * math.pi / wave.length
    k_lin = float(theory.wavenumber(period, depth))
    x = np.linspace(0.0, wave.length, samples, endpoint=False)
    surface = wave.surface_elevation(x)  # raschii's z runs up from the bed
    vs = wave.velocity(x, surface)
    bernoulli = -c * vs[:, 0] + 0.5 * (vs ** 2).sum(axis=1) + theory.G * surface
    R = float(bernoulli.mean())
    a1 = first_harmonic(surface - depth)
    rows = []
    for z in heights:
        v = wave.velocity(x, np.full_like(x, max(z, 1e-9)))
        p = R + c * v[:, 0] - 0.5 * (v ** 2).sum(axis=1) - theory.G * z
        p1 = first_harmonic(p)
        rows.append({"z": z,
                     "own_k": p1 / (theory.G * a1 * math.cosh(k_own * z) / math.cosh(k_own * depth)),
                     "linear_k": p1 / (theory.G * a1 * math.cosh(k_lin * z) / math.cosh(k_lin * depth))})
    return {"a1": a1, "length": wave.length, "linear_length": 2.0 * math.pi / k_lin,
            "bernoulli_spread": float(bernoulli.std()), "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--height", type=float, required=True, help="crest-to-trough height (m)")
    ap.add_argument("--depth", type=float, required=True)
    ap.add_argument("--period", type=float, required=True)
    ap.add_argument("--z", type=float, nargs="+", default=[0.0], help="heights above the bed (m)")
    ap.add_argument("--modes", type=int, default=16)
    args = ap.parse_args(argv)
    r = pressure_profile(args.height, args.depth, args.period, args.z, args.modes)
    print(f"H {args.height} m, h {args.depth} m, T {args.period} s: L {r['length']:.3f} m (linear {r['linear_length']:.3f}), "
          f"a1 {1e3 * r['a1']:.1f} mm, Bernoulli constant's spread on the surface {r['bernoulli_spread']:.1e} m^2/s^2")
    print("| z (m) | p1 / linear formula, the wave's k | with linear theory's k |")
    print("|---|---|---|")
    for row in r["rows"]:
        print(f"| {row['z']:.2f} | {row['own_k']:.4f} | {row['linear_k']:.4f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
