"""CUDA backend: the stages of :mod:`wavegym.sph.stages` in numba-cuda kernels.

:class:`CudaSolver` keeps the particle state on the device and runs the same
per-particle functions as the CPU (:mod:`wavegym.sph.stages` compiled with
``cuda.jit(device=True)``), one thread per particle in grid-stride loops (so
the same code runs with a handful of threads in Numba's CUDA simulator).  What
is the device's own: the loops, the sort by cell and the reductions.

Sorting by cell is a counting sort on the device: an atomic histogram of cell
ids, a two-level block scan into ``cell_start``, an atomic scatter into the
cells' slots and a per-cell insertion sort of the few particles in each cell
by their previous slot, which makes the sort stable -- the permutation is the
CPU's, bit for bit, and runs are reproducible.

Precision: positions, velocities and densities (the integrated state), and all
pair arithmetic, are float64.  A step moves a particle by ~1e-5 m while the
float32 spacing at x = 6 m is 5e-7 m, and the density diffusion works on
rho_a - rho_b ~ 0.06 kg/m^3 next to rho ~ 1000 kg/m^3 (float32 spacing
6e-5), so float32 there would cost percent-level errors; data-centre GPUs run
float64 at half the float32 rate.  float32 holds what is only ever added to
float64 state once, scaled by dt, or used as a bound: the rates ax, az, drho,
the sound speed and the viscous time-step bound (relative rounding 6e-8).

Host-device traffic per time step: one 48-byte read of the reduction flags
(maximum acceleration and viscous rate for dt, density deviation, NaN and
out-of-domain counts), which the host needs anyway to choose dt and evaluate
the piston motion (a Python object).  Probe samples copy a fluid-fraction
column (~1 kB) or one pressure per probe.  Nothing else moves.
"""
from __future__ import annotations

import numpy as np
from numba import config as _nb_config
from numba import cuda, float64, int32

from . import stages
from .solver import Kernels, Solver

SIMULATOR = bool(getattr(_nb_config, "ENABLE_CUDASIM", 0))

# launch shapes: one thread per particle on a GPU; a few threads in the
# simulator (each simulated thread is a Python thread), still over two blocks
# so that the multi-block paths (scan, reductions) run there too
TPB = 2 if SIMULATOR else 256
TPB_INTERACT = 2 if SIMULATOR else 128
TPB_COLUMN = 2 if SIMULATOR else 64
SIM_BLOCKS = 2
MAX_BLOCKS = 65535
SCAN_TPB = 2 if SIMULATOR else 256
SCAN_IPT = 64 if SIMULATOR else 8
SCAN_CHUNK = SCAN_TPB * SCAN_IPT
RED_TPB = TPB

_dev = cuda.jit(device=True)

# the stages shared line for line with the CPU
# (rates_symmetric writes to neighbours: it would need atomics here; the GPU gathers)
(cell_of, equation_of_state_over, rates_over, _, _, limits_over, predictor_over, corrector_over,
 fluid_fraction_over, pressure_at_point,
 leaked_over, relax_over) = stages.build(_dev)

filter_fit_over, filter_apply_over = stages.build_velocity_filter(_dev)

# flags (float64 device array): 0 max |a|^2 of fluid, 1 max viscous rate mu,
# 2 max |rho/rho0 - 1| of fluid, 3 NaN count, 4 particles outside the grid,
# 5 leaked fluid particles
N_FLAGS = 6


