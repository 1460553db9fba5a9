"""Decay benchmark: how much of a regular wave's height the SPH tank keeps per wavelength.

A piston makes a regular wave (Biesel stroke of the case) in a flat tank; elevation
gauges stand every wavelength L from x = L to x = N L, the tank is cut 0.5 L behind
the last gauge and closed by a one-wavelength damping zone.  Each gauge's steady
window starts :data:`~wavegym.plan.FRONT_MARGIN_PERIODS` periods after the ramp and
the group-velocity front and holds ``steady_cycles`` periods.  Measured there:

* the steady amplitude (mean H/2 of the zero-up-crossing waves) against the linear
  tier's over the same window (the linear tier is Biesel plus dispersion without
  damping; the same window cancels the dispersive front's transient), fitted as
  ``a_sph / a_linear = R0 exp(-gamma x / L)`` (:func:`~wavegym.validation.convergence.
  decay_fit`): the decay per wavelength ``1 - exp(-gamma)`` and the near-piston loss
  ``1 - R0``;
* the phase speed: the first-harmonic phase of every gauge against x, fitted by a
  line (slope k_sph), c = omega / k_sph against linear dispersion L / T and against the
  steady nonlinear wave of the piston's period and the gauges' own height in a closed
  flume (Stokes fifth order with zero mean mass flux, :func:`stokes_phase_speed`): the
  Kobe case's H = 85 mm (kH/2 = 0.145, kh = 1.37) runs 0.93 % faster than linear theory
  there, 2.18 % with no mean current (the open sea);
* the mean level at every gauge, in units of the wave height H;
* at one x (``pressure_x``), the dynamic pressure at the bed, h/4, h/2 and 3h/4: its
  first-harmonic amplitude against rho g a1 cosh(k z) / cosh(k h) with the first-
  harmonic elevation amplitude a1 the tank itself shows at that x;
* the cost: CPU seconds and particle-steps of the settle and of the run.

``wavegym validate decay --case kobe --dp 0.02 --numerics alpha=0.0001`` runs one case
and writes ``<out>/<case>_dp<dp>mm_<N>L_<numerics>.json`` and ``<out>/decay.md`` (the
table of every JSON in the folder).  A JSON whose key (parameters and every source the
solver and this module import) matches is not run again.
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from .. import theory
from ..analysis import NotEnoughWaves, steady_amplitude
from ..probes import ELEVATION, PRESSURE, Probe
from .cache import cache_key, code_version, read_record
from .convergence import decay_fit

#: heights of the pressure profile, as fractions of the depth (bed, h/4, h/2, 3h/4)
PRESSURE_LEVELS = (0.0, 0.25, 0.5, 0.75)
#: bump when the layout of a result changes
FORMAT = 1


@dataclass(frozen=True)
class DecayCase:
    """A regular wave: period T (s), depth h (m), piston amplitude (m), ramp in periods."""

    name: str
    period: float
    depth: float
    piston_amplitude: float
    ramp_periods: float = 3.0
    #: where the pressure profile is read, in wavelengths from the piston (None: 2 L)
    pressure_wavelengths: Optional[float] = None

    @property
    def wavelength(self) -> float:
        return float(theory.wavelength(self.period, self.depth))

    @property
    def height(self) -> float:
        """First-order (Biesel) wave height of the piston amplitude."""
        return 2.0 * self.piston_amplitude * float(theory.biesel_piston(self.period, self.depth))


def training_case() -> DecayCase:
    """The wave of the default (training) scene, pressure read at its probe."""
    from ..scene import load_scene

    s = load_scene(None)
    w = s.waves
    L = float(theory.wavelength(w.period, s.depth))
    xp = next((p.x for p in s.probes if p.kind == PRESSURE), 2.0 * L)
    return DecayCase("training", w.period, s.depth, w.amplitude, w.ramp_time / w.period, xp / L)


#: the standard cases: the Kobe T = 1.15 s wave at A = 33 mm (H/dp 4.3, 8.6, 17 at dp 20, 10, 5 mm), its
#: A = 50.5 mm sibling (the case of docs/validation/decay_numerics, the cheap screen at dp 40 mm)
CASES = {
    "kobe": DecayCase("kobe", 1.15, 0.4, 0.033, 3.0),
    "kobe_a50": DecayCase("kobe_a50", 1.15, 0.4, 0.0505, 3.0),
}


def get_case(name: str) -> DecayCase:
    if name == "training":
        return training_case()
    if name not in CASES:
        raise ValueError(f"--case: unknown case {name!r}; one of {', '.join(sorted(CASES) + ['training'])}")
    return CASES[name]


# --- layout ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Layout:
    gauges_x: tuple
    pressure_x: float
    length: float
    damping_length: float
    duration: float
    windows: tuple  # (t_start, t_end) per gauge


def layout(case: DecayCase, wavelengths: int = 8, steady_cycles: float = 6.0) -> Layout:
    from ..plan import CUT_MARGIN_WAVELENGTHS, DAMPING_WAVELENGTHS, FRONT_MARGIN_PERIODS

    L, T = case.wavelength, case.period
    cg = float(theory.group_velocity(T, case.depth))
    xs = tuple(float(n * L) for n in range(1, wavelengths + 1))
    xp = (case.pressure_wavelengths or 2.0) * L
    ramp = case.ramp_periods * T
    windows = tuple((ramp + x / cg + FRONT_MARGIN_PERIODS * T, ramp + x / cg + (FRONT_MARGIN_PERIODS + steady_cycles) * T)
                    for x in xs)
    damping = DAMPING_WAVELENGTHS * L
    length = max(xs[-1], xp) + CUT_MARGIN_WAVELENGTHS * L + damping
    return Layout(xs, xp, length, damping, windows[-1][1] + 0.25 * T, windows)


#: extra read-outs just above the bed, in dp (the sensor's read-out near the wall)
NEAR_BED_DP = (0.5, 1.0, 2.0)


def probes_for(lay: Layout, depth: float, dp: Optional[float] = None) -> tuple:
    ps = [Probe(f"g{n + 1}", ELEVATION, x) for n, x in enumerate(lay.gauges_x)]
    if not any(abs(x - lay.pressure_x) < 1e-9 for x in lay.gauges_x):
        ps.append(Probe("gp", ELEVATION, lay.pressure_x))
    ps += [Probe(f"p{int(round(100 * f)):02d}", PRESSURE, lay.pressure_x, f * depth) for f in PRESSURE_LEVELS]
    if dp is not None:
        ps += [Probe(f"pbed{str(f).replace('.', 'p')}dp", PRESSURE, lay.pressure_x, f * dp) for f in NEAR_BED_DP]
    return tuple(ps)


def boundary_pressure(tank, xp: float) -> float:
    """The bed's pressure read from its boundary particles: the Tait pressure of the top bottom layer
    (z = -dp/2) kernel-weighted along x around xp (Shepard), without any shift to z = 0."""
    cfg = tank.config
    sel = (tank.kind != 0) & (np.abs(tank.z + 0.5 * cfg.dp) < 0.25 * cfg.dp) & (np.abs(tank.x - xp) < 2 * tank.h)
    if not np.any(sel):
        return 0.0
    q = np.abs(tank.x[sel] - xp) / tank.h
    wgt = (1 - 0.5 * q) ** 4 * (2 * q + 1)
    p = cfg.B * ((tank.rho[sel] / cfg.rho0) ** cfg.gamma - 1.0)
    return float(np.sum(wgt * p) / np.sum(wgt))


# --- analysis (pure: the tests feed it synthetic records) ------------------------------------
def harmonics(t, y, period: float, t_start: float, t_end: float, n: int = 2) -> tuple[list, list, float]:
    """Amplitudes and phases of y(t) ~ mean + trend + sum_m A_m cos(m omega t + phase_m), m = 1..n, fitted
    together by least squares over the whole periods in the window (the trend keeps a slow drift out)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    n_per = math.floor((t_end - t_start) / period + 1e-9)
    if n_per < 1:
        raise NotEnoughWaves(f"window [{t_start:.3f}, {t_end:.3f}] holds no whole period of {period:g} s")
    sel = (t >= t_start) & (t < t_start + n_per * period)
    ts, ys = t[sel], y[sel]
    if ts.size < 8:
        raise NotEnoughWaves(f"only {ts.size} samples in [{t_start:.3f}, {t_start + n_per * period:.3f}]")
    om = 2 * math.pi / period
    cols = [np.ones_like(ts), ts - ts.mean()]
    for m in range(1, n + 1):
        cols += [np.cos(m * om * ts), np.sin(m * om * ts)]
    c, *_ = np.linalg.lstsq(np.vstack(cols).T, ys, rcond=None)
    amps = [float(math.hypot(c[2 * m], c[2 * m + 1])) for m in range(1, n + 1)]
    # A cos(wt + phase) = A cos(phase) cos wt - A sin(phase) sin wt
    phases = [float(math.atan2(-c[2 * m + 1], c[2 * m])) for m in range(1, n + 1)]
    return amps, phases, float(c[0])


