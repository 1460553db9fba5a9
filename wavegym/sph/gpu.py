"""CUDA backend: the twin of :mod:`wavegym.sph.cpu` in numba-cuda.

The module-level functions below have the signatures of their namesakes in
``cpu.py`` and take device arrays; :class:`CudaSPHTank` keeps the particle
state on the device and lets :class:`~wavegym.sph.tank.SPHTank` sequence these
functions exactly as it sequences the CPU kernels.  The pair physics is the
same source: :mod:`wavegym.sph.kernels` compiled with
``cuda.jit(device=True)``; the time-integration stages and the pressure
read-out are the same lines too (:mod:`wavegym.sph.stages`, compiled for each
backend), so only the interaction's pair loop, the sort and the reductions are
written per device.

Kernels run one thread per particle (grid-stride loops, so the same code runs
with a handful of threads in Numba's CUDA simulator).  Sorting by cell is a
counting sort on the device: an atomic histogram of cell ids, a two-level
block scan into ``cell_start``, an atomic scatter into the cells' slots and
a per-cell insertion sort of the few particles in each cell by their previous
slot, which makes the sort stable -- the permutation is the CPU's, bit for bit,
and runs are reproducible.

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

import math

import numpy as np
from numba import config as _nb_config
from numba import cuda, float64, int32

from ..errors import SimulationDiverged
from . import cpu as C
from . import kernels as K
from . import stages
from .backends import BackendUnavailable, cuda_status
from .geometry import FLUID
from .tank import SPHTank

SIMULATOR = bool(getattr(_nb_config, "ENABLE_CUDASIM", 0))

# launch shapes: one thread per particle on a GPU; a few threads in the
# simulator (each simulated thread is a Python thread), still over two blocks
# so that the multi-block paths (scan, reductions) run there too
TPB = 2 if SIMULATOR else 256
TPB_INTERACT = 2 if SIMULATOR else 128
SIM_BLOCKS = 2
MAX_BLOCKS = 65535
SCAN_TPB = 2 if SIMULATOR else 256
SCAN_IPT = 64 if SIMULATOR else 8
SCAN_CHUNK = SCAN_TPB * SCAN_IPT
RED_TPB = TPB

_dev = cuda.jit(device=True)
w_kernel = _dev(K.wendland_w)
grad_factor = _dev(K.wendland_grad_factor)
tait = _dev(K.tait_pressure)
sound = _dev(K.sound_speed)
viscous_rate = _dev(K.viscous_rate)
viscosity = _dev(K.monaghan_viscosity)

# the per-particle stages shared line for line with the CPU (stages.py)
(predictor_particle, corrector_particle, verlet_kick_drift_particle, verlet_kick_particle,
 pressure_at_point) = stages.build(_dev)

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
def _cell_ids(x, z, xmin, zmin, inv_cell, ncx, ncz, cid, counts, flags):
    """cid and the per-cell histogram; particles off the grid (or NaN) are
    clamped into it and counted in flags[4], as cpu.cell_ids counts them."""
    for i in range(cuda.grid(1), x.shape[0], cuda.gridsize(1)):
        xi = x[i]
        zi = z[i]
        if not (xi == xi and zi == zi):
            cuda.atomic.add(flags, 4, 1.0)
            c = 0
        else:
            fx = (xi - xmin) * inv_cell
            fz = (zi - zmin) * inv_cell
            # int() truncates like the CPU kernel: inside iff -1 < f < n
            inside = fx > -1.0 and fx < ncx and fz > -1.0 and fz < ncz
            if inside:
                cx = int(fx)
                cz = int(fz)
            else:
                cuda.atomic.add(flags, 4, 1.0)
                cx = 0 if not fx > -1.0 else (ncx - 1 if not fx < ncx else int(fx))
                cz = 0 if not fz > -1.0 else (ncz - 1 if not fz < ncz else int(fz))
            c = cx * ncz + cz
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
# interactions
# --------------------------------------------------------------------------
@cuda.jit
def _equation_of_state(rho, rho0, B, gamma, c0, p_rho, csound, inv_rho):
    for i in range(cuda.grid(1), rho.shape[0], cuda.gridsize(1)):
        r = rho[i]
        inv_rho[i] = 1.0 / r
        p_rho[i] = tait(r, rho0, B, gamma) / r
        csound[i] = sound(r, rho0, c0, gamma)


@cuda.jit
def _interact(x, z, u, w, rho, p_rho, csound, inv_rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz, reach,
              mass, h, alpha_d, rho0, c0, alpha, delta, diffusion, g, ax, az, drho, visc_max):
    """cpu.interact, one thread per particle a, neighbours visited in the same order."""
    h_inv = 1.0 / h
    r_max2 = 4.0 * h * h
    eta2 = 0.01 * h * h
    dif = 2.0 * delta * h * c0 if diffusion != 0 else 0.0
    # Fourtakas: subtract the hydrostatic density difference rho0 g (z_b - z_a) / c0^2
    hyd = rho0 * g / (c0 * c0) if diffusion == 2 else 0.0
    for a in range(cuda.grid(1), x.shape[0], cuda.gridsize(1)):
        xa = x[a]
        za = z[a]
        ua = u[a]
        wa = w[a]
        ra = rho[a]
        pra = p_rho[a]
        ia = inv_rho[a]
        ca = float64(csound[a])
        fluid_a = kind[a] == FLUID
        sax = 0.0
        saz = 0.0
        sdr = 0.0
        vmax = 0.0
        cx = min(max(int((xa - xmin) * inv_cell), 0), ncx - 1)
        cz = min(max(int((za - zmin) * inv_cell), 0), ncz - 1)
        z_lo = max(cz - reach, 0)
        z_hi = min(cz + reach, ncz - 1)
        for ccx in range(max(cx - reach, 0), min(cx + reach + 1, ncx)):
            base = ccx * ncz
            b0 = cell_start[base + z_lo]
            b1 = cell_start[base + z_hi + 1]
            for b in range(b0, b1):
                dx = xa - x[b]
                dz = za - z[b]
                r2 = dx * dx + dz * dz
                if r2 >= r_max2 or b == a:
                    continue
                fluid_b = kind[b] == FLUID
                if not fluid_a:
                    if fluid_b:
                        F = grad_factor(math.sqrt(r2), h_inv, alpha_d)
                        sdr += mass * F * ((ua - u[b]) * dx + (wa - w[b]) * dz)
                    continue
                F = grad_factor(math.sqrt(r2), h_inv, alpha_d)
                dot_ur = (ua - u[b]) * dx + (wa - w[b]) * dz
                rb = rho[b]
                ib = inv_rho[b]
                fb = 1.0 if fluid_b else 0.0
                # continuity m_b u_ab.gradW, plus 2 delta h c0 (rho_a - rho_b - hydrostatic) F V_b
                sdr += mass * F * (dot_ur + dif * fb * (ra - rb - hyd * (z[b] - za)) * ib)
                # (P_a + P_b)/(rho_a rho_b) with per-particle P/rho and 1/rho, plus Pi_ab
                mu = viscous_rate(dot_ur, r2, h, eta2)
                pterm = pra * ib + p_rho[b] * ia + viscosity(mu, 0.5 * (ca + csound[b]), 0.5 * (ra + rb), alpha)
                vmax = max(vmax, -mu)
                coef = -mass * F * pterm
                sax += coef * dx
                saz += coef * dz
        drho[a] = sdr
        if fluid_a:
            ax[a] = sax
            az[a] = saz - g
        else:
            ax[a] = 0.0
            az[a] = 0.0
        visc_max[a] = vmax


@cuda.jit
def _step_limits(ax, az, drho, rho, visc_max, kind, rho0, flags):
    """Block-reduce max |a|^2, max mu, max |rho/rho0 - 1| and the NaN count into flags[0:4]."""
    s_a = cuda.shared.array(RED_TPB, float64)
    s_v = cuda.shared.array(RED_TPB, float64)
    s_d = cuda.shared.array(RED_TPB, float64)
    s_b = cuda.shared.array(RED_TPB, float64)
    amax = 0.0
    vmax = 0.0
    dmax = 0.0
    bad = 0.0
    for i in range(cuda.grid(1), ax.shape[0], cuda.gridsize(1)):
        axi = float64(ax[i])
        azi = float64(az[i])
        a2 = axi * axi + azi * azi
        dr = float64(drho[i])
        ri = rho[i]
        if not (a2 == a2) or not (dr == dr) or not (ri == ri):
            bad += 1.0
            continue
        if kind[i] == FLUID:
            amax = max(amax, a2)
            dmax = max(dmax, abs(ri / rho0 - 1.0))
        vmax = max(vmax, float64(visc_max[i]))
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


# --------------------------------------------------------------------------
# time integration
# --------------------------------------------------------------------------
@cuda.jit
def _predictor(x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt2, piston_dx, piston_u, rho0):
    for i in range(cuda.grid(1), x.shape[0], cuda.gridsize(1)):
        predictor_particle(i, x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt2, piston_dx, piston_u,
                           rho0)


@cuda.jit
def _corrector(x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt, piston_dx, piston_u, rho0,
               damp_x0, damp_x1, beta):
    for i in range(cuda.grid(1), x.shape[0], cuda.gridsize(1)):
        corrector_particle(i, x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt, piston_dx, piston_u,
                           rho0, damp_x0, damp_x1, beta)


@cuda.jit
def _verlet_kick_drift(x, z, u, w, rho, kind, ax, az, drho, dt, piston_dx, piston_u, rho0):
    for i in range(cuda.grid(1), x.shape[0], cuda.gridsize(1)):
        verlet_kick_drift_particle(i, x, z, u, w, rho, kind, ax, az, drho, dt, piston_dx, piston_u, rho0)


@cuda.jit
def _verlet_kick(u, w, rho, kind, x, ax, az, drho, dt, rho0, damp_x0, damp_x1, beta):
    for i in range(cuda.grid(1), u.shape[0], cuda.gridsize(1)):
        verlet_kick_particle(i, u, w, rho, kind, x, ax, az, drho, dt, rho0, damp_x0, damp_x1, beta)


# --------------------------------------------------------------------------
# probes
# --------------------------------------------------------------------------
@cuda.jit
def _fluid_fraction_column(xp, x, z, rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz,
                           mass, h, alpha_d, dz, frac):
    """One thread per height z_k = k dz; the same terms as cpu.fluid_fraction_column,
    added in the same (ascending particle) order."""
    h_inv = 1.0 / h
    two_h = 2.0 * h
    cx0 = max(int((xp - two_h - xmin) * inv_cell), 0)
    cx1 = min(int((xp + two_h - xmin) * inv_cell), ncx - 1)
    for k in range(cuda.grid(1), frac.shape[0], cuda.gridsize(1)):
        zk = k * dz
        cz0 = min(max(int((zk - two_h - zmin) * inv_cell) - 1, 0), ncz - 1)
        cz1 = min(max(int((zk + two_h - zmin) * inv_cell) + 1, 0), ncz - 1)
        s = 0.0
        for ccx in range(cx0, cx1 + 1):
            for b in range(cell_start[ccx * ncz + cz0], cell_start[ccx * ncz + cz1 + 1]):
                if kind[b] != FLUID:
                    continue
                dxb = xp - x[b]
                if dxb >= two_h or dxb <= -two_h:
                    continue
                dzb = zk - z[b]
                if dzb >= two_h or dzb <= -two_h:
                    continue
                r = math.sqrt(dxb * dxb + dzb * dzb)
                s += mass / rho[b] * w_kernel(r, h_inv, alpha_d)
        frac[k] = s


@cuda.jit
def _pressure_at(xp, zp, x, z, rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz,
                 mass, h, alpha_d, rho0, B, gamma, out):
    """cpu.pressure_at on one thread (a probe reads ~100 particles)."""
    if cuda.grid(1) != 0:
        return
    out[0] = pressure_at_point(xp, zp, x, z, rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz,
                               mass, h, alpha_d, rho0, B, gamma)


@cuda.jit
def _leaked_count(x, z, kind, piston_x, length, flags):
    for i in range(cuda.grid(1), x.shape[0], cuda.gridsize(1)):
        if kind[i] == FLUID and (z[i] < 0.0 or x[i] < piston_x or x[i] > length):
            cuda.atomic.add(flags, 5, 1.0)


# --------------------------------------------------------------------------
# host wrappers with the signatures of the cpu.py kernels (device arrays in)
# --------------------------------------------------------------------------
def equation_of_state(rho, rho0, B, gamma, c0, p_rho, csound, inv_rho):
    bl, tp = _grid(rho.shape[0])
    _equation_of_state[bl, tp](rho, rho0, B, gamma, c0, p_rho, csound, inv_rho)


def interact(x, z, u, w, rho, p_rho, csound, inv_rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz, reach,
             mass, h, alpha_d, rho0, c0, alpha, delta, diffusion, g, ax, az, drho, visc_max):
    bl, tp = _grid(x.shape[0], TPB_INTERACT)
    _interact[bl, tp](x, z, u, w, rho, p_rho, csound, inv_rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz,
                      reach, mass, h, alpha_d, rho0, c0, alpha, delta, diffusion, g, ax, az, drho, visc_max)


def predictor(x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt2, piston_dx, piston_u, rho0):
    bl, tp = _grid(x.shape[0])
    _predictor[bl, tp](x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt2, piston_dx, piston_u, rho0)


def corrector(x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt, piston_dx, piston_u, rho0,
              damp_x0, damp_x1, beta):
    bl, tp = _grid(x.shape[0])
    _corrector[bl, tp](x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt, piston_dx, piston_u, rho0,
                       damp_x0, damp_x1, beta)


def verlet_kick_drift(x, z, u, w, rho, kind, ax, az, drho, dt, piston_dx, piston_u, rho0):
    bl, tp = _grid(x.shape[0])
    _verlet_kick_drift[bl, tp](x, z, u, w, rho, kind, ax, az, drho, dt, piston_dx, piston_u, rho0)


def verlet_kick(u, w, rho, kind, x, ax, az, drho, dt, rho0, damp_x0, damp_x1, beta):
    bl, tp = _grid(u.shape[0])
    _verlet_kick[bl, tp](u, w, rho, kind, x, ax, az, drho, dt, rho0, damp_x0, damp_x1, beta)


def fluid_fraction_column(xp, x, z, rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz,
                          mass, h, alpha_d, dz, frac):
    bl, tp = _grid(frac.shape[0], 64 if not SIMULATOR else TPB)
    _fluid_fraction_column[bl, tp](xp, x, z, rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz,
                                   mass, h, alpha_d, dz, frac)


def surface_from_fraction(frac, dz):
    """The CPU's read-out on the copied column (a probe sample: ~1 kB)."""
    return C.surface_from_fraction(frac.copy_to_host(), dz)


