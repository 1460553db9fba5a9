"""SPHTank: the 2-D delta-SPH piston wave tank behind the WaveModel interface.

The tank owns the particle arrays and sequences the backend's kernels; the
physics lives in :mod:`wavegym.sph.kernels` (shared) and the loops in
:mod:`wavegym.sph.cpu` (or its CUDA twin).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import warnings
from pathlib import Path
from typing import Optional

import numba
import numpy as np

from .. import __version__
from ..errors import SimulationDiverged
from ..models.base import Motion, WaveModel
from . import cpu as C
from .config import SPHConfig
from .geometry import FLUID, build_particles, hydrostatic_density, particle_mass
from .kernels import alpha_d_2d

_FLOAT_STATE = ("x", "z", "u", "w", "rho")


#: |rho/rho0 - 1| beyond this breaks the weakly compressible assumption (the
#: usual 1 % rule: coefsound too small, or a violent impact); the tank then
#: keeps a message in ``SPHTank.warnings`` (per run) and warns (once per tank)
COMPRESSIBILITY_WARNING = 0.01


def code_fingerprint() -> str:
    """Hash of the solver's source, so cached settled states go stale with the code."""
    h = hashlib.sha256(__version__.encode())
    here = Path(__file__).parent
    for name in ("kernels.py", "cpu.py", "geometry.py", "config.py", "tank.py"):
        h.update((here / name).read_bytes())
    return h.hexdigest()[:16]


