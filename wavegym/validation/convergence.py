"""How far SPH holds: amplitude, mean level and decay along the tank against dp,
and the hydrostatic check of a still tank.

Decay: a Table 5 run with extra gauges (``wavegym validate table5 --gauges``)
records the steady amplitude a(x) at every gauge.  Each is divided by the
linear tier's amplitude at the same gauge over the same steady window (the
linear tier has no numerical damping, and the same window cancels the
dispersive front's transient common to both), and ln(a_sph / a_linear) is
fitted by a straight line in x / L:

    a_sph / a_linear = R0 exp(-gamma x / L)

The decay per wavelength is ``1 - exp(-gamma)`` (in %), and the distance the
wave holds is where the fitted ratio has lost 10 % (``x90``).
"""
from __future__ import annotations

import csv
import math
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from ..theory import G, RHO_WATER
from .cache import CaseCache
from .table5 import CaseSpec, analyse_record, build_scene

#: the fitted ratio a_sph / a_linear at which the wave no longer "holds"
HOLD_RATIO = 0.9


def linear_reference(result: dict) -> dict:
    """The linear tier's steady amplitude at each gauge of an SPH result, over the same windows.

    The windows are the ones the SPH result was analysed over (each gauge's first
    and last crossing, stored with it), not the planner's current rule: a stored
    result keeps the window it was analysed with.
    """
    from ..analysis import NotEnoughWaves, steady_amplitude
    from ..models.linear import LinearTank
    from ..plan import plan as make_plan

    spec = CaseSpec.from_dict(result["spec"])
    scene = build_scene(spec)
    p = make_plan(scene, model="sph", dp=spec.dp, duration=spec.duration)
    lin = LinearTank(scene.probes, scene.depth, output_dt=scene.output.dt, motion=scene.motion())
    lin.advance(max(p.duration, result.get("duration") or 0.0))
    t, v = lin.samples()
    out = {}
    for j, pr in enumerate(scene.probes):
        g = result.get("gauges", {}).get(pr.name, {})
        if pr.kind != "elevation":
            continue
        if g.get("t_start") is None or g.get("t_end") is None:
            out.update(analyse_record(t, v[:, j:j + 1], [pr], p))  # no analysed window: the planner's
            continue
        # a hair wider than the crossings, so the linear tier's own crossings fall inside
        pad = 0.25 * (g.get("period") or 0.0)
        try:
            s = steady_amplitude(t, v[:, j], g["t_start"] - pad, g["t_end"] + pad)
        except NotEnoughWaves as e:
            out[pr.name] = {"x": g.get("x"), "amplitude": None, "note": str(e)}
        else:
            out[pr.name] = {"x": g.get("x"), "amplitude": s.amplitude, "mean_level": s.mean_level,
                            "n_waves": s.n_waves, "t_start": s.t_start, "t_end": s.t_end}
    return out


def decay_fit(x: Sequence[float], ratio: Sequence[float], wavelength: float) -> dict:
    """Least-squares fit of ln(ratio) = ln R0 - gamma x / L."""
    x = np.asarray(x, float) / wavelength
    y = np.log(np.asarray(ratio, float))
    if x.size < 2:
        raise ValueError("need at least two gauges for a decay fit")
    A = np.vstack([np.ones_like(x), -x]).T
    (lnr0, gamma), *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ np.array([lnr0, gamma])
    x90 = (lnr0 - math.log(HOLD_RATIO)) / gamma if gamma > 0 else math.inf
    return {"R0": float(math.exp(lnr0)), "gamma": float(gamma),
            "decay_per_wavelength_pct": float(100.0 * (1.0 - math.exp(-gamma))),
            "hold_wavelengths": float(max(x90, 0.0)), "hold_m": float(max(x90, 0.0) * wavelength),
            "rms_residual": float(np.sqrt(np.mean(resid ** 2)))}


