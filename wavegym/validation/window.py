"""The coupled tier's window check: the incident wave past the generation zone and what the window reflects.

A Kobe scene is planned with the coupled tier (the window as the planner places it
for the scene's own probes), and elevation gauges are added inside the window at
:data:`GAUGES_L` wavelengths past the generation zone's inner edge; the window is
kept where the planner put it (the extra gauges do not move it).  The run is
extended so that the wave reflected by the outflow end (damping zone and far wall)
has reached every gauge and held :data:`REFLECTION_PERIODS` steady periods there.
Measured against the linear tier at the same x (:mod:`wavegym.models.linear`, the
window's own inflow):

* at every gauge, over the planner's steady window of the scene's own run length
  (the Table 5 window): steady height (mean H/2 of the zero-crossing waves), phase
  (cross-spectrum at the dominant frequency) and mean level
  (:func:`wavegym.analysis.compare`, :func:`wavegym.analysis.steady_amplitude`);
* incident and reflected first harmonics over the reflection window, from two gauges
  a quarter wavelength apart (Goda & Suzuki 1976) after the zone and near the damping
  zone, and from all gauges by least squares (Mansard & Funke 1980)
  (:func:`wavegym.analysis.reflection_analysis`); the linear tier through the same
  separation gives its floor (it reflects nothing).

``wavegym validate window --case kobe_T1.15_A50.5_h0.40 --dp 0.019`` writes
``<out>/<case>_dp<dp>mm[_numerics].json`` (the record beside it as npz) and
``<out>/window.md`` (every JSON in the folder).  A JSON whose key (parameters and
every source the coupled tier and this module import) matches is not run again.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from .. import theory
from ..analysis import compare, harmonic_amplitudes, reflection_analysis, steady_amplitude
from ..probes import ELEVATION, Probe
from ..fingerprint import source_fingerprint
from .cache import cache_key, code_version, read_record

#: gauges in wavelengths past the generation zone's inner edge: the check point (1 L), a pair 0.25 L
#: apart ending there, a pair 0.25 L apart ending 0.1 L before the damping zone (which starts 1.5 L past
#: the zone for the planner's window), and one half-way to the check point
GAUGES_L = (0.5, 0.75, 1.0, 1.15, 1.4)
#: the gauge the incident wave is checked at
TARGET_L = 1.0
#: Goda & Suzuki pairs (in GAUGES_L): after the zone, near the damping zone
PAIRS_L = ((0.75, 1.0), (1.15, 1.4))
#: periods analysed for the reflection, once the wall's reflection has reached the most upstream gauge
#: and FRONT_MARGIN_PERIODS more have passed
REFLECTION_PERIODS = 6
#: the gauges keep this many wavelengths off the damping zone
DAMPING_CLEARANCE_L = 0.05
#: what the issue asks: |height error| <= 3 %, |phase error| <= 0.05 T, |mean level| <= 0.1 H, kr < 5 %
BOUNDS = {"height_pct": 3.0, "phase_T": 0.05, "mean_level_H": 0.1, "kr": 0.05}
#: bump when the layout of a result changes
FORMAT = 1
#: what a run's record depends on besides its parameters: the coupled tier and the planner (their imports
#: reach the solver); this module's part of the run (gauges, window, duration) is in the parameters
RECORD_ENTRIES = ("wavegym.models.coupled", "wavegym.plan")


def gauge_name(f: float) -> str:
    return f"w{round(100 * f):03d}"


def window_gauges(window, wavelength: float) -> tuple:
    """The extra elevation gauges (tank x) at :data:`GAUGES_L` past the window's generation zone; a
    ValueError names the first that would lie in the damping zone (or too near it)."""
    out = []
    for f in GAUGES_L:
        x = window.zone_end + f * wavelength
        if x > window.damping_start - DAMPING_CLEARANCE_L * wavelength:
            raise ValueError(
                f"gauge {gauge_name(f)} at {f:g} L = {x:.4g} m past the generation zone lies within "
                f"{DAMPING_CLEARANCE_L:g} L of the damping zone (from {window.damping_start:.4g} m) of the window "
                f"[{window.x_in:.4g}, {window.x_out:.4g}] m: the window leaves {(window.damping_start - window.zone_end) / wavelength:.3g} L "
                f"between its zones, the check needs {max(GAUGES_L) + DAMPING_CLEARANCE_L:g} L")
        out.append(Probe(gauge_name(f), ELEVATION, float(x)))
    return tuple(out)


def reflection_start(x: float, x_out: float, period: float, depth: float, ramp_time: float,
                     margin_periods: float) -> float:
    """When the steady wave reflected by the window's far end (x_out) has reached x: the ramp, the group's
    way to x_out and back to x, and ``margin_periods`` periods for the front's tail."""
    cg = float(theory.group_velocity(period, depth))
    return ramp_time + (2.0 * x_out - x) / cg + margin_periods * period


