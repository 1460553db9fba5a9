"""The planner: model no more than the scene needs.

:func:`plan` turns a :class:`~wavegym.scene.Scene` into the cheapest model that
still answers the scene's question and says what it chose and why
(:meth:`Plan.describe`) before anything runs; :func:`build_model` then builds
that model.  The rules, each a module constant below:

* domain: cut the tank half a wavelength behind the last probe or obstacle and
  close it with a damping zone of at least one local wavelength, unless the
  scene asks for the far wall's reflections;
* resolution: the coarsest dp with at least :data:`DEPTH_PER_DP` particles per
  depth (and :data:`OBSTACLE_GAP_PER_DP` over an obstacle) at which the wave keeps
  all but :data:`DECAY_BUDGET` of its height to the farthest probe by the decay
  model of the run's numerics (:func:`travel_loss`, :data:`DECAY_MODELS`): inside
  the range of that model's measured runs it alone sizes dp, outside it for half
  the loss, and numerics without measured runs keep :data:`WAVE_HEIGHT_PER_DP`
  particles per wave height; an explicit dp wins but is warned about when coarser,
  with the height expected to arrive;
* duration: ramp + the front's arrival at the farthest probe at the group
  velocity + the steady cycles asked for (the still-water settle is separate);
* tier: with ``model="auto"`` the linear tier where the wave is linear enough
  (small steepness and Ursell number, no obstacle, no breaking); else the coupled
  tier where the far field is linear or second order (not breaking, Ursell number
  small), a window fits and costs at most :data:`COUPLED_AUTO_SAVING` of the full SPH
  tank at the same dp; SPH otherwise;
* window (coupled tier): a generation zone of :data:`RELAXATION_WAVELENGTHS` at least
  :data:`WINDOW_LEAD_WAVELENGTHS` before the obstacle (or the farthest probe), the
  damping zone half a wavelength behind the last; SPH starts when the linear wave
  reaches the zone (:data:`SPH_START_FRACTION` of its amplitude); second-order inflow
  when a2/a >= :data:`SECOND_ORDER_RATIO`;
* cost: particles x steps / the benchmark's measured throughput.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from . import numerics as schema
from . import theory
from .errors import SceneError
from .models.window import CoupledWindow, placement_problem, window_probes
from .probes import ELEVATION, PRESSURE, Probe
from .scene import DEFAULT_STILL_DURATION, NoWaves, RecordWaves, RegularWaves, Scene, record_duration
from .sph.backends import BACKENDS, resolve_backend  # noqa: F401 (BACKENDS: the env checks its argument)
from .sph.config import CPU_LIST_BELOW, SPHConfig
from .throughput import BENCH_COEFH
from .throughput import path as throughput_path
from .throughput import read_entry as read_throughput_entry

#: the model tiers, cheapest first; "auto" asks the planner to choose among them
TIERS = ("linear", "coupled", "sph")
MODELS = TIERS + ("auto",)
#: the tier ``wavegym run``/``plan`` and ``WaveTank-v0`` use when no model is named.  plan() itself
#: defaults to "sph": called from code it answers what the SPH run of a scene needs (the
#: validation and the benchmarks ask for that tier), while users get the cheapest tier that fits
DEFAULT_MODEL = "auto"

# --- resolution ---------------------------------------------------------------------
#: particles per wave height H.  The reference paper saw its 3 mm particles
#: (H/dp ~ 7 for the 10 mm-amplitude wave at h = 0.4 m) shift and damp the wave
#: and 2 mm (H/dp ~ 10) fix it; the validation's convergence study sets the final value.
WAVE_HEIGHT_PER_DP = 10.0
#: particles over the still-water depth: the vertical velocity profile of the
#: longest waves needs this many; also the convergence study's to refine.
DEPTH_PER_DP = 20.0
#: particles over the water above an obstacle, where the wave steepens and breaks
OBSTACLE_GAP_PER_DP = 10.0
#: a pressure probe this deep under the still surface in the wave's own decay length, k (h - z), reads
#: a wave pressure cosh k(h - z) times smaller than the surface's, and as sensitive to the wave's k: there
#: dp is at most L / DEEP_SENSOR_WAVELENGTH_PER_DP.  The held-out deep scene's bed sensor (kh 2.89) read
#: 0.874 of its wave at L/dp 48 (the SPH wave 2 % slow) and 0.967 at L/dp 76 (0.7 % slow), its gauges
#: right at both (docs/notes/bed-sensor-standoff.md)
DEEP_SENSOR_KD = 2.0
DEEP_SENSOR_WAVELENGTH_PER_DP = 75.0

# --- resolution for the distance travelled ----------------------------------------------
#: SPH loses wave height as the wave travels, faster at coarser dp.  Model: the
#: height at x is the linear tier's times (1 - g) (1 - d)^(x/L) times the artificial
#: viscosity's exp(-2 nu k^2 x / cg) (nu = alpha h c0 / 8, :func:`theory.viscous_decay_rate`).
#: d is the numerical decay per wavelength, g the loss already there near the piston (the
#: intercept of the decay fit), each a power of s, dp over the wavelength or the depth (per model)
#: against dp 40 mm on the reference case: d = d_ref s^p, g = g_ref s^q, per numerics, fitted on the
#: Kobe T = 1.15 s, A = 50.5 mm, h = 0.4 m case (L = 1.82 m) over dp 27-40 mm: other waves and finer
#: dp are an extrapolation.
DECAY_REF_DP_OVER_L = 0.04 / 1.8247
#: the same reference against the depth, for models whose loss follows depth/dp rather than dp/L
DECAY_REF_DP_OVER_DEPTH = 0.04 / 0.4


@dataclass(frozen=True)
class MeasuredDecay:
    """SPH's steady height over the linear tier's at gauges along one run: the points a decay model
    was fitted on (or checked against), with what it was: where, period T (s), depth h (m), wave
    height H (m), dp (m), and ((x in m from the piston, SPH/linear), ...)."""

    where: str
    T: float
    h: float
    H: float
    dp: float
    points: tuple


@dataclass(frozen=True)
class DecayModel:
    """One numerics' height loss with distance: (1 - g) (1 - d)^(x/L), d = max(d_ref s^p, d_floor) and
    g = max(g_ref s^q, g_floor), s = dp over the wavelength or the depth (``scale``) against the reference.
    ``measured``: the runs it was fitted on; where it has them, the planner trusts it inside their range
    (:meth:`outside`) and quotes its residuals as the prediction's uncertainty."""

    d_ref: float
    p: float
    g_ref: float
    q: float
    finest_dp: float
    basis: str
    scale: str = "wavelength"
    d_floor: float = 0.0
    g_floor: float = 0.0
    #: the uncertainty quoted outside the measured runs' range: the largest miss on scenes not fitted on
    outside_uncertainty: float = 0.0
    measured: tuple = ()

    def losses(self, dp: float, L: float, h: float) -> tuple[float, float]:
        """(d, g): the loss per wavelength and the loss near the piston at dp, wavelength L, depth h."""
        s = (dp / h) / DECAY_REF_DP_OVER_DEPTH if self.scale == "depth" else (dp / L) / DECAY_REF_DP_OVER_L
        return (min(max(self.d_ref * s ** self.p, self.d_floor), 0.999),
                min(max(self.g_ref * s ** self.q, self.g_floor), 0.999))

    def ratio(self, dp: float, x: float, T: float, h: float, g: float = theory.G) -> float:
        """The numerical part of SPH's height over the linear tier's at x (no artificial viscosity)."""
        L = float(theory.wavelength(T, h, g))
        d, g_loss = self.losses(dp, L, h)
        return (1.0 - g_loss) * (1.0 - d) ** (x / L)

    def residuals(self) -> list:
        """(where, x, measured, modelled - measured) at every measured gauge."""
        return [(m.where, x, r, self.ratio(m.dp, x, m.T, m.h) - r) for m in self.measured for x, r in m.points]

    @property
    def rms_residual(self) -> Optional[float]:
        res = [e for *_, e in self.residuals()]
        return math.sqrt(sum(e * e for e in res) / len(res)) if res else None

    def ranges(self) -> dict:
        """What the measured runs span: name -> (lowest, highest)."""
        figures = {"depth/dp": [], "H/dp": [], "kh": [], "H/L": [], "x/L": []}
        for m in self.measured:
            L = float(theory.wavelength(m.T, m.h))
            figures["depth/dp"].append(m.h / m.dp)
            figures["H/dp"].append(m.H / m.dp)
            figures["kh"].append(2 * math.pi * m.h / L)
            figures["H/L"].append(m.H / L)
            figures["x/L"] += [x / L for x, _ in m.points]
        return {k: (min(v), max(v)) for k, v in figures.items()} if self.measured else {}

    def outside(self, dp: float, x: float, wave_T: float, wave_H: float, h: float) -> list:
        """The scene's figures outside what the measured runs span (``kh 2.9 > 1.38 measured``); empty
        when the model covers the scene (or has no measured runs to say)."""
        if not self.measured:
            return []
        L = float(theory.wavelength(wave_T, h))
        here = {"depth/dp": h / dp, "H/dp": wave_H / dp, "kh": 2 * math.pi * h / L, "H/L": wave_H / L, "x/L": x / L}
        out = []
        for name, (lo, hi) in self.ranges().items():
            v = here[name]
            low, high = DECAY_RANGE_SIDES[name]
            # the fitted range, a little widened: the measured points are not its edge's only evidence
            if low and v < lo * (1 - DECAY_RANGE_SLACK):
                out.append(f"{name} {v:.3g} < {lo:.3g} measured")
            elif high and v > hi * (1 + DECAY_RANGE_SLACK):
                out.append(f"{name} {v:.3g} > {hi:.3g} measured")
        return out


#: a scene figure up to this fraction beyond the measured runs' range still counts as covered
DECAY_RANGE_SLACK = 0.1
#: which side of the measured range a decay model may not be trusted beyond, per figure: (below, above).
#: Fewer particles per depth or height than measured, a steeper wave, a longer travel are not covered;
#: finer particles (the loss has its floors there), a gentler, more linear wave, a shorter travel are
DECAY_RANGE_SIDES = {"depth/dp": (True, False), "H/dp": (True, False), "kh": (True, True), "H/L": (False, True),
                     "x/L": (False, True)}

