"""The rules of the time-step loop, written once for the compiled and the Python loop.

A backend runs many steps per call (:meth:`~wavegym.sph.solver.Solver.advance`):
the CPU in one compiled Numba loop (:func:`wavegym.sph.cpu.run_steps`), the
CUDA twin in Python around its kernel launches (``Solver.advance``).  Both take
the step's constants (:class:`LoopConstants`) and the piston's motion as a table
(:class:`PistonTable`), and decide with the functions below -- plain Python of
scalars, which Numba compiles into the CPU loop and the Python loop calls as they
are -- so every backend picks the same dt, moves the piston alike and stops for
the same reasons (:data:`OK` ... :data:`PISTON_TRAVEL`).

The piston table: a piecewise polynomial in time.  ``QUADRATIC`` segments are
x = x_i + v_i tau + a_i tau^2 / 2 (tau = t - t_i), evaluated exactly as
:class:`~wavegym.motion.ControlledMotion` evaluates its own knots (so the env's
piston is the same to the last bit); ``HERMITE`` segments are the cubic Hermite
interpolant of positions and velocities tabulated at the nodes (any other motion,
sampled every :data:`HERMITE_DT` s: position error <= dt^4 max|x''''| / 384,
velocity error <= sqrt(3) dt^3 max|x''''| / 216; for a 30 mm, 1 s sinusoid
1e-13 m and 4e-10 m/s).
"""
from __future__ import annotations

import math
from typing import NamedTuple

#: the loop's exit status: reached t_target (or max_steps), or why it stopped; NEIGHBOURS_FULL: the
#: CPU's neighbour list needs more room (its solver grows it and goes on: the tank never sees it)
OK, OUTSIDE, NOT_FINITE, DENSITY, DT_COLLAPSE, PISTON_TRAVEL, NEIGHBOURS_FULL = range(7)

#: piston table kinds
QUADRATIC, HERMITE = 0, 1

#: node spacing (s) of the Hermite table of a motion without exact segments
HERMITE_DT = 1e-3

#: the velocity filter runs once rate x (time since it last ran) reaches this: a few steps' worth of
#: eps at once, not every step.  From the cells it runs right after a sort (forced if none is due); over
#: the CPU's neighbour list, which holds every pair within 2h between its builds, without one
FILTER_EPS = 0.2


def filter_due(rate, elapsed):
    """Whether the velocity filter runs at the start of this step (rate 0: never)."""
    return rate > 0.0 and rate * elapsed >= FILTER_EPS


def filter_eps(rate, elapsed):
    """The fraction of the finest mode the filter takes out when it runs: rate x elapsed, at most all of it."""
    return min(rate * elapsed, 1.0)


class LoopConstants(NamedTuple):
    """What a run of steps needs besides the particles: the time-step rule, the
    limits that stop it, the piston and the velocity damping."""

    cfl: float
    h: float
    c0: float
    #: dt below this stops the run (DT_COLLAPSE)
    min_dt: float
    max_density_ratio: float
    #: 1: the piston follows the table; 0: it stays where it is (settling)
    moving: int
    piston_travel: float
    damp_x0: float
    damp_x1: float
    beta: float
    #: a coupled window's generation zone [0, relax_x1] (0: none), relaxed at relax_rate after every
    #: step toward the solver's targets; the loop returns, unrelaxed, after the step that reaches
    #: relax_until, for the caller to refresh the targets and relax that step itself
    relax_x1: float = 0.0
    relax_rate: float = 0.0
    relax_until: float = math.inf


class PistonTable(NamedTuple):
    """Piston position and velocity as a piecewise polynomial of time (see the module's docstring)."""

    t: object
    x: object
    v: object
    #: accelerations of QUADRATIC segments (unused by HERMITE)
    a: object
    kind: int


class RunResult(NamedTuple):
    """How a run of steps ended: status, the value behind it (particles off the grid,
    NaN count, density deviation, dt, piston position), and the clock."""

    status: int
    value: float
    t: float
    steps: int
    piston_x: float
    dt_last: float
    #: largest |rho/rho0 - 1| of fluid over the run's force evaluations
    max_density: float
    evaluations: int
    #: steps done in this run
    done: int


def piston_at(T, t):
    """(position, velocity) of the piston at time t."""
    n = T.t.shape[0]
    if n < 2:
        return (T.x[0] if n == 1 else 0.0), 0.0
    # the segment: i with t_i <= t < t_{i+1}, clipped to [0, n - 2] (numpy's
    # searchsorted(side="right") - 1, as ControlledMotion finds it); written out
    # here, as this function may call nothing (Numba compiles it into the CPU loop)
    lo = 0
    hi = n
    while lo < hi:
        mid = (lo + hi) // 2
        if T.t[mid] <= t:
            lo = mid + 1
        else:
            hi = mid
    i = min(max(lo - 1, 0), n - 2)
    if T.kind == QUADRATIC:
        # as ControlledMotion: held before the first knot and after the last
        tau = t - T.t[i]
        x = T.x[i] + T.v[i] * tau + 0.5 * T.a[i] * tau * tau
        v = T.v[i] + T.a[i] * tau
        if t <= T.t[0]:
            x = T.x[0]
        elif t >= T.t[n - 1]:
            x = T.x[n - 1]
        if t < T.t[0] or t > T.t[n - 1]:
            v = 0.0
        return x, v
    h = T.t[i + 1] - T.t[i]
    s = min(max((t - T.t[i]) / h, 0.0), 1.0)
    s2 = s * s
    s3 = s2 * s
    x0 = T.x[i]
    x1 = T.x[i + 1]
    m0 = h * T.v[i]
    m1 = h * T.v[i + 1]
    x = (2.0 * s3 - 3.0 * s2 + 1.0) * x0 + (s3 - 2.0 * s2 + s) * m0 + (3.0 * s2 - 2.0 * s3) * x1 + (s3 - s2) * m1
    v = ((6.0 * s2 - 6.0 * s) * (x0 - x1) + (3.0 * s2 - 4.0 * s + 1.0) * m0 + (3.0 * s2 - 2.0 * s) * m1) / h
    return x, v


def time_step(amax2, vmax, L, remaining):
    """dt from the last force evaluation: cfl min(sqrt(h / |a|max), h / (c0 + max mu)),
    cut to what remains before the target (two even steps rather than one and a sliver).
    Returns (dt, collapsed): collapsed when the rule's dt is below L.min_dt."""
    amax = math.sqrt(amax2)
    dt_f = math.sqrt(L.h / amax) if amax > 0 else math.inf
    dt_cv = L.h / (L.c0 + vmax)
    dt = L.cfl * min(dt_f, dt_cv)
    if dt < L.min_dt:
        return dt, True
    if dt > remaining:
        dt = remaining
    elif dt > 0.5 * remaining:
        dt = 0.5 * remaining
    return dt, False