def first_harmonic(t, y, period: float, t_start: float, t_end: float) -> tuple[float, float, float]:
    """(amplitude, phase, mean) of the first harmonic (fitted with the second, see :func:`harmonics`)."""
    amps, phases, mean = harmonics(t, y, period, t_start, t_end)
    return amps[0], phases[0], mean


def harmonic_ratio(t, y, period: float, t_start: float, t_end: float) -> float:
    """Second-harmonic amplitude over the first's (the shape's departure from a sinusoid)."""
    amps, _, _ = harmonics(t, y, period, t_start, t_end)
    return float(amps[1] / amps[0]) if amps[0] > 0 else math.nan


def phase_speed(xs: Sequence[float], phases: Sequence[float], period: float, depth: float) -> dict:
    """Phase speed from first-harmonic phases phi(x) (of cos(omega t + phi)): phi = phi0 - k x.

    Consecutive gauges are unwrapped against linear dispersion (each step is taken within
    pi of k_lin dx), so gauges a whole wavelength apart are not ambiguous as long as the
    speed is within ~50 % of linear."""
    xs = np.asarray(xs, float)
    ph = np.asarray(phases, float)
    k_lin = float(theory.wavenumber(period, depth))
    unwrapped = [ph[0]]
    for i in range(1, xs.size):
        expect = unwrapped[-1] - k_lin * (xs[i] - xs[i - 1])
        d = (ph[i] - expect + math.pi) % (2 * math.pi) - math.pi
        unwrapped.append(expect + d)
    unwrapped = np.asarray(unwrapped)
    slope, _ = np.polyfit(xs, unwrapped, 1)
    k = -slope
    omega = 2 * math.pi / period
    c_lin = omega / k_lin
    seg = [float(omega * (xs[i + 1] - xs[i]) / (unwrapped[i] - unwrapped[i + 1])) for i in range(xs.size - 1)]
    return {"c": float(omega / k), "c_linear": c_lin, "error_pct": float(100.0 * (k_lin / k - 1.0)),
            "segments": seg}