#: the measured decay models, one table per numerics: data, not code (a refit changes the dp a plan picks,
#: which records key separately, and nothing of a run at a given dp)
DECAY_MODELS_FILE = "data/decay_models.toml"
_DECAY_FIELDS = {"coefh": float, "diffusion": str, "velocity_filter": bool, "d_ref": float, "p": float,
                 "g_ref": float, "q": float, "finest_dp": float, "basis": str}
_DECAY_OPTIONAL = {"scale": str, "d_floor": float, "g_floor": float, "outside_uncertainty": float}
_MEASURED_FIELDS = {"where": str, "T": float, "h": float, "H": float, "dp": float, "points": list}


def _typed(table: dict, fields: dict, optional: dict, where: str) -> dict:
    """``table``'s fields converted to their types; a missing, unknown or mistyped field raises naming it."""
    out = {}
    for name in table:
        if name not in fields and name not in optional and name != "measured":
            raise ValueError(f"{where}: unknown field {name!r}")
    for name, kind in {**fields, **optional}.items():
        if name not in table:
            if name in fields:
                raise ValueError(f"{where}: missing field {name!r}")
            continue
        v = table[name]
        ok = isinstance(v, kind) if kind in (str, bool, list) else isinstance(v, (int, float)) and not isinstance(v, bool)
        if not ok:
            raise ValueError(f"{where}: field {name!r} = {v!r} is not a {kind.__name__}")
        out[name] = float(v) if kind is float else v
    return out


def read_decay_models(text: str, source: str = DECAY_MODELS_FILE) -> dict:
    """(coefh, diffusion, velocity filter on) -> DecayModel from the TOML text of the decay models."""
    import tomllib

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{source}: {e}") from None
    models = {}
    for n, table in enumerate(data.get("model", []), 1):
        where = f"{source}: model {n}"
        f = _typed(table, _DECAY_FIELDS, _DECAY_OPTIONAL, where)
        measured = []
        for m, run in enumerate(table.get("measured", []), 1):
            r = _typed(run, _MEASURED_FIELDS, {}, f"{where}, measured run {m}")
            try:
                points = tuple((float(x), float(q)) for x, q in r.pop("points"))
            except (TypeError, ValueError):
                raise ValueError(f"{where}, measured run {m}: points must be [x, ratio] pairs") from None
            measured.append(MeasuredDecay(points=points, **r))
        key = (round(f.pop("coefh"), 3), f.pop("diffusion"), f.pop("velocity_filter"))
        if key in models:
            raise ValueError(f"{where}: a second model of coefh {key[0]:g}, {key[1]}, filter {key[2]}")
        models[key] = DecayModel(measured=tuple(measured), **f)
    return models


def _shipped_decay_models() -> dict:
    from importlib import resources

    return read_decay_models(resources.files("wavegym").joinpath(DECAY_MODELS_FILE).read_text(encoding="utf-8"),
                             f"wavegym/{DECAY_MODELS_FILE}")


#: (coefh, diffusion, velocity filter on) -> the decay model of those numerics (wavegym/data/decay_models.toml)
DECAY_MODELS = _shipped_decay_models()

#: the loss of wave height by the farthest probe the resolution is chosen for
DECAY_BUDGET = 0.05

# --- domain -------------------------------------------------------------------------
#: undamped water kept behind the last probe or obstacle, in wavelengths: the
#: damping zone's own reflection and the box's wake stay away from the probe
CUT_MARGIN_WAVELENGTHS = 0.5
#: damping zone length in local wavelengths (SPHConfig.damping_length)
DAMPING_WAVELENGTHS = 1.0

# --- duration -----------------------------------------------------------------------
#: a probe's steady window starts this many periods after the front arrives:
#: the dispersive front's tail has passed by then.  Measured with the linear tier
#: on the 18 Kobe cases (window of 8 periods against Biesel, docs/notes/steady-window.md):
#: a start 2 periods after the front reads +2.2-2.5 % at T = 1.15 s, 3 periods
#: +0.35-0.48 %, and 3-10 periods stay within +-0.9 % (T = 1.95 s: 0.2 % from 2)
FRONT_MARGIN_PERIODS = 3.0

# --- tier ---------------------------------------------------------------------------
#: H/L below which first-order theory's amplitude error from steepness (second
#: order ~ kH) stays at a few percent; to be refined by the validation
LINEAR_STEEPNESS_MAX = 0.02
#: Ursell number H L^2 / h^3 below which the wave is Stokes-like rather than
#: cnoidal (the shallow T = 1.95 s Kobe cases sit at 5-14); to be refined by the validation
LINEAR_URSELL_MAX = 10.0
#: Miche's breaking limit: H/L < MICHE * tanh(kh)
MICHE_BREAKING = 0.142

# --- coupled tier: the SPH window ------------------------------------------------------
#: the generation zone's length in local wavelengths (about one: Jacobsen et al. 2012, Altomare et al. 2018)
RELAXATION_WAVELENGTHS = 1.0
#: undisturbed SPH water between the generation zone and the obstacle (or the farthest probe), in wavelengths
WINDOW_LEAD_WAVELENGTHS = 1.0
#: the window starts no nearer the piston than this many depths (the linear tier has no evanescent modes)
WINDOW_MIN_DEPTHS = 2.0
#: a probe the generation zone would cover moves the window upstream until it is this far past the zone (L)
PROBE_CLEARANCE_WAVELENGTHS = 0.25
#: second-order inflow (Stokes bound terms and the piston's free harmonic) where a2/a reaches this
SECOND_ORDER_RATIO = 0.05
#: SPH starts when the linear elevation in the generation zone reaches this fraction of the amplitude H/2
SPH_START_FRACTION = 0.01
#: the generation zone's relaxation rate at full weight, per angular frequency of the wave: the zone's
#: strong part must hold the target within its period (4 omega left the Kobe windows' first harmonic
#: 3-4 % low at the zone's end; 32 omega: 1-2 %, docs/notes/coupled-inflow.md)
RELAXATION_RATE_PER_OMEGA = 32.0
#: the zone's targets are refreshed this many times per period (evaluated half an interval ahead)
RELAXATION_REFRESHES_PER_PERIOD = 200
#: the inflow's kinematics samples per period (the cubic time interpolation keeps T/2 within 1e-4 at T/80)
KINEMATICS_SAMPLES_PER_PERIOD = 80
#: its stations per wavelength (of T/2 with second order: 6e-4 by cubic interpolation at L/16)
STATIONS_PER_WAVELENGTH = 16
#: ``model="auto"`` takes the coupled tier where it costs at most this fraction of the full SPH tank
COUPLED_AUTO_SAVING = 0.5

# --- cost ---------------------------------------------------------------------------
#: particle-steps per second when nothing has measured this machine: the slowest 2-core machine the
#: README's figures were measured on ran the default scene's waves at 1.5e6 (the fastest: 4.3e6 in the
#: benchmark), so a first plan errs long.  `wavegym bench`, or the first SPH run of a few seconds on
#: the CPU, measures this machine and replaces it.
DEFAULT_CPU_THROUGHPUT = 1.5e6
#: the velocity filter's share of a step, on top of the step without it, where it runs over the CPU's
#: neighbour list (below sph.config.CPU_LIST_BELOW particles) and where it searches the cells (larger
#: tanks, the GPU); on the default scene, one thread, its passes timed against a force evaluation: 4.4 %
#: and 7.2 % + 1.6 % for the sort it forces (docs/notes/env-step-speed.md)
VELOCITY_FILTER_STEP_COST = {"listed": 0.04, "cells": 0.10}
#: a rough figure for one current GPU, for the "minutes on a GPU" hint
GPU_THROUGHPUT_ESTIMATE = 300e6
#: warn about the CPU run time above this (s)
SLOW_RUN_SECONDS = 3600.0
#: wall seconds per output sample and probe of the linear tier (cheap; rough)
LINEAR_SECONDS_PER_SAMPLE = 2e-5
#: and per filter tap besides: each sample is a dot product over the probe's taps
#: (2-9 ns per tap measured at 400-350,000 taps; a distant probe has long filters)
LINEAR_SECONDS_PER_TAP = 1e-8
#: wall seconds per tap and probe to design the filters (FFT on a grid four responses long)
LINEAR_DESIGN_SECONDS_PER_TAP = 5e-6
#: bytes per tap the filter design peaks at, one probe at a time (its FFT grid, four responses
#: long; tracemalloc: 390 B at 2.6e5 taps for one probe), and per tap and probe kept after it
LINEAR_DESIGN_BYTES_PER_TAP = 400
LINEAR_BYTES_PER_TAP = 16

# --- feasibility ----------------------------------------------------------------------
#: host bytes per SPH particle: the solver's arrays (``SPHTank.memory_bytes``: ~360 B at coefh
#: sqrt 2, ~140 B of it the CPU's neighbour list) plus the build's copies (x, z, kind: 17 B)
#: and the settled state's (SPH_COPY_BYTES_PER_PARTICLE)
SPH_COPY_BYTES_PER_PARTICLE = 17 + 49
SPH_BYTES_PER_PARTICLE = 440
#: bytes per neighbour-grid cell (cell start and cursor, int64)
SPH_BYTES_PER_CELL = 16
#: a run planned to take longer than this on its backend is refused unless forced (s)
MAX_RUN_SECONDS = 86400.0
#: the share of the machine's available memory a run may plan to use
MEMORY_FRACTION = 0.8


# --- throughput from the benchmark --------------------------------------------------
def read_throughput(backend: str, path: Optional[Path] = None) -> tuple[float, str, list[str]]:
    """(particle-steps/s, where it came from, warnings) for ``backend`` ("cpu" or "cuda")."""
    path = throughput_path() if path is None else Path(path)
    default = (GPU_THROUGHPUT_ESTIMATE, "GPU estimate (no benchmark)") if backend == "cuda" else \
        (DEFAULT_CPU_THROUGHPUT, "shipped default, the slowest 2-core machine measured (nothing has measured "
                                 "this one: `wavegym bench` does, as does the first SPH run)")
    try:
        entry = read_throughput_entry(backend, path)
    except ValueError as e:  # json.JSONDecodeError is a ValueError
        return default[0], default[1], [f"ignored the benchmark file {path}: {e}"]
    if entry is None:
        return default[0], default[1], []
    value, source = entry
    return value, f"measured on this machine by {source} ({path})", []


