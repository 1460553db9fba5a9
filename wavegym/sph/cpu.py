"""CPU backend: the stages of :mod:`wavegym.sph.stages` in Numba ``prange`` loops.

Every per-particle loop is compiled (``parallel=True``), and so is the time-step
loop around them (:func:`run_steps`: many steps per call from Python, by the
rules of :mod:`~wavegym.sph.stepping`).  What is the CPU's own: the loops, a
serial counting sort, a chunked reduction and a pair loop that visits each pair
once (:func:`interact`).  At the env's sizes a parallel region costs as much as
the work it shares out (the threads sleep between regions and waking them takes
~50-200 us): below :data:`TEAM_BELOW` particles a run of steps is one parallel
region, a team (:mod:`~wavegym.sph.team`) whose first thread runs the loop and
shares its passes out as rounds of tasks (:func:`run_steps_team`); without a team
(one thread) the streaming passes
run on the calling thread below :data:`SERIAL_BELOW` particles, and a force
evaluation is one parallel region.

Neighbour search: a uniform grid of square cells (side h, a reach of two cells
covers the kernel support 2h).  Particles are counting-sorted by cell id
``cx * ncz + cz`` and the arrays physically reordered, so the cells of one grid
column are one contiguous index range and a particle's neighbours are near it
in memory.
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from typing import NamedTuple

import numba as nb
import numpy as np
from numba import prange

from ..fingerprint import source_fingerprint
from ..interrupts import signals_held
from . import stages, stepping, team
from .config import CPU_LIST_BELOW
from .solver import FLOAT_STATE, Kernels, Solver
from .state import Rates, Relaxation, Step, VelocityFilter
from .stepping import DENSITY, DT_COLLAPSE, NEIGHBOURS_FULL, NOT_FINITE, OK, OUTSIDE, PISTON_TRAVEL, RunResult

# The stages shared line for line with the CUDA twin.  The scalar physics is
# inlined into them; the stages themselves are called, not inlined, from the
# prange loops, one call per chunk of CHUNK particles: a write to an array
# reached through a named tuple inside a prange body is lost
# (numba/numba#7135), through a call it is not.  Called stages keep the error
# model of a prange body (a float division by zero gives inf, no check per
# division: the checks cost the pair loop ~10 %), and the pair loop may
# reassociate its sums (fastmath).
_stage = dict(inline="never", error_model="numpy")
(cell_of, equation_of_state_over, rates_over, clear_rates_over, rates_symmetric_over, limits_over, predictor_over,
 corrector_over, fluid_fraction_over, pressure_at_point,
 leaked_over, relax_over) = stages.build(nb.njit(inline="always"), nb.njit(**_stage), nb.njit(fastmath=True, **_stage))

pairs_listed_over, rates_listed_over = stages.build_listed(nb.njit(inline="always"), nb.njit(**_stage),
                                                         nb.njit(fastmath=True, **_stage))
filter_fit_over, filter_apply_over = stages.build_velocity_filter(nb.njit(inline="always"), nb.njit(**_stage))
(filter_fit_listed_over, filter_fit_finish_over, filter_apply_listed_over,
 filter_apply_finish_over) = stages.build_velocity_filter_listed(nb.njit(inline="always"), nb.njit(**_stage))

# the loop's rules, exactly as the Python loop evaluates them (no fastmath)
piston_at = nb.njit(inline="always")(stepping.piston_at)
time_step = nb.njit(inline="always")(stepping.time_step)
filter_due = nb.njit(inline="always")(stepping.filter_due)
filter_eps = nb.njit(inline="always")(stepping.filter_eps)

#: particles per prange iteration (the contiguous chunks are shared out among the threads)
CHUNK = 256
#: below this many items a streaming pass (state update, limits, reorder, equation of state)
#: runs on the calling thread: it costs a few ns per particle, while waking the sleeping
#: OpenMP threads for a parallel region costs ~50-80 us (OMP_WAIT_POLICY=PASSIVE); a step
#: has about ten such passes.  The pair loop, ~200 ns per particle, always runs in parallel.
#: Measured on 2 cores: serial passes win at 26 k particles, parallel ones at 52 k.
SERIAL_BELOW = 32768
#: the neighbour list's storage: this many times the pairs of the build that outgrew it
LIST_ROOM = 1.15
#: tanks of at least this many particles search the cells after every sort instead of keeping a
#: list (every pass over the list runs on the calling thread: at most SERIAL_BELOW)
LIST_BELOW = CPU_LIST_BELOW
assert LIST_BELOW <= SERIAL_BELOW
#: the most blocks of columns the pair loop's particles are split into (two alternating sets)
MAX_BLOCKS = 64
#: below this many particles a run of steps keeps a team of threads (team.py) instead of opening
#: a parallel region per force evaluation (0: never)
TEAM_BELOW = SERIAL_BELOW
#: the threading layers that start every member of a parallel region at once
TEAM_LAYERS = ("omp", "workqueue")
# a round holds at most team.MAX_TASKS tasks: the blocks of columns, or the chunks of a tank below TEAM_BELOW
assert MAX_BLOCKS <= team.MAX_TASKS and -(-TEAM_BELOW // CHUNK) <= team.MAX_TASKS

jit = nb.njit(cache=True)
pjit = nb.njit(cache=True, parallel=True)


# --------------------------------------------------------------------------
# neighbour grid
# --------------------------------------------------------------------------
@jit
def cell_ids(x, z, G, cid):
    """Cell id of every particle; returns how many fell outside the grid (or are NaN)."""
    outside = 0
    for i in range(x.shape[0]):
        c, off = cell_of(x[i], z[i], G)
        cid[i] = c
        outside += off
    return outside


@jit
def counting_sort(cid, ncell, cell_start, cursor, perm):
    """perm[k] = old index of the particle that goes to slot k; cell_start[c] = first slot of cell c."""
    cell_start[:] = 0
    for i in range(cid.shape[0]):
        cell_start[cid[i] + 1] += 1
    for c in range(ncell):
        cell_start[c + 1] += cell_start[c]
    for c in range(ncell):
        cursor[c] = cell_start[c]
    for i in range(cid.shape[0]):
        c = cid[i]
        perm[cursor[c]] = i
        cursor[c] += 1


@pjit
def gather(src, perm, dst):
    """dst[k] = src[perm[k]]; Numba compiles one version per dtype (float64, int64, int8)."""
    n = perm.shape[0]
    if n < SERIAL_BELOW:
        for k in range(n):
            dst[k] = src[perm[k]]
        return
    for k in prange(n):
        dst[k] = src[perm[k]]


# --------------------------------------------------------------------------
# the passes over all particles, chunk by chunk
# --------------------------------------------------------------------------
@jit
def n_chunks(n):
    return (n + CHUNK - 1) // CHUNK


@pjit
def equation_of_state(P, C):
    n = P.x.shape[0]
    if n < SERIAL_BELOW:
        equation_of_state_over(0, n, 1, P, C)
        return
    for c in prange(n_chunks(n)):
        equation_of_state_over(c * CHUNK, min(n, (c + 1) * CHUNK), 1, P, C)


@pjit
def interact_gather(P, G, C, R):
    """Every particle's rates from all its neighbours (stages.rates: each pair twice)."""
    n = P.x.shape[0]
    for c in prange(n_chunks(n)):
        rates_over(c * CHUNK, min(n, (c + 1) * CHUNK), 1, P, G, C, R)