# --- the nonlinear phase-speed reference ----------------------------------------------------------
#: the frame a steady wave's celerity is referred to: "mass", zero mean mass flux (Stokes' second
#: definition, c_S = 0: a closed flume, where a return current carries the waves' drift back), or
#: "eulerian", zero mean Eulerian current (the first definition, c_E = 0: the open sea)
MEAN_FLOWS = ("mass", "eulerian")
#: what the nonlinear reference is, for the record
NONLINEAR_REFERENCE = "Stokes fifth order (Fenton 1985), the gauges' mean zero-crossing H, zero mean mass flux"


def stokes_celerity_k(k: float, h: float, H: float, mean_flow: str = "mass", g: float = theory.G) -> float:
    """Celerity of the steady wave of height H (crest to trough) and wavenumber k in depth h, to fifth order
    in eps = k H / 2 (Fenton 1985, "A fifth-order Stokes theory for steady waves", J. Waterway, Port,
    Coastal and Ocean Eng. 111(2), 216-234): the mean fluid speed in the wave's frame
    u sqrt(k/g) = C0 + eps^2 C2 + eps^4 C4 is the celerity with no Eulerian current; with no mean mass
    flux the celerity is the wave frame's flux over the depth, Q / h, which adds D2 / kh and D4 / kh."""
    if mean_flow not in MEAN_FLOWS:
        raise ValueError(f"mean_flow: must be one of {', '.join(map(repr, MEAN_FLOWS))}, got {mean_flow!r}")
    kh = k * h
    e = math.exp(-2.0 * kh)
    S = 2.0 * e / (1.0 + e * e)  # sech(2 kh), without overflow in deep water
    C0 = math.sqrt(math.tanh(kh))
    eps2 = (0.5 * k * H) ** 2
    C2 = C0 * (2 + 7 * S ** 2) / (4 * (1 - S) ** 2)
    C4 = C0 * (4 + 32 * S - 116 * S ** 2 - 400 * S ** 3 - 71 * S ** 4 + 146 * S ** 5) / (32 * (1 - S) ** 5)
    if mean_flow == "mass":
        C2 += -1.0 / (2.0 * C0) / kh
        C4 += (2 + 4 * S + S ** 2 + 2 * S ** 3) / (8 * C0 * (1 - S) ** 3) / kh
    return (C0 + eps2 * C2 + eps2 ** 2 * C4) * math.sqrt(g / k)


def stokes_phase_speed(T: float, h: float, H: float, mean_flow: str = "mass", g: float = theory.G) -> dict:
    """The steady wave of period T (the piston's) and height H in depth h: its wavenumber and celerity
    (:func:`stokes_celerity_k`, solved for omega = k c)."""
    from scipy.optimize import brentq

    omega = 2 * math.pi / T
    k_lin = float(theory.wavenumber(T, h, g))
    k = brentq(lambda q: q * stokes_celerity_k(q, h, H, mean_flow, g) - omega, 0.5 * k_lin, 1.5 * k_lin,
               xtol=1e-14 * k_lin)
    return {"k": float(k), "c": float(omega / k), "eps": 0.5 * k * H, "c_linear": omega / k_lin}