_scalars = None  # small device buffer for the read-outs that return one number


def _scalar_buffer():
    global _scalars
    if _scalars is None:
        _scalars = cuda.device_array(N_FLAGS, np.float64)
    return _scalars


def pressure_at(xp, zp, x, z, rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz,
                mass, h, alpha_d, rho0, B, gamma):
    out = _scalar_buffer()
    _pressure_at[1, 1](xp, zp, x, z, rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz,
                       mass, h, alpha_d, rho0, B, gamma, out)
    return float(out.copy_to_host()[0])


def leaked_count(x, z, kind, piston_x, length):
    flags = _scalar_buffer()
    _reset_flags[1, 1](flags, 5, 6)
    bl, tp = _grid(x.shape[0])
    _leaked_count[bl, tp](x, z, kind, piston_x, length, flags)
    return int(flags.copy_to_host()[5])


# --------------------------------------------------------------------------
# the tank
# --------------------------------------------------------------------------
class _Kernels:
    """The namespace SPHTank calls its kernels from (cpu.py's names)."""

    equation_of_state = staticmethod(equation_of_state)
    interact = staticmethod(interact)
    predictor = staticmethod(predictor)
    corrector = staticmethod(corrector)
    verlet_kick_drift = staticmethod(verlet_kick_drift)
    verlet_kick = staticmethod(verlet_kick)
    fluid_fraction_column = staticmethod(fluid_fraction_column)
    surface_from_fraction = staticmethod(surface_from_fraction)
    pressure_at = staticmethod(pressure_at)
    leaked_count = staticmethod(leaked_count)


