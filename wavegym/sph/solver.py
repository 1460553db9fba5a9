"""The particle arrays of one tank on one backend, and the order its kernels run in.

:class:`Solver` is what :class:`~wavegym.sph.tank.SPHTank` steps: it owns the
particle state (host memory on the CPU, device memory on a GPU), hands the
kernels the named tuples of :mod:`wavegym.sph.state` and sequences the passes
of a force evaluation and of the integrators.  A backend (:mod:`.cpu`,
:mod:`.gpu`) subclasses it with its kernels (:class:`Kernels`), its memory
(``_place``, ``_to_host``, ``_write``), its launches (``_run``), its sort by
cell and its reductions.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .state import FLUID, Constants, Grid, Particles, Rates, Relaxation, Start, Step, VelocityFilter
from .stepping import (DENSITY, DT_COLLAPSE, NOT_FINITE, OK, OUTSIDE, PISTON_TRAVEL, RunResult, filter_due, filter_eps,
                       piston_at, time_step)

FLOAT_STATE = ("x", "z", "u", "w", "rho")
#: the arrays a snapshot holds, with their dtypes on every backend
STATE_DTYPES = {"x": np.float64, "z": np.float64, "u": np.float64, "w": np.float64, "rho": np.float64,
                "kind": np.int8, "pid": np.int64}


class Kernels(NamedTuple):
    """The compiled passes every backend provides, with these arguments."""

    equation_of_state: object  # (P, C)
    interact: object  # (P, G, C, R)
    predictor: object  # (P, R, S0, C, S)
    corrector: object  # (P, R, S0, C, S)
    fluid_fraction_column: object  # (xp, dz, P, G, C, frac), over the heights k dz
    pressure_at: object  # (xp, zp, P, G, C, out): out[0] = the pressure
    relax: object  # (P, pid, Z): the generation zone of a coupled window
    filter_fit: object  # (P, G, C, F): each fluid particle's velocity fit and residual into F
    filter_apply: object  # (P, G, C, F): every fluid velocity less F.eps R(R(v)) (after all residuals are known)


def surface_from_fraction(frac: np.ndarray, dz: float) -> float:
    """Highest z = k dz where the fluid fraction falls through 1/2, linearly interpolated; -1 if none."""
    k = np.flatnonzero((frac[:-1] >= 0.5) & (frac[1:] < 0.5))
    if k.size == 0:
        return -1.0
    k = int(k[-1])
    return (k + (frac[k] - 0.5) / (frac[k] - frac[k + 1])) * dz


class Solver:
    """Particle arrays of one tank, sorted by cell, and the kernels that step them.

    x, z, kind : the initial particles (host arrays); rho their densities.
    shape : the neighbour grid (its cell_start is the solver's own);
    constants : the physics (:class:`~wavegym.sph.state.Constants`);
    n_heights : the length of an elevation probe's fluid-fraction column.
    """

    name: str
    kernels: Kernels
    #: dtype of the rates and the sound speed (what is only added to the state scaled by dt)
    rate_dtype = np.float64

    def __init__(self, x, z, rho, kind, shape: Grid, constants: Constants, n_heights: int):
        n = x.shape[0]
        f8 = np.float64
        self.shape = shape
        self.constants = constants
        self.x, self.z, self.rho = (self._place(a, f8) for a in (x, z, rho))
        self.u, self.w = (self._place(np.zeros(n), f8) for _ in range(2))
        self.kind = self._place(kind, np.int8)
        self.pid = self._place(np.arange(n), np.int64)
        self.x0, self.z0, self.u0, self.w0, self.r0 = (self._place(np.zeros(n), f8) for _ in range(5))
        self.p_rho, self.inv_rho = (self._place(np.zeros(n), f8) for _ in range(2))
        self.ax, self.az, self.drho, self.visc, self.csound = (
            self._place(np.zeros(n), self.rate_dtype) for _ in range(5))
        self._frac = self._place(np.zeros(n_heights), f8)
        self._out = self._place(np.zeros(1), f8)
        #: the generation zone's target velocities by particle id (allocated by allocate_targets)
        self.u_target = self.w_target = None
        #: the velocity filter's scratch (set_velocity_filter; rate 0: the stage is not run)
        self.vf_c0 = self.vf_c1 = self.vf_c2 = self.vf_c3 = self.vf_c4 = self._place(np.zeros(1), f8)
        self.vf_ru = self.vf_rw = self.vf_c0
        self.vf_elapsed = np.zeros(1)  # on the host: the loop's clock, not the particles'
        self.vf_rate = 0.0
        self._allocate(n, shape.ncx * shape.ncz)

    # --- the tuples the kernels take -----------------------------------------
    def state(self) -> Particles:
        return Particles(self.x, self.z, self.u, self.w, self.rho, self.p_rho, self.csound, self.inv_rho, self.kind)

    def rates(self) -> Rates:
        return Rates(self.ax, self.az, self.drho, self.visc)

    def start(self) -> Start:
        return Start(self.x0, self.z0, self.u0, self.w0, self.r0)

    def set_neighbour_skin(self, skin: float) -> None:
        """Let the pair loop keep its neighbours over steps out to 2h + skin (m).  A backend that
        searches the cells every step (the CUDA twin) ignores it: the pairs are the same."""

    def velocity_filter(self) -> VelocityFilter:
        return VelocityFilter(self.vf_c0, self.vf_c1, self.vf_c2, self.vf_c3, self.vf_c4, self.vf_ru, self.vf_rw,
                              self.vf_elapsed, float(self.vf_rate), 0.0)

    def set_velocity_filter(self, rate: float) -> None:
        """Switch the velocity filter on: the finest mode of the packing loses ``rate`` (1/s) of itself."""
        self.vf_c0, self.vf_c1, self.vf_c2, self.vf_c3, self.vf_c4, self.vf_ru, self.vf_rw = (
            self._place(np.zeros(self.n), np.float64) for _ in range(7))
        self.vf_rate = float(rate)

    def filter_velocities(self) -> None:
        """The velocity filter with eps = rate x the time since it last ran (at most 1), on a fresh sort."""
        F = self.velocity_filter()._replace(eps=filter_eps(self.vf_rate, float(self.vf_elapsed[0])))
        self._run(self.kernels.filter_fit, self.n, self.state(), self.grid(), self.constants, F)
        self._run(self.kernels.filter_apply, self.n, self.state(), self.grid(), self.constants, F)
        self.vf_elapsed[0] = 0.0

    def grid(self) -> Grid:
        return Grid(self.cell_start, *self.shape[1:])

    @property
    def n(self) -> int:
        return int(self.x.shape[0])

    # --- the passes --------------------------------------------------------------
    def interact(self) -> None:
        """One force evaluation: the equation of state, then every particle's rates."""
        P, K, C = self.state(), self.kernels, self.constants
        self._run(K.equation_of_state, self.n, P, C)
        self._run(K.interact, self.n, P, self.grid(), C, self.rates())

    def predictor(self, S: Step) -> None:
        self._run(self.kernels.predictor, self.n, self.state(), self.rates(), self.start(), self.constants, S)

    def corrector(self, S: Step) -> None:
        self._run(self.kernels.corrector, self.n, self.state(), self.rates(), self.start(), self.constants, S)

    # --- the generation zone of a coupled window -----------------------------------
    def allocate_targets(self) -> None:
        """Target velocities (zero) for every particle id, for :meth:`relax`."""
        self._targets_host = np.zeros((2, self.n))
        self.u_target, self.w_target = (self._place(a, np.float64) for a in self._targets_host)

    def zone_particles(self, x1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(id, x, z) of the fluid particles with x < x1, on the host."""
        x, z, kind, pid = (self._to_host(a) for a in (self.x, self.z, self.kind, self.pid))
        sel = np.flatnonzero((x < x1) & (kind == FLUID))
        return pid[sel], x[sel], z[sel]

    def set_targets(self, ids: np.ndarray, u: np.ndarray, w: np.ndarray) -> None:
        """Target velocities of the particles ``ids`` (the others keep theirs)."""
        self._targets_host[0, ids] = u
        self._targets_host[1, ids] = w
        self._write(self.u_target, self._targets_host[0])
        self._write(self.w_target, self._targets_host[1])

    def _targets(self):
        """(u, w) targets by particle id; one-element arrays without a generation zone."""
        if self.u_target is None:
            return self._out, self._out
        return self.u_target, self.w_target

    def relax(self, x1: float, rate: float, dt: float) -> None:
        Z = Relaxation(self.u_target, self.w_target, float(x1), float(rate), float(dt))
        self._run(self.kernels.relax, self.n, self.state(), self.pid, Z)

    def advance(self, L, T, t: float, t_target: float, steps: int, piston_x: float, max_steps: int) -> RunResult:
        """Time steps from t until t_target or max_steps steps, whichever comes first.

        L: :class:`~wavegym.sph.stepping.LoopConstants`; T: the piston's
        :class:`~wavegym.sph.stepping.PistonTable`; steps: the tank's step count so far
        (it decides when to sort).  Stops early, with the state as it was at the start
        of the failing step, for the reasons of :mod:`wavegym.sph.stepping`.

        This is the loop in Python, around the backend's passes; the CPU runs the same
        loop compiled (:func:`wavegym.sph.cpu.run_steps`).
        """
        dmax_seen = 0.0
        evals = 0
        done = 0
        dt_last = 0.0
        while t < t_target - 1e-12 and done < max_steps:
            due = filter_due(self.vf_rate, self.vf_elapsed[0])
            outside = self.sort(defer=True)  # every step: no neighbour list on this loop
            if outside:
                return RunResult(OUTSIDE, outside, t, steps, piston_x, dt_last, dmax_seen, evals, done)
            if due:
                self.filter_velocities()
            self.interact()
            evals += 1
            bad, amax2, vmax, dmax, outside = self.limits()
            if outside:
                return RunResult(OUTSIDE, outside, t, steps, piston_x, dt_last, dmax_seen, evals, done)
            if bad > 0:
                return RunResult(NOT_FINITE, bad, t, steps, piston_x, dt_last, dmax_seen, evals, done)
            if dmax > L.max_density_ratio:
                return RunResult(DENSITY, dmax, t, steps, piston_x, dt_last, dmax_seen, evals, done)
            dmax_seen = max(dmax_seen, dmax)
            dt, collapsed = time_step(amax2, vmax, L, t_target - t)
            if collapsed:
                return RunResult(DT_COLLAPSE, dt, t, steps, piston_x, dt_last, dmax_seen, evals, done)
            if L.moving:
                xh, uh = piston_at(T, t + 0.5 * dt)
                x1, u1 = piston_at(T, t + dt)
                if not abs(x1) <= L.piston_travel:
                    return RunResult(PISTON_TRAVEL, x1, t, steps, piston_x, dt, dmax_seen, evals, done)
            else:
                xh = x1 = piston_x
                uh = u1 = 0.0
            self.predictor(Step(0.5 * dt, xh - piston_x, uh, L.damp_x0, L.damp_x1, L.beta))
            self.interact()
            evals += 1
            self.corrector(Step(dt, x1 - xh, u1, L.damp_x0, L.damp_x1, L.beta))
            self.vf_elapsed[0] += dt  # the velocity filter's clock
            piston_x = x1
            t = t + dt
            steps += 1
            done += 1
            dt_last = dt
            if L.relax_x1 > 0.0:
                if t >= L.relax_until - 1e-12:
                    break  # the caller refreshes the targets and relaxes this step
                self.relax(L.relax_x1, L.relax_rate, dt)
        return RunResult(OK, 0.0, t, steps, piston_x, dt_last, dmax_seen, evals, done)

    def surface(self, xp: float, dz: float) -> float:
        """The free surface's height above the line x = xp (-1 where there is none)."""
        self._run(self.kernels.fluid_fraction_column, self._frac.shape[0], xp, dz, self.state(), self.grid(),
                  self.constants, self._frac)
        return surface_from_fraction(self._to_host(self._frac), dz)

    def pressure(self, xp: float, zp: float) -> float:
        self._run(self.kernels.pressure_at, 1, xp, zp, self.state(), self.grid(), self.constants, self._out)
        return float(self._to_host(self._out)[0])

    # --- the state on the host ---------------------------------------------------
    def snapshot(self) -> dict:
        """Host copies of the particle state (cell-sorted order)."""
        return {k: self._to_host(getattr(self, k)) for k in STATE_DTYPES}

    def write(self, state: dict) -> None:
        """Overwrite the particle state (call sort() before the next step); the velocity filter's clock
        starts again (a restored state runs as it ran the first time)."""
        self.vf_elapsed[0] = 0.0
        for k, v in state.items():
            self._write(getattr(self, k), np.ascontiguousarray(v, STATE_DTYPES[k]))

    def memory_bytes(self) -> int:
        arrays = [getattr(self, k) for k in STATE_DTYPES] + [
            self.x0, self.z0, self.u0, self.w0, self.r0, self.p_rho, self.inv_rho, self.ax, self.az, self.drho,
            self.visc, self.csound, self._frac, self._out, self.vf_c0, self.vf_c1, self.vf_c2, self.vf_c3,
            self.vf_c4, self.vf_ru, self.vf_rw] + self._scratch() + (
            [] if self.u_target is None else [self.u_target, self.w_target])
        return int(sum(a.nbytes for a in arrays))

    def synchronize(self) -> None:
        """Wait for the device (nothing to wait for on the CPU)."""

    # --- what a backend provides ------------------------------------------------
    def _allocate(self, n: int, ncell: int) -> None:
        """The grid's arrays (``cell_start``, ``perm``, ...) and the backend's scratch."""
        raise NotImplementedError

    def _place(self, host: np.ndarray, dtype):
        """A copy of ``host`` where the backend computes."""
        raise NotImplementedError

    def _run(self, kernel, n: int, *args) -> None:
        """Run ``kernel`` over n items (particles, heights)."""
        raise NotImplementedError

    def _to_host(self, a) -> np.ndarray:
        raise NotImplementedError

    def _write(self, a, values: np.ndarray) -> None:
        raise NotImplementedError

    def _scratch(self) -> list:
        """The backend's own arrays, for memory_bytes()."""
        raise NotImplementedError

    def sort(self, defer: bool = False) -> int:
        """Reorder the particles by cell; returns how many are off the grid (or NaN).
        With ``defer`` a backend may report them with limits() instead (and return 0)."""
        raise NotImplementedError

    def limits(self):
        """(NaN count, max |a|^2 of fluid, max viscous rate, max |rho/rho0 - 1| of fluid,
        particles off the grid at a deferred sort) of the last force evaluation."""
        raise NotImplementedError

    def leaked(self, piston_x: float, length: float) -> int:
        """Fluid particles under the bottom, behind the piston or beyond the far wall."""
        raise NotImplementedError