def nonlinear_phase(res: dict, period: float, depth: float) -> Optional[dict]:
    """The measured phase speed of a result (its ``phase_speed`` and ``gauges``) against the closed flume's
    Stokes wave with the gauges' own mean height; None without a phase speed."""
    ps = res.get("phase_speed")
    amps = [g["amplitude"] for g in res.get("gauges", []) if "ratio" in g]
    if not ps or not amps:
        return None
    H = 2.0 * float(np.mean(amps))
    mass = stokes_phase_speed(period, depth, H, "mass")
    euler = stokes_phase_speed(period, depth, H, "eulerian")
    return {"c_nonlinear": mass["c"], "error_nonlinear_pct": 100.0 * (ps["c"] / mass["c"] - 1.0),
            "nonlinear_height": H, "nonlinear_eps": mass["eps"], "c_nonlinear_eulerian": euler["c"],
            "nonlinear_reference": NONLINEAR_REFERENCE}


def analyse(t, values, probes: Sequence[Probe], case: DecayCase, lay: Layout,
            linear_amplitude: Optional[dict] = None) -> dict:
    """Everything the benchmark reports from a probe record (``values``: samples x probes).

    ``linear_amplitude``: the linear tier's steady amplitude per gauge name over the same
    window; None divides by the Biesel amplitude instead."""
    t = np.asarray(t, float)
    v = np.asarray(values, float)
    L, T, h = case.wavelength, case.period, case.depth
    H = case.height
    col = {p.name: j for j, p in enumerate(probes)}
    gauges = []
    for n, (x, (t0, t1)) in enumerate(zip(lay.gauges_x, lay.windows)):
        name = f"g{n + 1}"
        eta = v[:, col[name]]
        g = {"name": name, "x": x, "x_over_L": x / L, "t_start": t0, "t_end": t1}
        try:
            s = steady_amplitude(t, eta, t0, min(t1, float(t[-1])))
            a1, ph, mean1 = first_harmonic(t, eta, T, t0, min(t1, float(t[-1])))
        except ValueError as e:  # NotEnoughWaves included: a run too short for the window
            g["note"] = str(e)
            gauges.append(g)
            continue
        ref = (linear_amplitude or {}).get(name) or 0.5 * H
        g.update(amplitude=s.amplitude, first_harmonic=a1, phase=ph, mean_level=s.mean_level,
                 mean_level_over_H=s.mean_level / H, crest=s.crest, trough=s.trough, n_waves=s.n_waves,
                 reference_amplitude=ref, ratio=s.amplitude / ref, ratio_biesel=s.amplitude / (0.5 * H))
        gauges.append(g)
    ok = [g for g in gauges if "ratio" in g]
    out = {"gauges": gauges}
    if len(ok) >= 2:
        fit = decay_fit([g["x"] for g in ok], [g["ratio"] for g in ok], L)
        out["fit"] = fit
        out["decay_per_wavelength_pct"] = fit["decay_per_wavelength_pct"]
        out["near_piston_loss_pct"] = 100.0 * (1.0 - fit["R0"])
        out["phase_speed"] = phase_speed([g["x"] for g in ok], [g["phase"] for g in ok], T, h)
        out["phase_speed"].update(nonlinear_phase(out, T, h) or {})
    if ok:
        out["max_abs_mean_level_over_H"] = max(abs(g["mean_level_over_H"]) for g in ok)
    out["pressure"] = pressure_profile(t, v, probes, case, lay, col)
    return out