def _harmonics(t, y, period: float, t0: float, t1: float) -> np.ndarray:
    """First three harmonics' complex amplitudes over the whole periods of [t0, t1]."""
    n = int(math.floor((t1 - t0) / period + 1e-9))
    sel = (t >= t0 - 1e-9) & (t < t0 + n * period - 1e-9)
    return harmonic_amplitudes(t[sel] - t0, y[sel], 2 * math.pi / period)


def analyse(t, v, t_lin, v_lin, names: Sequence[str], xs: Sequence[float], period: float, depth: float,
            steady: dict, reflection_window: tuple, target: str, pairs: Sequence[tuple]) -> dict:
    """The window's record against the linear tier's (columns ``names`` at ``xs``).

    ``steady``: per gauge name, its (t_start, t_end) for height, phase and mean level; ``reflection_window``:
    (t_start, t_end) for the separations; ``pairs``: gauge-name pairs for Goda & Suzuki.
    """
    t, v, t_lin, v_lin = (np.asarray(a, dtype=float) for a in (t, v, t_lin, v_lin))
    col = {n: j for j, n in enumerate(names)}
    gauges = []
    for n, x in zip(names, xs):
        t0, t1 = steady[n]
        c = compare(t, v[:, col[n]], t_lin, v_lin[:, col[n]], t0, t1)
        s = steady_amplitude(t, v[:, col[n]], t0, t1)
        H = 2.0 * c.amplitude_ref
        z, zl = (_harmonics(tt, vv[:, col[n]], period, t0, t1) for tt, vv in ((t, v), (t_lin, v_lin)))
        gauges.append({"name": n, "x": float(x), "t_start": float(t0), "t_end": float(t1),
                       "amplitude": c.amplitude, "amplitude_linear": c.amplitude_ref,
                       "height_error_pct": c.amplitude_error_pct, "phase_error_T": c.phase_error_s / period,
                       "mean_level": s.mean_level, "mean_level_over_H": s.mean_level / H, "n_waves": c.n_waves,
                       "first_harmonic": abs(z[0]), "first_harmonic_linear": abs(zl[0]),
                       "first_harmonic_ratio": abs(z[0]) / abs(zl[0]), "second_harmonic": abs(z[1])})
    r0, r1 = reflection_window

    def separate(sel):
        out = {}
        for tag, tt, vv in (("sph", t, v), ("linear", t_lin, v_lin)):
            r = reflection_analysis(tt, [vv[:, col[n]] for n in sel], [xs[col[n]] for n in sel], depth,
                                    period=period, t_start=r0, t_end=r1)
            out[tag] = r
        s, lin = out["sph"], out["linear"]
        return {"gauges": list(sel), "x": [float(xs[col[n]]) for n in sel], "method": s.method,
                "kr": s.kr, "kr_linear": lin.kr, "incident": s.incident, "incident_linear": lin.incident,
                "incident_ratio": s.incident / lin.incident, "reflected": s.reflected,
                "residual": s.residual, "t_start": s.t_start, "t_end": s.t_end}

    refl = [separate(p) for p in pairs] + [separate(tuple(names))]
    tg = next(g for g in gauges if g["name"] == target)
    worst_kr = max(r["kr"] for r in refl)
    checks = {"height": abs(tg["height_error_pct"]) <= BOUNDS["height_pct"],
              "phase": abs(tg["phase_error_T"]) <= BOUNDS["phase_T"],
              "mean_level": abs(tg["mean_level_over_H"]) <= BOUNDS["mean_level_H"],
              "reflection": worst_kr < BOUNDS["kr"]}
    return {"gauges": gauges, "target": target, "reflection": refl, "checks": checks, "max_kr": worst_kr}


def _numerics_tag(numerics: dict) -> str:
    from .table5 import numerics_tag

    return numerics_tag(tuple(sorted(numerics.items())))