# --- the plan -----------------------------------------------------------------------
@dataclass(frozen=True)
class SteadyWindow:
    """Where a probe's record is steady: after the front and its tail, until the end."""

    probe: str
    t_start: float
    t_end: float


@dataclass(frozen=True)
class Plan:
    """What the planner chose for a scene and why.  Times in s, lengths in m."""

    scene: str
    tier: str
    backend: str
    #: particle spacing (None for the linear tier)
    dp: Optional[float]
    #: simulated length of tank and the damping zone at its end
    domain_length: float
    damping_length: float
    #: simulated time after t = 0 (the piston starts); settle_time runs before it
    duration: float
    settle_time: float
    particles: int
    #: expected solver steps, settle included (output samples for the linear tier)
    est_steps: int
    #: expected step size (s); the solver adapts its own
    dt: Optional[float]
    est_seconds: float
    #: particle-steps/s used for est_seconds, and where that number came from
    throughput: Optional[float]
    throughput_source: str
    #: the wave the model is sized for (None for still water)
    period: Optional[float]
    wave_height: Optional[float]
    wavelength: Optional[float]
    group_velocity: Optional[float]
    steepness: Optional[float]
    ursell: Optional[float]
    ramp_time: float
    steady_windows: tuple[SteadyWindow, ...] = ()
    #: first-order (Biesel) steady amplitude per probe: m for elevation, Pa for pressure
    linear_amplitudes: dict = field(default_factory=dict)
    reasons: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    sph_config: Optional[SPHConfig] = None
    #: the coupled tier's SPH window (its sph_config is the window's tank, in the window's x)
    window: Optional[CoupledWindow] = None
    #: the coupled tier's comparison: the full SPH tank at the same dp (particles, est_steps, est_seconds, ...)
    full_sph: Optional[dict] = None
    #: per probe name, the tier that reads it (the coupled tier: "sph" inside the window, "linear" outside)
    probe_models: dict = field(default_factory=dict)
    #: the host memory the run is expected to need (bytes)
    memory_bytes: int = 0
    #: why the run cannot fit (memory) or finish (time) here, with the ways out; None: feasible
    refusal: Optional[str] = None
    #: the SPH height expected at the farthest SPH gauge as a fraction of the linear tier's (the decay model,
    #: :func:`travel_loss`; for the coupled tier over the window's SPH travel) and its quoted uncertainty
    expected_ratio: Optional[float] = None
    expected_uncertainty: Optional[float] = None

    @property
    def particle_steps(self) -> float:
        return float(self.particles) * float(self.est_steps)

    def steady_window(self, probe: str) -> Optional[SteadyWindow]:
        for w in self.steady_windows:
            if w.probe == probe:
                return w
        return None

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["steady_windows"] = [dataclasses.asdict(w) for w in self.steady_windows]
        d["linear_amplitudes"] = dict(self.linear_amplitudes)
        d["reasons"] = list(self.reasons)
        d["warnings"] = list(self.warnings)
        d["particle_steps"] = self.particle_steps
        d["sph_config"] = None if self.sph_config is None else self.sph_config.to_dict()
        d["window"] = None if self.window is None else self.window.to_dict()
        d["full_sph"] = None if self.full_sph is None else dict(self.full_sph)
        d["probe_models"] = dict(self.probe_models)
        return d

    def describe(self) -> str:
        """What was chosen and why, for a person reading the terminal."""
        lines = [f"plan for scene {self.scene!r}: {self.tier} tier"
                 + (f" on the {self.backend} backend" if self.tier in ("sph", "coupled") else "")]
        lines += [f"  - {r}" for r in self.reasons]
        cost = f"  cost: {_human_seconds(self.est_seconds)}"
        if self.tier in ("sph", "coupled"):
            f = 1.0 if self.sph_config is None else step_cost_factor(self.sph_config, self.particles, self.backend)
            cost += (f" ({self.particles:,} particles x {self.est_steps:,} steps = "
                     f"{self.particle_steps:.3g} particle-steps{f' x {f:.2f}' if abs(f - 1) > 1e-9 else ''} "
                     f"at {self.throughput:.3g} particle-steps/s, "
                     f"{self.throughput_source})")
        lines.append(cost)
        if self.window is not None and self.full_sph is not None:
            f = self.full_sph
            w = self.window
            lines.append(f"  window: [{w.x_in:.4g}, {w.x_out:.4g}] m ({w.length:.3g} m), {self.particles:,} particles, "
                         f"SPH from t = {w.planned_start:.3g} s to {self.duration:.3g} s; SPH reads "
                         f"{', '.join(w.sph_probes) or 'no probe'}, the linear tier {', '.join(w.linear_probes) or 'none'}")
            lines.append(f"  full SPH tank at the same dp: {f['domain_length']:.3g} m, {f['particles']:,} particles x "
                         f"{f['est_steps']:,} steps = {f['particle_steps']:.3g} particle-steps, "
                         f"{_human_seconds(f['est_seconds'])}: the window costs {self.est_seconds / f['est_seconds']:.0%}"
                         " of it")
        if self.memory_bytes:
            lines.append(f"  memory: about {_human_bytes(self.memory_bytes)}")
        if self.warnings:
            lines.append("  warnings:")
            lines += [f"  ! {w}" for w in self.warnings]
        if self.refusal:
            lines.append(f"  refused: {self.refusal}")
        return "\n".join(lines)

    def check_feasible(self, force: bool = False) -> None:
        """Raise :class:`SceneError` with :attr:`refusal` unless the run fits (or ``force``)."""
        if self.refusal and not force:
            raise SceneError(self.refusal)


def _human_seconds(s: float) -> str:
    if s < 1:
        return "under a second"
    if s < 120:
        return f"about {s:.0f} s"
    if s < 7200:
        return f"about {s / 60:.0f} min"
    if s < 3 * 86400:
        return f"about {s / 3600:.1f} h"
    return f"about {s / 86400:.0f} days"