def pressure_profile(t, v, probes, case: DecayCase, lay: Layout, col: dict) -> dict:
    """Dynamic pressure at the profile's heights against rho g a1 cosh(kz)/cosh(kh), a1 from the tank."""
    T, h = case.period, case.depth
    k = float(theory.wavenumber(T, h))
    xg = next((p.name for p in probes if p.kind == ELEVATION and abs(p.x - lay.pressure_x) < 1e-9), None)
    if xg is None:
        return {}
    cg = float(theory.group_velocity(T, h))
    from ..plan import FRONT_MARGIN_PERIODS

    t0 = case.ramp_periods * T + lay.pressure_x / cg + FRONT_MARGIN_PERIODS * T
    t1 = min(t0 + 6 * T, float(t[-1]))
    out = {"x": lay.pressure_x, "x_over_L": lay.pressure_x / case.wavelength, "t_start": t0, "t_end": t1}
    try:
        eta = v[:, col[xg]]
        a1, ph_eta, _ = first_harmonic(t, eta, T, t0, t1)
        s_eta = steady_amplitude(t, eta, t0, t1)
        out.update(eta_first_harmonic=a1, eta_amplitude=s_eta.amplitude,
                   eta_second_over_first=harmonic_ratio(t, eta, T, t0, t1),
                   eta_crest_over_trough=s_eta.crest / s_eta.trough if s_eta.trough > 0 else None)
    except ValueError as e:
        out["note"] = str(e)
        return out
    rho, g = theory.RHO_WATER, theory.G
    levels = []
    for p in probes:
        if p.kind != PRESSURE:
            continue
        y = v[:, col[p.name]]
        row = {"name": p.name, "z": p.z, "z_over_h": p.z / h}
        try:
            p1, ph_p, pm = first_harmonic(t, y, T, t0, t1)
            sp = steady_amplitude(t, y, t0, t1)
        except ValueError as e:
            row["note"] = str(e)
            levels.append(row)
            continue
        kz = float(theory.dynamic_pressure_factor_kz(k, h, p.z))
        ref = rho * g * a1 * kz
        row.update(first_harmonic_pa=p1, reference_pa=ref, ratio=p1 / ref if ref > 0 else None,
                   zero_crossing_pa=sp.amplitude, zero_crossing_ratio=sp.amplitude / (rho * g * s_eta.amplitude * kz),
                   mean_pa=pm, hydrostatic_pa=rho * g * (h - p.z), mean_error_pct=100 * (pm / (rho * g * (h - p.z)) - 1)
                   if h > p.z else None,
                   phase_lag_deg=float(math.degrees((ph_eta - ph_p + math.pi) % (2 * math.pi) - math.pi)),
                   second_over_first=harmonic_ratio(t, y, T, t0, t1),
                   crest_over_trough=sp.crest / sp.trough if sp.trough > 0 else None)
        levels.append(row)
    out["levels"] = levels
    return out


# --- running -------------------------------------------------------------------------------
def sph_config(case: DecayCase, dp: float, lay: Layout, numerics: dict):
    """The benchmark's tank; an unknown or bad numerics key fails here, naming it, before any particle."""
    from .. import numerics as schema
    from ..sph.config import SPHConfig

    unknown = sorted(set(numerics) - (set(schema.KEYS) - {"dp", "damping_length"}))
    if unknown:
        raise ValueError(f"--numerics: unknown key {unknown[0]!r}; one of "
                         f"{', '.join(k for k in schema.KEYS if k not in ('dp', 'damping_length'))}")
    numerics = dict(numerics)
    # the benchmark compares numerics against the solver's plain field defaults; a preset named sets its keys
    preset = numerics.pop("preset", None)
    if preset is not None:
        problem = schema.preset_problem(preset)
        if problem is not None:
            raise ValueError(f"--numerics: preset {problem}")
        numerics = {**schema.PRESETS[preset], **numerics}
    return SPHConfig(length=lay.length, depth=case.depth, dp=dp, damping_length=lay.damping_length,
                     probes=probes_for(lay, case.depth, dp), output_dt=case.period / 50.0, **numerics)


def linear_amplitudes(case: DecayCase, lay: Layout, probes, duration: float, output_dt: float) -> dict:
    """The linear tier's steady amplitude per gauge over the SPH gauge's window."""
    from ..models.linear import LinearTank

    el = [p for p in probes if p.kind == ELEVATION]
    lin = LinearTank(el, case.depth, output_dt=output_dt, motion=motion_for(case))
    lin.advance(duration)
    t, v = lin.samples()
    out = {}
    for n, (t0, t1) in enumerate(lay.windows):
        name = f"g{n + 1}"
        j = next(i for i, p in enumerate(el) if p.name == name)
        try:
            out[name] = steady_amplitude(t, v[:, j], t0, t1).amplitude
        except NotEnoughWaves:
            out[name] = None
    return out


def motion_for(case: DecayCase):
    from ..motion import RegularMotion

    return RegularMotion(case.period, case.piston_amplitude, ramp_time=case.ramp_periods * case.period)


def numerics_tag(numerics: dict) -> str:
    if not numerics:
        return "defaults"
    return "-".join(f"{k}{v:g}" if isinstance(v, float) else f"{k}-{v}" for k, v in sorted(numerics.items()))


def params(case: DecayCase, dp: float, wavelengths: int, steady_cycles: float, numerics: dict) -> dict:
    return {"case": asdict(case), "dp": dp, "wavelengths": wavelengths, "steady_cycles": steady_cycles,
            "numerics": dict(sorted(numerics.items()))}


