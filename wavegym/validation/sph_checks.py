"""Physics checks of the SPH tank against hydrostatics, an experiment and linear theory.

Each function builds a small tank, runs it and returns the measured numbers
(plain dicts, so tests assert on them and ``docs/sph-physics.md`` prints them):

* :func:`still_water` -- bottom pressure against rho g (h - z) after settling,
  and how far the particles still move over the last second;
* :func:`dam_break` -- the surge front of a collapsing a x 2a column against
  Martin & Moyce (1952);
* :func:`regular_wave` -- steady wave height against the Biesel transfer
  function and phase celerity against linear dispersion;
* :func:`pressure_noise` -- the high-frequency part of a pressure probe's
  signal (density diffusion on/off, probe depth).

``wavegym validate checks [--slow]`` (or ``python -m wavegym.validation.sph_checks
[--slow]``) prints every table of the docs page.
"""
from __future__ import annotations

import argparse
import math
import time
from typing import Optional

import numpy as np

from .. import theory
from ..analysis import celerity, steady_amplitude
from ..motion import RegularMotion
from ..probes import ELEVATION, PRESSURE, Probe
from ..sph.config import SPHConfig
from ..sph.tank import SPHTank


#: Martin & Moyce (1952), Phil. Trans. R. Soc. A 244, 312-324, column of width a
#: and height 2a (n^2 = 2), a = 2.25 in: surge-front position Z = x/a at the
#: nondimensional time T = t sqrt(2 g / a) (their Table 2, as reprinted in many
#: dam-break validations)
MARTIN_MOYCE_T = np.array([0.41, 0.84, 1.19, 1.43, 1.63, 1.83, 1.98, 2.20, 2.32, 2.51, 2.65, 2.83, 2.98, 3.11])
MARTIN_MOYCE_Z = np.array([1.11, 1.22, 1.44, 1.67, 1.89, 2.11, 2.33, 2.56, 2.78, 3.00, 3.22, 3.44, 3.67, 3.89])
#: the column width of their n^2 = 2 series (m), to put a nondimensional delay in ms
MARTIN_MOYCE_A = 2.25 * 0.0254
#: Koshizuka & Oka (1996), Nucl. Sci. Eng. 123, 421-434: the same nondimensional front
#: of their a = 0.146 m, 2a high column (digitised values as tabulated by PySPH's
#: examples); up to 6 % above Martin & Moyce around T = 1.2-1.5, 6 % below at T = 2.3
KOSHIZUKA_OKA_T = np.array([0.381, 0.769, 1.153, 1.537, 1.935, 2.323, 2.719, 3.096])
KOSHIZUKA_OKA_Z = np.array([1.111, 1.252, 1.505, 1.892, 2.241, 2.615, 3.003, 3.624])


# --- still water ------------------------------------------------------------------------
def still_water(diffusion: str = "fourtakas", length: float = 0.6, depth: float = 0.2, dp: float = 0.01,
                settle_time: Optional[float] = None, run_time: float = 2.0, **numerics) -> dict:
    """Settle a still tank, run it ``run_time`` s and compare pressures with rho g (h - z).

    Pressure probes at mid-tank on the bottom (z = 0) and at 1/4, 1/2, 3/4 of the
    depth; their mean over the last second of the run is compared with
    hydrostatics.  The bottom sensor reads the field two smoothing lengths up and carries
    it down; the field itself 1 dp above the bed, at the end, is ``near_bed_error_pct``
    (where a diffusion term drains the bed's density).  Particle motion: the displacement of every fluid particle over
    the last second (in dp) and the largest and rms speed at the end.
    """
    zs = (0.0, 0.25 * depth, 0.5 * depth, 0.75 * depth)
    probes = tuple(Probe(f"p{int(round(100 * z / depth)):02d}", PRESSURE, length / 2, z) for z in zs)
    kw = dict(numerics)
    if settle_time is not None:
        kw["settle_time"] = settle_time
    cfg = SPHConfig(length=length, depth=depth, dp=dp, diffusion=diffusion, probes=probes, output_dt=0.02, **kw)
    wall0 = time.perf_counter()
    tank = SPHTank(cfg, cache_dir=False)
    tank.settle()
    last = min(1.0, run_time)
    tank.advance(run_time - last)
    p0 = tank.particles()
    fluid = p0["fluid"]
    tank.advance(run_time)
    p1 = tank.particles()
    t, v = tank.samples()
    rho_g = cfg.rho0 * cfg.gravity
    disp = np.hypot(p1["x"][fluid] - p0["x"][fluid], p1["z"][fluid] - p0["z"][fluid]) / dp
    speed = np.hypot(p1["u"][fluid], p1["w"][fluid])
    errors = {}
    late = t >= run_time - last - 1e-9
    for j, z in enumerate(zs):
        errors[z] = 100.0 * (float(np.mean(v[late, j])) / (rho_g * (depth - z)) - 1.0)
    near_bed = near_bed_error_pct(tank, length / 2)
    return {
        "case": "still water", "diffusion": diffusion, "length": length, "depth": depth, "dp": dp,
        "particles": tank.n_particles, "fluid_particles": tank.n_fluid, "settle_time": cfg.settle_time,
        "run_time": run_time, "bottom_error_pct": errors[0.0], "error_pct_by_z": errors,
        "near_bed_error_pct": near_bed,
        "bottom_std_pa": float(np.std(v[late, 0])),
        "mean_displacement_dp": float(disp.mean()), "max_displacement_dp": float(disp.max()),
        "max_speed": float(speed.max()), "rms_speed": float(np.sqrt(np.mean(speed ** 2))),
        "max_density_variation": tank.max_density_variation, "leaked": tank.leaked,
        "wall_seconds": time.perf_counter() - wall0,
    }


