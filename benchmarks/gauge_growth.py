"""Growth of a run's wave along the tank against growth in time, from its two elevation gauges g1 and g2.

    PYTHONPATH=. python benchmarks/gauge_growth.py docs/validation/bed_sensor/steep_dp23 ...

For each run folder (probes.csv, summary.json of ``wavegym run``): the first harmonic at g2 against g1
over the part of their steady windows they share, and at g1 the last half of its window against the
first half.  A wave that grows in time reads higher at a gauge whose window starts later, which a fit of
height against distance takes for growth along the tank.  With ``--separate G,G,G`` (gauges a fraction of
a wavelength apart) the incident and reflected waves there (Mansard & Funke's least squares,
``analysis.reflection_analysis``) over the first and the last half of the window they share (two periods each, overlapping, where it is
shorter than four).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from wavegym.analysis import reflection_analysis
from wavegym.outputs import read_probes_csv
from wavegym.validation.decay import first_harmonic


def growth(folder: Path) -> dict:
    names, t, v = read_probes_csv(folder / "probes.csv")
    summary = json.loads((folder / "summary.json").read_text())
    T = float(summary["plan"]["period"])
    windows = {w["probe"]: (w["t_start"], w["t_end"]) for w in summary["plan"]["steady_windows"]}
    t_end = float(t[-1])
    t0 = max(windows["g1"][0], windows["g2"][0])
    t1 = min(windows["g1"][1], windows["g2"][1], t_end)
    a1 = {g: first_harmonic(t, v[:, names.index(g)], T, t0, t1)[0] for g in ("g1", "g2")}
    g0, g1 = windows["g1"][0], min(windows["g1"][1], t_end)
    half = int((g1 - g0) / T) // 2 * T
    early = first_harmonic(t, v[:, names.index("g1")], T, g0, g0 + half)[0]
    late = first_harmonic(t, v[:, names.index("g1")], T, g1 - half, g1)[0]
    return {"run": str(folder), "shared_window": (t0, t1), "g1": a1["g1"], "g2": a1["g2"],
            "along": a1["g2"] / a1["g1"], "in_time": late / early}


def separate(folder: Path, gauges: list[str]) -> list[dict]:
    names, t, v = read_probes_csv(folder / "probes.csv")
    summary = json.loads((folder / "summary.json").read_text())
    T = float(summary["plan"]["period"])
    x = {p["name"]: p["x"] for p in summary["probes"]}
    windows = {w["probe"]: (w["t_start"], w["t_end"]) for w in summary["plan"]["steady_windows"]}
    t0 = max(windows[g][0] for g in gauges)
    t1 = min(min(windows[g][1] for g in gauges), float(t[-1]))
    # halves, or two periods each (and a sample: whole periods of samples) where the window is shorter
    part = max(int((t1 - t0) / T) // 2, 2) * T + float(summary["plan"].get("output_dt", 0.02))
    rows = []
    for label, (a, b) in (("first", (t0, t0 + part)), ("last", (t1 - part, t1))):
        r = reflection_analysis(t, [v[:, names.index(g)] for g in gauges], [x[g] for g in gauges],
                                float(summary["depth"]), T, a, b)
        rows.append({"part": label, "t": (a, b), "incident": r.incident, "reflected": r.reflected, "kr": r.kr})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--separate", help="comma-separated elevation gauges for the incident/reflected separation")
    args = ap.parse_args(argv)
    if args.separate:
        print("| run | part of the window (s) | incident (mm) | reflected (mm) | Kr |")
        print("|---|---|---|---|---|")
        for folder in args.runs:
            for r in separate(folder, args.separate.split(",")):
                print(f"| {folder} | {r['part']} {r['t'][0]:.1f}-{r['t'][1]:.1f} | {1e3 * r['incident']:.2f} | "
                      f"{1e3 * r['reflected']:.2f} | {r['kr']:.3f} |")
        return 0
    print("| run | shared window (s) | g1, g2 first harmonic (mm) | g2 / g1 | g1: late half / early half |")
    print("|---|---|---|---|---|")
    for folder in args.runs:
        r = growth(folder)
        print(f"| {r['run']} | {r['shared_window'][0]:.1f}-{r['shared_window'][1]:.1f} | {1e3 * r['g1']:.2f}, "
              f"{1e3 * r['g2']:.2f} | {r['along']:.4f} | {r['in_time']:.4f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