def run_case(case: DecayCase, dp: float, wavelengths: int = 8, steady_cycles: float = 6.0,
             numerics: Optional[dict] = None, log=print, cache_dir=None) -> dict:
    """Run one case (settle included) and analyse it."""
    from ..sph.tank import SPHTank

    numerics = dict(numerics or {})
    lay = layout(case, wavelengths, steady_cycles)
    cfg = sph_config(case, dp, lay, numerics)
    tank = SPHTank(cfg, motion=motion_for(case), cache_dir=cache_dir)
    c0, w0 = time.process_time(), time.perf_counter()
    tank.settle()
    settle_cpu, settle_wall = time.process_time() - c0, time.perf_counter() - w0
    log(f"settled: {tank.n_particles} particles, {tank.settle_steps} steps, {settle_cpu:.0f} CPU-s")
    c0, w0 = time.process_time(), time.perf_counter()
    tank.advance(0.0)
    bed = [boundary_pressure(tank, lay.pressure_x)]
    t_log = 2.0
    while tank.time < lay.duration - 1e-9:
        tank.advance(min(tank.next_sample_time(), lay.duration))
        bed.append(boundary_pressure(tank, lay.pressure_x))
        if tank.time >= t_log - 1e-9:
            t_log += 2.0
            log(f"  t = {tank.time:6.2f} / {lay.duration:.2f} s, {tank.steps} steps, "
                f"{time.process_time() - c0:.0f} CPU-s, max |rho/rho0 - 1| {tank.max_density_variation:.4f}")
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    t, v = tank.samples()
    bed = np.asarray(bed[:t.size])
    # the boundary particles' read-out as one more pressure probe on the bed
    probes = tuple(cfg.probes) + (Probe("pbnd", PRESSURE, lay.pressure_x, 0.0),)
    v = np.column_stack([v, bed])
    lin = linear_amplitudes(case, lay, cfg.probes, lay.duration, cfg.output_dt)
    res = analyse(t, v, probes, case, lay, lin)
    L = case.wavelength
    res.update({
        "case": case.name, "period": case.period, "depth": case.depth, "piston_amplitude": case.piston_amplitude,
        "wavelength": L, "height": case.height, "dp": dp, "H_over_dp": case.height / dp,
        "depth_over_dp": case.depth / dp, "wavelengths": wavelengths, "numerics": numerics,
        "numerics_tag": numerics_tag(numerics), "h": cfg.h, "coefh": cfg.coefh,
        "particles": tank.n_particles, "fluid_particles": tank.n_fluid, "steps": tank.steps,
        "settle_steps": tank.settle_steps, "particle_steps": tank.n_particles * tank.steps,
        "settle_particle_steps": tank.n_particles * tank.settle_steps,
        "cpu_seconds": cpu, "wall_seconds": wall, "settle_cpu_seconds": settle_cpu,
        "settle_wall_seconds": settle_wall, "threads": _threads(),
        "cpu_seconds_per_wavelength": cpu / (lay.gauges_x[-1] / L) if cpu else None,
        "max_density_variation": tank.max_density_variation, "leaked": tank.leaked,
        "warnings": list(tank.warnings), "duration": lay.duration, "domain_length": lay.length,
        **viscous_prediction(case, cfg),
    })
    res["record"] = {"t": [round(float(x), 5) for x in t],
                     "names": [p.name for p in probes],
                     "values": [[round(float(y), 6) for y in row] for row in v.T]}
    return res


def viscous_prediction(case: DecayCase, cfg) -> dict:
    """The decay per wavelength the viscosities alone predict: Monaghan's alpha as nu = alpha h c0 / 8 (2-D)
    plus the laminar nu, amplitude e^(-2 nu k^2 t) over the L / cg a wavelength takes."""
    nu_art = cfg.alpha * cfg.h * cfg.c0 / 8.0
    nu = nu_art + cfg.laminar_nu
    rate = float(theory.viscous_decay_rate(case.period, case.depth, nu))
    travel = case.wavelength / float(theory.group_velocity(case.period, case.depth))
    return {"nu_artificial": nu_art, "nu_laminar": cfg.laminar_nu,
            "viscous_decay_per_wavelength_pct": 100.0 * (1.0 - math.exp(-rate * travel))}


def _threads() -> int:
    import numba

    return int(numba.get_num_threads())


def result_path(out: Path, case: DecayCase, dp: float, numerics: dict, wavelengths: int) -> Path:
    return out / f"{case.name}_dp{dp * 1e3:g}mm_{wavelengths}L_{numerics_tag(numerics)}.json"