# --- dam break --------------------------------------------------------------------------
def _front(tank: SPHTank) -> float:
    fluid = tank.kind == 0
    return float(tank.x[fluid].max()) + 0.5 * tank.config.dp


def dam_break(n: int = 20, a: float = 0.1, t_star_end: float = 3.2, **numerics) -> dict:
    """Collapse of a water column a wide and 2a high (n particles across a) against Martin & Moyce.

    The resting piston is the column's back wall; no settling (the column starts
    with hydrostatic density, as behind a gate).  The front is the largest x of
    the fluid particles plus dp/2, recorded every 0.02 nondimensional times.

    Besides the error at each experimental point the result holds the front
    speed dZ/dT fitted over T >= 1.9 (the run-out, against the same fit of the
    experiment) and the delay dT that best aligns the experiment with the run
    (experiment at T matched with SPH at T - dT, least squares over
    0.8 <= T <= 2.5): the experiment's clock starts when its gate begins to
    open, the SPH column is released at once, and the first point (T = 0.41)
    falls while the gate is still going.
    """
    dp = a / n
    kw = dict(numerics)
    kw.setdefault("settle_time", 0.0)
    # the column stands on its lattice, as behind a gate: without a settle to relax
    # it, a jittered start would only add a burst of sound
    kw.setdefault("lattice_jitter", 0.0)
    cfg = SPHConfig(length=5 * a, depth=2 * a, dp=dp, fluid_length=a, output_dt=0.01, **kw)
    wall0 = time.perf_counter()
    tank = SPHTank(cfg, cache_dir=False)
    tank.settle()
    scale = math.sqrt(2 * cfg.gravity / a)
    T_rec = np.arange(0.0, t_star_end + 1e-9, 0.02)
    Z_rec = np.empty_like(T_rec)
    for i, T in enumerate(T_rec):
        if T > 0:
            tank.advance(T / scale)
        Z_rec[i] = _front(tank) / a
    Z_at = np.interp(MARTIN_MOYCE_T, T_rec, Z_rec)
    err = 100.0 * (Z_at / MARTIN_MOYCE_Z - 1.0)
    early = MARTIN_MOYCE_T <= 2.5
    fit = early & (MARTIN_MOYCE_T >= 0.8)
    late = MARTIN_MOYCE_T >= 1.9
    run_out = (T_rec >= 1.9) & (T_rec <= MARTIN_MOYCE_T[-1] + 1e-9)
    speed_sph = float(np.polyfit(T_rec[run_out], Z_rec[run_out], 1)[0])
    speed_exp = float(np.polyfit(MARTIN_MOYCE_T[late], MARTIN_MOYCE_Z[late], 1)[0])
    shifts = np.arange(-0.1, 0.6001, 0.005)
    cost = [np.sum((np.interp(MARTIN_MOYCE_T[fit] - s, T_rec, Z_rec) / MARTIN_MOYCE_Z[fit] - 1) ** 2)
            for s in shifts]
    dT = float(shifts[int(np.argmin(cost))])
    err_shift = 100.0 * (np.interp(MARTIN_MOYCE_T - dT, T_rec, Z_rec) / MARTIN_MOYCE_Z - 1.0)
    err_ko = 100.0 * (np.interp(KOSHIZUKA_OKA_T, T_rec, Z_rec) / KOSHIZUKA_OKA_Z - 1.0)
    return {
        "case": "dam break", "n_across": n, "a": a, "dp": dp, "particles": tank.n_particles,
        "fluid_particles": tank.n_fluid, "alpha": cfg.alpha, "T": MARTIN_MOYCE_T, "Z_exp": MARTIN_MOYCE_Z,
        "Z_sph": Z_at, "error_pct": err, "max_abs_error_pct_T25": float(np.max(np.abs(err[early]))),
        "front_speed_sph": speed_sph, "front_speed_exp": speed_exp,
        "front_speed_error_pct": 100.0 * (speed_sph / speed_exp - 1.0),
        "delay_T": dT, "delay_ms_in_experiment": 1e3 * dT / math.sqrt(2 * cfg.gravity / MARTIN_MOYCE_A),
        "error_pct_delayed": err_shift, "T_ko": KOSHIZUKA_OKA_T, "error_pct_ko": err_ko,
        "max_abs_error_pct_ko_T25": float(np.max(np.abs(err_ko[KOSHIZUKA_OKA_T <= 2.5]))), "max_abs_error_pct_delayed_T25": float(np.max(np.abs(err_shift[fit]))),
        "T_record": T_rec, "Z_record": Z_rec, "max_density_variation": tank.max_density_variation,
        "warnings": list(tank.warnings), "steps": tank.steps, "wall_seconds": time.perf_counter() - wall0,
    }


