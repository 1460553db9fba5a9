"""How far above a bed the SPH tank's pressure field carries the wave's dynamic pressure.

    PYTHONPATH=. python benchmarks/bed_sensor_standoff.py [--out docs/validation/bed_sensor/default.json]

Runs the default scene as planned (the quick start's tank) and, at every output sample, reads at the
bed sensor's x: the bed sensor as it would read from each standoff s above the bed
(``SPHTank.sensor_pressure`` with its ``standoff`` = s, carried down to the bed), and the
raw field at z = s.  Over the last four periods it fits each series' first harmonic and divides it by
linear theory's for the measured wave at the same x: rho g a1 cosh(k z) / cosh(k h).  Prints and writes
the ratios (JSON).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from sampled_run import first_harmonic, run_reading

from wavegym import theory
from wavegym.plan import build_model, plan
from wavegym.scene import load_scene

STANDOFFS_DP = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
FIT_PERIODS = 4


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=None, help="write the ratios here (JSON)")
    args = ap.parse_args(argv)
    scene = load_scene(None)
    p = plan(scene, model="sph")
    model = build_model(p, scene)
    cfg = model.config
    x = next(q.x for q in scene.probes if q.kind == "pressure")

    def read(tank):
        sensor = [tank.sensor_pressure(x, 0.0, standoff=s * cfg.dp) for s in STANDOFFS_DP]
        field = [tank.solver.pressure(x, s * cfg.dp) for s in STANDOFFS_DP]
        return [tank.time, tank.solver.surface(x, tank._dz_probe) - cfg.depth, *sensor, *field]

    a = run_reading(model, p.duration, read)
    period = scene.waves.period
    omega = 2.0 * math.pi / period
    k = float(theory.wavenumber(period, cfg.depth))
    last = a[:, 0] >= a[-1, 0] - FIT_PERIODS * period
    t = a[last, 0]
    a1 = first_harmonic(t, a[last, 1], omega)
    bed = cfg.rho0 * cfg.gravity * a1 / math.cosh(k * cfg.depth)
    n = len(STANDOFFS_DP)
    result = {"scene": "default", "x": x, "dp": cfg.dp, "coefh": cfg.coefh, "h": cfg.h, "kh": k * cfg.depth,
              "a1_m": a1, "fit_periods": FIT_PERIODS, "t_end": float(a[-1, 0]),
              "standoffs_dp": list(STANDOFFS_DP),
              "sensor_over_linear": [first_harmonic(t, a[last, 2 + j], omega) / bed for j in range(n)],
              "field_over_linear": [first_harmonic(t, a[last, 2 + n + j], omega)
                                    / (bed * math.cosh(k * s * cfg.dp)) for j, s in enumerate(STANDOFFS_DP)]}
    print("| standoff (dp) | standoff (h) | bed sensor / linear | field at the standoff / linear |")
    print("|---|---|---|---|")
    for s, sen, fld in zip(STANDOFFS_DP, result["sensor_over_linear"], result["field_over_linear"]):
        print(f"| {s:g} | {s * cfg.dp / cfg.h:.2f} | {sen:.3f} | {fld:.3f} |")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