def run_cached(case: DecayCase, dp: float, out, wavelengths: int = 8, steady_cycles: float = 6.0,
               numerics: Optional[dict] = None, log=print, keep_record: bool = False) -> dict:
    out = Path(out)
    numerics = dict(numerics or {})
    p = params(case, dp, wavelengths, steady_cycles, numerics)
    version = code_version("sph", (__name__,))
    key = cache_key(p, version)
    path = result_path(out, case, dp, numerics, wavelengths)
    cached = _read_cached(path, key, log)
    if cached is not None:
        return cached
    from .table5 import git_state

    git = git_state()  # the code that runs is the code at its start
    res = run_case(case, dp, wavelengths, steady_cycles, numerics, log=log)
    rec = res.pop("record")
    res.update(code_version=version, git=git)
    _store(path, key, p, res, rec, keep_record)
    return res


# --- the default scene's pressure sensor --------------------------------------------------------
def run_scene_sensor(scene_name: Optional[str] = None, numerics: Optional[dict] = None, log=print,
                     cache_dir=None, duration: Optional[float] = None) -> dict:
    """The scene as ``wavegym run`` plans it (domain, dp, numerics, duration), plus a pressure profile and
    near-bed read-outs at its pressure sensor's x; analysed like a decay case with the scene's elevation
    probe as the one gauge.  The extra probes change nothing in the run (they are read, not felt)."""
    import dataclasses

    from ..plan import FRONT_MARGIN_PERIODS, plan as make_plan
    from ..scene import load_scene
    from ..sph.tank import SPHTank

    scene = load_scene(scene_name)
    p = make_plan(scene, model="sph")
    if duration is not None:
        p = dataclasses.replace(p, duration=duration)
    w = scene.waves
    case = DecayCase(scene.name, w.period, scene.depth, w.amplitude, w.ramp_time / w.period)
    sensor = next(q for q in scene.probes if q.kind == PRESSURE)
    gauge = min((q for q in scene.probes if q.kind == ELEVATION), key=lambda q: abs(q.x - sensor.x))
    cg = float(theory.group_velocity(w.period, scene.depth))
    t0 = w.ramp_time + gauge.x / cg + FRONT_MARGIN_PERIODS * w.period
    lay = Layout((gauge.x,), sensor.x, p.domain_length, p.damping_length, p.duration, ((t0, p.duration),))
    cfg0 = p.sph_config
    extra = probes_for(lay, scene.depth, cfg0.dp)
    cfg = dataclasses.replace(cfg0, probes=extra, **(numerics or {}))
    tank = SPHTank(cfg, motion=scene.motion(), cache_dir=cache_dir)
    c0 = time.process_time()
    tank.settle()
    settle_cpu = time.process_time() - c0
    c0 = time.process_time()
    tank.advance(0.0)
    bed = [boundary_pressure(tank, sensor.x)]
    while tank.time < p.duration - 1e-9:
        tank.advance(min(tank.next_sample_time(), p.duration))
        bed.append(boundary_pressure(tank, sensor.x))
    cpu = time.process_time() - c0
    t, v = tank.samples()
    probes = tuple(cfg.probes) + (Probe("pbnd", PRESSURE, sensor.x, 0.0),)
    v = np.column_stack([v, np.asarray(bed[:t.size])])
    lin = linear_amplitudes(case, lay, cfg.probes, p.duration, cfg.output_dt)
    res = analyse(t, v, probes, case, lay, lin)
    res.update({"case": f"scene:{scene.name}", "period": w.period, "depth": scene.depth,
                "piston_amplitude": w.amplitude, "wavelength": case.wavelength, "height": case.height,
                "dp": cfg.dp, "H_over_dp": case.height / cfg.dp, "depth_over_dp": scene.depth / cfg.dp,
                "numerics": dict(numerics or {}), "numerics_tag": numerics_tag(numerics or {}),
                "h": cfg.h, "coefh": cfg.coefh, "alpha": cfg.alpha, "particles": tank.n_particles,
                "steps": tank.steps, "settle_steps": tank.settle_steps, "cpu_seconds": cpu,
                "settle_cpu_seconds": settle_cpu, "max_density_variation": tank.max_density_variation,
                "leaked": tank.leaked, "duration": p.duration, "domain_length": p.domain_length,
                "wavelengths": 0, "cpu_seconds_per_wavelength": None})
    res["record"] = {"t": [round(float(x), 5) for x in t], "names": [q.name for q in probes],
                     "values": [[round(float(y), 6) for y in row] for row in v.T]}
    return res