_F64 = ("x", "z", "u", "w", "rho", "x0", "z0", "u0", "w0", "r0", "p_rho", "inv_rho")
_F32 = ("ax", "az", "drho", "visc", "csound")
_STATE_DTYPES = {"x": np.float64, "z": np.float64, "u": np.float64, "w": np.float64, "rho": np.float64,
                 "kind": np.int8, "pid": np.int64}


class CudaSPHTank(SPHTank):
    """SPHTank with its particle state on a CUDA device (``SPHTank(cfg, backend="cuda")``)."""

    _kernels = _Kernels
    _backend_name = "cuda"

    def _backend_init(self) -> None:
        ok, why = cuda_status()
        if not ok:
            raise BackendUnavailable(f"backend='cuda' needs an NVIDIA GPU: {why}")
        n = self.x.shape[0]
        if n >= 2 ** 31 - 1:
            raise ValueError(f"{n} particles: the CUDA backend indexes with int32")
        for name in _F64:
            setattr(self, name, cuda.to_device(np.ascontiguousarray(getattr(self, name), np.float64)))
        for name in _F32:
            setattr(self, name, cuda.to_device(np.ascontiguousarray(getattr(self, name), np.float32)))
        self.kind = cuda.to_device(np.ascontiguousarray(self.kind, np.int8))
        self._kscratch = cuda.device_array(n, np.int8)
        self.pid = cuda.to_device(np.ascontiguousarray(self.pid, np.int64))
        self._iscratch = cuda.device_array(n, np.int64)
        self.cid = cuda.device_array(n, np.int32)
        self.perm = cuda.device_array(n, np.int32)
        ncell = self.ncx * self.ncz
        self.cell_start = cuda.device_array(ncell + 1, np.int32)
        self._cursor = cuda.device_array(ncell, np.int32)
        self._counts = cuda.device_array(ncell, np.int32)
        # two-level scan: cells -> chunk totals -> totals of chunk totals (a few, scanned serially)
        self._chunk_sums, self._chunk_offsets, self._chunk_sums2 = scan_scratch(ncell)
        self._frac = cuda.to_device(np.zeros(self._frac.shape[0]))
        self._flags = cuda.to_device(np.zeros(N_FLAGS))
        self._hflags = np.zeros(N_FLAGS)
        self._limits = None
        self._defer_outside = False
        self._outside_pending = False

    # --- sorting -------------------------------------------------------------
    def _sort(self) -> None:
        n = self.x.shape[0]
        ncell = self.ncx * self.ncz
        bl, tp = _grid(ncell)
        _fill_i32[bl, tp](self._counts, 0)
        _reset_flags[1, 1](self._flags, 4, 5)
        bl, tp = _grid(n)
        _cell_ids[bl, tp](self.x, self.z, self.xmin, self.zmin, self.inv_cell, self.ncx, self.ncz, self.cid,
                          self._counts, self._flags)
        scan_cells(self._counts, self.cell_start, self._cursor, self._chunk_sums, self._chunk_offsets,
                   self._chunk_sums2, n)
        bl, tp = _grid(n)
        _scatter[bl, tp](self.cid, self._cursor, self.perm)
        bl, tp = _grid(ncell)
        _order_cells[bl, tp](self.cell_start, ncell, self.perm)
        # x0..r0 are free between steps: the gather's scratch, then swapped in
        bl, tp = _grid(n)
        _gather[bl, tp](self.perm, self.x, self.z, self.u, self.w, self.rho, self.pid, self.kind,
                        self.x0, self.z0, self.u0, self.w0, self.r0, self._iscratch, self._kscratch)
        (self.x, self.x0), (self.z, self.z0), (self.u, self.u0) = (self.x0, self.x), (self.z0, self.z), (self.u0, self.u)
        (self.w, self.w0), (self.rho, self.r0) = (self.w0, self.w), (self.r0, self.rho)
        self.pid, self._iscratch = self._iscratch, self.pid
        self.kind, self._kscratch = self._kscratch, self.kind
        if self._defer_outside:
            self._outside_pending = True  # read with the step's limits, one transfer
        else:
            self._flags.copy_to_host(self._hflags)
            self._raise_outside()

    def _raise_outside(self) -> None:
        outside = int(self._hflags[4])
        if outside:
            raise SimulationDiverged(f"{outside} particles left the domain (or became NaN)", self._steps, self._t)

    def _step(self, t_target: float, moving: bool, relax: float = 0.0) -> None:
        self._defer_outside = True
        try:
            super()._step(t_target, moving, relax)
        finally:
            self._defer_outside = False
            self._outside_pending = False

    # --- health and time step: device reduction, one small copy ----------------
    def _limits_check(self):
        _reset_flags[1, 1](self._flags, 0, 4)
        n = self.x.shape[0]
        bl, _ = _grid(n, RED_TPB)
        _step_limits[bl, RED_TPB](self.ax, self.az, self.drho, self.rho, self.visc, self.kind,
                                  self.config.rho0, self._flags)
        f = self._hflags
        self._flags.copy_to_host(f)
        if self._outside_pending:
            self._outside_pending = False
            self._raise_outside()
        return self._judge_limits(f[3], f[0], f[1], f[2])

    # --- probes and inspection ---------------------------------------------------
    def _snapshot(self) -> dict:
        return {k: getattr(self, k).copy_to_host() for k in _FLOAT_STATE_AND_IDS}

    def _restore(self, state: dict) -> None:
        for k, v in state.items():
            getattr(self, k).copy_to_device(np.ascontiguousarray(v, _STATE_DTYPES[k]))
        self._sort()

    def host_state(self) -> dict:
        """The particle state copied to the host, in the device's (cell-sorted) order."""
        return self._snapshot()

    def particles(self) -> dict:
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
        cuda.synchronize()

    def memory_bytes(self) -> int:
        """Device memory of the particle and grid arrays."""
        arrays = [getattr(self, k) for k in _F64 + _F32] + [
            self.kind, self._kscratch, self.pid, self._iscratch, self.cid, self.perm, self.cell_start,
            self._cursor, self._counts, self._chunk_sums, self._chunk_offsets, self._chunk_sums2, self._frac,
            self._flags]
        return int(sum(a.nbytes for a in arrays))


_FLOAT_STATE_AND_IDS = ("x", "z", "u", "w", "rho", "kind", "pid")