def setup(case: str, dp: float, numerics: Optional[dict] = None):
    """(scene with the gauges, its coupled plan, the scene's own plan, gauges, reflection window): checked,
    nothing run.  Bad numerics, a window without room for the gauges, raise a one-line error."""
    from ..plan import FRONT_MARGIN_PERIODS, plan as make_plan
    from ..scene import RegularWaves, load_scene
    from ..scene import with_numerics

    scene = load_scene(case)
    if not isinstance(scene.waves, RegularWaves):
        raise ValueError(f"scene {case!r}: the window check needs regular waves, got {scene.waves.type!r}")
    if numerics:
        scene = with_numerics(scene, dict(numerics))
    base = make_plan(scene, model="coupled", dp=dp)
    w, T, h = base.window, scene.waves.period, scene.depth
    L = float(theory.wavelength(T, h))
    gauges = window_gauges(w, L)
    x_first = min(g.x for g in gauges)
    r0 = reflection_start(x_first, w.x_out, T, h, scene.ramp_time, FRONT_MARGIN_PERIODS)
    dt = scene.output.dt
    duration = max(base.duration, math.ceil((r0 + REFLECTION_PERIODS * T) / dt - 1e-9) * dt)
    gauged = dataclasses.replace(scene, probes=tuple(scene.probes) + gauges)
    p = make_plan(gauged, model="coupled", dp=dp, window=(w.x_in, w.x_out), duration=duration)
    return gauged, p, base, gauges, (r0, duration)


def params(case: str, dp: float, numerics: dict) -> dict:
    scene, p, base, gauges, rw = setup(case, dp, numerics)
    sd = scene.to_dict()
    sd.pop("source", None)
    return {"scene": sd, "dp": dp, "numerics": dict(sorted(numerics.items())), "gauges_L": list(GAUGES_L),
            "pairs_L": [list(q) for q in PAIRS_L], "window": [p.window.x_in, p.window.x_out],
            "duration": p.duration, "reflection_window": list(rw)}


def simulate(case: str, dp: float, numerics: Optional[dict] = None, log=print) -> dict:
    """Run the coupled window and the linear tier on the gauged scene: the window's elevation gauges
    (both tiers) and what the run cost."""
    from ..plan import build_model, plan as make_plan

    numerics = dict(numerics or {})
    scene, p, base, gauges, _ = setup(case, dp, numerics)
    log(p.describe())
    model = build_model(p, scene)
    c0 = time.process_time()
    model.settle()
    settle_cpu = time.process_time() - c0
    c0, w0 = time.process_time(), time.perf_counter()
    t_next = 0.0
    while model.time < p.duration - 1e-9:
        t_next = min(p.duration, t_next + 2.0)
        model.advance(t_next)
        log(f"t = {model.time:.1f} / {p.duration:.1f} s, {model.steps} steps, "
            f"{time.process_time() - c0:.0f} CPU-s")
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    t, v = model.samples()
    ref = build_model(make_plan(scene, model="linear", duration=p.duration), scene)
    ref.advance(p.duration)
    tl, vl = ref.samples()
    names = [q.name for q in scene.probes]
    elev = list(gauges)  # the scene's own gauge at 1 L is w100's twin: kept out of the least squares
    ej = [names.index(q.name) for q in elev]
    import numba

    meta = {"sph_start": model.sph_start, "particles": model.n_particles, "steps": model.steps,
            "cpu_seconds": cpu, "wall_seconds": wall, "settle_cpu_seconds": settle_cpu,
            "settle_steps": int(model.sph.settle_steps), "threads": int(numba.get_num_threads()),
            "leaked": int(model.sph.leaked), "planned_seconds": p.est_seconds,
            "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    return {"t": t, "values": v[:, ej], "t_linear": tl, "values_linear": vl[:, ej],
            "names": [q.name for q in elev], "x": [q.x for q in elev], "meta": meta}