def near_bed_error_pct(tank: SPHTank, x: float) -> float:
    """The field itself 1 dp above a flat bottom at x (no bed sensor's carry) against rho g (h - dp), in %."""
    cfg = tank.config
    return 100.0 * (tank.solver.pressure(x, cfg.dp) / (cfg.rho0 * cfg.gravity * (cfg.depth - cfg.dp)) - 1.0)


# --- regular waves ------------------------------------------------------------------------
def regular_wave(period: float = 0.9, depth: float = 0.2, steepness: float = 0.02, dp: float = 0.01,
                 ramp_periods: float = 2.0, steady_periods: float = 4.0, **numerics) -> dict:
    """A regular wave in a short tank against first-order wave-maker theory.

    Gauges at 1.5 and 2 linear wavelengths L from the piston; undamped water to
    2.5 L, then a damping zone of one L.  The piston amplitude is the Biesel
    stroke for the target height H = steepness * L.  The steady window at each
    gauge starts 2 periods after the ramp and the group-velocity front and holds
    ``steady_periods`` periods.  Height: 2 x the steady amplitude at 2 L against
    H; celerity: zero-up-crossing lag between the gauges against L / T.
    """
    L = float(theory.wavelength(period, depth))
    cg = float(theory.group_velocity(period, depth))
    H = steepness * L
    stroke = H / 2 / float(theory.biesel_piston(period, depth))
    xa, xb = 1.5 * L, 2.0 * L
    probes = (Probe("eta_a", ELEVATION, xa), Probe("eta_b", ELEVATION, xb))
    cfg = SPHConfig(length=3.5 * L, depth=depth, dp=dp, damping_length=L, probes=probes,
                    output_dt=period / 50, **numerics)
    ramp = ramp_periods * period
    t_end = ramp + xb / cg + (2.0 + steady_periods) * period
    wall0, cpu0 = time.perf_counter(), time.process_time()
    tank = SPHTank(cfg, motion=RegularMotion(period, stroke, ramp_time=ramp), cache_dir=False)
    tank.settle()
    tank.advance(t_end)
    t, v = tank.samples()
    t0b = ramp + xb / cg + 2.0 * period
    t0a = ramp + xa / cg + 2.0 * period
    amp_b = steady_amplitude(t, v[:, 1], t0b)
    amp_a = steady_amplitude(t, v[:, 0], t0a)
    c_lin = L / period
    cel = celerity(t, v[:, 0], v[:, 1], xb - xa, t_start=t0b - 0.5 * period, c_guess=c_lin)
    return {
        "case": "regular wave", "period": period, "depth": depth, "kh": 2 * math.pi / L * depth,
        "wavelength": L, "H_target": H, "stroke": stroke, "dp": dp, "H_per_dp": H / dp,
        "particles": tank.n_particles, "fluid_particles": tank.n_fluid,
        "H_at_2L": 2 * amp_b.amplitude, "H_at_1.5L": 2 * amp_a.amplitude,
        "height_error_pct": 100.0 * (2 * amp_b.amplitude / H - 1.0),
        "height_error_pct_1.5L": 100.0 * (2 * amp_a.amplitude / H - 1.0),
        "mean_level_2L": amp_b.mean_level, "waves": amp_b.n_waves, "period_measured": amp_b.period,
        "celerity": cel.c, "celerity_linear": c_lin, "celerity_error_pct": 100.0 * (cel.c / c_lin - 1.0),
        "max_density_variation": tank.max_density_variation, "leaked": tank.leaked,
        "loss_between_gauges_pct": 100.0 * (1.0 - amp_b.amplitude / amp_a.amplitude),
        "steps": tank.steps, "t_end": t_end, "wall_seconds": time.perf_counter() - wall0,
        "cpu_seconds": time.process_time() - cpu0,
    }


