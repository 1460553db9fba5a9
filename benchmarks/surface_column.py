"""Which wave the water under a gauge carries: the gauge's surface against the column's volume and flow.

    PYTHONPATH=. python benchmarks/surface_column.py [SCENE] [--dp DP] [--numerics key=value,...] [--out FILE.json]

Runs the scene (default: the quick start's) as planned and, at every output sample, reads at its bed
sensor's x:

* the elevation gauge (the fluid fraction's crossing, as a run reads it);
* the column's volume: sum of m/rho over the fluid particles, weighted by a Gaussian in x of unit
  integral (sigma 1.5 dp), less the depth; for an incompressible wave this is the surface's elevation
  (on an exact linear wave it reads the amplitude within 1 %, the gauge within 0.7 %);
* the column's flux, sum of m/rho u with the same weight: the elevation it implies is flux / celerity;
* the horizontal velocity at mid-depth and the vertical velocity at 3/4 of the depth (Gaussian-weighted
  means of the particles near);
* the bed sensor;
* the kernel sum of the water 2.5 h under the surface (out of the surface's reach), and the surface where
  the gauge's fluid fraction crosses half of that instead of 1/2.

Over the last four periods it fits each series' first harmonic and gives the elevation each implies by
linear theory with the linear k (eta = Q / c, u = a omega cosh kz / sinh kh, w = a omega sinh kz / sinh kh, p = rho g a / cosh kh at the
bed).  Each ratio is against the gauge's first harmonic.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from sampled_run import first_harmonic, run_reading

from wavegym import theory
from wavegym.numerics import parse_numerics
from wavegym.plan import build_model, plan
from wavegym.scene import load_scene, with_numerics

FIT_PERIODS = 4
#: the read-outs' Gaussian width in x (and z) in particle spacings; the wave it smooths by exp(-(k sigma)^2 / 2),
#: which the implied amplitudes are divided by
SIGMA_DP = 1.5


def weight(dx: np.ndarray, sigma: float) -> np.ndarray:
    """A Gaussian of unit integral, cut at 5 sigma: on particles dp apart its sum is 1 to ~exp(-2 pi^2
    (sigma/dp)^2) (a compact bump's is off by a few per cent, which the column's depth multiplies)."""
    q = dx / sigma
    return np.where(np.abs(q) < 5.0, np.exp(-0.5 * q * q), 0.0) / (sigma * math.sqrt(2.0 * math.pi))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", nargs="?", default=None, help="a scene (default: the quick start's)")
    ap.add_argument("--numerics", default="", help="key=value,... on top of the scene's numerics")
    ap.add_argument("--dp", type=float, default=None, help="particle spacing (m; default: the plan's)")
    ap.add_argument("--out", type=Path, default=None, help="write the ratios here (JSON)")
    args = ap.parse_args(argv)
    scene = load_scene(args.scene)
    if args.numerics:
        scene = with_numerics(scene, dict(parse_numerics(args.numerics)))
    p = plan(scene, model="sph", dp=args.dp)
    model = build_model(p, scene)
    cfg = model.config
    x = next(q.x for q in scene.probes if q.kind == "pressure")
    sigma = SIGMA_DP * cfg.dp

    def read(tank):
        s = tank.particles()
        f = s["fluid"]
        xf, zf, rho = s["x"][f], s["z"][f], s["rho"][f]
        vol = tank.mass / rho
        wx = weight(xf - x, sigma)
        column = float(np.sum(vol * wx)) - cfg.depth
        flux = float(np.sum(vol * wx * s["u"][f]))
        near = []
        for zc in (0.5 * cfg.depth, 0.75 * cfg.depth):
            wk = wx * weight(zf - zc, sigma)
            near.append((float(np.sum(wk * s["u"][f]) / np.sum(wk)), float(np.sum(wk * s["w"][f]) / np.sum(wk))))
        zs = tank.solver.surface(x, tank._dz_probe)
        frac = tank.solver._to_host(tank.solver._frac).copy()
        # the kernel sum of the water under the surface, out of the surface's reach: the level the gauge's
        # crossing of 1/2 assumes is 1
        k_in = int((zs - 2.5 * cfg.h) / tank._dz_probe)
        interior = float(np.mean(frac[max(k_in - 4, 0):k_in + 1]))
        half = np.flatnonzero((frac[:-1] >= 0.5 * interior) & (frac[1:] < 0.5 * interior))
        j = int(half[-1])
        zs_own = (j + (frac[j] - 0.5 * interior) / (frac[j] - frac[j + 1])) * tank._dz_probe
        return [tank.time, zs - cfg.depth, column, flux, near[0][0], near[1][1], tank.sensor_pressure(x, 0.0),
                interior, zs_own - cfg.depth]

    a = run_reading(model, p.duration, read)
    T = scene.waves.period
    omega = 2.0 * math.pi / T
    h = cfg.depth
    k = float(theory.wavenumber(T, h))
    last = a[:, 0] >= a[-1, 0] - FIT_PERIODS * T
    t = a[last, 0]
    gauge = first_harmonic(t, a[last, 1], omega)
    smooth = math.exp(-0.5 * (k * sigma) ** 2)
    c = omega / k
    implied = {
        "gauge": gauge,
        "column volume": first_harmonic(t, a[last, 2], omega) / smooth,
        "column flux / c": first_harmonic(t, a[last, 3], omega) / smooth / c,
        "u at h/2": first_harmonic(t, a[last, 4], omega) / smooth * math.sinh(k * h) / (omega * math.cosh(0.5 * k * h)),
        "w at 3h/4": first_harmonic(t, a[last, 5], omega) / smooth * math.sinh(k * h) / (omega * math.sinh(0.75 * k * h)),
        "bed sensor": first_harmonic(t, a[last, 6], omega) * math.cosh(k * h) / (cfg.rho0 * cfg.gravity),
        "gauge at half the interior's kernel sum": first_harmonic(t, a[last, 8], omega),
    }
    interior = {"mean": float(np.mean(a[last, 7])), "first_harmonic": first_harmonic(t, a[last, 7], omega)}
    result = {"scene": scene.name, "numerics": args.numerics, "x": x, "dp": cfg.dp, "kh": k * h,
              "fit_periods": FIT_PERIODS, "t_end": float(a[-1, 0]),
              "implied_amplitude_m": implied, "interior_kernel_sum": interior, "over_gauge": {key: v / gauge for key, v in implied.items()}}
    print(f"{scene.name} {args.numerics or ''} dp {cfg.dp * 1e3:g} mm, x {x:g} m, kh {k * h:.2f}")
    print("| read-out | implied first-harmonic amplitude (mm) | over the gauge's |")
    print("|---|---|---|")
    for key, v in implied.items():
        print(f"| {key} | {1e3 * v:.2f} | {v / gauge:.3f} |")
    print(f"the kernel sum 2.5 h under the surface: mean {interior['mean']:.4f}, first harmonic "
          f"{interior['first_harmonic']:.4f}")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
