"""SPHTank: the 2-D delta-SPH piston wave tank behind the WaveModel interface.

The tank builds the particles, chooses each time step and drives the piston;
its :class:`~wavegym.sph.solver.Solver` (from the backend table,
:mod:`wavegym.sph.backends`) owns the particle arrays and runs the kernels.
"""
from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import warnings
from pathlib import Path
from typing import Optional

import numpy as np

from ..cachedir import cache_dir as user_cache_dir
from ..errors import SimulationDiverged
from ..files import temp_beside
from ..fingerprint import source_fingerprint
from ..wavemodel import Motion, WaveModel
from ..motion import StillPiston
from .backends import resolve_backend, solver_class
from .config import SPHConfig
from .geometry import build_particles, hydrostatic_density, particle_mass
from .kernels import alpha_d_2d
from .solver import STATE_DTYPES
from .state import DIFFUSION_CODES, FLUID, NO_DIFFUSION, Constants, Grid
from .stepping import (DENSITY, DT_COLLAPSE, HERMITE, HERMITE_DT, NOT_FINITE, OK, OUTSIDE, PISTON_TRAVEL, QUADRATIC,
                       LoopConstants, PistonTable)

#: |rho/rho0 - 1| beyond the still water's own compression at the bed (g depth / c0^2, which the
#: equation of state carries exactly) by more than this breaks the weakly compressible assumption
#: (the usual 1 %, a Mach number of 0.1: coefsound too small, or a violent impact); the tank then
#: keeps a message in ``SPHTank.warnings`` (per run) and warns (once per tank)
COMPRESSIBILITY_WARNING = 0.01
#: a pressure sensor on a bed (the bottom or an obstacle's top) is read this many smoothing lengths
#: into the fluid and carried onto the bed: from 2h up the read's kernel holds no boundary particle,
#: whose pressure is the dynamic boundary's and not the wave's.  On the quick start's tank (coefh 1.5)
#: the field's dynamic pressure is 0.84 of linear theory's at 0.47 h, 0.91 at 0.94 h and flat at
#: 0.955-0.96 from 1.9 h up (docs/notes/bed-sensor-standoff.md); at most half the water over the bed
BED_SENSOR_STANDOFF_H = 2.0
#: the half-width, in depths, of the stencil the bed sensor takes the dynamic pressure's curvature over
#: (d2p/dx2 = -k^2 p for a linear wave, a term of (k s)^2 / 2): at kh <= pi the second difference over it
#: is within 20 % of the curvature; one of the standoff's width took up to 4 % of the dynamic pressure of
#: its own from the packing the wave sweeps past the read points (docs/notes/planner-decay.md)
CURVATURE_STENCIL_DEPTHS = 0.5

#: neighbour cells of side h, searched two cells either way: ~25 h^2 of
#: candidates per particle where cells of side 2h (reach 1) test 36 h^2
CELL_REACH = 2
#: particle-steps per compiled call of a settle (about half a second at 2 M particle-steps/s):
#: the compiled loop holds the interpreter, so the settle's progress line can only move
#: between calls; a run cut by max_steps takes the same steps as one call to the same end
SETTLE_CALL_PARTICLE_STEPS = 1_000_000

#: the module whose imports hold every source a settled state depends on
SOURCE_ENTRY = __name__


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """Hash of the solver's sources (every module the tank imports, its backends
    included), so cached settled states go stale with the code.  Once per process
    (the code that runs is the code imported): reading and parsing the sources
    takes longer than loading a settled state."""
    return source_fingerprint(SOURCE_ENTRY)


#: the neighbour list's skin (in h) during the settle: still water, whose particles creep; the run's
#: skin is sized for its piston (wavegym.plan.neighbour_skin)
SETTLE_NEIGHBOUR_SKIN = 0.1