def run_scene_cached(scene_name: Optional[str], out, numerics: Optional[dict] = None, log=print) -> dict:
    """:func:`run_scene_sensor`, its result kept as ``<out>/scene_<name>_<numerics>.json`` (and the record as
    npz) under a key of the scene, the numerics and the code."""
    from ..scene import load_scene

    out = Path(out)
    numerics = dict(numerics or {})
    scene = load_scene(scene_name)
    p = {"scene": scene.to_dict(), "numerics": dict(sorted(numerics.items()))}
    version = code_version("sph", (__name__,))
    key = cache_key(p, version)
    path = out / f"scene_{scene.name}_{numerics_tag(numerics)}.json"
    cached = _read_cached(path, key, log)
    if cached is not None:
        return cached
    from .table5 import git_state

    git = git_state()
    res = run_scene_sensor(scene_name, numerics, log=log)
    rec = res.pop("record")
    res.update(code_version=version, git=git)
    _store(path, key, p, res, rec, keep_record=True)
    return res


def _read_cached(path: Path, key: str, log) -> Optional[dict]:
    return read_record(path, key, FORMAT, log)


def _store(path: Path, key: str, p: dict, res: dict, rec: dict, keep_record: bool) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"format": FORMAT, "key": key, "params": p, "result": res}
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True, default=float) + "\n")
    os.replace(tmp, path)
    if keep_record:
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
        np.savez_compressed(tmp, t=np.asarray(rec["t"]), values=np.asarray(rec["values"]),
                            names=np.asarray(rec["names"]))
        os.replace(tmp, path.with_suffix(".npz"))


# --- report --------------------------------------------------------------------------------
def _f(v, nd=1, scale=1.0):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{scale * v:.{nd}f}"


def load_results(out) -> list[dict]:
    rs = []
    for p in sorted(Path(out).glob("*.json")):
        try:
            d = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(d, dict) and isinstance(d.get("result"), dict):
            rs.append(dict(d["result"], file=p.name))
    return rs


def bottom_ratio(r: dict, name: str = "p00") -> Optional[float]:
    for lv in (r.get("pressure") or {}).get("levels", []):
        if lv.get("name") == name:
            return lv.get("ratio")
    return None


def markdown(results: Sequence[dict]) -> str:
    head = ("| case | dp (mm) | H/dp | numerics | gauges | decay %/L | viscosity's %/L | near-piston loss % | "
            "phase speed error % | phase speed error % against the nonlinear wave | "
            "max abs mean level / H | bed p / (rho g a1 / cosh kh): sensor, boundary particles, 1 dp up | "
            "p ratio at h/4, h/2, 3h/4 | particles | "
            "CPU s | CPU s per L | max abs rho/rho0-1 |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in sorted(results, key=lambda r: (r["case"], -r["dp"], r["numerics_tag"])):
        levels = {lv.get("name"): lv.get("ratio") for lv in (r.get("pressure") or {}).get("levels", [])}
        lines.append("| " + " | ".join([
            r["case"], _f(r["dp"], 0, 1e3), _f(r["H_over_dp"], 1), r["numerics_tag"],
            f"{len([g for g in r['gauges'] if 'ratio' in g])} to {r['gauges'][-1]['x_over_L']:.0f} L",
            _f(r.get("decay_per_wavelength_pct"), 2), _f(r.get("viscous_decay_per_wavelength_pct"), 2),
            _f(r.get("near_piston_loss_pct"), 1),
            _f((r.get("phase_speed") or {}).get("error_pct"), 2),
            _f((r.get("phase_speed") or {}).get("error_nonlinear_pct"), 2), _f(r.get("max_abs_mean_level_over_H"), 3),
            ", ".join(_f(levels.get(k), 3) for k in ("p00", "pbnd", "pbed1p0dp")),
            ", ".join(_f(levels.get(k), 3) for k in ("p25", "p50", "p75")),
            f"{r['particles']:,}", _f(r["cpu_seconds"], 0), _f(r.get("cpu_seconds_per_wavelength"), 0),
            _f(r.get("max_density_variation"), 4)]) + " |")
    return "\n".join(lines) + "\n"


REPORT_NOTES = ("\nPhase speed error: c = omega / k from the line through the gauges' first-harmonic phases, "
                "against linear dispersion, and against the nonlinear wave: the piston's period and the gauges' "
                "mean zero-crossing height H in a closed flume (zero mean mass flux, Stokes' second definition "
                "of celerity), Stokes fifth order (Fenton 1985).\n")


def write_report(out) -> Path:
    out = Path(out)
    rs = load_results(out)
    p = out / "decay.md"
    p.write_text("# Decay benchmark\n\n" + markdown(rs) + REPORT_NOTES)
    return p


def parse_numerics(text: str) -> dict:
    if not text:
        return {}
    from ..numerics import parse_numerics as pn

    return dict(pn(text))