@jit
def column_blocks(cell_start, ncx, ncz, reach, blocks):
    """Split the grid's columns into blocks of at least ``reach`` columns and about
    equal particle counts; blocks[k] is block k's first column, blocks[nb] = ncx.
    Returns nb.  A pair loop that writes to the ``reach`` columns right of a
    particle may run blocks 0, 2, 4, ... at once, then 1, 3, 5, ..."""
    n = cell_start[ncx * ncz]
    most = blocks.shape[0] - 1
    target = max(1, (n + most - 1) // most)
    nb = 0
    blocks[0] = 0
    first = 0
    for c in range(ncx):
        width = c + 1 - first
        count = cell_start[(c + 1) * ncz] - cell_start[first * ncz]
        if width >= reach and count >= target and ncx - (c + 1) >= reach:
            nb += 1
            blocks[nb] = c + 1
            first = c + 1
    nb += 1
    blocks[nb] = ncx
    return nb


@jit
def _clear_odd(lo, hi, R2):
    for i in range(lo, hi):
        R2.ax[i] = 0.0
        R2.az[i] = 0.0
        R2.drho[i] = 0.0
        R2.visc_max[i] = 0.0


@jit
def _add_odd(lo, hi, R, R2):
    for i in range(lo, hi):
        R.ax[i] += R2.ax[i]
        R.az[i] += R2.az[i]
        R.drho[i] += R2.drho[i]
        R.visc_max[i] = max(R.visc_max[i], R2.visc_max[i])


class Neighbours(NamedTuple):
    """The pair-once loop's neighbour list, kept over steps (``skin`` > 0): every pair of the
    sort closer than 2h + skin, rebuilt (with a sort) at the start of a step in which some
    particle could be skin / 2 from where it was listed (:func:`moved_most`), so that no
    pair within 2h is ever missing at a force evaluation."""

    #: start[a]:start[a + 1] is particle a's run of pairs (int64, n + 1)
    start: object
    #: the other particle of each pair (uint32, the capacity)
    pairs: object
    #: the positions at the build
    xb: object
    zb: object
    #: listed[0] = 1 while the list holds the pairs of the particles' present order
    listed: object
    #: (2h + skin)^2 and skin / 2; on = 0: no list (a sort every step, cells searched)
    r_list2: float
    half_skin: float
    on: int


@jit
def moved_most(P, N, dt_max):
    """How far a particle may be from where the list was built at this step's second force
    evaluation: the largest move since the build plus the largest speed times dt_max (a step's
    midpoint is half a step of at most dt_max away; twice that covers the piston's own
    acceleration).  NaN if a position or velocity is NaN.  On the calling thread, like every
    pass over the list: it is kept only below LIST_BELOW <= SERIAL_BELOW particles."""
    m = 0.0
    v = 0.0
    for i in range(P.x.shape[0]):
        dx = P.x[i] - N.xb[i]
        dz = P.z[i] - N.zb[i]
        d2 = dx * dx + dz * dz
        if not d2 <= m:  # NaN counts as a move: the sort then finds the particle off the grid
            m = d2
        v2 = P.u[i] * P.u[i] + P.w[i] * P.w[i]
        if not v2 <= v:
            v = v2
    return math.sqrt(m) + dt_max * math.sqrt(v)


@jit
def build_neighbours(P, G, cell, N):
    """The list of the present sort: counted, summed, filled.  Returns 0, or the pairs it needs
    where they do not fit (the list is then left invalid)."""
    n = P.x.shape[0]
    N.listed[0] = 0
    pairs_listed_over(0, n, 1, P, G, cell, N.r_list2, N.start, N.pairs, 0)
    need = _list_starts(N, n)
    if need:
        return need
    pairs_listed_over(0, n, 1, P, G, cell, N.r_list2, N.start, N.pairs, 1)
    _list_built(P, N)
    return 0


@jit
def _list_starts(N, n):
    """The counts summed into each particle's start; the pairs needed if they do not fit, else 0."""
    start = N.start
    start[0] = 0
    for a in range(n):
        start[a + 1] += start[a]
    return start[n] if start[n] > N.pairs.shape[0] else 0


@jit
def _list_built(P, N):
    for i in range(P.x.shape[0]):
        N.xb[i] = P.x[i]
        N.zb[i] = P.z[i]
    N.listed[0] = 1


@jit
def _pair_block(lo, hi, P, G, C, R, cell, N, listed):
    if listed:
        rates_listed_over(lo, hi, 1, P, C, R, N.start, N.pairs)
    else:
        rates_symmetric_over(lo, hi, 1, P, G, C, R, cell)


@pjit
def interact(P, G, C, R, R2, cell, blocks, nb, N):
    """One force evaluation, each pair once (stages.rates_symmetric).  Two blocks of
    columns next to each other write to the same particles (a block writes to the
    ``reach`` columns right of it).  Below SERIAL_BELOW particles it is one parallel
    region: the even blocks add to R, the odd ones to R2, added to R after; each
    region wakes the sleeping threads (~50-80 us), which at the env's 2-20 k particles
    costs as much as the pairs of a block.  Above it the even blocks run in parallel,
    then the odd ones, all adding to R (no second set to clear and add).  The
    pairs come from the neighbour list N where it is valid, else from the cells."""
    n = P.x.shape[0]
    listed = N.on and N.listed[0] == 1
    ncz = G.ncz
    if n < SERIAL_BELOW:
        equation_of_state_over(0, n, 1, P, C)
        clear_rates_over(0, n, 1, P, C, R)
        _clear_odd(0, n, R2)
        for j in prange(nb):
            lo = G.cell_start[blocks[j] * ncz]
            hi = G.cell_start[blocks[j + 1] * ncz]
            if j % 2 == 0:
                _pair_block(lo, hi, P, G, C, R, cell, N, listed)
            else:
                _pair_block(lo, hi, P, G, C, R2, cell, N, listed)
        _add_odd(0, n, R, R2)
        return
    for c in prange(n_chunks(n)):
        equation_of_state_over(c * CHUNK, min(n, (c + 1) * CHUNK), 1, P, C)
        clear_rates_over(c * CHUNK, min(n, (c + 1) * CHUNK), 1, P, C, R)
    for parity in range(2):
        for k in prange((nb - parity + 1) // 2):
            j = 2 * k + parity
            _pair_block(G.cell_start[blocks[j] * ncz], G.cell_start[blocks[j + 1] * ncz], P, G, C, R, cell, N, listed)


@pjit
def predictor(P, R, S0, C, S):
    n = P.x.shape[0]
    if n < SERIAL_BELOW:
        predictor_over(0, n, 1, P, R, S0, C, S)
        return
    for c in prange(n_chunks(n)):
        predictor_over(c * CHUNK, min(n, (c + 1) * CHUNK), 1, P, R, S0, C, S)


@pjit
def corrector(P, R, S0, C, S):
    n = P.x.shape[0]
    if n < SERIAL_BELOW:
        corrector_over(0, n, 1, P, R, S0, C, S)
        return
    for c in prange(n_chunks(n)):
        corrector_over(c * CHUNK, min(n, (c + 1) * CHUNK), 1, P, R, S0, C, S)


@pjit
def relax(P, pid, Z):
    n = P.x.shape[0]
    if n < SERIAL_BELOW:
        relax_over(0, n, 1, P, pid, Z)
        return
    for c in prange(n_chunks(n)):
        relax_over(c * CHUNK, min(n, (c + 1) * CHUNK), 1, P, pid, Z)


@pjit
def fluid_fraction_column(xp, dz, P, G, C, frac):
    n = frac.shape[0]
    if n < SERIAL_BELOW:
        fluid_fraction_over(0, n, 1, xp, dz, P, G, C, frac)
        return
    for c in prange(n_chunks(n)):
        fluid_fraction_over(c * CHUNK, min(n, (c + 1) * CHUNK), 1, xp, dz, P, G, C, frac)


@jit
def pressure_at(xp, zp, P, G, C, out):
    out[0] = pressure_at_point(xp, zp, P, G, C)


# --------------------------------------------------------------------------
# reductions
# --------------------------------------------------------------------------
@jit
def _limits_of_chunk(c, n, P, R, C, out):
    amax, vmax, dmax, bad = limits_over(c * CHUNK, min(n, (c + 1) * CHUNK), 1, P, R, C)
    out[c, 0] = amax
    out[c, 1] = vmax
    out[c, 2] = dmax
    out[c, 3] = bad


@pjit
def step_limits(P, R, C, out):
    """out[c] = (max |a|^2, max mu, max |rho/rho0 - 1| over fluid, NaN count) of chunk c."""
    n = P.x.shape[0]
    if n < SERIAL_BELOW:  # chunk by chunk on this thread: the same maxima
        for c in range(n_chunks(n)):
            _limits_of_chunk(c, n, P, R, C, out)
        return
    for c in prange(n_chunks(n)):
        _limits_of_chunk(c, n, P, R, C, out)


@jit
def leaked_count(P, piston_x, length):
    return leaked_over(0, P.x.shape[0], 1, P, piston_x, length)


# --------------------------------------------------------------------------
# the time-step loop, compiled: many steps per call from Python
# --------------------------------------------------------------------------
class CpuArrays(NamedTuple):
    """Everything the compiled loop reads and writes."""

    P: object
    R: object
    #: the odd blocks' sums (interact)
    R2: object
    S0: object
    G: object
    C: object
    pid: object
    cid: object
    cell: object
    perm: object
    cursor: object
    iscratch: object
    kscratch: object
    blocks: object
    #: nblocks[0]: how many blocks of columns the last sort made
    nblocks: object
    limits: object
    #: the velocity filter's scratch, clock and rate (its eps is set each time it runs)
    Vf: object
    #: the neighbour list (N.on = 0: none)
    N: object
    #: a coupled window's target velocities by particle id (Solver.allocate_targets)
    Zu: object
    Zw: object
    #: the velocity filter's pair-once sums over the list (FilterSums)
    Fs: object


class FilterSums(NamedTuple):
    """The velocity filter's sums over the neighbour list (n x stages.FILTER_SUMS each; zero between
    runs): the even blocks' and the odd blocks' (no filter, or no list: 1 x FILTER_SUMS, unused)."""

    S: object
    S2: object


@jit
def sort_all(W):
    """The sort of CpuSolver.sort, in place (the compiled loop cannot swap arrays)."""
    P = W.P
    G = W.G
    outside = cell_ids(P.x, P.z, G, W.cid)
    if outside:
        return outside
    counting_sort(W.cid, G.ncx * G.ncz, G.cell_start, W.cursor, W.perm)
    S0 = W.S0
    reorder(P.x, P.z, P.u, P.w, P.rho, P.kind, W.pid, W.cid, W.perm, S0.x, S0.z, S0.u, S0.w, S0.rho, W.iscratch,
            W.kscratch, W.cell)
    W.nblocks[0] = column_blocks(G.cell_start, G.ncx, G.ncz, G.reach, W.blocks)
    return 0


@jit
def _gather_sorted(lo, hi, x, z, u, w, rho, kind, pid, cid, perm, x0, z0, u0, w0, r0, iscratch, kscratch, cell):
    for k in range(lo, hi):
        j = perm[k]
        x0[k] = x[j]
        z0[k] = z[j]
        u0[k] = u[j]
        w0[k] = w[j]
        r0[k] = rho[j]
        iscratch[k] = pid[j]
        kscratch[k] = kind[j]
        cell[k] = cid[j]


@jit
def _copy_back(lo, hi, x, z, u, w, rho, kind, pid, x0, z0, u0, w0, r0, iscratch, kscratch):
    for k in range(lo, hi):
        x[k] = x0[k]
        z[k] = z0[k]
        u[k] = u0[k]
        w[k] = w0[k]
        rho[k] = r0[k]
        pid[k] = iscratch[k]
        kind[k] = kscratch[k]


@pjit
def reorder(x, z, u, w, rho, kind, pid, cid, perm, x0, z0, u0, w0, r0, iscratch, kscratch, cell):
    """The state in sorted order, in place, in two passes rather than one per array
    (each parallel pass wakes the threads): gathered into the start-of-step arrays
    (free between steps) and the scratch, then copied back; cell[k] = cid[perm[k]].
    Plain arrays, not named tuples: a write through a named tuple in a prange body
    is lost (numba/numba#7135)."""
    n = perm.shape[0]
    if n < SERIAL_BELOW:
        _gather_sorted(0, n, x, z, u, w, rho, kind, pid, cid, perm, x0, z0, u0, w0, r0, iscratch, kscratch, cell)
        _copy_back(0, n, x, z, u, w, rho, kind, pid, x0, z0, u0, w0, r0, iscratch, kscratch)
        return
    for c in prange(n_chunks(n)):
        _gather_sorted(c * CHUNK, min(n, (c + 1) * CHUNK), x, z, u, w, rho, kind, pid, cid, perm, x0, z0, u0, w0,
                       r0, iscratch, kscratch, cell)
    for c in prange(n_chunks(n)):
        _copy_back(c * CHUNK, min(n, (c + 1) * CHUNK), x, z, u, w, rho, kind, pid, x0, z0, u0, w0, r0, iscratch,
                   kscratch)


@jit
def force(W, Q, after):
    """One force evaluation: :func:`interact`, or with a team (Q not empty) its small-tank path (one set
    of blocks, the odd ones into R2) as three rounds: the chunks' equation of state and cleared sums,
    the blocks, the chunks' sums added (``after``: AFTER_PAIRS, or AFTER_PAIRS_LIMITS to find each
    chunk's limits too, as step_limits does)."""
    if Q.shape[0]:
        chunks = n_chunks(W.P.x.shape[0])
        drive_round(W, Q, team.open_round(Q, BEFORE_PAIRS, chunks), chunks)
        drive_round(W, Q, team.open_round(Q, PAIR_BLOCKS, W.nblocks[0]), W.nblocks[0])
        drive_round(W, Q, team.open_round(Q, after, chunks), chunks)
    else:
        interact(W.P, W.G, W.C, W.R, W.R2, W.cell, W.blocks, W.nblocks[0], W.N)


@jit
def unliteral(x, Q):
    """x as a plain int64: passed on as a constant, Numba would compile the callee (and all it calls) once
    per value."""
    return x + 0 * Q.shape[0]


@jit
def evaluate(W, Q):
    """One force evaluation; returns the step's limits (NaN count, max |a|^2, max mu, max |rho/rho0 - 1|)."""
    lim = W.limits
    force(W, Q, unliteral(AFTER_PAIRS_LIMITS, Q))
    if Q.shape[0] == 0:
        step_limits(W.P, W.R, W.C, lim)
    bad = 0.0
    amax2 = 0.0
    vmax = 0.0
    dmax = 0.0
    for c in range(lim.shape[0]):
        amax2 = max(amax2, lim[c, 0])
        vmax = max(vmax, lim[c, 1])
        dmax = max(dmax, lim[c, 2])
        bad += lim[c, 3]
    return bad, amax2, vmax, dmax


@pjit
def filter_fit(P, G, C, F):
    """The velocity filter's first pass: every fluid particle's fit and residual (stages.build_velocity_filter)."""
    n = P.x.shape[0]
    for c in prange(n_chunks(n)):
        filter_fit_over(c * CHUNK, min(n, (c + 1) * CHUNK), 1, P, G, C, F)


@pjit
def filter_apply(P, G, C, F):
    """The velocity filter's second pass: every fluid velocity less eps R(R(v))."""
    n = P.x.shape[0]
    for c in prange(n_chunks(n)):
        filter_apply_over(c * CHUNK, min(n, (c + 1) * CHUNK), 1, P, G, C, F)


@jit
def velocity_filter(P, G, C, F):
    """The velocity filter: all residuals known before any velocity changes."""
    filter_fit(P, G, C, F)
    filter_apply(P, G, C, F)


@jit
def filter_listed(P, C, F, Fs, G, blocks, nb, N):
    """The velocity filter over the neighbour list, each pair once (stages.build_velocity_filter_listed),
    on the calling thread: the fit's and the second pass's sums by the blocks of columns of :func:`interact`
    (the even ones into Fs.S, the odd ones into Fs.S2, as a team's rounds add them: the same sums), each
    followed by its per-particle finish.  Without a team a run that keeps a list has one thread: no
    parallel region here, whose compile costs more than it would buy."""
    n = P.x.shape[0]
    ncz = G.ncz
    for j in range(nb):
        lo = G.cell_start[blocks[j] * ncz]
        hi = G.cell_start[blocks[j + 1] * ncz]
        filter_fit_listed_over(lo, hi, 1, P, C, Fs.S if j % 2 == 0 else Fs.S2, N.start, N.pairs)
    filter_fit_finish_over(0, n, 1, P, C, F, Fs.S, Fs.S2)
    for j in range(nb):
        lo = G.cell_start[blocks[j] * ncz]
        hi = G.cell_start[blocks[j + 1] * ncz]
        filter_apply_listed_over(lo, hi, 1, P, C, F, Fs.S if j % 2 == 0 else Fs.S2, N.start, N.pairs)
    filter_apply_finish_over(0, n, 1, P, C, F, Fs.S, Fs.S2)


@jit
def filter_velocities(W, Q):
    """The velocity filter with eps = rate x the time since it last ran (at most 1): over the neighbour
    list where one is kept (it holds every pair within 2h: no sort needed), else from the cells right
    after a sort; with a team, its passes as rounds (blocks of columns and chunks, or chunks)."""
    F = W.Vf
    eps = filter_eps(F.rate, F.elapsed[0])
    F.elapsed[0] = 0.0
    if W.N.on:
        if Q.shape[0]:
            chunks = n_chunks(W.P.x.shape[0])
            blocks = W.nblocks[0]
            drive_round(W, Q, team.open_round(Q, FILTER_FIT_PAIRS, blocks), blocks)
            drive_round(W, Q, team.open_round(Q, FILTER_FIT_FINISH, chunks), chunks)
            drive_round(W, Q, team.open_round(Q, FILTER_APPLY_PAIRS, blocks), blocks)
            Q.view(np.float64)[team.PAYLOAD] = eps
            drive_round(W, Q, team.open_round(Q, FILTER_APPLY_FINISH, chunks), chunks)
        else:
            filter_listed(W.P, W.C, VelocityFilter(F.c0, F.c1, F.c2, F.c3, F.c4, F.ru, F.rw, F.elapsed, F.rate, eps),
                          W.Fs, W.G, W.blocks, W.nblocks[0], W.N)
        return
    if Q.shape[0]:
        chunks = n_chunks(W.P.x.shape[0])
        drive_round(W, Q, team.open_round(Q, FILTER_FIT, chunks), chunks)
        Q.view(np.float64)[team.PAYLOAD] = eps
        drive_round(W, Q, team.open_round(Q, FILTER_APPLY, chunks), chunks)
    else:
        velocity_filter(W.P, W.G, W.C, VelocityFilter(F.c0, F.c1, F.c2, F.c3, F.c4, F.ru, F.rw, F.elapsed, F.rate, eps))


@jit
def run_steps(W, L, T, t, t_target, steps, piston_x, max_steps, Q):
    """Solver.advance's loop, compiled (the same rules from stepping.py, the same passes).  Q: the
    control array of the team this thread drives (:func:`run_steps_team`), or NO_TEAM."""
    dmax_seen = 0.0
    evals = 0
    done = 0
    dt_last = 0.0
    N = W.N
    chunks = n_chunks(W.P.x.shape[0])
    while t < t_target - 1e-12 and done < max_steps:
        due = filter_due(W.Vf.rate, W.Vf.elapsed[0])
        if N.on:  # sort and list again once a particle may have come within 2h of one not listed
            if N.listed[0] == 0 or not moved_most(W.P, N, L.cfl * L.h / L.c0) <= N.half_skin:
                outside = sort_all(W)
                if outside:
                    return RunResult(OUTSIDE, float(outside), t, steps, piston_x, dt_last, dmax_seen, evals, done)
                need = build_neighbours_team(W, Q) if Q.shape[0] else build_neighbours(W.P, W.G, W.cell, N)
                if need:
                    return RunResult(NEIGHBOURS_FULL, float(need), t, steps, piston_x, dt_last, dmax_seen, evals,
                                     done)
        else:
            outside = sort_all(W)
            if outside:
                return RunResult(OUTSIDE, float(outside), t, steps, piston_x, dt_last, dmax_seen, evals, done)
        if due:
            filter_velocities(W, Q)
        bad, amax2, vmax, dmax = evaluate(W, Q)
        evals += 1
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
            xh = piston_x
            x1 = piston_x
            uh = 0.0
            u1 = 0.0
        half = Step(0.5 * dt, xh - piston_x, uh, L.damp_x0, L.damp_x1, L.beta)
        if Q.shape[0]:
            drive_round(W, Q, open_stage(Q, PREDICT, half, chunks), chunks)
        else:
            predictor(W.P, W.R, W.S0, W.C, half)
        force(W, Q, unliteral(AFTER_PAIRS, Q))  # limits not needed
        evals += 1
        whole = Step(dt, x1 - xh, u1, L.damp_x0, L.damp_x1, L.beta)
        if Q.shape[0]:
            drive_round(W, Q, open_stage(Q, CORRECT, whole, chunks), chunks)
        else:
            corrector(W.P, W.R, W.S0, W.C, whole)
        W.Vf.elapsed[0] += dt  # the velocity filter's clock
        piston_x = x1
        t = t + dt
        steps += 1
        done += 1
        dt_last = dt
        if L.relax_x1 > 0.0:
            if t >= L.relax_until - 1e-12:
                break  # the caller refreshes the targets and relaxes this step
            relax(W.P, W.pid, Relaxation(W.Zu, W.Zw, L.relax_x1, L.relax_rate, dt))
    return RunResult(OK, 0.0, t, steps, piston_x, dt_last, dmax_seen, evals, done)


# --------------------------------------------------------------------------
# a team of threads through a run of steps (team.py): the pair blocks and the
# list's build as rounds of tasks, everything else on the driver as without it
# --------------------------------------------------------------------------
#: no team: the parallel regions of the code above
NO_TEAM = np.zeros(0, np.int64)
#: the rounds' kinds of task: a block of columns' pairs; a chunk of CHUNK particles' list counts, list
#: fill, equation of state and rates cleared, odd blocks' sums added (and the step's limits), the
#: Symplectic predictor, its corrector (their Step in the control array's payload)
PAIR_BLOCKS, LIST_COUNT, LIST_FILL, BEFORE_PAIRS, AFTER_PAIRS, AFTER_PAIRS_LIMITS, PREDICT, CORRECT = range(1, 9)
#: the velocity filter's two passes from the cells, over chunks (the second's eps in the payload); over the
#: list, each pass's pairs over the blocks of columns and its finish over chunks (the last's eps in the payload)
FILTER_FIT, FILTER_APPLY = 9, 10
FILTER_FIT_PAIRS, FILTER_FIT_FINISH, FILTER_APPLY_PAIRS, FILTER_APPLY_FINISH = 11, 12, 13, 14


@jit
def open_stage(Q, kind, S, chunks):
    """The driver opens a round of the integrator's stage S (kind PREDICT or CORRECT) over the chunks; its
    Step goes to the control array's payload.  Returns the round's number."""
    _put_step(Q, S)
    return team.open_round(Q, kind, chunks)


@jit
def _put_step(Q, S):
    F = Q.view(np.float64)
    F[team.PAYLOAD] = S.dt
    F[team.PAYLOAD + 1] = S.piston_dx
    F[team.PAYLOAD + 2] = S.piston_u
    F[team.PAYLOAD + 3] = S.damp_x0
    F[team.PAYLOAD + 4] = S.damp_x1
    F[team.PAYLOAD + 5] = S.beta


@jit
def _step_of(Q):
    F = Q.view(np.float64)
    a = team.PAYLOAD
    return Step(F[a], F[a + 1], F[a + 2], F[a + 3], F[a + 4], F[a + 5])


@jit
def team_task(W, Q, kind, k):
    if kind == PAIR_BLOCKS or kind == FILTER_FIT_PAIRS or kind == FILTER_APPLY_PAIRS:
        G = W.G
        lo = G.cell_start[W.blocks[k] * G.ncz]
        hi = G.cell_start[W.blocks[k + 1] * G.ncz]
        if kind == FILTER_FIT_PAIRS:
            filter_fit_listed_over(lo, hi, 1, W.P, W.C, W.Fs.S if k % 2 == 0 else W.Fs.S2, W.N.start, W.N.pairs)
            return
        if kind == FILTER_APPLY_PAIRS:
            filter_apply_listed_over(lo, hi, 1, W.P, W.C, W.Vf, W.Fs.S if k % 2 == 0 else W.Fs.S2, W.N.start,
                                     W.N.pairs)
            return
        listed = W.N.on and W.N.listed[0] == 1
        if k % 2 == 0:
            _pair_block(lo, hi, W.P, G, W.C, W.R, W.cell, W.N, listed)
        else:
            _pair_block(lo, hi, W.P, G, W.C, W.R2, W.cell, W.N, listed)
        return
    n = W.P.x.shape[0]
    lo = k * CHUNK
    hi = min(n, (k + 1) * CHUNK)
    if kind == BEFORE_PAIRS:
        equation_of_state_over(lo, hi, 1, W.P, W.C)
        clear_rates_over(lo, hi, 1, W.P, W.C, W.R)
        _clear_odd(lo, hi, W.R2)
    elif kind == AFTER_PAIRS or kind == AFTER_PAIRS_LIMITS:
        _add_odd(lo, hi, W.R, W.R2)
        if kind == AFTER_PAIRS_LIMITS:
            _limits_of_chunk(k, n, W.P, W.R, W.C, W.limits)
    elif kind == PREDICT:
        predictor_over(lo, hi, 1, W.P, W.R, W.S0, W.C, _step_of(Q))
    elif kind == CORRECT:
        corrector_over(lo, hi, 1, W.P, W.R, W.S0, W.C, _step_of(Q))
    elif kind == FILTER_FIT:
        filter_fit_over(lo, hi, 1, W.P, W.G, W.C, W.Vf)
    elif kind == FILTER_APPLY:
        F = W.Vf
        eps = Q.view(np.float64)[team.PAYLOAD]
        filter_apply_over(lo, hi, 1, W.P, W.G, W.C,
                          VelocityFilter(F.c0, F.c1, F.c2, F.c3, F.c4, F.ru, F.rw, F.elapsed, F.rate, eps))
    elif kind == FILTER_FIT_FINISH:
        filter_fit_finish_over(lo, hi, 1, W.P, W.C, W.Vf, W.Fs.S, W.Fs.S2)
    elif kind == FILTER_APPLY_FINISH:
        F = W.Vf
        eps = Q.view(np.float64)[team.PAYLOAD]
        filter_apply_finish_over(lo, hi, 1, W.P, W.C, VelocityFilter(F.c0, F.c1, F.c2, F.c3, F.c4, F.ru, F.rw,
                                                                      F.elapsed, F.rate, eps), W.Fs.S, W.Fs.S2)
    else:
        N = W.N
        pairs_listed_over(lo, hi, 1, W.P, W.G, W.cell, N.r_list2, N.start, N.pairs, 1 if kind == LIST_FILL else 0)


@jit
def take_tasks(W, Q, gen, from_end):
    """Take round gen's tasks until none is left: the driver from the front, the others from the end."""
    while True:
        k = team.claim(Q, gen, from_end)
        if k < 0:
            return
        team_task(W, Q, team.atomic_load(Q, team.KIND), k)
        team.finished(Q)


# Numba optimises every compiled function with all it calls linked in, so each function above the
# pair loops costs compile time, once per literal value of an argument (it specialises on them):
# the rounds are opened where they are needed (team.open_round, small, takes the literal kind) and
# run by the one function below.
@jit
def drive_round(W, Q, gen, count):
    """The driver takes tasks of the round it opened and waits until all are done."""
    take_tasks(W, Q, gen, unliteral(0, Q) != 0)
    team.wait_round(Q, count)


@jit
def team_serve(W, Q):
    """A member other than the driver: the rounds' tasks until the driver stops the team or the member
    has idled long enough."""
    seen = 0
    while True:
        gen = team.next_round(Q, seen)
        if gen < 0:
            return
        seen = gen
        take_tasks(W, Q, gen, unliteral(1, Q) != 0)


@jit
def build_neighbours_team(W, Q):
    """build_neighbours with the counts and the fill as rounds of chunks of CHUNK particles (each
    particle's pairs are its own: the same list)."""
    N = W.N
    n = W.P.x.shape[0]
    chunks = n_chunks(n)
    N.listed[0] = 0
    drive_round(W, Q, team.open_round(Q, LIST_COUNT, chunks), chunks)
    need = _list_starts(N, n)
    if need:
        return need
    drive_round(W, Q, team.open_round(Q, LIST_FILL, chunks), chunks)
    _list_built(W.P, N)
    return 0


@jit
def team_member(driver, W, L, T, t, t_target, steps, piston_x, max_steps, Q, out):
    if driver:
        res = run_steps(W, L, T, t, t_target, steps, piston_x, max_steps, Q)
        team.stop(Q)
        out[0] = res.status
        out[1] = res.value
        out[2] = res.t
        out[3] = res.steps
        out[4] = res.piston_x
        out[5] = res.dt_last
        out[6] = res.max_density
        out[7] = res.evaluations
        out[8] = res.done
    else:
        team_serve(W, Q)


@pjit
def run_steps_team(P, R, R2, S0, G, C, pid, cid, cell, perm, cursor, iscratch, kscratch, blocks, nblocks, limits,
                   Vf, N, Zu, Zw, Fs, L, T, t, t_target, steps, piston_x, max_steps, Q, out, members):
    """run_steps with a team of ``members`` threads in one parallel region: the first drives, the others
    serve its rounds.  The result goes to out (RunResult's fields in order).  CpuArrays comes in field by
    field: a parallel region cannot take a named tuple of named tuples."""
    for r in prange(members):
        team_member(r == 0, CpuArrays(P, R, R2, S0, G, C, pid, cid, cell, perm, cursor, iscratch, kscratch, blocks,
                                      nblocks, limits, Vf, N, Zu, Zw, Fs), L, T, t, t_target,
                    steps, piston_x, max_steps, Q, out)


def _stale_with_imports(*kernels) -> None:
    """Numba checks a cached kernel against the file that defines it and nothing
    else, while these kernels compile the stages and physics of other modules:
    add those modules' bytes to the check, so an edit of stages.py or kernels.py
    alone recompiles the kernels rather than loading the old machine code.
    (Where Numba's cache does not look as expected, it keeps its own check.)"""
    sources = source_fingerprint(__name__)
    for k in kernels:
        cache_file = getattr(getattr(k, "_cache", None), "_cache_file", None)
        if cache_file is not None and hasattr(cache_file, "_source_stamp"):
            cache_file._source_stamp = (cache_file._source_stamp, sources)


_stale_with_imports(moved_most, build_neighbours, _pair_block, cell_ids,
                    counting_sort, gather, n_chunks, equation_of_state, interact_gather, column_blocks,
                    velocity_filter, filter_fit, filter_apply, filter_velocities,
                    filter_listed,
                    interact, _clear_odd, _add_odd, predictor, corrector, sort_all,
                    reorder, _gather_sorted, _copy_back, evaluate, run_steps,
                    fluid_fraction_column, pressure_at, step_limits, _limits_of_chunk, leaked_count, relax,
                    _list_starts, _list_built, build_neighbours_team, force, team_task,
                    _put_step, _step_of, open_stage, unliteral, take_tasks, drive_round, team_serve, team_member,
                    run_steps_team)


# --------------------------------------------------------------------------
# the solver
# --------------------------------------------------------------------------
@contextmanager
def _compiled_and_held(dispatcher, args):
    """Compile ``dispatcher`` for ``args`` (or load it from the cache) where Ctrl-C may interrupt it,
    then hold Ctrl-C and SIGTERM for the compiled call (:mod:`wavegym.interrupts`: a handler that
    raises inside compiled code kills the process)."""
    overloads = getattr(dispatcher, "overloads", None)  # None: not a Numba dispatcher (a test's stand-in)
    if overloads is not None:
        sig = tuple(nb.typeof(a) for a in args)
        if sig not in overloads:
            dispatcher.compile(sig)
    with signals_held():
        yield


class CpuSolver(Solver):
    """The particle arrays in host memory, sorted and stepped by the kernels above."""

    name = "cpu"
    # (the table's pair loop is the gather; interact() below runs the pair-once loop)
    kernels = Kernels(equation_of_state, interact_gather, predictor, corrector,
                      fluid_fraction_column, pressure_at, relax, filter_fit, filter_apply)

    def _allocate(self, n: int, ncell: int) -> None:
        self.cid = np.empty(n, np.int64)
        self.cell = np.zeros(n, np.int64)  # the cell each (sorted) particle was sorted into
        self._blocks = np.zeros(MAX_BLOCKS + 1, np.int64)
        self._nblocks = np.zeros(1, np.int64)
        self.perm = np.empty(n, np.int64)
        self.cell_start = np.zeros(ncell + 1, np.int64)
        self._cursor = np.zeros(ncell, np.int64)
        self._iscratch = np.empty(n, np.int64)
        self._kscratch = np.empty(n, np.int8)
        self._limits = np.zeros((max(1, n_chunks(n)), 4))
        self._odd = Rates(*(np.zeros(n, self.rate_dtype) for _ in range(4)))
        self._neighbours = Neighbours(np.zeros(n + 1, np.int64), np.zeros(0, np.uint32), np.zeros(0), np.zeros(0),
                                      np.zeros(1, np.int64), 0.0, 0.0, 0)
        self._filter_sums = FilterSums(*(np.zeros((1, stages.FILTER_SUMS)) for _ in range(2)))

    def set_neighbour_skin(self, skin: float) -> None:
        """Keep the pair loop's neighbours in a list over steps, out to 2h + skin (m), below
        LIST_BELOW particles; 0: search the cells after every sort.  The list's storage is sized by
        its first build (advance)."""
        N = self._neighbours
        if skin <= 0.0 or self.n >= LIST_BELOW:
            self._neighbours = N._replace(on=0, pairs=np.zeros(0, np.uint32), xb=np.zeros(0), zb=np.zeros(0))
        else:
            reach = 2.0 * self.constants.h + skin
            self._neighbours = N._replace(xb=np.zeros(self.n), zb=np.zeros(self.n), r_list2=float(reach * reach),
                                          half_skin=float(0.5 * skin), on=1)
            N.listed[0] = 0
        self._size_filter_sums()

    def _place(self, host: np.ndarray, dtype) -> np.ndarray:
        return np.array(host, dtype=dtype)

    def _run(self, kernel, n: int, *args):
        return kernel(*args)

    def sort(self, defer: bool = False) -> int:
        self._neighbours.listed[0] = 0  # the list holds indices of the order before
        G = self.grid()
        outside = cell_ids(self.x, self.z, G, self.cid)
        if outside:
            return outside  # the arrays stay as they were: the tank raises
        counting_sort(self.cid, G.ncx * G.ncz, self.cell_start, self._cursor, self.perm)
        tmp = self.x0  # x0..r0 are free between steps: use them as gather scratch
        for name in FLOAT_STATE:
            arr = getattr(self, name)
            gather(arr, self.perm, tmp)
            setattr(self, name, tmp)
            tmp = arr
        self.x0 = tmp
        gather(self.pid, self.perm, self._iscratch)
        self.pid, self._iscratch = self._iscratch, self.pid
        gather(self.kind, self.perm, self._kscratch)  # no temporary per step
        self.kind, self._kscratch = self._kscratch, self.kind
        gather(self.cid, self.perm, self.cell)
        self._nblocks[0] = column_blocks(self.cell_start, G.ncx, G.ncz, G.reach, self._blocks)
        return 0

    def set_velocity_filter(self, rate: float) -> None:
        super().set_velocity_filter(rate)
        self._size_filter_sums()

    def _size_filter_sums(self) -> None:
        """The filter's sums over the list: a row per particle where both are on, else one unused row."""
        rows = self.n if self.vf_rate > 0.0 and self._neighbours.on else 1
        if self._filter_sums.S.shape[0] != rows:
            self._filter_sums = FilterSums(*(np.zeros((rows, stages.FILTER_SUMS)) for _ in range(2)))

    def interact(self) -> None:
        """One force evaluation from Python."""
        interact(self.state(), self.grid(), self.constants, self.rates(), self._odd, self.cell, self._blocks,
                 self._nblocks[0], self._neighbours)

    def arrays(self) -> CpuArrays:
        return CpuArrays(self.state(), self.rates(), self._odd, self.start(), self.grid(), self.constants, self.pid,
                         self.cid, self.cell, self.perm, self._cursor, self._iscratch, self._kscratch,
                         self._blocks, self._nblocks, self._limits, self.velocity_filter(), self._neighbours, *self._targets(), self._filter_sums)

    def advance(self, L, T, t, t_target, steps, piston_x, max_steps) -> RunResult:
        done = evals = 0
        dmax = 0.0
        while True:
            r = self._run_steps(L, T, float(t), float(t_target), int(steps), float(piston_x), int(max_steps - done))
            done += r.done
            evals += r.evaluations
            dmax = max(dmax, r.max_density)
            if r.status != NEIGHBOURS_FULL:
                return r._replace(done=done, evaluations=evals, max_density=dmax)
            # room for the pairs and LIST_ROOM more, then on from the step that asked (nothing moved but the sort)
            self._neighbours = self._neighbours._replace(pairs=np.zeros(int(LIST_ROOM * r.value), np.uint32))
            t, steps, piston_x = r.t, r.steps, r.piston_x

    def team_members(self) -> int:
        """The threads a run of steps keeps as a team now (1: none; :meth:`_team_members`)."""
        return self._team_members(self.arrays())

    def _run_steps(self, L, T, t, t_target, steps, piston_x, max_steps) -> RunResult:
        W = self.arrays()
        members = self._team_members(W)
        if members < 2:
            args = (W, L, T, t, t_target, steps, piston_x, max_steps, NO_TEAM)
            with _compiled_and_held(run_steps, args):
                return run_steps(*args)
        out = np.zeros(9)
        args = (*W, L, T, t, t_target, steps, piston_x, max_steps, team.control(), out, members)
        with _compiled_and_held(run_steps_team, args):
            run_steps_team(*args)
        return RunResult(int(out[0]), out[1], out[2], int(out[3]), out[4], out[5], out[6], int(out[7]), int(out[8]))

    def _team_members(self, W) -> int:
        """The threads of a team for this run (team.py): Numba's thread count, or 1 (no team) below 2
        threads, from TEAM_BELOW particles up (where the parallel regions pay), and on a threading layer that may run a region's iterations one after another (TBB: the members would then
        run after the driver, which does every task itself, and only cost their idle wait)."""
        if self.n >= TEAM_BELOW:
            return 1
        members = nb.get_num_threads()
        if members < 2:
            return 1
        try:
            layer = nb.threading_layer()
        except ValueError:  # no parallel region has run yet: this run goes without a team
            return 1
        return members if layer in TEAM_LAYERS else 1

    def write(self, state: dict) -> None:
        super().write(state)
        self._neighbours.listed[0] = 0

    def limits(self):
        step_limits(self.state(), self.rates(), self.constants, self._limits)
        lim = self._limits
        return lim[:, 3].sum(), lim[:, 0].max(), lim[:, 1].max(), lim[:, 2].max(), 0

    def leaked(self, piston_x: float, length: float) -> int:
        return int(leaked_count(self.state(), piston_x, length))

    def _to_host(self, a) -> np.ndarray:
        return a.copy()

    def _write(self, a, values) -> None:
        a[:] = values

    def _scratch(self) -> list:
        N = self._neighbours
        return [self.cid, self.cell, self._blocks, self._nblocks, self.perm, self.cell_start, self._cursor,
                self._iscratch, self._kscratch, self._limits, *self._odd, N.start, N.pairs, N.xb, N.zb,
                *self._filter_sums]