def analyse_run(case: str, dp: float, numerics: dict, rec: dict) -> dict:
    """A simulated record (:func:`simulate`) analysed (:func:`analyse`) with the case's windows."""
    scene, p, base, gauges, (r0, r1) = setup(case, dp, numerics)
    w, T, h = p.window, scene.waves.period, scene.depth
    L = float(theory.wavelength(T, h))
    names = list(rec["names"])
    # height, phase, mean level over the Table 5 window: the planner's steady window of the scene's own run
    steady = {}
    for n in names:
        sw = p.steady_window(n)
        steady[n] = (sw.t_start, min(sw.t_end, base.duration))
    res = analyse(rec["t"], rec["values"], rec["t_linear"], rec["values_linear"], names, list(rec["x"]), T, h,
                  steady, (r0, r1), gauge_name(TARGET_L), [tuple(gauge_name(f) for f in pair) for pair in PAIRS_L])
    for g in res["gauges"]:
        g["x_past_zone_L"] = (g["x"] - w.zone_end) / L
    H = 2.0 * next(g for g in res["gauges"] if g["name"] == res["target"])["amplitude_linear"]
    res.update(dict(rec["meta"]))
    res.update({
        "case": case, "period": T, "depth": h, "piston_amplitude": scene.waves.amplitude, "wavelength": L,
        "height_linear": H, "dp": p.dp, "H_over_dp": H / p.dp, "depth_over_dp": h / p.dp,
        "numerics": dict(numerics), "numerics_tag": _numerics_tag(numerics),
        "window": w.to_dict(), "zone_end": w.zone_end, "damping_start": w.damping_start,
        "duration": p.duration, "table5_duration": base.duration,
        "reflection_window": [r0, r1], "second_order": w.second_order,
    })
    return res


def result_path(out: Path, case: str, dp: float, numerics: dict) -> Path:
    tag = _numerics_tag(numerics)
    return Path(out) / f"{case}_dp{dp * 1e3:g}mm{'_' + tag if tag else ''}.json"


def _load_record(path: Path, run_key: str) -> Optional[dict]:
    """The npz record of a run of the same parameters and solver code, or None."""
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if meta.get("run_key") != run_key:
                return None
            return {"t": z["t"], "values": z["values"], "t_linear": z["t_linear"],
                    "values_linear": z["values_linear"], "names": [str(n) for n in z["names"]],
                    "x": z["x"].tolist(), "meta": meta}
    except (OSError, ValueError, KeyError):
        return None


def run_cached(case: str, dp: float, out, numerics: Optional[dict] = None, log=print, command: str = "") -> dict:
    """:func:`simulate` and :func:`analyse_run`, kept as ``<out>/<case>_dp<dp>mm[_numerics].json`` under a
    key of the parameters and every source (a matching file is read, not run again), and the record as
    ``.npz`` under a key of the parameters and the sources of :data:`RECORD_ENTRIES`: a change of the
    analysis alone re-analyses the record without running it again."""
    out = Path(out)
    numerics = dict(numerics or {})
    prm = params(case, dp, numerics)
    version = code_version("coupled", (__name__,))
    key = cache_key(prm, version)
    run_key = cache_key(prm, source_fingerprint(*RECORD_ENTRIES, salt=f"window record {FORMAT}"))
    path = result_path(out, case, dp, numerics)
    cached = read_record(path, key, FORMAT, log)
    if cached is not None:
        return cached
    from .table5 import git_state

    out.mkdir(parents=True, exist_ok=True)
    npz = path.with_suffix(".npz")
    rec = _load_record(npz, run_key)
    if rec is None:
        git = git_state()  # the code that runs is the code at its start
        rec = simulate(case, dp, numerics, log=log)
        rec["meta"].update(run_key=run_key, git=git, command=command)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
        np.savez_compressed(tmp, t=rec["t"], values=rec["values"], t_linear=rec["t_linear"],
                            values_linear=rec["values_linear"], names=np.asarray(rec["names"]),
                            x=np.asarray(rec["x"], dtype=float), meta=np.asarray(json.dumps(rec["meta"])))
        os.replace(tmp, npz)
    else:
        log(f"{npz.name}: the run's record (same parameters and solver code); analysing it again")
    res = analyse_run(case, dp, numerics, rec)
    res.update(code_version=version, run_key=run_key)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    data = {"format": FORMAT, "key": key, "params": prm, "result": res}
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True, default=float) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return res


# --- report --------------------------------------------------------------------------------
def load_results(out) -> list[dict]:
    rs = []
    for p in sorted(Path(out).glob("*.json")):
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(d, dict) and d.get("format") == FORMAT and isinstance(d.get("result"), dict):
            rs.append(dict(d["result"], file=p.name))
    return rs