def decay_rows(results: Sequence[dict]) -> list[dict]:
    """One row per SPH result with extra gauges: amplitudes along the tank and the decay fit."""
    rows = []
    for r in results:
        if r.get("tier") != "sph" or not r.get("spec", {}).get("gauges"):
            continue
        lin = linear_reference(r)
        xs, ratios, amps, lins, levels = [], [], [], [], []
        for name, g in sorted(r["gauges"].items(), key=lambda kv: kv[1]["x"]):
            a, al = g.get("amplitude"), lin.get(name, {}).get("amplitude")
            if a is None or not al:
                continue
            xs.append(g["x"])
            amps.append(a)
            lins.append(al)
            ratios.append(a / al)
            levels.append(g.get("mean_level"))
        row = {"scene": r["scene"], "dp": r["dp"], "H_over_dp": r["H_over_dp"], "depth_over_dp": r["depth_over_dp"],
               "wavelength": r["wavelength"], "x": xs, "amplitude": amps, "linear_amplitude": lins, "ratio": ratios,
               "mean_level": levels, "particles": r["particles"], "wall_seconds": r["wall_seconds"],
               "cpu_seconds": r["cpu_seconds"], "error_pct": r.get("error_pct"),
               "amp_last_mm": 1e3 * r["amplitude"] if r.get("amplitude") is not None else None,
               "mean_level_last_mm": 1e3 * r["mean_level"] if r.get("mean_level") is not None else None,
               "code_version": r.get("code_version"), "domain_length": r.get("domain_length")}
        if len(xs) >= 2:
            row.update(decay_fit(xs, ratios, r["wavelength"]))
        else:
            row.update(R0=None, gamma=None, decay_per_wavelength_pct=None, hold_wavelengths=None, hold_m=None,
                       rms_residual=None)
        rows.append(row)
    # the same stretch of tank for every run: gauges up to the shortest run's last gauge
    x_common = min((max(r["x"]) for r in rows if r["x"]), default=None)
    for r in rows:
        keep = [(x, q) for x, q in zip(r["x"], r["ratio"]) if x_common is not None and x <= x_common + 1e-9]
        r["x_common"] = x_common
        r["decay_common_pct"] = (decay_fit([k[0] for k in keep], [k[1] for k in keep], r["wavelength"])
                                 ["decay_per_wavelength_pct"] if len(keep) >= 2 else None)
    rows.sort(key=lambda d: (d["scene"], -d["dp"], -(d["domain_length"] or 0)))
    return rows


def drift_rows(results: Sequence[dict], window_periods: float = 4.0) -> list[dict]:
    """Steady amplitude and mean level in successive windows of ``window_periods`` periods at the
    first gauge of each SPH run with extra gauges (from its probes.csv), against the linear tier over
    the same windows; and the bottom pressure sensor's mean over the first and last 2 s, if any."""
    from ..analysis import NotEnoughWaves, steady_amplitude
    from ..models.linear import LinearTank
    from ..outputs import read_probes_csv

    rows = []
    for r in results:
        if r.get("tier") != "sph" or not r.get("spec", {}).get("gauges"):
            continue
        path = Path(r["run_dir"]) / "probes.csv"
        if not path.is_file():
            continue
        names, t, v = read_probes_csv(path)
        spec = CaseSpec.from_dict(r["spec"])
        scene = build_scene(spec)
        first = min((g for g in r["gauges"].items()), key=lambda kv: kv[1]["x"])
        name, x = first[0], first[1]["x"]
        lin = LinearTank(scene.probes, scene.depth, output_dt=scene.output.dt, motion=scene.motion())
        lin.advance(float(t[-1]))
        tl, vl = lin.samples()
        jl = [p.name for p in scene.probes].index(name)
        j = names.index(name)
        T_ = r["T"]
        t0 = first[1].get("t_start") or 0.0
        windows = []
        while t0 + window_periods * T_ <= t[-1] + 1e-9:
            t1 = t0 + window_periods * T_
            try:
                a = steady_amplitude(t, v[:, j], t0, t1)
                al = steady_amplitude(tl, vl[:, jl], t0, t1)
                windows.append({"t_start": t0, "t_end": t1, "amplitude": a.amplitude,
                                "linear_amplitude": al.amplitude, "ratio": a.amplitude / al.amplitude,
                                "mean_level": a.mean_level})
            except NotEnoughWaves:
                pass
            t0 = t1
        row = {"scene": r["scene"], "dp": r["dp"], "gauge": name, "x": x, "windows": windows}
        if "p_bottom" in names:
            jp = names.index("p_bottom")
            row["p_bottom_first_2s"] = float(np.mean(v[t <= 2.0, jp]))
            row["p_bottom_last_2s"] = float(np.mean(v[t >= t[-1] - 2.0, jp]))
            row["p_hydrostatic"] = RHO_WATER * G * r["h"]
        rows.append(row)
    rows.sort(key=lambda d: (d["scene"], -d["dp"]))
    return rows