def _grid(n, tpb=TPB):
    if SIMULATOR:
        return SIM_BLOCKS, tpb
    return max(1, min((n + tpb - 1) // tpb, MAX_BLOCKS)), tpb


# --------------------------------------------------------------------------
# neighbour grid: counting sort on the device
# --------------------------------------------------------------------------
@cuda.jit
def _fill_i32(a, v):
    for i in range(cuda.grid(1), a.shape[0], cuda.gridsize(1)):
        a[i] = v


@cuda.jit
def _reset_flags(flags, lo, hi):
    if cuda.grid(1) == 0:
        for k in range(lo, hi):
            flags[k] = 0.0


@cuda.jit
def _cell_ids(x, z, G, cid, counts, flags):
    """cid and the per-cell histogram; particles off the grid (or NaN) are
    clamped into it and counted in flags[4]."""
    for i in range(cuda.grid(1), x.shape[0], cuda.gridsize(1)):
        c, off = cell_of(x[i], z[i], G)
        if off:
            cuda.atomic.add(flags, 4, 1.0)
        cid[i] = c
        cuda.atomic.add(counts, c, 1)


@cuda.jit
def _scan_chunks(counts, ncell, out, chunk_sums):
    """out[c] = exclusive prefix sum of counts within each chunk of SCAN_CHUNK cells."""
    tmp = cuda.shared.array(SCAN_TPB, int32)
    t = cuda.threadIdx.x
    blk = cuda.blockIdx.x
    base = blk * SCAN_CHUNK + t * SCAN_IPT
    s = 0
    for j in range(SCAN_IPT):
        c = base + j
        if c < ncell:
            s += counts[c]
    tmp[t] = s
    cuda.syncthreads()
    off = 1
    while off < SCAN_TPB:  # Hillis-Steele inclusive scan of the per-thread sums
        v = 0
        if t >= off:
            v = tmp[t - off]
        cuda.syncthreads()
        tmp[t] += v
        cuda.syncthreads()
        off *= 2
    run = tmp[t] - s
    for j in range(SCAN_IPT):
        c = base + j
        if c < ncell:
            out[c] = run
            run += counts[c]
    if t == SCAN_TPB - 1:
        chunk_sums[blk] = tmp[t]


@cuda.jit
def _scan_chunk_sums(chunk_sums, nchunks):
    """Exclusive scan in place on one thread: the top level, a handful of totals."""
    if cuda.grid(1) == 0:
        run = 0
        for k in range(nchunks):
            v = chunk_sums[k]
            chunk_sums[k] = run
            run += v


@cuda.jit
def _add_offsets(a, offsets, m):
    for c in range(cuda.grid(1), m, cuda.gridsize(1)):
        a[c] += offsets[c // SCAN_CHUNK]


@cuda.jit
def _add_chunk_offsets(cell_start, chunk_sums, ncell, n, cursor):
    for c in range(cuda.grid(1), ncell, cuda.gridsize(1)):
        v = cell_start[c] + chunk_sums[c // SCAN_CHUNK]
        cell_start[c] = v
        cursor[c] = v
    if cuda.grid(1) == 0:
        cell_start[ncell] = n


@cuda.jit
def _scatter(cid, cursor, perm):
    for i in range(cuda.grid(1), cid.shape[0], cuda.gridsize(1)):
        perm[cuda.atomic.add(cursor, cid[i], 1)] = i


@cuda.jit
def _order_cells(cell_start, ncell, perm):
    """Insertion-sort each cell's slots by previous index: the stable order of cpu.counting_sort."""
    for c in range(cuda.grid(1), ncell, cuda.gridsize(1)):
        lo = cell_start[c]
        hi = cell_start[c + 1]
        for k in range(lo + 1, hi):
            v = perm[k]
            j = k - 1
            while j >= lo and perm[j] > v:
                perm[j + 1] = perm[j]
                j -= 1
            perm[j + 1] = v


@cuda.jit
def _gather(perm, x, z, u, w, rho, pid, kind, x2, z2, u2, w2, rho2, pid2, kind2):
    for k in range(cuda.grid(1), perm.shape[0], cuda.gridsize(1)):
        i = perm[k]
        x2[k] = x[i]
        z2[k] = z[i]
        u2[k] = u[i]
        w2[k] = w[i]
        rho2[k] = rho[i]
        pid2[k] = pid[i]
        kind2[k] = kind[i]


def scan_scratch(ncell):
    """The three int32 scratch arrays scan_cells needs for ncell cells."""
    n1 = (ncell + SCAN_CHUNK - 1) // SCAN_CHUNK
    return (cuda.device_array(n1, np.int32), cuda.device_array(n1, np.int32),
            cuda.device_array((n1 + SCAN_CHUNK - 1) // SCAN_CHUNK, np.int32))


def scan_cells(counts, cell_start, cursor, chunk_sums, chunk_offsets, chunk_sums2, n):
    """cell_start[c] = sum(counts[:c]) (and cursor = the same), cell_start[ncell] = n.

    Two levels of block scans (SCAN_CHUNK cells per block) and a serial scan of
    the few top-level totals: ncell up to SCAN_CHUNK^2 times a few.
    """
    ncell = counts.shape[0]
    n1 = chunk_sums.shape[0]
    n2 = chunk_sums2.shape[0]
    _scan_chunks[n1, SCAN_TPB](counts, ncell, cell_start, chunk_sums)
    _scan_chunks[n2, SCAN_TPB](chunk_sums, n1, chunk_offsets, chunk_sums2)
    _scan_chunk_sums[1, 1](chunk_sums2, n2)
    bl, tp = _grid(n1)
    _add_offsets[bl, tp](chunk_offsets, chunk_sums2, n1)
    bl, tp = _grid(ncell)
    _add_chunk_offsets[bl, tp](cell_start, chunk_offsets, ncell, n, cursor)


# --------------------------------------------------------------------------
# the passes over all particles: each thread takes its grid-stride range
# --------------------------------------------------------------------------
@cuda.jit
def _equation_of_state(P, C):
    equation_of_state_over(cuda.grid(1), P.x.shape[0], cuda.gridsize(1), P, C)


@cuda.jit
def _interact(P, G, C, R):
    rates_over(cuda.grid(1), P.x.shape[0], cuda.gridsize(1), P, G, C, R)


@cuda.jit
def _predictor(P, R, S0, C, S):
    predictor_over(cuda.grid(1), P.x.shape[0], cuda.gridsize(1), P, R, S0, C, S)


@cuda.jit
def _corrector(P, R, S0, C, S):
    corrector_over(cuda.grid(1), P.x.shape[0], cuda.gridsize(1), P, R, S0, C, S)


@cuda.jit
def _relax(P, pid, Z):
    relax_over(cuda.grid(1), P.x.shape[0], cuda.gridsize(1), P, pid, Z)


@cuda.jit
def _filter_fit(P, G, C, F):
    filter_fit_over(cuda.grid(1), P.x.shape[0], cuda.gridsize(1), P, G, C, F)


@cuda.jit
def _filter_apply(P, G, C, F):
    filter_apply_over(cuda.grid(1), P.x.shape[0], cuda.gridsize(1), P, G, C, F)


@cuda.jit
def _fluid_fraction_column(xp, dz, P, G, C, frac):
    """One thread per height z_k = k dz."""
    fluid_fraction_over(cuda.grid(1), frac.shape[0], cuda.gridsize(1), xp, dz, P, G, C, frac)


@cuda.jit
def _pressure_at(xp, zp, P, G, C, out):
    """One thread (a probe reads ~100 particles)."""
    if cuda.grid(1) == 0:
        out[0] = pressure_at_point(xp, zp, P, G, C)


# --------------------------------------------------------------------------
# reductions
# --------------------------------------------------------------------------
@cuda.jit
def _step_limits(P, R, C, flags):
    """Block-reduce max |a|^2, max mu, max |rho/rho0 - 1| and the NaN count into flags[0:4]."""
    s_a = cuda.shared.array(RED_TPB, float64)
    s_v = cuda.shared.array(RED_TPB, float64)
    s_d = cuda.shared.array(RED_TPB, float64)
    s_b = cuda.shared.array(RED_TPB, float64)
    amax, vmax, dmax, bad = limits_over(cuda.grid(1), P.x.shape[0], cuda.gridsize(1), P, R, C)
    t = cuda.threadIdx.x
    s_a[t] = amax
    s_v[t] = vmax
    s_d[t] = dmax
    s_b[t] = bad
    cuda.syncthreads()
    half = RED_TPB // 2
    while half > 0:
        if t < half:
            s_a[t] = max(s_a[t], s_a[t + half])
            s_v[t] = max(s_v[t], s_v[t + half])
            s_d[t] = max(s_d[t], s_d[t + half])
            s_b[t] += s_b[t + half]
        cuda.syncthreads()
        half //= 2
    if t == 0:
        cuda.atomic.max(flags, 0, s_a[0])
        cuda.atomic.max(flags, 1, s_v[0])
        cuda.atomic.max(flags, 2, s_d[0])
        if s_b[0] > 0.0:
            cuda.atomic.add(flags, 3, s_b[0])


@cuda.jit
def _leaked_count(P, piston_x, length, flags):
    n = leaked_over(cuda.grid(1), P.x.shape[0], cuda.gridsize(1), P, piston_x, length)
    if n > 0:
        cuda.atomic.add(flags, 5, float64(n))


#: threads per block of the kernels that do not take TPB (a pressure probe is one thread's work)
_THREADS = {_interact: TPB_INTERACT, _filter_fit: TPB_INTERACT, _filter_apply: TPB_INTERACT,
            _fluid_fraction_column: TPB_COLUMN, _pressure_at: 1}


# --------------------------------------------------------------------------
# the solver
# --------------------------------------------------------------------------
class CudaSolver(Solver):
    """The particle arrays on a CUDA device; one small copy to the host per time step."""

    name = "cuda"
    kernels = Kernels(_equation_of_state, _interact, _predictor, _corrector,
                      _fluid_fraction_column, _pressure_at, _relax, _filter_fit, _filter_apply)
    rate_dtype = np.float32

    def _allocate(self, n: int, ncell: int) -> None:
        if n >= 2 ** 31 - 1:
            raise ValueError(f"{n} particles: the CUDA backend indexes with int32")
        self._kscratch = cuda.device_array(n, np.int8)
        self._iscratch = cuda.device_array(n, np.int64)
        self.cid = cuda.device_array(n, np.int32)
        self.perm = cuda.device_array(n, np.int32)
        self.cell_start = cuda.device_array(ncell + 1, np.int32)
        self._cursor = cuda.device_array(ncell, np.int32)
        self._counts = cuda.device_array(ncell, np.int32)
        # two-level scan: cells -> chunk totals -> totals of chunk totals (a few, scanned serially)
        self._chunk_sums, self._chunk_offsets, self._chunk_sums2 = scan_scratch(ncell)
        self._flags = cuda.to_device(np.zeros(N_FLAGS))
        self._hflags = np.zeros(N_FLAGS)
        self._outside_pending = False

    def _place(self, host, dtype):
        return cuda.to_device(np.ascontiguousarray(host, dtype))

    def _run(self, kernel, n: int, *args) -> None:
        bl, tp = _grid(n, _THREADS.get(kernel, TPB))
        kernel[bl, tp](*args)

    def _to_host(self, a) -> np.ndarray:
        return a.copy_to_host()

    def _write(self, a, values) -> None:
        a.copy_to_device(values)

    def _scratch(self) -> list:
        return [self._kscratch, self._iscratch, self.cid, self.perm, self.cell_start, self._cursor, self._counts,
                self._chunk_sums, self._chunk_offsets, self._chunk_sums2, self._flags]

    def sort(self, defer: bool = False) -> int:
        """The device sort; with ``defer`` the off-grid count is read with the step's limits (one transfer)."""
        n = self.n
        G = self.grid()
        ncell = G.ncx * G.ncz
        bl, tp = _grid(ncell)
        _fill_i32[bl, tp](self._counts, 0)
        _reset_flags[1, 1](self._flags, 4, 5)
        bl, tp = _grid(n)
        _cell_ids[bl, tp](self.x, self.z, G, self.cid, self._counts, self._flags)
        scan_cells(self._counts, self.cell_start, self._cursor, self._chunk_sums, self._chunk_offsets,
                   self._chunk_sums2, n)
        _scatter[bl, tp](self.cid, self._cursor, self.perm)
        bl, tp = _grid(ncell)
        _order_cells[bl, tp](self.cell_start, ncell, self.perm)
        # x0..r0 are free between steps: the gather's scratch, then swapped in
        bl, tp = _grid(n)
        _gather[bl, tp](self.perm, self.x, self.z, self.u, self.w, self.rho, self.pid, self.kind,
                        self.x0, self.z0, self.u0, self.w0, self.r0, self._iscratch, self._kscratch)
        self.x, self.x0, self.z, self.z0 = self.x0, self.x, self.z0, self.z
        self.u, self.u0, self.w, self.w0 = self.u0, self.u, self.w0, self.w
        self.rho, self.r0 = self.r0, self.rho
        self.pid, self._iscratch = self._iscratch, self.pid
        self.kind, self._kscratch = self._kscratch, self.kind
        if defer:
            self._outside_pending = True
            return 0
        self._flags.copy_to_host(self._hflags)
        return int(self._hflags[4])

    def limits(self):
        _reset_flags[1, 1](self._flags, 0, 4)
        bl, _ = _grid(self.n, RED_TPB)
        _step_limits[bl, RED_TPB](self.state(), self.rates(), self.constants, self._flags)
        f = self._hflags
        self._flags.copy_to_host(f)
        outside = int(f[4]) if self._outside_pending else 0
        self._outside_pending = False
        return f[3], f[0], f[1], f[2], outside

    def leaked(self, piston_x: float, length: float) -> int:
        _reset_flags[1, 1](self._flags, 5, 6)
        bl, tp = _grid(self.n)
        _leaked_count[bl, tp](self.state(), piston_x, length, self._flags)
        self._flags.copy_to_host(self._hflags)
        return int(self._hflags[5])

    def synchronize(self) -> None:
        cuda.synchronize()
