"""Scenes no model was fitted on, run as the planner plans them: predicted against measured height.

Each scene (``configs/heldout/*.toml`` by default) is planned on the SPH tier and run with the same
engine as ``wavegym run`` into ``<out>/<scene>/`` (probes.csv, summary.json); a run whose summary says
it completed for the same scene and dp with the same sources (the summary's ``versions.sources``, which
the run engine writes) is not run again, so the study fills over several sittings.
:func:`analyse` then reads each probe's first harmonic over the plan's steady window against the
linear tier's at the same x and window, the planner's predicted height there, the bed sensor against
what the gauge's own wave implies (rho g a1 / cosh kh), and the CPU time against the plan's estimate.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

import numpy as np

from .. import theory
from ..probes import ELEVATION, PRESSURE

#: the record of a completed run inside a scene's folder
SUMMARY = "summary.json"


def shipped_heldout_dir() -> Optional[Path]:
    """The held-out scenes of a source checkout (configs/heldout), or None."""
    from ..scene import shipped_scene_dir

    d = shipped_scene_dir()
    return None if d is None or not (d / "heldout").is_dir() else d / "heldout"


def own_wavenumber(t, v, names: list, gauges: list, windows: dict, T: float, h: float) -> Optional[dict]:
    """The tank's own wavenumber from its elevation gauges' first-harmonic phases over the steady window they
    share: {"k", "celerity_error_pct", "t_start", "t_end"}, or None with fewer than two gauges or a shared
    window under two periods.  ``gauges``: (name, x) pairs; ``windows``: name -> (t_start, t_end)."""
    from .decay import first_harmonic, phase_speed

    if len(gauges) < 2:
        return None
    t0 = max(windows[name][0] for name, _ in gauges)
    t1 = min(windows[name][1] for name, _ in gauges)
    if t1 - t0 < 2 * T:
        return None
    phases = [first_harmonic(t, v[:, names.index(name)], T, t0, t1)[1] for name, _ in gauges]
    c = phase_speed([x for _, x in gauges], phases, T, h)
    return {"k": 2 * math.pi / T / c["c"], "celerity_error_pct": c["error_pct"], "t_start": t0, "t_end": t1}


def completed_run(folder: Path, dp: Optional[float] = None, code: Optional[str] = None) -> Optional[dict]:
    """The summary of a completed run (of this dp and these sources, when given: ``versions.sources``,
    :func:`~wavegym.outputs.versions`) in ``folder``, or None."""
    f = Path(folder) / SUMMARY
    try:
        s = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if s.get("status") != "completed" or not isinstance(s.get("plan"), dict):
        return None
    if code is not None and (s.get("versions") or {}).get("sources") != code:
        return None
    if dp is None:
        return s
    return s if math.isclose(float(s["plan"].get("dp") or 0.0), dp, rel_tol=1e-9) else None


def run_scene(path: Path, out: Path, log=print, quiet: bool = True) -> Path:
    """Plan ``path``'s scene on the SPH tier and run it into ``out/<name>`` unless a completed run of
    the same plan's dp is there; the folder."""
    from ..fingerprint import source_fingerprint
    from ..outputs import RUN_ENTRY
    from ..plan import plan as make_plan
    from ..run import run_planned
    from ..scene import load_scene

    scene = load_scene(str(path))
    p = make_plan(scene, model="sph")
    folder = Path(out) / scene.name
    code = source_fingerprint(RUN_ENTRY)
    if completed_run(folder, p.dp, code) is not None:
        log(f"{scene.name}: completed run in {folder}")
        return folder
    log(f"{scene.name}: dp {p.dp * 1e3:.3g} mm, {p.particles:,} particles, about {p.est_seconds / 60:.0f} min")
    run_planned(scene, p, folder, plot=False, quiet=quiet)
    return folder