def _human_bytes(n: float) -> str:
    for unit, size in (("GiB", 2 ** 30), ("MiB", 2 ** 20), ("KiB", 2 ** 10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def available_memory() -> Optional[int]:
    """Bytes of memory this machine can give a new run (MemAvailable on Linux, else the physical
    memory); None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        import os

        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def _round_down(x: float, digits: int = 2) -> float:
    """x rounded down to ``digits`` significant digits (a tidy dp that still meets the rule)."""
    if x <= 0:
        return x
    scale = 10 ** (math.floor(math.log10(x)) - digits + 1)
    return math.floor(x / scale * (1 + 1e-12)) * scale


@dataclass(frozen=True)
class TravelLoss:
    """Expected SPH wave height at a distance, as a fraction of the linear tier's."""

    ratio: float           # total
    numerical: float       # (1 - g) (1 - d)^(x/L)
    viscous: float         # exp(-2 nu k^2 x / cg)
    per_wavelength: float  # d
    #: how the numerics' decay is known (None: not measured, the default numerics' assumed)
    basis: Optional[str]
    #: the finest dp that decay was measured at (below it the model extrapolates)
    finest_measured_dp: float
    #: the rms of the model's residuals over its measured runs (None: it has none listed)
    uncertainty: Optional[float] = None
    #: the scene's figures outside the measured runs' range (empty: covered, or nothing to say)
    outside: tuple = ()


def decay_model(coefh: float, diffusion: str, velocity_filter: float = 0.0) -> Optional[DecayModel]:
    """The measured decay model of these numerics (None: not measured)."""
    return DECAY_MODELS.get((round(float(coefh), 3), diffusion, float(velocity_filter) > 0.0))


def travel_loss(dp: float, x: float, T: float, h: float, coefh: float, diffusion: str, alpha: float,
                coefsound: float, velocity_filter: float = 0.0, g: float = theory.G,
                H: Optional[float] = None) -> TravelLoss:
    """The planner's model of SPH's height loss over x metres (see DECAY_MODELS); ``H``, the wave
    height, lets it say whether the measured runs cover the wave."""
    return _travel_model(x, T, h, coefh, diffusion, alpha, coefsound, velocity_filter, g, H)(dp)


def _travel_model(x, T, h, coefh, diffusion, alpha, coefsound, velocity_filter=0.0, g=theory.G, H=None):
    """dp -> TravelLoss for one wave, distance and numerics (the wave's k, L, cg found once)."""
    k = float(theory.wavenumber(T, h, g))
    cg = float(theory.group_velocity(T, h, g))
    model = decay_model(coefh, diffusion, velocity_filter)
    basis = None if model is None else model.basis
    if model is None:
        model = DECAY_MODELS[(1.2, "fourtakas", False)]
    rms = model.rms_residual
    # the viscous rate 2 nu k^2 with nu = alpha h c0 / 8 is linear in dp: its value per metre of dp
    rate_per_dp = float(theory.viscous_decay_rate(T, h, alpha * coefh * math.sqrt(2.0) * coefsound
                                                  * math.sqrt(g * h) / 8.0, g))
    L = 2 * math.pi / k

    def at(dp: float) -> TravelLoss:
        d, g_loss = model.losses(dp, L, h)
        numerical = (1.0 - g_loss) * (1.0 - d) ** (x / L)
        viscous = math.exp(-rate_per_dp * dp * x / cg)
        outside = tuple(model.outside(dp, x, T, H, h)) if H is not None and basis is not None else ()
        return TravelLoss(numerical * viscous, numerical, viscous, d, basis, model.finest_dp,
                          None if basis is None else (max(rms, model.outside_uncertainty) if outside else rms),
                          outside)

    return at


#: where no dp meets the budget (the model's loss has a floor), the planner takes the coarsest dp whose
#: loss is within this much of the floor's: finer would cost more and keep no more of the wave
FLOOR_MARGIN = 0.002


def dp_for_travel(x: float, T: float, h: float, budget: float = DECAY_BUDGET, **numerics) -> float:
    """The coarsest dp whose modelled height loss over x is at most ``budget``; where no dp meets it
    (:func:`budget_reachable`), the coarsest within FLOOR_MARGIN of the loss at the finest dp."""
    loss = _travel_model(x, T, h, **numerics)
    lo, hi = 1e-5, schema.max_dp(h)
    budget = max(budget, 1.0 - loss(lo).ratio + FLOOR_MARGIN)
    if 1.0 - loss(hi).ratio <= budget:
        return hi
    for _ in range(60):  # the loss grows with dp: bisect in log dp
        mid = math.sqrt(lo * hi)
        if 1.0 - loss(mid).ratio <= budget:
            lo = mid
        else:
            hi = mid
    return lo


def least_loss(x: float, T: float, h: float, **numerics) -> float:
    """The modelled height loss over x at the finest dp: what no refinement can take below."""
    return 1.0 - _travel_model(x, T, h, **numerics)(1e-5).ratio


def estimate_particles(length: float, depth: float, dp: float, top: float, layers: int = 3,
                       piston_travel: float = 0.0, obstacle=None) -> int:
    """Fluid on a dp lattice plus ``layers`` of boundary under the bottom (and the
    piston's travel), behind the piston and the far wall, and inside the box's faces."""
    fluid = round(length / dp) * round(depth / dp)
    shell = 0
    if obstacle is not None:
        fluid -= round(obstacle.length / dp) * round(obstacle.height / dp)
        shell = layers * round((2 * obstacle.height + obstacle.length) / dp)
    bottom = layers * math.ceil((length + piston_travel + 2 * layers * dp) / dp)
    walls = 2 * layers * math.ceil(top / dp)
    return int(fluid + bottom + walls + shell)


@dataclass
class Decision:
    """One rule's answer: its value and what it says about it (reasons) or against it (warnings)."""

    value: object
    reasons: list = field(default_factory=list)
    warnings: list = field(default_factory=list)


@dataclass(frozen=True)
class Wave:
    """The wave the model is sized for: period T (s), height H (m), and what follows from them at depth h."""

    T: float
    H: float
    k: float
    L: float
    cg: float
    steepness: float
    ursell: float
    note: str

    @classmethod
    def of(cls, scene: Scene) -> Optional["Wave"]:
        """The scene's wave (None for still water)."""
        character = scene.wave_character()
        if character is None:
            return None
        T, H, h = character.period, character.height, scene.depth
        k = theory.wavenumber(T, h)
        L = 2 * math.pi / k
        return cls(T=T, H=H, k=k, L=L, cg=theory.group_velocity(T, h), steepness=H / L, ursell=H * L ** 2 / h ** 3,
                   note=character.note)

    def describe(self, h: float) -> str:
        return (f"wave: T = {self.T:g} s, H = {self.H * 1e3:.1f} mm ({self.note}), L = {self.L:.3g} m at h = {h:g} m "
                f"(kh = {self.k * h:.2f}), H/L = {self.steepness:.4f}, Ursell = {self.ursell:.2f}")


def _farthest_probe(scene: Scene) -> float:
    return max(p.x for p in scene.probes)


def tier_rule(scene: Scene, model: str, wave: Optional[Wave]) -> Decision:
    """"linear" where the wave is linear enough to trust first-order theory (model "auto"), else "sph"."""
    h = scene.depth
    nonlinear = []
    if scene.obstacle is not None:
        nonlinear.append("an obstacle (the linear tier has a flat bottom)")
    if wave is not None:
        miche = MICHE_BREAKING * math.tanh(wave.k * h)
        if wave.steepness >= miche:
            nonlinear.append(f"breaking (H/L = {wave.steepness:.3f} >= {MICHE_BREAKING} tanh kh = {miche:.3f})")
        if wave.steepness >= LINEAR_STEEPNESS_MAX:
            nonlinear.append(f"steepness H/L = {wave.steepness:.4f} >= {LINEAR_STEEPNESS_MAX}")
        if wave.ursell >= LINEAR_URSELL_MAX:
            nonlinear.append(f"Ursell number {wave.ursell:.1f} >= {LINEAR_URSELL_MAX}")
    if model != "auto":
        d = Decision(model, [f"tier {model}: asked for"])
        if model == "linear" and nonlinear:
            d.warnings.append("the linear tier is outside its validity here: " + "; ".join(nonlinear))
        return d
    if nonlinear:
        return Decision("sph", ["tier sph (auto): " + "; ".join(nonlinear)])
    why = ("still water" if wave is None else
           f"H/L = {wave.steepness:.4f} < {LINEAR_STEEPNESS_MAX}, Ursell {wave.ursell:.2f} < {LINEAR_URSELL_MAX}, "
           "no obstacle, not breaking")
    return Decision("linear", [f"tier linear (auto): the scene is linear enough to trust first-order theory ({why})"])


def duration_rule(scene: Scene, duration: Optional[float], wave: Optional[Wave]) -> Decision:
    """Simulated seconds after t = 0: asked for, the scene's, the record's, or ramp + front + steady cycles."""
    if duration is not None:
        return Decision(float(duration), [f"duration {float(duration):g} s: asked for"])
    if scene.output.duration is not None:
        run_time = scene.output.duration
        return Decision(run_time, [f"duration {run_time:g} s: [output].duration of the scene"])
    if isinstance(scene.waves, NoWaves):
        return Decision(DEFAULT_STILL_DURATION,
                        [f"duration {DEFAULT_STILL_DURATION:g} s: still water, no wave to wait for"])
    if isinstance(scene.waves, RecordWaves):
        run_time = record_duration(scene.motion())
        return Decision(run_time, [f"duration {run_time:g} s: the length of the piston record"])
    ramp, x_far = scene.ramp_time, _farthest_probe(scene)
    arrival = x_far / wave.cg
    cycles = scene.output.steady_cycles
    # up to a whole output sample, so the last steady cycle is recorded to its end
    run_time = math.ceil((ramp + arrival + cycles * wave.T) / scene.output.dt - 1e-9) * scene.output.dt
    return Decision(run_time, [f"duration {run_time:.3g} s = ramp {ramp:.3g} s + front at the farthest probe "
                               f"({x_far:g} m / cg {wave.cg:.3g} m/s = {arrival:.3g} s) + {cycles} steady cycles "
                               f"x {wave.T:g} s"])


def planned_duration(scene: Scene) -> float:
    """The simulated seconds :func:`plan` gives ``scene`` when no duration is asked for (cheap: no other rule runs)."""
    return duration_rule(scene, None, Wave.of(scene)).value


def steady_rule(scene: Scene, wave: Optional[Wave], run_time: float) -> Decision:
    """(steady windows, first-order amplitudes per probe) of the run."""
    windows, amplitudes, warnings = [], {}, []
    if wave is None:
        return Decision((windows, amplitudes))
    T, h = wave.T, scene.depth
    for p in scene.probes:
        t0 = scene.ramp_time + p.x / wave.cg + FRONT_MARGIN_PERIODS * T
        if run_time - t0 >= 2 * T:
            windows.append(SteadyWindow(p.name, t0, run_time))
        elif p.kind == ELEVATION:
            warnings.append(f"probe {p.name!r}: the run ends {run_time:.3g} s, before two steady periods "
                            f"{FRONT_MARGIN_PERIODS:g} periods after the front (from {t0:.3g} s): no steady amplitude")
    if isinstance(scene.waves, RegularWaves):
        a = theory.biesel_piston(T, h) * scene.waves.amplitude
        for p in scene.probes:
            if p.kind == ELEVATION:
                amplitudes[p.name] = a
            elif p.kind == PRESSURE:
                amplitudes[p.name] = theory.RHO_WATER * theory.G * a * theory.dynamic_pressure_factor(T, h, p.z)
    return Decision((windows, amplitudes), warnings=warnings)


def _travel_numerics(scene: Scene) -> dict:
    """The numerics SPH's height loss with distance depends on, as the scene's preset and keys give them."""
    return {k: scene.numerics.value(k) for k in ("coefh", "diffusion", "alpha", "coefsound", "velocity_filter")}


def resolution_rule(scene: Scene, dp: Optional[float], wave: Optional[Wave],
                    travel: Optional[float] = None, probes: Optional[tuple] = None) -> Decision:
    """The coarsest dp that meets every accuracy limit, or the one asked for (warned about when coarser).
    ``travel``: how far (m) the wave runs in SPH (default: to the farthest probe from the piston);
    ``probes``: the probes SPH reads (default: the scene's)."""
    h = scene.depth
    x_far = _farthest_probe(scene) if travel is None else travel
    limits = {f"depth/dp >= {DEPTH_PER_DP:g}": h / DEPTH_PER_DP}
    notes = []
    if wave is not None:
        deep = [(wave.k * (h - p.z), p.name) for p in (scene.probes if probes is None else probes)
                if p.kind == PRESSURE and wave.k * (h - p.z) >= DEEP_SENSOR_KD]
        if deep:
            kd, name = max(deep)
            limits[f"L/dp >= {DEEP_SENSOR_WAVELENGTH_PER_DP:g} (pressure probe {name!r} lies k (h - z) = {kd:.2f} "
                   f"under the surface, where the wave's pressure follows its k)"] = \
                wave.L / DEEP_SENSOR_WAVELENGTH_PER_DP
    if scene.obstacle is not None:
        gap = h - scene.obstacle.height
        limits[f"(water over the box {gap:g} m)/dp >= {OBSTACLE_GAP_PER_DP:g}"] = gap / OBSTACLE_GAP_PER_DP
    if wave is not None:
        num = _travel_numerics(scene)
        model = decay_model(num["coefh"], num["diffusion"], num["velocity_filter"])
        where = f"the height lost by {x_far:g} m" + (" of window" if travel is not None else "")
        measured = model is not None and bool(model.measured)
        # the measured model alone sizes dp where its runs cover the scene; elsewhere it is asked for half
        # the loss (a margin for what it has not seen) rather than trusted as it is
        outside = model.outside(dp_for_travel(x_far, wave.T, h, **num), x_far, wave.T, wave.H, h) if measured else []
        budget = DECAY_BUDGET / 2 if outside else DECAY_BUDGET
        dp_decay = dp_for_travel(x_far, wave.T, h, budget=budget, **num)
        floor = least_loss(x_far, wave.T, h, **num)
        if floor + FLOOR_MARGIN > budget:
            notes.append(f"no dp keeps the loss by {x_far:g} m within {budget:.1%}: these numerics lose "
                         f"{floor:.1%} there at any dp (their decay model's floor), so dp is the coarsest "
                         f"within {FLOOR_MARGIN:.1%} of that")
            target = f"{where} within {FLOOR_MARGIN:.1%} of the least these numerics allow ({floor:.1%})"
        else:
            target = f"{where} <= {budget:.1%}"
        if outside:
            limits[f"{target} (half the {DECAY_BUDGET:.0%} budget: the decay model's runs do not cover "
                   f"{', '.join(outside)})"] = dp_decay
        elif measured:
            limits[f"{target} (the decay model of these numerics, inside its measured range)"] = dp_decay
        else:
            # numerics without measured runs keep the particles-per-height rule as well
            limits[f"H/dp >= {WAVE_HEIGHT_PER_DP:g} (the numerics' decay has no measured range)"] = \
                wave.H / WAVE_HEIGHT_PER_DP
            limits[target] = dp_decay
    rule, dp_target = min(limits.items(), key=lambda kv: kv[1])
    dp_target = _round_down(dp_target)
    explicit = dp if dp is not None else scene.numerics.dp
    if explicit is None:
        per_h = f"H/dp = {wave.H / dp_target:.1f}, " if wave is not None else ""
        return Decision(dp_target, [f"dp = {dp_target * 1e3:.3g} mm: the coarsest that meets {rule} "
                                    f"({per_h}depth/dp = {h / dp_target:.0f})"], warnings=notes)
    dp_used = float(explicit)
    origin = "--dp" if dp is not None else "[numerics].dp of the scene"
    if dp_used > schema.max_dp(h):
        raise SceneError(f"{scene.source}: dp = {dp_used:g} m ({origin}) is coarser than "
                         f"depth/{schema.MIN_DEPTH_PER_DP:g} = {schema.max_dp(h):g} m, the least the SPH tank "
                         "accepts")
    d = Decision(dp_used, [f"dp = {dp_used * 1e3:.3g} mm: {origin} (the accuracy rule, {rule}, gives "
                           f"{dp_target * 1e3:.3g} mm)"])
    if dp_used > dp_target * (1 + 1e-9):
        per_h = f"H/dp = {wave.H / dp_used:.1f}, " if wave is not None else ""
        d.warnings.append(f"dp = {dp_used * 1e3:.3g} mm is coarser than the accuracy target {dp_target * 1e3:.3g} mm "
                          f"({rule}; here {per_h}depth/dp = {h / dp_used:.1f}): expect damped, shifted waves")
    return d


def numerics_rule(scene: Scene) -> Decision:
    """Which preset the SPH numerics start from and what the scene sets on top of it."""
    n = scene.numerics
    own = {k: v for k, v in n.pinned().items() if k not in ("dp", "damping_length")}
    chosen = " (the default)" if n.preset is None else ""
    on_top = ("; set on top: " + ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                                           for k, v in own.items())) if own else ""
    return Decision(n.preset_name, [f"numerics: the {n.preset_name!r} preset{chosen}{on_top}"])


def obstacle_clear_of_piston(scene: Scene, dp: float) -> None:
    """A box in the SPH tank must leave at least a particle spacing of water in front of the piston at
    its farthest travel; else :class:`SceneError` naming the box and the limit."""
    ob = scene.obstacle
    if ob is None:
        return
    gap = ob.x0 - scene.piston.stroke_limit
    if gap < dp:
        raise SceneError(f"{scene.source}: [obstacle].x0 = {ob.x0:g} m leaves {gap * 1e3:.3g} mm between the "
                         f"piston at its stroke limit ({scene.piston.stroke_limit:g} m) and the box, less than "
                         f"the particle spacing dp = {dp * 1e3:.3g} mm: move the box or choose a finer --dp")


def travel_rule(scene: Scene, dp_used: float, explicit: bool, wave: Optional[Wave],
                travel: Optional[float] = None) -> Decision:
    """What the planner expects SPH to keep of the wave's height by the farthest probe at ``dp_used``
    (``travel``: over that many metres of SPH instead)."""
    if wave is None:
        return Decision(None)
    x_far = _farthest_probe(scene) if travel is None else travel
    num = _travel_numerics(scene)
    travel_given = travel
    travel = travel_loss(dp_used, x_far, wave.T, scene.depth, H=wave.H, **num)
    extrapolated = (f", extrapolated to {dp_used * 1e3:.3g} mm" if dp_used < travel.finest_measured_dp * (1 - 1e-9)
                    and travel.uncertainty is None else "")
    measured = f"; decay {travel.basis}{extrapolated}" if travel.basis is not None else (
        f"; coefh {num['coefh']:g} with {num['diffusion']}{' and the velocity filter' if num['velocity_filter'] else ''}"
        " was not measured, the default numerics' decay is assumed")
    spread = ""
    if travel.uncertainty is not None:
        spread = f" +- {travel.uncertainty:.0%}" + (" (rms of its measured runs)" if not travel.outside else
                                                    " (its largest miss on the held-out scenes; outside its "
                                                    "measured runs: " + ", ".join(travel.outside) + ")")
    d = Decision(travel, [f"expected SPH height at {x_far:g} m: {travel.ratio:.1%}{spread} of the linear tier's "
                          f"(numerical decay {100 * travel.per_wavelength:.2g} % per wavelength over "
                          f"{x_far / wave.L:.3g} L: {travel.numerical:.0%}; artificial viscosity alpha "
                          f"{num['alpha']:g}: {travel.viscous:.0%}){measured}"])
    gauges = sorted((p for p in scene.probes if p.kind == ELEVATION), key=lambda p: p.x)
    if travel_given is None and len(gauges) > 1:
        each = [f"{p.name} ({p.x:g} m) {travel_loss(dp_used, p.x, wave.T, scene.depth, H=wave.H, **num).ratio:.1%}"
                for p in gauges]
        d.reasons.append("expected SPH height at each gauge: " + ", ".join(each))
    if travel.outside:
        d.warnings.append("the decay model's measured runs do not cover this scene (" + ", ".join(travel.outside)
                          + "): its prediction is an extrapolation")
    if 1.0 - travel.ratio > DECAY_BUDGET and explicit:
        d.warnings.append(f"at dp = {dp_used * 1e3:.3g} mm the wave is expected to arrive at {x_far:g} m "
                          f"with {travel.ratio:.0%} of its height (the planner's budget: lose at most "
                          f"{DECAY_BUDGET:.0%})")
    if travel.viscous < 1.0 - DECAY_BUDGET:
        d.warnings.append(f"the artificial viscosity alone (alpha = {num['alpha']:g}) takes "
                          f"{1 - travel.viscous:.0%} of the height by {x_far:g} m at this dp; a lower "
                          "[numerics].alpha damps less")
    return d


def domain_rule(scene: Scene, wave: Optional[Wave]) -> Decision:
    """(simulated length, damping zone length): the tank cut behind the last probe or obstacle, or all of it."""
    tank = scene.tank
    if tank.far_wall_reflections or wave is None:
        why = "far-wall reflections asked for" if tank.far_wall_reflections else "no waves to absorb"
        return Decision((tank.length, 0.0), [f"domain: the whole {tank.length:g} m tank, no damping zone ({why})"])
    L = wave.L
    d = Decision(None)
    damping = DAMPING_WAVELENGTHS * L
    if scene.numerics.damping_length is not None:
        damping = scene.numerics.damping_length
        if damping < DAMPING_WAVELENGTHS * L:
            d.warnings.append(f"[numerics].damping_length = {damping:g} m is shorter than {DAMPING_WAVELENGTHS:g} "
                              f"local wavelength ({L:.3g} m): expect reflections from the end of the domain")
    x_last = max([p.x for p in scene.probes] + ([scene.obstacle.x1] if scene.obstacle else []))
    wanted = x_last + CUT_MARGIN_WAVELENGTHS * L + damping
    last_what = ("the obstacle's end" if scene.obstacle is not None and x_last == scene.obstacle.x1
                 else "the last probe")
    if wanted <= tank.length:
        domain = wanted
        d.reasons.append(f"domain: {domain:.3g} m of the {tank.length:g} m tank: cut {CUT_MARGIN_WAVELENGTHS:g} L = "
                         f"{CUT_MARGIN_WAVELENGTHS * L:.3g} m behind {last_what} at {x_last:g} m, then a "
                         f"{damping:.3g} m damping zone ({damping / L:.3g} local wavelength{'' if damping == L else 's'})")
    elif tank.length - damping >= x_last + 0.25 * L:
        domain = tank.length
        d.reasons.append(f"domain: the whole {tank.length:g} m tank; its last {damping:.3g} m are a damping zone "
                         f"({damping / L:.2g} local wavelengths) absorbing like a beach")
    else:
        domain = wanted
        d.reasons.append(f"domain: {domain:.3g} m, past the tank's {tank.length:g} m: the {damping:.3g} m damping "
                         f"zone behind {last_what} at {x_last:g} m models the far end as absorbing")
        d.warnings.append(f"the tank is shorter than {last_what} + {CUT_MARGIN_WAVELENGTHS:g} L + a "
                          f"{DAMPING_WAVELENGTHS:g} L damping zone; the domain extends to {domain:.3g} m")
    d.value = (domain, damping)
    return d


#: the CPU's neighbour list is sized (its skin) to outlast this many steps of particles moving at the
#: piston's velocity limit: an env's piston moving at full speed rebuilt a 0.1 h list every few steps
#: (docs/notes/env-step-speed.md)
LIST_KEPT_STEPS = 20
#: the skin's bounds (fractions of h): below, rebuilding costs more than it saves; above, the pairs
#: listed beyond 2h cost more than the rebuilds they save
NEIGHBOUR_SKIN_RANGE = (0.1, 0.3)


def neighbour_skin(cfg: SPHConfig, velocity: float) -> float:
    """The neighbour list's skin (in h) that particles moving at ``velocity`` (m/s) take LIST_KEPT_STEPS
    steps to cross half of: a step (cfl h / c0) moves them velocity cfl / c0 of h."""
    lo, hi = NEIGHBOUR_SKIN_RANGE
    return min(max(2.0 * LIST_KEPT_STEPS * velocity * cfg.cfl / cfg.c0, lo), hi)


def sph_config(scene: Scene, dp: float, domain: float, damping: float) -> SPHConfig:
    """The SPH tank the plan describes: the planned geometry and resolution, the scene's numerics, the
    neighbour list's skin for the piston's velocity limit (:func:`neighbour_skin`)."""
    kwargs = dict(length=domain, depth=scene.depth, dp=dp, probes=tuple(scene.probes), obstacle=scene.obstacle,
                  damping_length=damping, output_dt=scene.output.dt, piston_travel=scene.piston.stroke_limit)
    kwargs.update(scene.numerics.sph_overrides())
    try:
        cfg = SPHConfig(**kwargs)
        return dataclasses.replace(cfg, neighbour_skin=neighbour_skin(cfg, scene.piston.velocity_limit))
    except ValueError as e:
        raise SceneError(f"{scene.source}: the planned SPH tank is invalid: {e}") from e


def _settle_words(cfg: SPHConfig) -> str:
    if cfg.settle_c0 < cfg.c0 and cfg.settle_time > 0:
        return f"{cfg.settle_time:g} s settle (the steps of {cfg.settle_run_time:.3g} s: mostly at a lower sound speed)"
    return f"{cfg.settle_time:g} s settle"


def step_cost_factor(cfg: SPHConfig, particles: int, backend: str = "cpu") -> float:
    """A particle-step of ``cfg`` against one of the benchmark's tanks (which the throughput is
    measured on): its pairs, (coefh / BENCH_COEFH)^2, and the velocity filter's share (smaller where
    it runs over the CPU's neighbour list)."""
    if cfg.velocity_filter <= 0:
        filt = 0.0
    else:
        listed = (backend == "cpu" and cfg.neighbour_skin > 0
                  and particles < CPU_LIST_BELOW)
        filt = VELOCITY_FILTER_STEP_COST["listed" if listed else "cells"]
    return (cfg.coefh / BENCH_COEFH) ** 2 * (1.0 + filt)


def _cost_words(cfg: SPHConfig, particles: int, backend: str) -> str:
    f = step_cost_factor(cfg, particles, backend)
    if abs(f - 1.0) < 1e-9:
        return ""
    filt = ", the velocity filter" if cfg.velocity_filter > 0 else ""
    return f"; a step costs {f:.2f} of the benchmark's per particle (coefh {cfg.coefh:g} against {BENCH_COEFH:.3g}{filt})"


def cost_rule(scene: Scene, cfg: SPHConfig, run_time: float, backend: str,
              throughput_file: Optional[Path]) -> Decision:
    """(particles, steps, dt, seconds, throughput, its source) of the SPH run on ``backend``."""
    throughput, source, more = read_throughput(backend, throughput_file)
    d = Decision(None, warnings=list(more))
    particles = estimate_particles(cfg.length, cfg.depth, cfg.dp, cfg.top, cfg.boundary_layers, cfg.piston_travel,
                                   scene.obstacle)
    dt = cfg.cfl * cfg.h / cfg.c0
    steps = int(math.ceil((run_time + cfg.settle_run_time) / dt))
    seconds = particles * steps * step_cost_factor(cfg, particles, backend) / throughput
    d.reasons.append(f"time step ~ cfl h / c0 = {cfg.cfl:g} x {cfg.h * 1e3:.3g} mm / {cfg.c0:.3g} m/s = {dt:.3g} s: "
                     f"{steps:,} steps for {_settle_words(cfg)} + {run_time:.3g} s"
                     f"{_cost_words(cfg, particles, backend)}")
    if seconds > SLOW_RUN_SECONDS and backend == "cpu":
        gpu = particles * steps * step_cost_factor(cfg, particles, "cuda") / GPU_THROUGHPUT_ESTIMATE
        d.warnings.append(f"this run would take {_human_seconds(seconds)} on the CPU; on a GPU "
                          f"(~{GPU_THROUGHPUT_ESTIMATE:.0e} particle-steps/s) {_human_seconds(gpu)} "
                          "(--backend cuda), or coarsen with --dp")
    d.value = (particles, steps, dt, seconds, throughput, source)
    return d


# --- the coupled tier's window -------------------------------------------------------------
def _targets(scene: Scene) -> tuple[float, float, str]:
    """(first x, last x, what) the window must resolve: the obstacle, else the farthest probe."""
    if scene.obstacle is not None:
        o = scene.obstacle
        return o.x0, o.x1, f"the obstacle [{o.x0:g}, {o.x1:g}] m"
    far = max(scene.probes, key=lambda p: p.x)
    return far.x, far.x, f"the farthest probe {far.name!r} at {far.x:g} m"


def window_rule(scene: Scene, wave: Optional[Wave], window: Optional[tuple] = None) -> Decision:
    """Where the SPH window goes: (x_in, x_out, generation zone, damping zone), or None where none fits
    (the reason in the Decision's reasons).  ``window``: (x_in, x_out) asked for, checked, never moved.

    The generation zone (:data:`RELAXATION_WAVELENGTHS`) ends :data:`WINDOW_LEAD_WAVELENGTHS` before the
    obstacle, or the farthest probe; the window ends :data:`CUT_MARGIN_WAVELENGTHS` behind the last
    obstacle or probe in it, plus the damping zone; it starts no nearer the piston than
    :data:`WINDOW_MIN_DEPTHS` depths, and moves upstream past a probe its zone would cover.
    """
    h, tank = scene.depth, scene.tank
    if wave is None:
        return Decision(None, ["coupled tier: still water, no wave to carry into a window"])
    L = wave.L
    rz = RELAXATION_WAVELENGTHS * L
    damping = DAMPING_WAVELENGTHS * L if scene.numerics.damping_length is None else scene.numerics.damping_length
    first, last, what = _targets(scene)
    d = Decision(None)
    if window is not None:
        x_in, x_out = (float(v) for v in window)
        problem = placement_problem(x_in, x_out, rz, damping, tank.length, scene.probes, scene.obstacle)
        if problem is not None:
            raise SceneError(f"{scene.source}: --window: {problem}")
        lead = first - (x_in + rz)
        d.reasons.append(f"window: [{x_in:g}, {x_out:g}] m asked for; generation zone {rz:.3g} m (1 L), damping "
                         f"zone {damping:.3g} m")
        if first >= x_in + rz and lead < WINDOW_LEAD_WAVELENGTHS * L * (1 - 1e-9):
            d.warnings.append(f"the generation zone ends {lead:.3g} m ({lead / L:.2g} L) before {what}, less than "
                              f"{WINDOW_LEAD_WAVELENGTHS:g} wavelength: the zone is in the near field of what the "
                              "window resolves")
        if x_in < WINDOW_MIN_DEPTHS * h:
            d.warnings.append(f"the window starts {x_in:g} m from the piston, within {WINDOW_MIN_DEPTHS:g} depths, "
                              "where the linear tier's missing evanescent modes still matter")
        d.value = (x_in, x_out, rz, damping)
        return d
    x_min = WINDOW_MIN_DEPTHS * h
    x_in = first - WINDOW_LEAD_WAVELENGTHS * L - rz
    why = (f"its generation zone ({rz:.3g} m, {RELAXATION_WAVELENGTHS:g} L) ends {WINDOW_LEAD_WAVELENGTHS:g} L "
           f"before {what}")
    for p in sorted(scene.probes, key=lambda q: -q.x):  # a probe the zone would cover: start before it
        if x_in <= p.x < x_in + rz:
            x_in = p.x - rz - PROBE_CLEARANCE_WAVELENGTHS * L
            why += f", moved to end {PROBE_CLEARANCE_WAVELENGTHS:g} L before probe {p.name!r}"
    if x_in < x_min:
        short = x_min + rz
        if short >= first:
            return Decision(None, [f"coupled tier: no window fits: {what} is {first:g} m from the piston, within "
                                   f"{WINDOW_MIN_DEPTHS:g} depths + the {rz:.3g} m generation zone"])
        d.warnings.append(f"the window starts at {x_min:g} m ({WINDOW_MIN_DEPTHS:g} depths from the piston), so its "
                          f"generation zone ends only {first - short:.3g} m ({(first - short) / L:.2g} L) before {what}")
        x_in = x_min
        why = f"it starts {WINDOW_MIN_DEPTHS:g} depths from the piston"
    inside = [p.x for p in scene.probes if p.x >= x_in]
    x_last = max([last] + inside)
    x_out = x_last + CUT_MARGIN_WAVELENGTHS * L + damping
    if x_out > tank.length:
        d.warnings.append(f"the window ends at {x_out:.3g} m, past the tank's {tank.length:g} m: its damping zone "
                          "models the far end as absorbing")
    problem = placement_problem(x_in, x_out, rz, damping, max(tank.length, x_out), scene.probes, scene.obstacle)
    if problem is not None:
        return Decision(None, [f"coupled tier: no window fits: {problem}"])
    d.reasons.append(f"window: [{x_in:.4g}, {x_out:.4g}] m ({x_out - x_in:.3g} m of the {tank.length:g} m tank): {why}; "
                     f"it ends {CUT_MARGIN_WAVELENGTHS:g} L behind x = {x_last:g} m with a {damping:.3g} m damping zone")
    d.value = (x_in, x_out, rz, damping)
    return d


def second_order_rule(scene: Scene, wave: Wave, asked: Optional[bool]) -> Decision:
    """Whether the window's inflow carries the bound second-order terms: a2/a >= SECOND_ORDER_RATIO."""
    ratio = float(theory.stokes_second_order_ratio(wave.H, wave.T, scene.depth))
    if asked is not None:
        return Decision(bool(asked), [f"inflow: {'second' if asked else 'first'} order, asked for (Stokes a2/a = "
                                      f"{ratio:.1%})"])
    if not isinstance(scene.waves, RegularWaves):
        # the bound terms are those of one carrier (Stokes); an irregular sea's differ per pair of components
        return Decision(False, [f"inflow: first order (not a regular wave: no single carrier's bound terms; "
                                f"Stokes a2/a at T = {wave.T:.3g} s would be {ratio:.1%})"])
    on = ratio >= SECOND_ORDER_RATIO
    return Decision(on, [f"inflow: {'second' if on else 'first'} order (Stokes a2/a = {ratio:.1%} "
                         f"{'>=' if on else '<'} {SECOND_ORDER_RATIO:.0%}"
                         + ("; the bound harmonic and the piston's free one are added)" if on else ")")])


def planned_start(scene: Scene, x_in: float, level: float, run_time: float) -> float:
    """When the linear elevation at x_in first reaches ``level`` for the scene's own piston motion (s,
    a whole output sample; ``run_time`` if never)."""
    from .models.linear import linear_response

    dt = scene.output.dt
    t = np.arange(int(math.ceil(run_time / dt - 1e-9)) + 1) * dt
    eta = linear_response(t, np.asarray(scene.motion().position(t), dtype=float), x_in, scene.depth)
    hit = np.flatnonzero(np.abs(eta) >= level)
    return float(t[hit[0]]) if hit.size else float(run_time)


def window_config(scene: Scene, dp: float, win: CoupledWindow) -> SPHConfig:
    """The window's SPH tank: its own x from the inflow piston's rest face, the window's probes, the
    obstacle, the generation and damping zones, the scene's numerics."""
    by_name = {p.name: p for p in scene.probes}
    probes = tuple(Probe(n, by_name[n].kind, win.local(by_name[n].x), by_name[n].z) for n in win.sph_probes)
    o = scene.obstacle
    obstacle = None if o is None else type(o)(x0=win.local(o.x0), length=o.length, height=o.height)
    kwargs = dict(length=win.length, depth=scene.depth, dp=dp, probes=probes, obstacle=obstacle,
                  damping_length=win.damping_length, output_dt=scene.output.dt,
                  piston_travel=scene.piston.stroke_limit, relaxation_length=win.relaxation_length,
                  relaxation_rate=win.relaxation_rate, relaxation_refresh=win.refresh)
    kwargs.update(scene.numerics.sph_overrides())
    try:
        return SPHConfig(**kwargs)
    except ValueError as e:
        raise SceneError(f"{scene.source}: the planned SPH window is invalid: {e}") from e


def _coupled(scene: Scene, wave: Wave, dp: Optional[float], run_time: float, backend: str,
             throughput_file: Optional[Path], window: Optional[tuple], second_order: Optional[bool],
             common: dict) -> tuple[Optional[Plan], list]:
    """The coupled plan (None where no window fits) and the reasons it says why."""
    placed = window_rule(scene, wave, window)
    if placed.value is None:
        return None, placed.reasons
    reasons, warnings = list(common["reasons"]), list(common["warnings"])
    reasons += placed.reasons
    warnings += placed.warnings
    x_in, x_out, rz, damping = placed.value
    bound = second_order_rule(scene, wave, second_order)
    reasons += bound.reasons
    first, last, _ = _targets(scene)
    travel = float(f"{max([last] + [p.x for p in scene.probes if x_in <= p.x <= x_out]) - (x_in + rz):.3g}")
    reasons += numerics_rule(scene).reasons
    res = resolution_rule(scene, dp, wave, travel=travel,
                          probes=tuple(p for p in scene.probes if x_in <= p.x <= x_out))
    reasons += res.reasons
    warnings += res.warnings
    dp_used = res.value
    trav = travel_rule(scene, dp_used, dp is not None or scene.numerics.dp is not None, wave, travel=travel)
    reasons += [r.replace(f"at {travel:g} m", f"after {travel:.3g} m of window") for r in trav.reasons]
    warnings += trav.warnings
    from .models.linear import DEFAULT_MIN_PERIOD as LINEAR_MIN_PERIOD

    T = wave.T
    level = SPH_START_FRACTION * 0.5 * wave.H
    start = planned_start(scene, x_in, level, run_time)
    sph_probes, linear_probes = window_probes(x_in, x_out, scene.probes)
    n_dt = int(math.ceil(scene.output.dt / (T / KINEMATICS_SAMPLES_PER_PERIOD) - 1e-9))
    win = CoupledWindow(
        x_in=x_in, x_out=x_out, relaxation_length=rz, damping_length=damping, period=T,
        second_order=bool(bound.value), relaxation_rate=RELAXATION_RATE_PER_OMEGA * 2 * math.pi / T,
        start_level=level, planned_start=start, sph_probes=sph_probes, linear_probes=linear_probes,
        min_period=min(LINEAR_MIN_PERIOD, 0.3 * T),
        station_spacing=float(theory.wavelength(T / 2 if bound.value else T, scene.depth)) / STATIONS_PER_WAVELENGTH,
        kinematics_dt=scene.output.dt / n_dt, refresh=T / RELAXATION_REFRESHES_PER_PERIOD)
    reasons.append(f"SPH starts at t = {start:.3g} s, when the linear wave in the generation zone reaches "
                   f"{SPH_START_FRACTION:.0%} of its amplitude ({level * 1e3:.2g} mm); the still water before is "
                   "the settled state")
    cfg = window_config(scene, dp_used, win)
    try:
        backend_used = resolve_backend(backend, planning=True)
    except ValueError as e:
        raise SceneError(str(e)) from e
    throughput, source, more = read_throughput(backend_used, throughput_file)
    warnings += more
    particles = estimate_particles(cfg.length, cfg.depth, cfg.dp, cfg.top, cfg.boundary_layers, cfg.piston_travel,
                                   cfg.obstacle)
    dt = cfg.cfl * cfg.h / cfg.c0
    steps = int(math.ceil((run_time - start + cfg.settle_run_time) / dt))
    seconds = particles * steps * step_cost_factor(cfg, particles, backend_used) / throughput
    reasons.append(f"time step ~ cfl h / c0 = {dt:.3g} s: {steps:,} steps for {_settle_words(cfg)} + "
                   f"{run_time - start:.3g} s of SPH{_cost_words(cfg, particles, backend_used)}")
    domain, full_damping = domain_rule(scene, wave).value
    full = sph_config(scene, dp_used, domain, full_damping)
    fp, fs, _, fsec, _, _ = cost_rule(scene, full, run_time, backend_used, throughput_file).value
    full_sph = {"domain_length": domain, "damping_length": full_damping, "dp": dp_used, "particles": fp,
                "est_steps": fs, "particle_steps": float(fp) * fs, "est_seconds": fsec}
    if seconds > SLOW_RUN_SECONDS and backend_used == "cpu":
        warnings.append(f"this run would take {_human_seconds(seconds)} on the CPU")
    common = {**common, "reasons": reasons, "warnings": warnings}
    _, linear_seconds, linear_memory = linear_cost(scene, run_time)
    memory = sph_memory(cfg, particles) + linear_memory
    ways = ["--model linear", "a coarser --dp",
            "--backend cuda" if backend_used == "cpu" else None, "a shorter --duration"]
    refusal = feasibility_rule("coupled", backend_used, seconds + linear_seconds, memory,
                               "use " + ", ".join(w for w in ways if w)).value
    p = Plan(tier="coupled", backend=backend_used, dp=dp_used, domain_length=cfg.length, damping_length=damping,
             settle_time=cfg.settle_time, particles=particles, est_steps=steps, dt=dt, est_seconds=seconds,
             throughput=throughput, throughput_source=source, sph_config=cfg, window=win, full_sph=full_sph,
             memory_bytes=memory, refusal=refusal, expected_ratio=trav.value and trav.value.ratio,
             expected_uncertainty=trav.value and trav.value.uncertainty,
             probe_models={p.name: ("sph" if p.name in sph_probes else "linear") for p in scene.probes}, **common)
    return p, []


def _far_field_problem(scene: Scene, wave: Optional[Wave]) -> Optional[str]:
    """Why the linear tier cannot carry the wave to a window (for ``model="auto"``), or None."""
    if wave is None:
        return "still water"
    if scene.tank.far_wall_reflections:
        return "far-wall reflections asked for (the linear far field has no far wall)"
    miche = MICHE_BREAKING * math.tanh(wave.k * scene.depth)
    if wave.steepness >= miche:
        return f"the wave breaks (H/L = {wave.steepness:.3f} >= {miche:.3f})"
    if wave.ursell >= LINEAR_URSELL_MAX:
        return f"Ursell number {wave.ursell:.1f} >= {LINEAR_URSELL_MAX:g}: the far field is not Stokes-like"
    return None


def linear_cost(scene: Scene, run_time: float) -> tuple[int, float, int]:
    """(longest filter in taps, wall seconds, bytes) of the linear tier's run of ``scene``:
    a distant probe has a long impulse response, and each sample is a product over it."""
    from .models.linear import DEFAULT_MIN_PERIOD, _effective_cutoff, response_duration

    oversample = max(1, int(math.ceil(4.0 * scene.output.dt / DEFAULT_MIN_PERIOD - 1e-9)))
    dt = scene.output.dt / oversample
    f_cut = _effective_cutoff(dt, DEFAULT_MIN_PERIOD)
    if scene.tank.far_wall_reflections:  # the reflecting tank's images (models/reflecting.py), each a probe
        from .models.reflecting import image_distances

        distances = [d for _, d, _ in image_distances(scene.probes, scene.depth, scene.tank.length, run_time)]
    else:
        distances = [p.x for p in scene.probes]
    n_probes = len(distances)
    taps = max(int(math.ceil(response_duration(x, scene.depth, f_cut) / dt)) + 1 for x in distances)
    samples = int(math.ceil(run_time / scene.output.dt))
    seconds = (samples * n_probes * (LINEAR_SECONDS_PER_SAMPLE + taps * LINEAR_SECONDS_PER_TAP)
               + taps * n_probes * LINEAR_DESIGN_SECONDS_PER_TAP)
    memory = taps * (LINEAR_DESIGN_BYTES_PER_TAP + n_probes * LINEAR_BYTES_PER_TAP) + samples * (n_probes + 1) * 16
    return taps, seconds, memory


def sph_memory(cfg: SPHConfig, particles: int) -> int:
    """Host bytes of an SPH tank of ``particles``: the particle arrays and the neighbour grid."""
    cell = cfg.h
    cells = math.ceil((cfg.length + 2 * cfg.piston_travel) / cell + 8) * math.ceil((cfg.top + cfg.depth) / cell + 8)
    return int(particles * SPH_BYTES_PER_PARTICLE + cells * SPH_BYTES_PER_CELL)


def feasibility_rule(tier: str, backend: str, seconds: float, memory: int, ways_out: str,
                     available: Optional[int] = None) -> Decision:
    """Refuse (value: a one-line reason with the ways out) a run that cannot fit in this machine's
    memory or would take longer than :data:`MAX_RUN_SECONDS` on its backend; None when it can run."""
    available = available_memory() if available is None else available
    problems = []
    # a GPU run keeps its particles on the device, whose memory the planner does not know
    if available is not None and not (tier == "sph" and backend == "cuda") and memory > MEMORY_FRACTION * available:
        problems.append(f"needs about {_human_bytes(memory)} of memory and this machine has "
                        f"{_human_bytes(available)} available")
    if seconds > MAX_RUN_SECONDS:
        problems.append(f"would take {_human_seconds(seconds)} on the {backend if tier != 'linear' else 'cpu'} "
                        f"(the limit is {MAX_RUN_SECONDS / 3600:g} h)")
    if not problems:
        return Decision(None)
    return Decision(f"the {tier} run " + " and ".join(problems) + f"; {ways_out}, or --force to run it anyway")


def plan(scene: Scene, model: str = "sph", dp: Optional[float] = None, duration: Optional[float] = None,
         backend: str = "cpu", *, throughput_file: Optional[Path] = None, window: Optional[tuple] = None,
         second_order: Optional[bool] = None) -> Plan:
    """Choose the model for ``scene``: tier, resolution, domain, duration and expected cost.

    ``model``: "sph", "linear", "coupled" or "auto" (linear where the scene is
    linear enough, coupled where a window pays, see the module's constants);
    ``dp`` and ``duration`` override the rules (dp is warned about when coarser
    than the accuracy target); ``backend``: "cpu", "cuda" or "auto" for the SPH
    tier; ``window`` (x_in, x_out) and ``second_order`` override the coupled
    tier's window and inflow order.  Each rule is a function of its own
    (:func:`tier_rule`, :func:`duration_rule`, :func:`resolution_rule`,
    :func:`domain_rule`, :func:`window_rule`, :func:`cost_rule`, ...); the plan
    collects their reasons and warnings in that order.
    """
    if window is not None:
        try:
            x_in, x_out = (float(v) for v in window)
        except (TypeError, ValueError):
            raise SceneError(f"window must be (x_in, x_out) in m, got {window!r}") from None
        if not (math.isfinite(x_in) and math.isfinite(x_out)):
            raise SceneError(f"window must be finite (x_in, x_out) in m, got {window!r}")
        if model != "coupled":
            raise SceneError(f"a window is for the coupled tier (model='coupled'), got model={model!r}")
    if model not in MODELS:
        raise SceneError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    if dp is not None and not (isinstance(dp, (int, float)) and math.isfinite(dp) and dp > 0):
        raise SceneError(f"dp must be a positive number, got {dp!r}")
    if duration is not None and not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise SceneError(f"duration must be a positive number of seconds, got {duration!r}")
    reasons: list[str] = []
    warnings: list[str] = []

    def take(decision: Decision):
        reasons.extend(decision.reasons)
        warnings.extend(decision.warnings)
        return decision.value

    h, tank = scene.depth, scene.tank
    wave = Wave.of(scene)
    reasons.append(wave.describe(h) if wave is not None else f"no waves: still water, h = {h:g} m")
    tier = take(tier_rule(scene, model, wave))
    i_tier = len(reasons) - 1
    far = _far_field_problem(scene, wave) if tier == "coupled" or (model == "auto" and tier == "sph") else None
    if tier == "coupled" and far is not None:
        warnings.append(f"the coupled tier's linear far field is outside its validity here: {far}")
    run_time = take(duration_rule(scene, duration, wave))
    windows, amplitudes = take(steady_rule(scene, wave, run_time))
    common = dict(scene=scene.name, duration=run_time, period=wave and wave.T, wave_height=wave and wave.H,
                  wavelength=wave and wave.L, group_velocity=wave and wave.cg, steepness=wave and wave.steepness,
                  ursell=wave and wave.ursell, ramp_time=scene.ramp_time, steady_windows=tuple(windows),
                  linear_amplitudes=amplitudes, reasons=reasons, warnings=warnings)

    if tier == "linear":
        steps = int(math.ceil(run_time / scene.output.dt))
        taps, seconds, memory = linear_cost(scene, run_time)
        reasons.append(f"linear tier: {steps:,} output samples at dt = {scene.output.dt:g} s, whole {tank.length:g} m "
                       f"tank (no particles, no domain to cut); filters of up to {taps:,} taps")
        if tank.far_wall_reflections:
            reasons.append(f"far wall: the wall at {tank.length:g} m reflects the whole wave and the paddle "
                           "re-reflects what comes back (images of the linear tier, models/reflecting.py)")
        refusal = feasibility_rule("linear", "cpu", seconds, memory,
                                   "place the probes nearer the piston or shorten --duration").value
        return Plan(tier="linear", backend="cpu", dp=None, domain_length=tank.length, damping_length=0.0,
                    settle_time=0.0, particles=0, est_steps=steps, dt=None, est_seconds=seconds, throughput=None,
                    throughput_source="linear tier (no particles)", sph_config=None, memory_bytes=memory,
                    refusal=refusal, probe_models={p.name: "linear" for p in scene.probes}, **common)

    if tier == "coupled" or (model == "auto" and far is None):
        coupled, why_not = _coupled(scene, wave, dp, run_time, backend, throughput_file, window, second_order,
                                    common)
        if tier == "coupled":
            if coupled is None:
                raise SceneError(f"{scene.source}: {why_not[0]}")
            return coupled
        share = None if coupled is None else coupled.est_seconds / coupled.full_sph["est_seconds"]
        if share is not None and share <= COUPLED_AUTO_SAVING:
            coupled.reasons[i_tier] = (reasons[i_tier].replace("tier sph (auto)", "tier coupled (auto)")
                                       + f"; the far field stays linear or second order (not breaking, Ursell "
                                       f"{wave.ursell:.2g} < {LINEAR_URSELL_MAX:g}) and the window costs "
                                       f"{share:.0%} of the full SPH tank at the same dp")
            return coupled
        reasons[i_tier] += (f" (not the coupled tier: {why_not[0].removeprefix('coupled tier: ')})" if coupled is None
                            else f" (not the coupled tier: its window would cost {share:.0%} of the full tank, "
                                 f"more than {COUPLED_AUTO_SAVING:.0%})")
    elif model == "auto" and far is not None and tier == "sph":
        reasons[i_tier] += f" (not the coupled tier: {far})"

    take(numerics_rule(scene))
    dp_used = take(resolution_rule(scene, dp, wave))
    obstacle_clear_of_piston(scene, dp_used)
    travel = take(travel_rule(scene, dp_used, dp is not None or scene.numerics.dp is not None, wave))
    domain, damping = take(domain_rule(scene, wave))
    cfg = sph_config(scene, dp_used, domain, damping)
    try:
        backend_used = resolve_backend(backend, planning=True)
    except ValueError as e:
        raise SceneError(str(e)) from e
    particles, steps, dt, seconds, throughput, source = take(cost_rule(scene, cfg, run_time, backend_used,
                                                                       throughput_file))
    memory = sph_memory(cfg, particles)
    ways = ["--model linear", "a coarser --dp",
            "--backend cuda" if backend_used == "cpu" else None, "a shorter --duration"]
    refusal = feasibility_rule("sph", backend_used, seconds, memory,
                               "use " + ", ".join(w for w in ways if w)).value
    return Plan(tier="sph", backend=backend_used, dp=dp_used, domain_length=domain, damping_length=damping,
                settle_time=cfg.settle_time, particles=particles, est_steps=steps, dt=dt, est_seconds=seconds,
                throughput=throughput, throughput_source=source, sph_config=cfg, memory_bytes=memory,
                refusal=refusal, probe_models={p.name: "sph" for p in scene.probes},
                expected_ratio=None if travel is None else travel.ratio,
                expected_uncertainty=None if travel is None else travel.uncertainty, **common)


def build_model(plan: Plan, scene: Scene, backend: Optional[str] = None):
    """The WaveModel the plan describes, driven by the scene's piston motion.

    ``backend`` defaults to the plan's (the SPH tier only).
    """
    motion = scene.motion()
    if plan.tier == "linear":
        if scene.tank.far_wall_reflections:
            from .models.reflecting import ReflectingTank

            return ReflectingTank(scene.probes, scene.depth, scene.tank.length, max_time=plan.duration,
                                  output_dt=scene.output.dt, motion=motion)
        from .models.linear import LinearTank

        return LinearTank(scene.probes, scene.depth, output_dt=scene.output.dt, motion=motion)
    if plan.tier == "sph":
        from .sph.tank import SPHTank

        return SPHTank(plan.sph_config, motion=motion, backend=backend or plan.backend)
    if plan.tier == "coupled":
        from .models.coupled import CoupledTank

        return CoupledTank(plan.sph_config, plan.window, scene.probes, scene.depth, motion=motion,
                           backend=backend or plan.backend)
    raise ValueError(f"unknown tier {plan.tier!r}")