def drift_markdown(rows: Sequence[dict]) -> str:
    lines = ["Drift in time at the first gauge (windows of 4 periods; SPH/linear over the same window, mean level):", "",
             "| case | dp (mm) | gauge | window (s) | SPH (mm) | linear (mm) | SPH/linear | mean level (mm) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for w in r["windows"]:
            lines.append(f"| {r['scene']} | {r['dp'] * 1e3:g} | {r['gauge']} (x = {r['x']:g} m) | "
                         f"{w['t_start']:.1f}-{w['t_end']:.1f} | {w['amplitude'] * 1e3:.1f} | "
                         f"{w['linear_amplitude'] * 1e3:.1f} | {w['ratio']:.3f} | {w['mean_level'] * 1e3:.1f} |")
    with_p = [r for r in rows if "p_bottom_first_2s" in r]
    if with_p:
        lines += ["", "Bottom pressure sensor at 24.6 m (mean of the first and last 2 s; still water is rho g h):", "",
                  "| case | dp (mm) | first 2 s (Pa) | last 2 s (Pa) | rho g h (Pa) |", "|---|---|---|---|---|"]
        for r in with_p:
            lines.append(f"| {r['scene']} | {r['dp'] * 1e3:g} | {r['p_bottom_first_2s']:.0f} | "
                         f"{r['p_bottom_last_2s']:.0f} | {r['p_hydrostatic']:.0f} |")
    return "\n".join(lines) + "\n"


def decay_table(out) -> list[dict]:
    return decay_rows(CaseCache(Path(out) / "cache").entries())


def _f(v, nd=1):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{nd}f}"


