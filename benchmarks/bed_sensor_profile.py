"""The wave's dynamic pressure through the water column of a run, against linear theory for the wave its
own gauges measured.

    wavegym run docs/validation/bed_sensor/deep_profile.toml --model sph --out docs/validation/bed_sensor/deep_dp16
    wavegym run docs/validation/bed_sensor/deep_profile.toml --model sph --dp 0.01 --out docs/validation/bed_sensor/deep_dp10
    PYTHONPATH=. python benchmarks/bed_sensor_profile.py docs/validation/bed_sensor/deep_dp16 docs/validation/bed_sensor/deep_dp10

For each run folder (probes.csv, summary.json of ``wavegym run``): over the window the elevation gauges'
steady windows share, the first harmonic of the two gauges (their phases give the tank's own
wavenumber and celerity) and of every pressure probe at the last gauge's x, each against
rho g a1 cosh(k z) / cosh(k h) with the last gauge's a1, once with linear theory's k and once with the
tank's own.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from wavegym import theory
from wavegym.outputs import read_probes_csv
from wavegym.validation.decay import first_harmonic
from wavegym.validation.heldout import own_wavenumber


def profile(folder: Path) -> dict:
    import json

    summary = json.loads((folder / "summary.json").read_text())
    probes = summary["probes"]
    T = float(summary["plan"]["period"])
    h = float(summary["depth"])
    windows = {w["probe"]: (w["t_start"], w["t_end"]) for w in summary["plan"]["steady_windows"]}
    names, t, v = read_probes_csv(folder / "probes.csv")
    gauges = [p for p in probes if p["kind"] == "elevation"]
    wave_k = own_wavenumber(t, v, names, [(g["name"], g["x"]) for g in gauges], windows, T, h)
    t0, t1, k_own = wave_k["t_start"], wave_k["t_end"], wave_k["k"]
    k_lin = float(theory.wavenumber(T, h))
    last = gauges[-1]
    a1 = first_harmonic(t, v[:, names.index(last["name"])], T, t0, t1)[0]
    rows = []
    for p in probes:
        if p["kind"] != "pressure" or abs(p["x"] - last["x"]) > 1e-9:
            continue
        pa = first_harmonic(t, v[:, names.index(p["name"])], T, t0, t1)[0]
        rho_g_a = theory.RHO_WATER * theory.G * a1
        rows.append({"probe": p["name"], "z": p["z"], "pa": pa,
                     "ratio_linear_k": pa / (rho_g_a * float(theory.dynamic_pressure_factor_kz(k_lin, h, p["z"]))),
                     "ratio_own_k": pa / (rho_g_a * float(theory.dynamic_pressure_factor_kz(k_own, h, p["z"])))})
    lin = summary["steady_amplitudes"][last["name"]]["linear_theory"]
    return {"run": str(folder), "dp": summary["plan"]["dp"], "L_over_dp": 2 * math.pi / k_lin / summary["plan"]["dp"],
            "celerity_error_pct": wave_k["celerity_error_pct"], "gauge_over_linear": a1 / lin,
            "cpu_seconds": summary["cost"]["cpu_seconds"], "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path)
    args = ap.parse_args(argv)
    for folder in args.runs:
        r = profile(folder)
        print(f"{r['run']}: dp {r['dp'] * 1e3:.3g} mm (L/dp {r['L_over_dp']:.0f}), celerity "
              f"{r['celerity_error_pct']:+.2f} %, last gauge {r['gauge_over_linear']:.3f} of linear, "
              f"{r['cpu_seconds']:.0f} CPU-s")
        print("| probe | z (m) | first harmonic (Pa) | / linear k | / the tank's k |")
        print("|---|---|---|---|---|")
        for row in r["rows"]:
            print(f"| {row['probe']} | {row['z']:.2f} | {row['pa']:.2f} | {row['ratio_linear_k']:.3f} | "
                  f"{row['ratio_own_k']:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