class SPHTank(WaveModel):
    """A 2-D weakly compressible delta-SPH tank with a piston at x = 0.

    Parameters
    ----------
    config : SPHConfig
        Geometry, probes and numerics (validated there).
    motion : object with position(t), velocity(t), optional
        Piston motion for t >= 0; at rest if omitted.
    backend : "cpu", "cuda" (the CUDA twin in :mod:`wavegym.sph.gpu`, state on the
        device; a clear BackendUnavailable error without a GPU) or "auto" (the
        GPU where there is one, else the CPU with a RuntimeWarning saying so).
    cache_dir : where settled still-water states are kept (npz, keyed by the
        configuration and the solver's code); None for the user cache dir,
        False to never touch the disk.
    """

    tier = "sph"

    def __init__(self, config: SPHConfig, motion: Optional[Motion] = None, backend: str = "cpu",
                 cache_dir=None):
        super().__init__(config.probes, config.depth, config.output_dt)
        self.backend = resolve_backend(backend)
        self.config = cfg = config
        self.cache_dir = None if cache_dir is False else Path(cache_dir) if cache_dir else user_cache_dir()
        self.motion: Motion = motion if motion is not None else StillPiston()
        self.h = cfg.h
        self.alpha_d = alpha_d_2d(cfg.h)
        self.diffusion_code = DIFFUSION_CODES[cfg.diffusion] if cfg.delta != 0.0 else NO_DIFFUSION
        self.mass = particle_mass(cfg)
        self.constants = Constants(
            mass=float(self.mass), h=float(self.h), alpha_d=float(self.alpha_d), rho0=float(cfg.rho0),
            c0=float(cfg.c0), B=float(cfg.B), gamma=float(cfg.gamma), alpha=float(cfg.alpha),
            delta=float(cfg.delta), diffusion=int(self.diffusion_code), g=float(cfg.gravity),
            nu=float(cfg.laminar_nu))

        x, z, kind = build_particles(cfg, cfg.piston_travel)
        self.n_fluid = int(np.count_nonzero(kind == FLUID))
        rho = hydrostatic_density(np.where(kind == FLUID, z, np.maximum(z, 0.0)), cfg)

        # the neighbour grid: covers everything a particle may reach
        self.reach = CELL_REACH
        self.cell = 2.0 * self.h / self.reach
        nl = cfg.boundary_layers
        self.xmin = -cfg.piston_travel - (nl + 1) * cfg.dp - self.cell
        xmax = cfg.length + (nl + 1) * cfg.dp + self.cell
        self.zmin = -(nl + 1) * cfg.dp - self.cell
        zmax = cfg.top + max(cfg.depth, 2 * self.cell)
        self.ncx = int(math.ceil((xmax - self.xmin) / self.cell))
        self.ncz = int(math.ceil((zmax - self.zmin) / self.cell))
        self.inv_cell = 1.0 / self.cell
        shape = Grid(None, float(self.xmin), float(self.zmin), float(self.inv_cell), self.ncx, self.ncz, self.reach)
        # probes: an elevation gauge reads the fluid fraction on heights dp/4 apart
        self._dz_probe = cfg.dp / 4.0
        n_heights = int(math.ceil((cfg.top + cfg.depth) / self._dz_probe)) + 2
        #: the particle arrays and the kernels of the backend
        self.solver = solver_class(self.backend)(x.astype(np.float64), z.astype(np.float64), rho, kind, shape,
                                                 self.constants, n_heights)
        if cfg.velocity_filter > 0.0:
            self.solver.set_velocity_filter(cfg.velocity_filter)
        self._set_list_skin(cfg.neighbour_skin)
        #: interaction passes so far (the benchmark reports them per step)
        self.force_evaluations = 0
        #: a coupled window's generation zone: ``relaxation_source(x, z, t)`` -> target (u, w) at the
        #: fluid particles (x, z) of the zone at tank time t (wavegym.models.coupled sets it)
        self.relaxation_source = None
        self._relax_next = -math.inf
        if cfg.relaxation_length > 0:
            self.solver.allocate_targets()

        self._t = 0.0
        self._steps = 0
        self._piston_x = 0.0
        self.dt_last = 0.0
        self.dt_ref = cfg.cfl * self.h / cfg.c0
        self.settled = False
        self.settle_steps = 0
        self.max_density_variation = 0.0
        self.leaked = 0
        #: what went wrong without stopping the run (compressibility beyond 1 %);
        #: cleared by reset(), while the RuntimeWarning is raised once per tank
        self.warnings: list[str] = []
        self._warned = False
        self._settled_state = None
        #: the piston table of a settle (the piston stays where it is)
        self._still_table = PistonTable(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), QUADRATIC)
        self._sort()

    # --- the particle arrays (the solver's: host arrays on the CPU, device arrays on a GPU) --------
    x = property(lambda self: self.solver.x, doc="x of every particle, in the solver's (cell-sorted) order")
    z = property(lambda self: self.solver.z)
    u = property(lambda self: self.solver.u)
    w = property(lambda self: self.solver.w)
    rho = property(lambda self: self.solver.rho)
    kind = property(lambda self: self.solver.kind)
    pid = property(lambda self: self.solver.pid)

    # --- WaveModel contract -------------------------------------------------
    @property
    def time(self) -> float:
        return self._t

    @property
    def steps(self) -> int:
        return self._steps

    @property
    def n_particles(self) -> int:
        return int(self.x.shape[0])

    @property
    def piston_position(self) -> float:
        return self._piston_x

    def set_motion(self, motion: Motion) -> None:
        if not (hasattr(motion, "position") and hasattr(motion, "velocity")):
            raise TypeError("motion must have position(t) and velocity(t)")
        self.motion = motion

    def reset(self) -> None:
        if not self.settled:
            self.settle()
        self._restore(self._settled_state)
        self._t = 0.0
        self._steps = 0
        self._piston_x = 0.0
        self._relax_next = -math.inf
        self.max_density_variation = 0.0
        self.warnings = []
        self.recorder.clear()

    def advance(self, t_end: float) -> None:
        if not self.settled:
            self.settle()
        if self.recorder.n == 0:
            self._sample()
        while self._t < t_end - 1e-12:
            t_next = self.next_sample_time()
            target = min(t_end, t_next)
            self._run(target, moving=True)
            if self._t >= t_next - 1e-12:
                self._t = max(self._t, t_next)
                self._sample()

    # --- settling -------------------------------------------------------------
    def settle_key(self) -> str:
        d = self.config.to_dict()
        d.pop("probes")
        d.pop("output_dt")
        blob = json.dumps({"config": d, "code": code_fingerprint(), "threads_independent": True},
                          sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:24]

    def settle(self) -> None:
        """Let still water relax for settle_time with the piston held at rest:
        velocities relaxed, then free, then relaxed again (``SPHConfig.settle_phases``).

        The settled state is kept in memory (so reset() is cheap) and on disk
        (npz without pickles) under a key of the configuration and the code.
        """
        path = None
        if self.cache_dir is not None:
            path = self.cache_dir / "settled" / f"{self.settle_key()}.npz"
            state = self._load_state(path)
            if state is not None:
                self._restore(state)
                self._settled_state = state
                self.settled = True
                self.settle_steps = 0
                return
        cfg = self.config
        motion, self.motion = self.motion, StillPiston()
        self._t = -cfg.settle_time
        t_end = self._t
        phases = cfg.settle_phases()
        try:
            self._set_smoothing(cfg.settle_h)
            # still water barely moves: the run's skin is sized for its piston
            self._set_list_skin(min(cfg.neighbour_skin, SETTLE_NEIGHBOUR_SKIN))
            self._set_sound_speed(cfg.settle_c0)
            for k, (duration, beta) in enumerate(phases):
                if k == len(phases) - 1:
                    self._set_sound_speed(cfg.c0)
                t_end += duration
                chunk = max(1, SETTLE_CALL_PARTICLE_STEPS // self.n_particles)
                while self._t < t_end - 1e-12:
                    self._run(t_end, moving=False, relax=beta, max_steps=chunk)
        finally:
            self.motion = motion
            self._set_sound_speed(cfg.c0)
            self._set_smoothing(cfg.h)
            self._set_list_skin(cfg.neighbour_skin)
        self.settle_steps = self._steps
        self.max_density_variation = 0.0  # the settle's, at its own sound speed, is not the run's
        self._t = 0.0
        self._steps = 0
        rest = np.zeros(self.n_particles)
        self.solver.write({"u": rest, "w": rest})
        self._settled_state = self._snapshot()
        # go on from the state exactly as a later run loads it from the cache (sorted afresh, no
        # neighbour list kept): a run that settled and one that loaded the state give the same bits
        self._restore(self._settled_state)
        self.settled = True
        if path is not None:
            self._save_state(path, self._settled_state)

    def settled_state_cached(self) -> bool:
        """Whether :meth:`settle` will take its state from the cache (no steps)."""
        if self.settled or self.cache_dir is None:
            return False
        return self._load_state(self.cache_dir / "settled" / f"{self.settle_key()}.npz") is not None

    def _set_sound_speed(self, c0: float) -> None:
        """Step with the sound speed c0 from now on (a settle's cheaper phases): B = rho0 c0^2 /
        gamma, and every density mapped to the one that gives the same pressure under it."""
        C = self.solver.constants
        if c0 == C.c0:
            return
        B = self.config.rho0 * c0 * c0 / C.gamma
        p = C.B * ((self.solver.snapshot()["rho"] / C.rho0) ** C.gamma - 1.0)
        self.solver.write({"rho": C.rho0 * np.maximum(1.0 + p / B, 1e-6) ** (1.0 / C.gamma)})
        self.solver.constants = C._replace(c0=float(c0), B=float(B))

    def _set_smoothing(self, h: float) -> None:
        """Step with the smoothing length h from now on (a settle at ``settle_coefh``; the neighbour
        grid, sized for the run's h, covers any shorter one)."""
        if h == self.h:
            return
        self.h = h
        self.solver.constants = self.solver.constants._replace(h=float(h), alpha_d=float(alpha_d_2d(h)))

    def _set_list_skin(self, skin: float) -> None:
        """Keep the pair loop's neighbour list with a skin of ``skin`` times the present h (where it keeps one)."""
        self.solver.set_neighbour_skin(skin * self.h)

    def _snapshot(self) -> dict:
        """Host copies of the particle state (x, z, u, w, rho, kind, pid) in the solver's order."""
        return self.solver.snapshot()

    def _restore(self, state: dict) -> None:
        self.solver.write(state)
        self._sort()

    def _save_state(self, path: Path, state: dict) -> None:
        """Write the state atomically: a temporary file of this writer's own, then a rename
        (concurrent writers of one key each rename a whole file; readers never see half of one)."""
        tmp = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = temp_beside(path, suffix=".tmp.npz")
            with os.fdopen(fd, "wb") as f:
                np.savez(f, key=np.array(self.settle_key()), **state)
            os.replace(tmp, path)
            tmp = None
        except OSError:
            pass  # a cache that cannot be written only costs time
        finally:
            if tmp is not None:  # failed, or interrupted (Ctrl-C): leave no temporary file behind
                try:
                    os.unlink(tmp)
                except OSError:
                    pass

    def _load_state(self, path: Path):
        """The cached state if it is whole, of this configuration and code, and consistent
        with the tank just built (:meth:`_state_problem`); else None (the caller settles again)."""
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as f:
                if str(f["key"]) != self.settle_key():
                    return None
                state = {k: f[k].copy() for k in STATE_DTYPES}
        except Exception:
            return None
        n = self.n_particles
        for k, v in state.items():
            if v.shape != (n,) or v.dtype != STATE_DTYPES[k] or (v.dtype.kind == "f" and not np.all(np.isfinite(v))):
                return None
        if self._state_problem(state) is not None:
            return None
        return state

    def _state_problem(self, state: dict) -> Optional[str]:
        """What makes a loaded settled state unusable for this tank, or None: every particle id
        once; kinds as built, by id; boundary particles exactly where the build puts them; fluid
        inside the tank; densities within the divergence limit; speeds below the sound speed."""
        cfg = self.config
        fresh = self._snapshot()
        order_new = np.argsort(fresh["pid"])
        order_old = np.argsort(state["pid"])
        if not np.array_equal(state["pid"][order_old], fresh["pid"][order_new]):
            return "particle ids differ"
        kind_new, kind_old = fresh["kind"][order_new], state["kind"][order_old]
        if not np.array_equal(kind_old, kind_new):
            return "particle kinds differ"
        wall = kind_new != FLUID
        for k in ("x", "z"):
            if not np.array_equal(state[k][order_old][wall], fresh[k][order_new][wall]):
                return "boundary particles moved"
        fluid = ~wall
        x, z = state["x"][order_old][fluid], state["z"][order_old][fluid]
        if np.any(x < -cfg.piston_travel) or np.any(x > cfg.length) or np.any(z < 0) or np.any(z > cfg.top):
            return "fluid outside the tank"
        if np.any(np.abs(state["rho"][order_old][fluid] / cfg.rho0 - 1.0) > cfg.max_density_ratio):
            return "density beyond the divergence limit"
        if np.any(np.hypot(state["u"], state["w"]) > cfg.c0):
            return "speeds beyond the sound speed"
        return None

    # --- one time step --------------------------------------------------------
    def _sort(self, defer: bool = False) -> None:
        """Reorder the particles by cell; with ``defer`` the solver may report particles
        off the grid with the step's limits (one transfer on a GPU)."""
        outside = self.solver.sort(defer)
        if outside:
            self._raise_outside(outside)

    def _raise_outside(self, outside) -> None:
        raise SimulationDiverged(f"{int(outside)} particles left the domain (or became NaN)", self._steps, self._t)

    def _interact(self) -> None:
        self.force_evaluations += 1
        self.solver.interact()

    def _piston_table(self, t0: float, t1: float) -> PistonTable:
        """The piston's motion over [t0, t1] as the loop reads it: the knots of a motion
        that has exact quadratic segments (the env's ControlledMotion), else positions
        and velocities every HERMITE_DT s for cubic Hermite interpolation."""
        segments = getattr(self.motion, "quadratic_segments", None)
        if segments is not None:
            kt, kx, kv, ka = segments()
            if kt.shape[0]:
                return PistonTable(kt, kx, kv, ka, QUADRATIC)
            held = np.array([float(self.motion.position(t0))])
            return PistonTable(np.array([t0]), held, np.zeros(1), np.zeros(1), QUADRATIC)
        ts = np.linspace(t0, t1, max(1, int(math.ceil((t1 - t0) / HERMITE_DT))) + 1)
        try:
            xs = np.asarray(self.motion.position(ts), dtype=np.float64)
            vs = np.asarray(self.motion.velocity(ts), dtype=np.float64)
            if xs.shape != ts.shape or vs.shape != ts.shape:
                raise ValueError("not vectorised")
        except (TypeError, ValueError):  # a motion of scalar times only
            xs = np.array([float(self.motion.position(t)) for t in ts])
            vs = np.array([float(self.motion.velocity(t)) for t in ts])
        return PistonTable(ts, np.ascontiguousarray(xs), np.ascontiguousarray(vs), vs, HERMITE)

    def _run(self, t_target: float, moving: bool, relax: float = 0.0, max_steps: int = 2 ** 62) -> None:
        """Time steps until t_target (or max_steps of them): the piston follows the motion
        (``moving``) or stays where it is with every velocity relaxed at the rate
        ``relax`` (settling).  Raises SimulationDiverged (or ValueError for a piston
        beyond its travel) with the state as it was at the start of the failing step."""
        cfg = self.config
        if moving:
            damp_x1 = cfg.length
            damp_x0 = cfg.length - cfg.damping_length if cfg.damping_length > 0 else cfg.length + 1.0
            beta = cfg.damping_beta
            # a step is at most cfl h / c0 = dt_ref long: the table need not reach further
            t_table = min(t_target, self._t + max_steps * self.dt_ref) if max_steps < 2 ** 40 else t_target
            table = self._piston_table(self._t, max(t_table, self._t))
        else:
            # settling: relax every velocity at the rate relax (the sponge at full strength everywhere)
            damp_x0, damp_x1, beta = self.xmin - 2.0, self.xmin - 1.0, relax
            table = self._still_table
        c0 = self.solver.constants.c0
        L = LoopConstants(float(cfg.cfl), float(self.h), float(c0), float(cfg.min_dt_fraction * self.h * cfg.cfl / c0),
                          float(cfg.max_density_ratio),
                          int(moving), float(cfg.piston_travel), float(damp_x0), float(damp_x1), float(beta))
        if moving and cfg.relaxation_length > 0:
            # a coupled window's generation zone relaxes after every step, in the loop; the loop
            # returns at each refresh of its targets, which this relaxes (_relax)
            L = L._replace(relax_x1=float(cfg.relaxation_length), relax_rate=float(cfg.relaxation_rate))
            done = 0
            while self._t < t_target - 1e-12 and done < max_steps:
                s0 = self._steps
                self._advance(L._replace(relax_until=float(self._relax_next)), table, t_target, max_steps - done)
                done += self._steps - s0
                if self._steps > s0 and self._t >= self._relax_next - 1e-12:
                    self._relax(self.dt_last)
        else:
            self._advance(L, table, t_target, max_steps)

    def _advance(self, L: LoopConstants, table: PistonTable, t_target: float, max_steps: int) -> None:
        r = self.solver.advance(L, table, self._t, t_target, self._steps, self._piston_x, max_steps)
        self.force_evaluations += int(r.evaluations)
        self._t, self._steps, self._piston_x = float(r.t), int(r.steps), float(r.piston_x)
        self.max_density_variation = max(self.max_density_variation, float(r.max_density))
        if r.done and r.status != PISTON_TRAVEL:
            self.dt_last = float(r.dt_last)
        if r.status != OK:
            self._stopped(r)

    def _stopped(self, r) -> None:
        """Raise what stopped a run of steps."""
        cfg = self.config
        if r.status == OUTSIDE:
            self._raise_outside(r.value)
        if r.status == NOT_FINITE:
            raise SimulationDiverged(f"NaN/inf in {int(r.value)} particles' state", self._steps, self._t)
        if r.status == DENSITY:
            raise SimulationDiverged(
                f"density deviates {100 * r.value:.1f} % from rho0 (limit {100 * cfg.max_density_ratio:.0f} %)",
                self._steps, self._t)
        if r.status == DT_COLLAPSE:
            raise SimulationDiverged(f"time step collapsed to {r.value:.3e} s", self._steps, self._t)
        if r.status == PISTON_TRAVEL:
            raise ValueError(
                f"piston position {r.value:.4f} m at t = {self._t + r.dt_last:.3f} s is beyond the tank's "
                f"piston_travel {cfg.piston_travel} m (or not finite)")
        raise RuntimeError(f"unknown stop {r.status}")

    def _step(self, t_target: float, moving: bool, relax: float = 0.0) -> None:
        """One time step toward t_target."""
        self._run(t_target, moving, relax, max_steps=1)

    def _relax(self, dt: float) -> None:
        """The generation zone after the step: targets refreshed every relaxation_refresh s (evaluated
        half an interval ahead, so they lag by none on average), then the relaxation over dt."""
        cfg = self.config
        if self.relaxation_source is None:
            raise RuntimeError("the tank has a generation zone (relaxation_length > 0) but no relaxation_source")
        if self._t >= self._relax_next - 1e-12:
            ids, x, z = self.solver.zone_particles(cfg.relaxation_length)
            u, w = self.relaxation_source(x, z, self._t + 0.5 * cfg.relaxation_refresh)
            self.solver.set_targets(ids, u, w)
            self._relax_next = self._t + cfg.relaxation_refresh
        self.solver.relax(cfg.relaxation_length, cfg.relaxation_rate, dt)

    # --- probes ---------------------------------------------------------------
    def read_probes(self) -> np.ndarray:
        """Current probe readings: eta (m) for elevation gauges, gauge pressure (Pa)."""
        cfg = self.config
        self._sort()  # probes need the cell list of the current positions
        out = np.empty(len(self.probes))
        for j, p in enumerate(self.probes):
            if p.kind == "elevation":
                zs = self.solver.surface(p.x, self._dz_probe)
                out[j] = (zs if zs >= 0 else 0.0) - cfg.depth
            else:
                out[j] = self.sensor_pressure(p.x, p.z)
        if not np.all(np.isfinite(out)):
            raise SimulationDiverged("probe reading is not finite", self._steps, self._t)
        return out

    def bed_height(self, x: float) -> float:
        """Height of the bed under x: an obstacle's top over its length, else the bottom (z = 0)."""
        o = self.config.obstacle
        return float(o.height) if o is not None and o.x0 <= x <= o.x1 else 0.0

    def bed_sensor_standoff(self, x: float) -> float:
        """How far above the bed under x a bed sensor reads the field (BED_SENSOR_STANDOFF_H)."""
        cfg = self.config
        return min(BED_SENSOR_STANDOFF_H * cfg.h, 0.5 * (cfg.depth - self.bed_height(x)))

    def sensor_pressure(self, x: float, z: float, standoff: float | None = None) -> float:
        """Gauge pressure a sensor at (x, z) reads.  Within ``standoff`` (metres; the tank's
        :meth:`bed_sensor_standoff` unless given) of a bed it is read at s above the bed, where
        the fluid's kernel sum holds no boundary particle, and carried down
        with the bed's own conditions: dp/dz = -rho0 g (no vertical acceleration on a flat bed) and
        a dynamic pressure that is harmonic (linear potential flow: d2/dz2 = -d2/dx2), so
        p(z) = p(s) + rho0 g (s - z) + (s^2 - z'^2) / 2 d2p/dx2 at s, z' = z - bed; the error is
        O((k s)^4), 0.1 % at k s = 0.4."""
        cfg = self.config
        bed = self.bed_height(x)
        s = self.bed_sensor_standoff(x) if standoff is None else float(standoff)
        if z - bed >= s or z < bed - 1e-9:
            return self.solver.pressure(x, z)
        zs = bed + s
        p_s = self.solver.pressure(x, zs)
        curvature = 0.0
        # the curvature's stencil is as wide as the flat bed and the tank allow, up to CURVATURE_STENCIL_DEPTHS
        # depths: its term is (k s)^2/2 of the dynamic pressure, while the particle-scale pattern the wave sweeps
        # past each read point enters it as (s / dx)^2 of its size
        dx = CURVATURE_STENCIL_DEPTHS * cfg.depth
        while dx >= s and not (x - dx > self._piston_x + s and x + dx < cfg.length - s
                               and self.bed_height(x - dx) == bed == self.bed_height(x + dx)
                               and not self._bed_changes_between(x - dx, x + dx)):
            dx *= 0.5
        if dx >= s:
            curvature = (self.solver.pressure(x - dx, zs) - 2.0 * p_s + self.solver.pressure(x + dx, zs)) / dx ** 2
        zb = z - bed
        return p_s + cfg.rho0 * cfg.gravity * (zs - z) + 0.5 * (s * s - zb * zb) * curvature

    def _bed_changes_between(self, x0: float, x1: float) -> bool:
        """Whether an obstacle's face lies strictly between x0 and x1."""
        o = self.config.obstacle
        return o is not None and (x0 < o.x0 < x1 or x0 < o.x1 < x1)

    def _sample(self) -> None:
        self.recorder.append(self.recorder.n * self.output_dt, self.read_probes())
        self.leaked = self.solver.leaked(self._piston_x, self.config.length)
        cfg = self.config
        # the still water's compression at the bed, from the equation of state: 1/coefsound^2 to first order
        hydrostatic = (1.0 + cfg.gamma * cfg.gravity * cfg.depth / cfg.c0 ** 2) ** (1.0 / cfg.gamma) - 1.0
        # the still water's own compression must be small (it lowers the surface by about h g h / 2 c0^2), and
        # what the flow adds to it as well
        too_stiff = hydrostatic > COMPRESSIBILITY_WARNING
        if (too_stiff or self.max_density_variation > COMPRESSIBILITY_WARNING + hydrostatic) and not self.warnings:
            what = (f"the still water's own compression at the bed ({100 * hydrostatic:.2g} %) is beyond the "
                    f"{100 * COMPRESSIBILITY_WARNING:.0f} % of weak compressibility" if too_stiff else
                    f"more than the {100 * COMPRESSIBILITY_WARNING:.0f} % of weak compressibility beyond the still "
                    f"water's {100 * hydrostatic:.2g} % at the bed")
            msg = (f"density deviated {100 * self.max_density_variation:.1f} % from rho0 (by t = {self._t:.3f} s), "
                   f"{what}: pressures are not trustworthy; raise coefsound (now {cfg.coefsound:g}) or lower cfl "
                   f"(now {cfg.cfl:g})")
            self.warnings.append(msg)
            if not self._warned:  # an environment resetting a thousand times says it once
                self._warned = True
                warnings.warn(msg, RuntimeWarning, stacklevel=3)

    # --- inspection -------------------------------------------------------------
    def particles(self) -> dict:
        """Copies of the particle state, ordered by particle id."""
        s = self._snapshot()
        order = np.argsort(s["pid"])
        cfg = self.config
        rho = s["rho"][order]
        kind = s["kind"][order]
        return {
            "id": s["pid"][order], "x": s["x"][order], "z": s["z"][order],
            "u": s["u"][order], "w": s["w"][order],
            "rho": rho, "p": cfg.B * ((rho / cfg.rho0) ** cfg.gamma - 1.0),
            "kind": kind, "fluid": kind == FLUID,
        }

    def synchronize(self) -> None:
        """Wait for the backend (a GPU runs ahead of the host)."""
        self.solver.synchronize()

    def memory_bytes(self) -> int:
        """Memory of the particle and grid arrays (device memory on a GPU)."""
        return self.solver.memory_bytes()