def _f(v, nd=1, scale=1.0, sign=False):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{scale * v:+.{nd}f}" if sign else f"{scale * v:.{nd}f}"


def markdown(results: Sequence[dict]) -> str:
    """Two tables: the check point 1 L past the zone per case, and the separations per case."""
    head = ("| case | dp (mm) | H/dp | window (m) | SPH from (s) | gauge | height / linear (mm) | height error % | "
            "phase error / T | mean level / H | kr (G&S after zone, G&S near damping, M&F all) | "
            "incident / linear (M&F) | particles | CPU s (run + settle) |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in sorted(results, key=lambda r: (r["case"], -r["dp"], r["numerics_tag"])):
        g = next(x for x in r["gauges"] if x["name"] == r["target"])
        w = r["window"]
        kr = ", ".join(_f(s["kr"], 1, 100) for s in r["reflection"])
        lines.append("| " + " | ".join([
            r["case"] + (f" ({r['numerics_tag']})" if r["numerics_tag"] else ""), _f(r["dp"], 1, 1e3),
            _f(r["H_over_dp"], 1), f"[{w['x_in']:.2f}, {w['x_out']:.2f}]", _f(r["sph_start"], 1),
            f"{g['name']} ({g['x']:.2f} m, {g['x_past_zone_L']:.2f} L)",
            f"{_f(g['amplitude'], 1, 2e3)} / {_f(g['amplitude_linear'], 1, 2e3)}",
            _f(g["height_error_pct"], 1, sign=True), _f(g["phase_error_T"], 3, sign=True),
            _f(g["mean_level_over_H"], 3, sign=True), kr + " %",
            _f(r["reflection"][-1]["incident_ratio"], 3), f"{r['particles']:,}",
            f"{_f(r['cpu_seconds'], 0)} + {_f(r['settle_cpu_seconds'], 0)}"]) + " |")
    lines += ["", "Every gauge (height, phase and mean level over the planner's steady window of the scene's own "
              "run length; x in wavelengths past the generation zone's inner edge):", "",
              "| case | dp (mm) | gauge | x (m) | x past zone (L) | window (s) | height SPH / linear (mm) | "
              "error % | phase error / T | mean level / H | first harmonic / linear | second harmonic (mm) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(results, key=lambda r: (r["case"], -r["dp"], r["numerics_tag"])):
        for g in r["gauges"]:
            lines.append("| " + " | ".join([
                r["case"], _f(r["dp"], 1, 1e3), g["name"], f"{g['x']:.3f}", _f(g["x_past_zone_L"], 2),
                f"{g['t_start']:.1f}-{g['t_end']:.1f}",
                f"{_f(g['amplitude'], 1, 2e3)} / {_f(g['amplitude_linear'], 1, 2e3)}",
                _f(g["height_error_pct"], 1, sign=True), _f(g["phase_error_T"], 3, sign=True),
                _f(g["mean_level_over_H"], 3, sign=True), _f(g.get("first_harmonic_ratio"), 3),
                _f(g.get("second_harmonic"), 1, 1e3)]) + " |")
    lines += ["", "Separations of the first harmonic (incident and reflected), SPH and the linear tier over the same "
              "window:", "",
              "| case | dp (mm) | method | gauges | window (s) | kr SPH % | kr linear % | incident SPH / linear (mm) |",
              "|---|---|---|---|---|---|---|---|"]
    for r in sorted(results, key=lambda r: (r["case"], -r["dp"], r["numerics_tag"])):
        for s in r["reflection"]:
            lines.append("| " + " | ".join([
                r["case"], _f(r["dp"], 1, 1e3), s["method"], ", ".join(s["gauges"]),
                f"{s['t_start']:.1f}-{s['t_end']:.1f}", _f(s["kr"], 2, 100), _f(s["kr_linear"], 2, 100),
                f"{_f(s['incident'], 2, 1e3)} / {_f(s['incident_linear'], 2, 1e3)}"]) + " |")
    return "\n".join(lines) + "\n"


def write_report(out) -> Path:
    out = Path(out)
    rs = load_results(out)
    p = out / "window.md"
    cmds = sorted({r.get("command") for r in rs if r.get("command")})
    made = "".join(f"* `{c}`\n" for c in cmds)
    p.write_text("# The coupled window: incident wave and reflection\n\n" + (f"Made by\n\n{made}\n" if made else "")
                 + markdown(rs), encoding="utf-8")
    return p
