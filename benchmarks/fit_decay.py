"""Fit the planner's decay model of one numerics to committed runs, and print its residuals.

The model (wavegym.plan.DecayModel; its figures in wavegym/data/decay_models.toml): SPH's height over
the linear tier's at x is (1 - g)(1 - d)^(x/L), d = max(d_ref s^p, d_floor), g = max(g_ref s^q, g_floor),
s = (dp/h)/0.1.  The points are every gauge of the runs given, each against the linear tier over the gauge's own steady window (as a run's
probes are read): the decay benchmark's records (``wavegym validate decay``) and Table 5 runs with
extra gauges (``wavegym validate table5 --gauges``).

    PYTHONPATH=. python benchmarks/fit_decay.py DECAY.json ... TABLE5_CACHE.json ... [HELDOUT.json#SCENE,SCENE]

(HELDOUT.json: a held-out study's runs, ``wavegym validate heldout``; the scenes named after # only.)

It prints the fitted coefficients, every gauge's residual, and the model's figures and measured runs as
wavegym/data/decay_models.toml lists them.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from wavegym import theory
from wavegym.plan import DECAY_REF_DP_OVER_DEPTH


def heldout_points(path: Path, names: list) -> list:
    """The runs of a held-out study's heldout.json (``wavegym validate heldout``), those named only."""
    out = []
    for r in json.loads(Path(path).read_text()):
        if names and r["scene"] not in names:
            continue
        out.append({"where": f"the held-out {r['scene']} as planned ({Path(path).parent})", "T": float(r["period"]),
                    "h": float(r["depth"]), "H": float(r["wave_height"]), "dp": float(r["dp"]),
                    "points": tuple((round(g["x"], 3), round(g["measured"], 4)) for g in r["gauges"])})
    return out


def decay_points(path: Path) -> dict:
    """One run's (where, T, h, H, dp, ((x, ratio), ...)) from a decay record or a Table 5 cached result."""
    rec = json.loads(Path(path).read_text())
    r = rec["result"]
    if "spec" in r:  # a Table 5 result with extra gauges
        from wavegym.validation.convergence import decay_rows

        row = decay_rows([r])[0]
        H = float(r["wave_height_planned"])
        return {"where": f"{r['scene']} at dp {1e3 * r['dp']:.3g} mm ({path.parent.parent})", "T": float(r["T"]),
                "h": float(r["h"]), "H": H, "dp": float(r["dp"]),
                "points": tuple((round(x, 3), round(q, 4)) for x, q in zip(row["x"], row["ratio"]))}
    name = r["case"] if r["case"] != "scene" else rec["params"]["scene"]["name"]
    return {"where": f"the {name} decay case at dp {1e3 * r['dp']:.3g} mm ({path.parent})", "T": float(r["period"]),
            "h": float(r["depth"]), "H": float(r["height"]), "dp": float(r["dp"]),
            "points": tuple((round(g["x"], 3), round(g["ratio"], 4)) for g in r["gauges"] if "ratio" in g)}


def model(params, dp, x, T, h):
    d_ref, p, g_ref, q, d_floor, g_floor = params
    L = float(theory.wavelength(T, h))
    s = (dp / h) / DECAY_REF_DP_OVER_DEPTH
    d = min(max(d_ref * s ** p, d_floor), 0.999)
    g = min(max(g_ref * s ** q, g_floor), 0.999)
    return (1 - g) * (1 - d) ** (x / L)


def main(paths) -> int:
    runs = []
    for p in paths:
        if "#" in p:  # heldout.json#scene,scene
            f, names = p.split("#", 1)
            runs += heldout_points(Path(f), [n for n in names.split(",") if n])
        else:
            runs.append(decay_points(Path(p)))
    pts = [(r, x, q) for r in runs for x, q in r["points"]]

    def resid(params):
        return np.array([model(params, r["dp"], x, r["T"], r["h"]) - q for r, x, q in pts])

    best = None
    for p0 in ([0.03, 2.0, 0.05, 2.0, 0.0, 0.0], [0.02, 1.0, 0.07, 3.0, 0.005, 0.01], [0.05, 3.0, 0.03, 1.0, 0.0, 0.02]):
        fit = least_squares(resid, p0, bounds=([0, 0.1, 0, 0.1, 0, 0], [0.5, 6, 0.5, 6, 0.05, 0.1]))
        if best is None or fit.cost < best.cost:
            best = fit
    e = resid(best.x)
    names = ("d_ref", "p", "g_ref", "q", "d_floor", "g_floor")
    print("fit: " + ", ".join(f"{n} {v:.4g}" for n, v in zip(names, best.x)))
    print(f"{len(e)} gauges of {len(runs)} runs: rms {math.sqrt(np.mean(e ** 2)):.4f}, largest {e[np.argmax(abs(e))]:+.4f}")
    for (r, x, q), err in zip(pts, e):
        print(f"  {r['where']:70s} x {x:6.2f} m  measured {q:.3f}  model - measured {err:+.3f}")
    print("\nthe model's table in wavegym/data/decay_models.toml:\n")
    print("\n".join(f"{n} = {v:.4g}" if v > 1e-6 else f"{n} = 0.0" for n, v in zip(names, best.x)))
    for r in runs:
        pts_text = ", ".join(f"[{x:g}, {q:.4f}]" for x, q in r["points"])
        print(f"\n[[model.measured]]\nwhere = {json.dumps(r['where'])}\nT = {r['T']:g}\nh = {r['h']:g}\n"
              f"H = {r['H']:.4g}\ndp = {r['dp']:g}\npoints = [{pts_text}]")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