def decay_markdown(rows: Sequence[dict], command: str = "") -> str:
    lines = [f"Made by `{command}`.", ""] if command else []
    lines += ["| case | dp (mm) | H/dp | depth/dp | domain (m) | code | particles | CPU s | amplitude at 24.6 m (mm) | error vs exp % "
              "| mean level at 24.6 m (mm) | SPH/linear at first gauge | decay per wavelength % | decay per wavelength "
              f"% up to x = {rows[0]['x_common'] if rows else 0:g} m | holds (90 %) to |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["hold_wavelengths"] is None:
            hold = "-"
        elif r["hold_wavelengths"] == 0.0:
            hold = "below 90 % from the piston on"
        else:
            hold = f"{r['hold_wavelengths']:.1f} L = {r['hold_m']:.1f} m"
        lines.append("| " + " | ".join([
            r["scene"], f"{r['dp'] * 1e3:g}", _f(r["H_over_dp"]), _f(r["depth_over_dp"]), _f(r["domain_length"]),
            str(r["code_version"])[:8], f"{r['particles']:,}",
            _f(r["cpu_seconds"], 0), _f(r["amp_last_mm"]), _f(r["error_pct"]), _f(r["mean_level_last_mm"], 2),
            _f(r["ratio"][0], 3) if r["ratio"] else "-", _f(r["decay_per_wavelength_pct"], 2),
            _f(r.get("decay_common_pct"), 2), hold]) + " |")
    xs = sorted({x for r in rows for x in r["x"]})
    lines += ["", "Amplitude along the tank (SPH / linear tier over the same window):", "",
              "| case | dp (mm) | " + " | ".join(f"x = {x:g} m" for x in xs) + " |",
              "|---|---|" + "---|" * len(xs)]
    for r in rows:
        by_x = dict(zip(r["x"], r["ratio"]))
        lines.append(f"| {r['scene']} | {r['dp'] * 1e3:g} | "
                     + " | ".join(f"{by_x[x]:.3f}" if x in by_x else "-" for x in xs) + " |")
    return "\n".join(lines) + "\n"


def write_decay(out, rows: Sequence[dict], command: str = "") -> None:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    text = decay_markdown(rows, command)
    drift = drift_rows(CaseCache(out / "cache").entries())
    if drift:
        text += "\n" + drift_markdown(drift)
    (out / "convergence.md").write_text(text, encoding="utf-8")
    with (out / "convergence.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["scene", "dp_mm", "H_over_dp", "depth_over_dp", "x_m", "x_over_L", "amplitude_mm",
                    "linear_amplitude_mm", "ratio", "mean_level_mm", "decay_per_wavelength_pct", "hold_m",
                    "code_version"])
        for r in rows:
            for x, a, al, q, lev in zip(r["x"], r["amplitude"], r["linear_amplitude"], r["ratio"], r["mean_level"]):
                w.writerow([r["scene"], f"{r['dp'] * 1e3:g}", f"{r['H_over_dp']:.3g}", f"{r['depth_over_dp']:.3g}",
                            f"{x:g}", f"{x / r['wavelength']:.3f}", f"{a * 1e3:.4g}", f"{al * 1e3:.4g}", f"{q:.4f}",
                            "" if lev is None else f"{lev * 1e3:.4g}",
                            _f(r["decay_per_wavelength_pct"], 3), _f(r["hold_m"], 2), r["code_version"]])