# --- pressure noise -----------------------------------------------------------------------
def high_frequency_std(t, p, f_cut: float, edge: float = 0.1) -> float:
    """Standard deviation of the part of p(t) above f_cut (Hz).

    The record is extended at both ends by its point reflection about the end
    values (value and slope continue smoothly, so the FFT's wrap-around adds
    almost nothing at high frequency), every bin below f_cut is zeroed, and the
    std is taken over the record less ``edge`` of its length at either end."""
    t = np.asarray(t, float)
    p = np.asarray(p, float)
    n = p.size
    left = 2.0 * p[0] - p[n - 1:0:-1]
    right = 2.0 * p[-1] - p[n - 2::-1]
    ext = np.concatenate([left, p, right])
    ext = ext - np.linspace(ext[0], ext[-1], ext.size)  # the ends meet: no jump at the wrap
    spec = np.fft.rfft(ext)
    f = np.fft.rfftfreq(ext.size, t[1] - t[0])
    spec[f < f_cut] = 0.0
    hf = np.fft.irfft(spec, ext.size)[n - 1: 2 * n - 1]
    k = int(edge * n)
    return float(np.std(hf[k: n - k]))


def pressure_noise(delta: float, diffusion: str = "fourtakas", length: float = 0.6, depth: float = 0.2,
                   dp: float = 0.01, run_time: float = 1.5, t_skip: float = 0.5, f_cut: float = 10.0,
                   **numerics) -> dict:
    """Pressure noise of a still tank started from its initial lattice (no settling).

    The initial lattice rearranges and rings (sound waves bouncing between the
    bottom and the surface, ~c0 / 4h = 35 Hz here); nothing physical moves, so
    whatever a probe reads above ``f_cut`` after ``t_skip`` is numerical noise.
    Probes at mid-tank: on the bottom, at mid-depth and 3 dp below the surface.
    """
    zs = {"bottom": 0.0, "mid": 0.5 * depth, "near_surface": depth - 3 * dp}
    probes = tuple(Probe(f"p_{k}", PRESSURE, length / 2, z) for k, z in zs.items())
    kw = dict(numerics)
    kw.setdefault("settle_time", 0.0)
    kw.setdefault("lattice_jitter", 0.0)
    cfg = SPHConfig(length=length, depth=depth, dp=dp, delta=delta, diffusion=diffusion, probes=probes,
                    output_dt=0.002, **kw)
    wall0 = time.perf_counter()
    tank = SPHTank(cfg, cache_dir=False)
    tank.advance(run_time)
    t, v = tank.samples()
    late = t >= t_skip
    rho_g = cfg.rho0 * cfg.gravity
    out = {"case": "pressure noise", "delta": delta, "diffusion": diffusion, "dp": dp, "depth": depth,
           "particles": tank.n_particles, "f_cut": f_cut, "window": (t_skip, run_time),
           "max_density_variation": tank.max_density_variation, "wall_seconds": 0.0}
    for j, (k, z) in enumerate(zs.items()):
        out[f"std_hf_{k}"] = high_frequency_std(t[late], v[late, j], f_cut)
        out[f"mean_error_pct_{k}"] = 100.0 * (float(np.mean(v[late, j])) / (rho_g * (depth - z)) - 1.0)
        out[f"z_{k}"] = z
    out["wall_seconds"] = time.perf_counter() - wall0
    return out