def default_cache_dir() -> Path:
    root = os.environ.get("WAVEGYM_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "wavegym")
    return Path(root)


class _AtRest:
    def position(self, t):
        return 0.0 * np.asarray(t, dtype=float)

    def velocity(self, t):
        return 0.0 * np.asarray(t, dtype=float)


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
    #: the namespace of the kernels this tank sequences (cpu.py; gpu.py's twin for CUDA)
    _kernels = C
    _backend_name = "cpu"

    def __new__(cls, config=None, motion=None, backend: str = "cpu", cache_dir=None):
        if cls is SPHTank and backend != "cpu":
            from .backends import resolve_backend

            if resolve_backend(backend) == "cuda":
                from .gpu import CudaSPHTank

                cls = CudaSPHTank
        return super().__new__(cls)

    def __init__(self, config: SPHConfig, motion: Optional[Motion] = None, backend: str = "cpu",
                 cache_dir=None):
        super().__init__(config.probes, config.depth, config.output_dt)
        if backend not in ("cpu", "cuda", "auto"):
            raise ValueError(f"backend must be one of cpu, cuda, auto, got {backend!r}")
        if backend == "cuda" and self._backend_name != "cuda":
            raise ValueError(f"{type(self).__name__} runs on the CPU; backend='cuda' is SPHTank(...)'s CudaSPHTank")
        self.config = cfg = config
        self.backend = self._backend_name
        self.cache_dir = None if cache_dir is False else Path(cache_dir) if cache_dir else default_cache_dir()
        self.motion: Motion = motion if motion is not None else _AtRest()
        self.h = cfg.h
        self.alpha_d = alpha_d_2d(cfg.h)
        self.diffusion_code = {"none": 0, "molteni": 1, "fourtakas": 2}[cfg.diffusion]
        if cfg.delta == 0.0:
            self.diffusion_code = 0

        x, z, kind = build_particles(cfg, cfg.piston_travel)
        self.mass = particle_mass(cfg)
        n = x.shape[0]
        self.n_fluid = int(np.count_nonzero(kind == FLUID))
        self.x, self.z = x.astype(np.float64), z.astype(np.float64)
        self.u = np.zeros(n)
        self.w = np.zeros(n)
        self.rho = hydrostatic_density(np.where(kind == FLUID, z, np.maximum(z, 0.0)), cfg)
        self.kind = kind.astype(np.int8)
        self.pid = np.arange(n, dtype=np.int64)
        # scratch and rates
        self.x0, self.z0, self.u0, self.w0, self.r0 = (np.empty(n) for _ in range(5))
        self.ax, self.az, self.drho, self.visc = (np.zeros(n) for _ in range(4))
        #: interaction passes so far (the benchmark reports them per step)
        self.force_evaluations = 0
        self.p_rho, self.csound, self.inv_rho = np.zeros(n), np.zeros(n), np.zeros(n)
        self.cid = np.empty(n, np.int64)
        self.perm = np.empty(n, np.int64)
        self._iscratch = np.empty(n, np.int64)
        self._kscratch = np.empty(n, np.int8)

        # neighbour grid: cells of side 2h covering everything a particle may reach
        # cells of side h with a reach of 2 cells test ~25 h^2 of candidates per
        # particle instead of the 36 h^2 of 2h cells: fewer rejected pairs
        self.reach = int(os.environ.get("WAVEGYM_CELL_REACH", "2"))
        self.cell = 2.0 * self.h / self.reach
        nl = cfg.boundary_layers
        self.xmin = -cfg.piston_travel - (nl + 1) * cfg.dp - self.cell
        xmax = cfg.length + (nl + 1) * cfg.dp + self.cell
        self.zmin = -(nl + 1) * cfg.dp - self.cell
        zmax = cfg.top + max(cfg.depth, 2 * self.cell)
        self.ncx = int(math.ceil((xmax - self.xmin) / self.cell))
        self.ncz = int(math.ceil((zmax - self.zmin) / self.cell))
        self.inv_cell = 1.0 / self.cell
        self.cell_start = np.zeros(self.ncx * self.ncz + 1, np.int64)
        self._cursor = np.zeros(self.ncx * self.ncz, np.int64)
        self.n_chunks = max(1, 4 * numba.get_num_threads())
        self._limits = np.zeros((self.n_chunks, 4))
        # probe scratch
        self._dz_probe = cfg.dp / 4.0
        self._frac = np.zeros(int(math.ceil((cfg.top + cfg.depth) / self._dz_probe)) + 2)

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
        self._backend_init()
        self._sort()

    def _backend_init(self) -> None:
        """Move the arrays to where the backend computes (nothing to do on the CPU)."""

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
        self.max_density_variation = 0.0
        self.warnings = []
        self.recorder.clear()

    def advance(self, t_end: float) -> None:
        if not self.settled:
            self.settle()
        if self.recorder.n == 0:
            self._sample()
        cfg = self.config
        while self._t < t_end - 1e-12:
            t_next = self.next_sample_time()
            target = min(t_end, t_next)
            self._step(target, moving=True)
            if self._t >= t_next - 1e-12:
                self._t = max(self._t, t_next)
                self._sample()
        del cfg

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
        motion, self.motion = self.motion, _AtRest()
        self._t = -self.config.settle_time
        t_end = self._t
        try:
            for duration, beta in self.config.settle_phases():
                t_end += duration
                while self._t < t_end - 1e-12:
                    self._step(t_end, moving=False, relax=beta)
        finally:
            self.motion = motion
        self.settle_steps = self._steps
        self._t = 0.0
        self._steps = 0
        self.u[:] = 0.0
        self.w[:] = 0.0
        self._settled_state = self._snapshot()
        self.settled = True
        if path is not None:
            self._save_state(path, self._settled_state)

    def _snapshot(self) -> dict:
        return {k: getattr(self, k).copy() for k in _FLOAT_STATE + ("kind", "pid")}

    def _restore(self, state: dict) -> None:
        for k, v in state.items():
            getattr(self, k)[:] = v
        self._sort()

    def _save_state(self, path: Path, state: dict) -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp.npz")
            np.savez(tmp, key=np.array(self.settle_key()), **state)
            os.replace(tmp, path)
        except OSError:
            pass  # a cache that cannot be written only costs time

    def _load_state(self, path: Path):
        """The cached state if it is whole, of this configuration and code; else None."""
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as f:
                if str(f["key"]) != self.settle_key():
                    return None
                state = {k: f[k].copy() for k in _FLOAT_STATE + ("kind", "pid")}
        except Exception:
            return None
        n = self.x.shape[0]
        for k, v in state.items():
            if v.shape != (n,) or (v.dtype.kind == "f" and not np.all(np.isfinite(v))):
                return None
        if state["kind"].dtype != np.int8 or int(np.count_nonzero(state["kind"] == FLUID)) != self.n_fluid:
            return None
        return state

    # --- one time step --------------------------------------------------------
    def _sort(self) -> None:
        outside = C.cell_ids(self.x, self.z, self.xmin, self.zmin, self.inv_cell, self.ncx, self.ncz, self.cid)
        if outside:
            raise SimulationDiverged(f"{outside} particles left the domain (or became NaN)", self._steps, self._t)
        C.counting_sort(self.cid, self.ncx * self.ncz, self.cell_start, self._cursor, self.perm)
        tmp = self.x0  # x0..r0 are free between steps: use them as gather scratch
        for name in _FLOAT_STATE:
            arr = getattr(self, name)
            C.gather(arr, self.perm, tmp)
            setattr(self, name, tmp)
            tmp = arr
        self.x0 = tmp
        C.gather(self.pid, self.perm, self._iscratch)
        self.pid, self._iscratch = self._iscratch, self.pid
        C.gather(self.kind, self.perm, self._kscratch)  # no temporary per step
        self.kind, self._kscratch = self._kscratch, self.kind

    def _interact(self) -> None:
        cfg = self.config
        K = self._kernels
        self.force_evaluations += 1
        K.equation_of_state(self.rho, cfg.rho0, cfg.B, cfg.gamma, cfg.c0, self.p_rho, self.csound, self.inv_rho)
        K.interact(self.x, self.z, self.u, self.w, self.rho, self.p_rho, self.csound, self.inv_rho, self.kind,
                   self.cell_start, self.xmin, self.zmin, self.inv_cell, self.ncx, self.ncz, self.reach,
                   self.mass, self.h, self.alpha_d, cfg.rho0, cfg.c0,
                   cfg.alpha, cfg.delta, self.diffusion_code, cfg.gravity,
                   self.ax, self.az, self.drho, self.visc)

    def _limits_check(self):
        C.step_limits(self.ax, self.az, self.drho, self.rho, self.visc, self.kind,
                      self.config.rho0, self.n_chunks, self._limits)
        lim = self._limits
        return self._judge_limits(lim[:, 3].sum(), lim[:, 0].max(), lim[:, 1].max(), lim[:, 2].max())

    def _judge_limits(self, bad, amax2, vmax, dmax):
        """SimulationDiverged on NaN or density out of range; else (max |a|, max viscous rate)."""
        if bad > 0:
            raise SimulationDiverged(f"NaN/inf in {int(bad)} particles' state", self._steps, self._t)
        amax = math.sqrt(amax2)
        if dmax > self.config.max_density_ratio:
            raise SimulationDiverged(
                f"density deviates {100 * dmax:.1f} % from rho0 (limit {100 * self.config.max_density_ratio:.0f} %)",
                self._steps, self._t)
        self.max_density_variation = max(self.max_density_variation, dmax)
        return amax, vmax

    def _step(self, t_target: float, moving: bool, relax: float = 0.0) -> None:
        cfg = self.config
        if self._steps % cfg.sort_every == 0:
            self._sort()
        self._interact()
        amax, vmax = self._limits_check()
        h = self.h
        dt_f = math.sqrt(h / amax) if amax > 0 else math.inf
        dt_cv = h / (cfg.c0 + vmax)
        dt = cfg.cfl * min(dt_f, dt_cv)
        if dt < cfg.min_dt_fraction * self.dt_ref:
            raise SimulationDiverged(f"time step collapsed to {dt:.3e} s", self._steps, self._t)
        remaining = t_target - self._t
        if dt > remaining:
            dt = remaining
        elif dt > 0.5 * remaining:
            dt = 0.5 * remaining  # two even steps rather than one full and one sliver
        t0 = self._t
        if moving:
            xh = float(self.motion.position(t0 + 0.5 * dt))
            uh = float(self.motion.velocity(t0 + 0.5 * dt))
            x1 = float(self.motion.position(t0 + dt))
            u1 = float(self.motion.velocity(t0 + dt))
            if not (abs(x1) <= cfg.piston_travel):
                raise ValueError(
                    f"piston position {x1:.4f} m at t = {t0 + dt:.3f} s is beyond the tank's piston_travel "
                    f"{cfg.piston_travel} m (or not finite)")
        else:
            xh = x1 = self._piston_x
            uh = u1 = 0.0
        if moving:
            damp_x1 = cfg.length
            damp_x0 = cfg.length - cfg.damping_length if cfg.damping_length > 0 else cfg.length + 1.0
            beta = cfg.damping_beta
        else:
            # settling: relax every velocity at the rate relax (the sponge at full
            # strength everywhere)
            damp_x0, damp_x1, beta = self.xmin - 2.0, self.xmin - 1.0, relax
        K = self._kernels
        if cfg.scheme == "symplectic":
            K.predictor(self.x, self.z, self.u, self.w, self.rho, self.kind, self.ax, self.az, self.drho,
                        self.x0, self.z0, self.u0, self.w0, self.r0, 0.5 * dt, xh - self._piston_x, uh, cfg.rho0)
            self._interact()
            K.corrector(self.x, self.z, self.u, self.w, self.rho, self.kind, self.ax, self.az, self.drho,
                        self.x0, self.z0, self.u0, self.w0, self.r0, dt, x1 - xh, u1, cfg.rho0,
                        damp_x0, damp_x1, beta)
        else:
            # the start-of-step evaluation cannot be reused from the last step's end:
            # those rates pair the half-step velocity with the half-step density, and
            # kicking both with them is forward Euler on the acoustic mode (measured:
            # the dam break diverged at step 645).  DualSPHysics' one-evaluation Verlet
            # (leapfrog over 2 dt, a first-order step every 40) diverged at step 396 on
            # still water and the dam break at CFL 0.25, and still grew at CFL 0.1
            K.verlet_kick_drift(self.x, self.z, self.u, self.w, self.rho, self.kind, self.ax, self.az,
                                self.drho, dt, x1 - self._piston_x, u1, cfg.rho0)
            self._interact()
            K.verlet_kick(self.u, self.w, self.rho, self.kind, self.x, self.ax, self.az, self.drho, dt,
                          cfg.rho0, damp_x0, damp_x1, beta)
        self._piston_x = x1
        self._t = t0 + dt
        self._steps += 1
        self.dt_last = dt

    # --- probes ---------------------------------------------------------------
    def _grid_args(self):
        return (self.cell_start, self.xmin, self.zmin, self.inv_cell, self.ncx, self.ncz)

    def read_probes(self) -> np.ndarray:
        """Current probe readings: eta (m) for elevation gauges, gauge pressure (Pa)."""
        cfg = self.config
        self._sort()  # probes need the cell list of the current positions
        out = np.empty(len(self.probes))
        K = self._kernels
        for j, p in enumerate(self.probes):
            if p.kind == "elevation":
                K.fluid_fraction_column(p.x, self.x, self.z, self.rho, self.kind, *self._grid_args(),
                                        self.mass, self.h, self.alpha_d, self._dz_probe, self._frac)
                zs = K.surface_from_fraction(self._frac, self._dz_probe)
                out[j] = (zs if zs >= 0 else 0.0) - cfg.depth
            else:
                out[j] = K.pressure_at(p.x, p.z, self.x, self.z, self.rho, self.kind, *self._grid_args(),
                                       self.mass, self.h, self.alpha_d, cfg.rho0, cfg.B, cfg.gamma)
        if not np.all(np.isfinite(out)):
            raise SimulationDiverged("probe reading is not finite", self._steps, self._t)
        return out

    def _sample(self) -> None:
        self.recorder.append(self.recorder.n * self.output_dt, self.read_probes())
        self.leaked = int(self._kernels.leaked_count(self.x, self.z, self.kind, self._piston_x, self.config.length))
        if self.max_density_variation > COMPRESSIBILITY_WARNING and not self.warnings:
            cfg = self.config
            msg = (f"density deviated {100 * self.max_density_variation:.1f} % from rho0 (by t = {self._t:.3f} s), "
                   f"beyond the {100 * COMPRESSIBILITY_WARNING:.0f} % of weak compressibility: pressures are "
                   f"not trustworthy; raise coefsound (now {cfg.coefsound:g}; hydrostatics alone gives "
                   f"{100 / cfg.coefsound ** 2:.2g} %) or lower cfl (now {cfg.cfl:g})")
            self.warnings.append(msg)
            if not self._warned:  # an environment resetting a thousand times says it once
                self._warned = True
                warnings.warn(msg, RuntimeWarning, stacklevel=3)

    # --- inspection -------------------------------------------------------------
    def particles(self) -> dict:
        """Copies of the particle state, ordered by particle id."""
        order = np.argsort(self.pid)
        cfg = self.config
        rho = self.rho[order]
        return {
            "id": self.pid[order].copy(),
            "x": self.x[order].copy(), "z": self.z[order].copy(),
            "u": self.u[order].copy(), "w": self.w[order].copy(),
            "rho": rho.copy(), "p": cfg.B * ((rho / cfg.rho0) ** cfg.gamma - 1.0),
            "kind": self.kind[order].copy(), "fluid": self.kind[order] == FLUID,
        }

    def memory_bytes(self) -> int:
        arrays = [self.x, self.z, self.u, self.w, self.rho, self.kind, self.pid, self.x0, self.z0, self.u0,
                  self.w0, self.r0, self.ax, self.az, self.drho, self.visc, self.p_rho, self.csound, self.inv_rho, self.cid, self.perm,
                  self._iscratch, self._kscratch, self.cell_start, self._cursor]
        return int(sum(a.nbytes for a in arrays))