def plot_decay(path, out) -> Path:
    from ..outputs import _pyplot, save_figure

    plt = _pyplot()
    rows = decay_table(out)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for r in rows:
        x = np.asarray(r["x"]) / r["wavelength"]
        line, = ax.plot(x, r["ratio"], "o", label=f"{r['scene'].replace('kobe_', '')}, dp {r['dp'] * 1e3:g} mm "
                                                  f"(H/dp {r['H_over_dp']:.1f}), {r['domain_length'] or 0:.1f} m tank, "
                                                  f"code {str(r['code_version'])[:8]}")
        if r["gamma"] is not None:
            xf = np.linspace(0, x.max(), 50)
            ax.plot(xf, r["R0"] * np.exp(-r["gamma"] * xf), "-", color=line.get_color(), lw=1)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axhline(HOLD_RATIO, color="0.5", lw=0.8, ls="--")
    ax.set_xlabel("distance from the piston x / L (wavelengths)")
    ax.set_ylabel("steady amplitude, SPH / linear tier")
    ax.set_title("Wave decay along the tank: SPH against the linear tier (no damping)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return save_figure(fig, path, dpi=120)


# --- hydrostatic check ------------------------------------------------------------------
def hydrostatic_case(depth: float, dp: float, length: float = 2.0, duration: float = 2.0,
                     numerics: tuple = ()) -> dict:
    """A still tank settled and run for ``duration``; bottom pressure (mean of the last half) vs rho g h.
    The bottom sensor reads the field two smoothing lengths up (at most half the depth) and carries it
    down; ``near_bed_error_pct`` is the field itself 1 dp above the bed at the end.

    The Kobe scenes' numerics, with ``numerics`` ((key, value), ... as ``--numerics``
    gives them) replacing some (``reference.PAPER_NUMERICS``: the paper's Table 3).
    """
    from ..probes import PRESSURE, Probe
    from ..sph.config import SPHConfig
    from ..sph.tank import SPHTank
    from ..scene import load_scene
    from .sph_checks import near_bed_error_pct

    from ..scene import with_numerics

    scene = load_scene("kobe_T1.95_A16.5_h1.10")
    if numerics:
        scene = with_numerics(scene, dict(numerics))
    overrides = scene.numerics.sph_overrides()
    probes = (Probe("p_bottom", PRESSURE, length / 2, 0.0), Probe("p_mid", PRESSURE, length / 2, depth / 2))
    cfg = SPHConfig(length=length, depth=depth, dp=dp, probes=probes, **overrides)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    tank = SPHTank(cfg)
    tank.advance(duration)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    t, v = tank.samples()
    late = t >= duration / 2
    rho_g = cfg.rho0 * cfg.gravity
    p_bot = float(np.mean(v[late, 0]))
    p_mid = float(np.mean(v[late, 1]))
    near_bed = near_bed_error_pct(tank, length / 2)
    return {"depth": depth, "dp": dp, "length": length, "duration": duration, "particles": tank.n_particles,
            "pressure_pa": p_bot, "hydrostatic_pa": rho_g * depth, "error_pct": 100 * (p_bot / (rho_g * depth) - 1),
            "mid_pressure_pa": p_mid, "mid_hydrostatic_pa": rho_g * depth / 2,
            "mid_error_pct": 100 * (p_mid / (rho_g * depth / 2) - 1), "near_bed_error_pct": near_bed,
            "std_pa": float(np.std(v[late, 0])), "wall_seconds": wall, "cpu_seconds": cpu,
            "settle_time": cfg.settle_time, "max_density_variation": tank.max_density_variation,
            "coefh": cfg.coefh, "diffusion": cfg.diffusion}


def hydrostatic(out, depth: float = 1.1, dps: Sequence[float] = (0.055,), length: float = 2.0,
                duration: float = 2.0, command: str = "", numerics: tuple = ()) -> list[dict]:
    """Run :func:`hydrostatic_case` per dp (cached like the Table 5 cases) and write hydrostatic.md."""
    from .cache import cache_key, code_version

    cache = CaseCache(Path(out) / "cache_hydrostatic")
    rows = []
    for dp in dps:
        params = {"hydrostatic": {"depth": depth, "dp": dp, "length": length, "duration": duration}}
        if numerics:  # absent without, so the keys of the runs made before the option stay valid
            params["hydrostatic"]["numerics"] = dict(numerics)
        version = code_version("sph", entries=(__name__,))
        key = cache_key(params, version)
        r, _ = cache.load(key)
        if r is None:
            r = hydrostatic_case(depth, dp, length, duration, numerics)
            r.update(key=key, code_version=version)
            cache.store(key, r, params)
        rows.append(r)
    lines = [f"Made by `{command}`.", ""] if command else []
    lines += ["| depth (m) | dp (mm) | depth/dp | coefh, diffusion | particles | bottom p (Pa) | rho g h (Pa) | "
              "error % | mid-depth error % | std (Pa) | CPU s |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        num = f"{r['coefh']:g}, {r['diffusion']}" if "coefh" in r else "2, molteni"
        lines.append(f"| {r['depth']:g} | {r['dp'] * 1e3:g} | {r['depth'] / r['dp']:.0f} | {num} | {r['particles']:,} | "
                     f"{r['pressure_pa']:.1f} | {r['hydrostatic_pa']:.1f} | {r['error_pct']:+.2f} | "
                     f"{r['mid_error_pct']:+.2f} | {r['std_pa']:.1f} | {r['cpu_seconds']:.1f} |")
    lines += ["", "The paper (h = 1.1 m, dp = 3 mm): 1.87 % error at the bottom sensor.", ""]
    Path(out).mkdir(parents=True, exist_ok=True)
    from .table5 import numerics_tag

    name = "hydrostatic.md" if not numerics else f"hydrostatic_{numerics_tag(numerics)}.md"
    (Path(out) / name).write_text("\n".join(lines), encoding="utf-8")
    return rows