# --- the docs page's tables -----------------------------------------------------------------
def _row(*cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def report(slow: bool = False, out=print) -> None:
    """Print the Markdown tables of docs/sph-physics.md (``slow`` adds the long runs)."""
    d = SPHConfig(length=1.0, depth=0.1, dp=0.01)
    phases = " + ".join(f"{t:g} s {'relaxed' if b > 0 else 'free'}" for t, b in d.settle_phases())
    out(f"### Still water (0.6 m x 0.2 m, dp 10 mm, settle {phases}, 2 s run; last second)\n")
    out(_row("diffusion", "particles", "bottom sensor p error %", "field 1 dp above the bed %",
             "error % at z = h/4, h/2, 3h/4", "mean displacement (dp)", "max displacement (dp)",
             "max / rms speed (mm/s)", "wall s"))
    out(_row(*["---"] * 9))
    for d in ("fourtakas", "molteni"):
        r = still_water(d)
        e = r["error_pct_by_z"]
        zs = sorted(e)[1:]
        out(_row(d, f"{r['particles']:,}", f"{r['bottom_error_pct']:+.2f}", f"{r['near_bed_error_pct']:+.2f}",
                 ", ".join(f"{e[z]:+.2f}" for z in zs),
                 f"{r['mean_displacement_dp']:.3f}", f"{r['max_displacement_dp']:.2f}",
                 f"{1e3 * r['max_speed']:.1f} / {1e3 * r['rms_speed']:.1f}", f"{r['wall_seconds']:.0f}"))
    out("")
    out("### Dam break against Martin & Moyce (1952), column a = 0.1 m x 2a\n")
    for n in ((20, 40) if slow else (20,)):
        r = dam_break(n)
        out(f"n = {n} particles across a (dp = {1e3 * r['dp']:.1f} mm, {r['particles']:,} particles, "
            f"{r['wall_seconds']:.0f} s): front speed dZ/dT {r['front_speed_sph']:.3f} vs {r['front_speed_exp']:.3f} "
            f"({r['front_speed_error_pct']:+.1f} %); best delay dT = {r['delay_T']:.3f} "
            f"({r['delay_ms_in_experiment']:.1f} ms in the experiment)\n")
        out(_row("T", *[f"{x:.2f}" for x in r["T"]]))
        out(_row(*["---"] * (len(r["T"]) + 1)))
        out(_row("Z experiment", *[f"{x:.2f}" for x in r["Z_exp"]]))
        out(_row("Z SPH", *[f"{x:.2f}" for x in r["Z_sph"]]))
        out(_row("error %", *[f"{x:+.1f}" for x in r["error_pct"]]))
        out(_row("error % with dT", *[f"{x:+.1f}" for x in r["error_pct_delayed"]]))
        out("")
        out(f"Against Koshizuka & Oka (1996), no delay (max |error| for T <= 2.5: "
            f"{r['max_abs_error_pct_ko_T25']:.1f} %):\n")
        out(_row("T", *[f"{x:.2f}" for x in r["T_ko"]]))
        out(_row(*["---"] * (len(r["T_ko"]) + 1)))
        out(_row("Z Koshizuka & Oka", *[f"{x:.2f}" for x in KOSHIZUKA_OKA_Z]))
        out(_row("Z SPH", *[f"{x:.2f}" for x in np.interp(r["T_ko"], r["T_record"], r["Z_record"])]))
        out(_row("error %", *[f"{x:+.1f}" for x in r["error_pct_ko"]]))
        out("")
    out("### Dam break: resolution and artificial viscosity (raw errors, T <= 2.5)\n")
    out(_row("n across a", "dp (mm)", "alpha", "particles", "max error % vs Martin & Moyce",
             "max error % vs Koshizuka & Oka", "front speed error %", "fitted delay dT", "wall s"))
    out(_row(*["---"] * 9))
    for n, alpha in ([(10, 0.01), (20, 0.01), (40, 0.01), (80, 0.01), (20, 0.1), (20, 0.2), (40, 0.2)] if slow
                     else [(10, 0.01), (20, 0.01), (20, 0.2)]):
        r = dam_break(n, alpha=alpha)
        e = r["error_pct"][r["T"] <= 2.5]
        k = r["error_pct_ko"][r["T_ko"] <= 2.5]
        out(_row(n, f"{1e3 * r['dp']:.2f}", f"{alpha:g}", f"{r['particles']:,}", f"{e[np.argmax(np.abs(e))]:+.1f}",
                 f"{k[np.argmax(np.abs(k))]:+.1f}", f"{r['front_speed_error_pct']:+.1f}", f"{r['delay_T']:.3f}",
                 f"{r['wall_seconds']:.0f}"))
    out("")
    out("### Pressure noise above 10 Hz, still tank from its initial lattice (0.5-1.5 s)\n")
    out(_row("delta", "bottom std (Pa)", "mid-depth std (Pa)", "3 dp below surface std (Pa)",
             "bottom mean error %", "max |rho/rho0 - 1|"))
    out(_row(*["---"] * 6))
    for d in (0.0, 0.1):
        r = pressure_noise(d)
        out(_row(f"{d:g}", f"{r['std_hf_bottom']:.2f}", f"{r['std_hf_mid']:.2f}", f"{r['std_hf_near_surface']:.2f}",
                 f"{r['mean_error_pct_bottom']:+.2f}", f"{100 * r['max_density_variation']:.2f} %"))
    out("")
    out("### Numerics pushed too far (dam-break column, n = 20)\n")
    out(_row("setting", "outcome", "max |rho/rho0 - 1|", "front speed error %"))
    out(_row(*["---"] * 4))
    import warnings as _w

    from ..errors import SimulationDiverged

    for kw in (dict(), dict(cfl=1.0), dict(coefsound=3.0)):
        name = ", ".join(f"{k} = {v:g}" for k, v in kw.items()) or "defaults (cfl 0.25, coefsound 20)"
        with _w.catch_warnings():
            _w.simplefilter("ignore", RuntimeWarning)
            try:
                r = dam_break(20, **kw)
                outcome = "runs" + (" and warns" if r["warnings"] else "")
                out(_row(name, outcome, f"{100 * r['max_density_variation']:.1f} %", f"{r['front_speed_error_pct']:+.1f}"))
            except SimulationDiverged as e:
                out(_row(name, f"SimulationDiverged at step {e.step}, t = {e.time:.3f} s: {e.reason}", "-", "-"))
    out("")
    if slow:
        out("### Regular wave, T = 0.9 s, h = 0.2 m (kh = 1.19), gauges at 1.5 L and 2 L\n")
        out(_row("dp (mm)", "water", "H/dp", "particles", "H target (mm)", "H at 1.5 L", "H at 2 L",
                 "height error % at 2 L", "loss between the gauges %", "celerity error %", "CPU s"))
        out(_row(*["---"] * 11))
        # the default settle's water, and the water settled 2 s from the unjittered lattice
        for dp, steep, water, kw in ((0.02, 0.02, "settled", {}), (0.01, 0.025, "settled", {}),
                                     (0.01, 0.025, "the lattice", dict(lattice_jitter=0.0, settle_time=2.0))):
            r = regular_wave(dp=dp, steepness=steep, **kw)
            out(_row(f"{1e3 * dp:g}", water, f"{r['H_per_dp']:.1f}", f"{r['particles']:,}",
                     f"{1e3 * r['H_target']:.1f}", f"{1e3 * r['H_at_1.5L']:.1f}", f"{1e3 * r['H_at_2L']:.1f}",
                     f"{r['height_error_pct']:+.1f}", f"{r['loss_between_gauges_pct']:.1f}",
                     f"{r['celerity_error_pct']:+.1f}", f"{r['cpu_seconds']:.0f}"))
        out("")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m wavegym.validation.sph_checks", description=__doc__.splitlines()[0])
    ap.add_argument("--slow", action="store_true", help="add the long runs (dam break n = 40, regular waves)")
    report(slow=ap.parse_args(argv).slow)


if __name__ == "__main__":
    main()