def analyse(path: Path, folder: Path) -> dict:
    """The held-out table's rows for one scene's completed run in ``folder``."""
    from ..outputs import read_probes_csv
    from .decay import first_harmonic
    from ..plan import build_model, plan as make_plan, travel_loss
    from ..scene import load_scene

    scene = load_scene(str(path))
    summary = completed_run(folder)
    if summary is None:
        raise ValueError(f"{folder}: no completed run")
    pl = summary["plan"]
    names, t, v = read_probes_csv(Path(folder) / "probes.csv")
    T, h, dp = float(pl["period"]), scene.depth, float(pl["dp"])
    k = float(theory.wavenumber(T, h))
    windows = {w["probe"]: (w["t_start"], w["t_end"]) for w in pl["steady_windows"]}
    # the linear tier over the same samples, the reference a "fraction of linear" means
    lin_plan = make_plan(scene, model="linear", duration=float(pl["duration"]))
    lin = build_model(lin_plan, scene)
    lin.advance(float(pl["duration"]))
    lt, lv = lin.samples()
    lin_names = [q.name for q in scene.probes]
    num = {key: scene.numerics.value(key) for key in ("coefh", "diffusion", "alpha", "coefsound", "velocity_filter")}
    rows, a1_at = [], {}
    for q in scene.probes:
        if q.kind != ELEVATION or q.name not in windows:
            continue
        t0, t1 = windows[q.name]
        a_sph = first_harmonic(t, v[:, names.index(q.name)], T, t0, t1)[0]
        a_lin = first_harmonic(lt, lv[:, lin_names.index(q.name)], T, t0, t1)[0]
        pred = travel_loss(dp, q.x, T, h, H=float(pl["wave_height"]), **num)
        a1_at[q.x] = a_sph
        rows.append({"scene": scene.name, "probe": q.name, "x": q.x, "x_over_L": q.x * k / (2 * math.pi),
                     "measured": a_sph / a_lin, "predicted": pred.ratio, "uncertainty": pred.uncertainty,
                     "outside": list(pred.outside), "a_sph_mm": 1e3 * a_sph, "a_linear_mm": 1e3 * a_lin})
    # the tank's own wavenumber, from the gauges' first-harmonic phases over the window they share
    wave_k = own_wavenumber(t, v, names, [(q.name, q.x) for q in scene.probes
                                          if q.kind == ELEVATION and q.name in windows], windows, T, h)
    k_own, celerity_pct = (None, None) if wave_k is None else (wave_k["k"], wave_k["celerity_error_pct"])
    sensors = []
    for q in scene.probes:
        if q.kind != PRESSURE or q.name not in windows or q.x not in a1_at:
            continue
        t0, t1 = windows[q.name]
        p1 = first_harmonic(t, v[:, names.index(q.name)], T, t0, t1)[0]
        rho_g_a = theory.RHO_WATER * theory.G * a1_at[q.x]
        implied = rho_g_a * float(theory.dynamic_pressure_factor(T, h, q.z))
        own = None if k_own is None else rho_g_a * float(theory.dynamic_pressure_factor_kz(k_own, h, q.z))
        sensors.append({"probe": q.name, "x": q.x, "first_harmonic_pa": p1, "implied_pa": implied,
                        "ratio": p1 / implied, "implied_own_k_pa": own,
                        "ratio_own_k": None if own is None else p1 / own})
    cost = summary.get("cost", {})
    return {"scene": scene.name, "source": str(path), "period": T, "depth": h, "kh": k * h,
            "wave_height": float(pl["wave_height"]), "steepness": float(pl["steepness"]), "dp": dp,
            "H_over_dp": float(pl["wave_height"]) / dp, "depth_over_dp": h / dp,
            "particles": summary.get("particles_actual"), "cpu_seconds": cost.get("cpu_seconds"),
            "wall_seconds": cost.get("wall_seconds"), "estimated_seconds": float(pl["est_seconds"]),
            "throughput": float(pl["throughput"]), "gauges": rows, "sensors": sensors,
            "celerity_error_pct": celerity_pct,
            "reasons": [r for r in pl["reasons"] if r.startswith("dp =") or r.startswith("expected SPH")]}


def report(results: list, out: Path) -> Path:
    """heldout.md and heldout.json in ``out`` from :func:`analyse`'s results."""
    out = Path(out)
    lines = ["Made by `wavegym validate heldout --out " + str(out) + "` (each scene planned on the SPH tier and run "
             "as planned; the linear tier over the same steady window is the reference).", "",
             "| scene | kh | H/L | dp (mm) | H/dp | depth/dp | gauge | x/L | predicted | measured | "
             "measured - predicted | outside the model's runs |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        for g in r["gauges"]:
            lines.append(f"| {r['scene']} | {r['kh']:.2f} | {r['steepness']:.4f} | {r['dp'] * 1e3:.3g} | "
                         f"{r['H_over_dp']:.1f} | {r['depth_over_dp']:.0f} | {g['probe']} | {g['x_over_L']:.2f} | "
                         f"{g['predicted']:.3f} | {g['measured']:.3f} | {g['measured'] - g['predicted']:+.3f} | "
                         f"{', '.join(g['outside']) or '-'} |")
    lines += ["", "Bed pressure sensor: its first harmonic against rho g a1 cosh kz / cosh kh with the gauge's own a1 "
              "at the same x, with the linear k and with the tank's own k (from the gauges' first-harmonic phases "
              "over the window they share; its celerity against linear theory beside it), read as the code each run "
              "was made with reads it (summary.json `versions`); the run's wall and CPU seconds (settle included, "
              "on a machine shared with other work) against the plan's estimate of the wall time at its "
              "throughput:", "",
              "| scene | sensor | first harmonic (Pa) | implied (Pa) | ratio | celerity % | ratio with the tank's k | "
              "particles | wall s | CPU s | plan's estimate (s) | at particle-steps/s |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def opt(v, fmt):
        return "-" if v is None else format(v, fmt)

    for r in results:
        for s in r["sensors"] or [{"probe": "-", "first_harmonic_pa": float("nan"), "implied_pa": float("nan"),
                                   "ratio": float("nan")}]:
            cpu, wall = r["cpu_seconds"], r["wall_seconds"]
            lines.append(f"| {r['scene']} | {s['probe']} | {s['first_harmonic_pa']:.1f} | {s['implied_pa']:.1f} | "
                         f"{s['ratio']:.3f} | {opt(r.get('celerity_error_pct'), '+.2f')} | "
                         f"{opt(s.get('ratio_own_k'), '.3f')} | {r['particles'] or 0:,} | "
                         f"{wall if wall is None else round(wall)} | {cpu if cpu is None else round(cpu)} | "
                         f"{r['estimated_seconds']:.0f} | {r['throughput']:.2g} |")
    res = [g["measured"] - g["predicted"] for r in results for g in r["gauges"]]
    if res:
        lines += ["", f"Over {len(res)} gauges: measured - predicted rms {math.sqrt(np.mean(np.square(res))):.3f}, "
                      f"largest {max(res, key=abs):+.3f}."]
    md = out / "heldout.md"
    out.mkdir(parents=True, exist_ok=True)
    from ..files import write_text_atomic

    write_text_atomic(md, "\n".join(lines) + "\n")
    write_text_atomic(out / "heldout.json", json.dumps(results, indent=1, sort_keys=True) + "\n")
    return md
