"""CPU backend: Numba kernels over particle arrays kept sorted by cell.

Every per-particle and per-pair loop is compiled (``parallel=True`` with
``prange``); Python only sequences the kernels once per time step.  The pair
physics comes from :mod:`wavegym.sph.kernels`, shared with the CUDA twin.

Neighbour search: a uniform grid of square cells of side >= 2h (the kernel
support).  Particles are counting-sorted by cell id ``cx * ncz + cz`` and the
arrays physically reordered, so the three cells of one grid column are one
contiguous index range and a particle's neighbours are near it in memory.
"""
from __future__ import annotations

import numba as nb
import numpy as np
from numba import prange

from . import kernels as K
from . import stages

_inline = nb.njit(inline="always", cache=True, fastmath=False)
w_kernel = _inline(K.wendland_w)
grad_factor = _inline(K.wendland_grad_factor)
tait = _inline(K.tait_pressure)
sound = _inline(K.sound_speed)
viscous_rate = _inline(K.viscous_rate)
viscosity = _inline(K.monaghan_viscosity)

FLUID = 0

# the per-particle stages shared line for line with the CUDA twin (stages.py)
(predictor_particle, corrector_particle, verlet_kick_drift_particle, verlet_kick_particle,
 pressure_at_point) = stages.build(_inline)

jit = nb.njit(cache=True)
pjit = nb.njit(cache=True, parallel=True)


# --------------------------------------------------------------------------
# neighbour grid
# --------------------------------------------------------------------------
@jit
def cell_ids(x, z, xmin, zmin, inv_cell, ncx, ncz, cid):
    """Cell id of every particle; returns how many fell outside the grid."""
    n = x.shape[0]
    outside = 0
    for i in range(n):
        xi = x[i]
        zi = z[i]
        if not (xi == xi and zi == zi):  # NaN
            outside += 1
            cid[i] = 0
            continue
        cx = int((xi - xmin) * inv_cell)
        cz = int((zi - zmin) * inv_cell)
        if cx < 0 or cx >= ncx or cz < 0 or cz >= ncz:
            outside += 1
            cx = min(max(cx, 0), ncx - 1)
            cz = min(max(cz, 0), ncz - 1)
        cid[i] = cx * ncz + cz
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
    for k in prange(perm.shape[0]):
        dst[k] = src[perm[k]]


# --------------------------------------------------------------------------
# interactions: continuity (+ density diffusion) and momentum, fused
# --------------------------------------------------------------------------
@pjit
def equation_of_state(rho, rho0, B, gamma, c0, p_rho, csound, inv_rho):
    """Per-particle P/rho, sound speed and 1/rho, once per evaluation rather than per pair."""
    for i in prange(rho.shape[0]):
        r = rho[i]
        inv_rho[i] = 1.0 / r
        p_rho[i] = tait(r, rho0, B, gamma) / r
        csound[i] = sound(r, rho0, c0, gamma)


@nb.njit(cache=True, parallel=True, fastmath=True)
def interact(x, z, u, w, rho, p_rho, csound, inv_rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz, reach,
             mass, h, alpha_d, rho0, c0, alpha, delta, diffusion, g,
             ax, az, drho, visc_max):
    """Rates of change of every particle.

    diffusion: 0 none, 1 Molteni-Colagrossi, 2 Fourtakas (dynamic density only).
    Boundary particles (kind != 0) get only continuity from fluid neighbours
    (dynamic boundary condition); fluid particles feel everything.  Density
    diffusion acts between fluid particles only.

    The candidate loops are branch-free (out-of-support pairs get F = 0, the
    self pair contributes exactly zero, boundary neighbours are masked with a
    0/1 factor) over contiguous index ranges, so LLVM vectorises them.
    """
    n = x.shape[0]
    h_inv = 1.0 / h
    eta2 = 0.01 * h * h
    r_max2 = 4.0 * h * h
    dif = 2.0 * delta * h * c0 if diffusion != 0 else 0.0
    # Fourtakas: subtract the hydrostatic density difference rho0 g (z_b - z_a) / c0^2
    hyd = rho0 * g / (c0 * c0) if diffusion == 2 else 0.0
    for a in prange(n):
        xa = x[a]
        za = z[a]
        ua = u[a]
        wa = w[a]
        ra = rho[a]
        pra = p_rho[a]
        ia = inv_rho[a]
        ca = csound[a]
        sax = 0.0
        saz = 0.0
        sdr = 0.0
        vmax = 0.0
        cx = int((xa - xmin) * inv_cell)
        cz = int((za - zmin) * inv_cell)
        cx = min(max(cx, 0), ncx - 1)
        cz = min(max(cz, 0), ncz - 1)
        z_lo = max(cz - reach, 0)
        z_hi = min(cz + reach, ncz - 1)
        fluid_a = kind[a] == FLUID
        for ccx in range(max(cx - reach, 0), min(cx + reach + 1, ncx)):
            base = ccx * ncz
            b0 = cell_start[base + z_lo]
            b1 = cell_start[base + z_hi + 1]
            if fluid_a:
                for b in range(b0, b1):
                    dx = xa - x[b]
                    dz = za - z[b]
                    r2 = dx * dx + dz * dz
                    if r2 >= r_max2:
                        continue
                    F = grad_factor(np.sqrt(r2), h_inv, alpha_d)
                    dot_ur = (ua - u[b]) * dx + (wa - w[b]) * dz
                    rb = rho[b]
                    ib = inv_rho[b]
                    fb = 1.0 if kind[b] == FLUID else 0.0
                    # continuity m_b u_ab.gradW, plus 2 delta h c0 (rho_a - rho_b - hydrostatic) F V_b
                    sdr += mass * F * (dot_ur + dif * fb * (ra - rb - hyd * (z[b] - za)) * ib)
                    # (P_a + P_b)/(rho_a rho_b) written with per-particle P/rho and 1/rho, plus Pi_ab
                    mu = viscous_rate(dot_ur, r2, h, eta2)
                    pterm = pra * ib + p_rho[b] * ia + viscosity(mu, 0.5 * (ca + csound[b]), 0.5 * (ra + rb), alpha)
                    vmax = max(vmax, -mu)
                    coef = -mass * F * pterm
                    sax += coef * dx
                    saz += coef * dz
            else:
                for b in range(b0, b1):
                    dx = xa - x[b]
                    dz = za - z[b]
                    r2 = dx * dx + dz * dz
                    if r2 >= r_max2 or kind[b] != FLUID:
                        continue
                    F = grad_factor(np.sqrt(r2), h_inv, alpha_d)
                    sdr += mass * F * ((ua - u[b]) * dx + (wa - w[b]) * dz)
        drho[a] = sdr
        if fluid_a:
            ax[a] = sax
            az[a] = saz - g
        else:
            ax[a] = 0.0
            az[a] = 0.0
        visc_max[a] = vmax


# --------------------------------------------------------------------------
# reductions: time step and health of the state, one pass
# --------------------------------------------------------------------------
@pjit
def step_limits(ax, az, drho, rho, visc_max, kind, rho0, n_chunks, out):
    """out[c] = (max |a|^2, max mu, max |rho/rho0 - 1| over fluid, NaN count) per chunk."""
    n = ax.shape[0]
    size = (n + n_chunks - 1) // n_chunks
    for c in prange(n_chunks):
        amax = 0.0
        vmax = 0.0
        dmax = 0.0
        bad = 0.0
        for i in range(c * size, min(n, (c + 1) * size)):
            a2 = ax[i] * ax[i] + az[i] * az[i]
            if not (a2 == a2) or not (drho[i] == drho[i]) or not (rho[i] == rho[i]):
                bad += 1.0
                continue
            if kind[i] == FLUID:
                if a2 > amax:
                    amax = a2
                d = abs(rho[i] / rho0 - 1.0)
                if d > dmax:
                    dmax = d
            if visc_max[i] > vmax:
                vmax = visc_max[i]
        out[c, 0] = amax
        out[c, 1] = vmax
        out[c, 2] = dmax
        out[c, 3] = bad


# --------------------------------------------------------------------------
# time integration (Symplectic, as DualSPHysics): predictor, corrector
# --------------------------------------------------------------------------
@pjit
def predictor(x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt2,
              piston_dx, piston_u, rho0):
    for i in prange(x.shape[0]):
        predictor_particle(i, x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt2, piston_dx, piston_u,
                           rho0)


@pjit
def corrector(x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt,
              piston_dx, piston_u, rho0, damp_x0, damp_x1, beta):
    for i in prange(x.shape[0]):
        corrector_particle(i, x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt, piston_dx, piston_u,
                           rho0, damp_x0, damp_x1, beta)


@pjit
def verlet_kick_drift(x, z, u, w, rho, kind, ax, az, drho, dt, piston_dx, piston_u, rho0):
    """First half of a kick-drift-kick step: u += dt/2 a, x += dt u, rho += dt/2 drho."""
    for i in prange(x.shape[0]):
        verlet_kick_drift_particle(i, x, z, u, w, rho, kind, ax, az, drho, dt, piston_dx, piston_u, rho0)


@pjit
def verlet_kick(u, w, rho, kind, x, ax, az, drho, dt, rho0, damp_x0, damp_x1, beta):
    """Second half: u += dt/2 a(new), rho += dt/2 drho(new), then the sponge."""
    for i in prange(u.shape[0]):
        verlet_kick_particle(i, u, w, rho, kind, x, ax, az, drho, dt, rho0, damp_x0, damp_x1, beta)


# --------------------------------------------------------------------------
# probes
# --------------------------------------------------------------------------
@jit
def fluid_fraction_column(xp, x, z, rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz,
                          mass, h, alpha_d, dz, frac):
    """Kernel-interpolated fluid fraction sum_b V_b W on the vertical line x = xp at z_k = k dz."""
    frac[:] = 0.0
    h_inv = 1.0 / h
    two_h = 2.0 * h
    nk = frac.shape[0]
    cx0 = int((xp - two_h - xmin) * inv_cell)
    cx1 = int((xp + two_h - xmin) * inv_cell)
    for ccx in range(max(cx0, 0), min(cx1 + 1, ncx)):
        b0 = cell_start[ccx * ncz]
        b1 = cell_start[(ccx + 1) * ncz]
        for b in range(b0, b1):
            if kind[b] != FLUID:
                continue
            dxb = xp - x[b]
            if dxb >= two_h or dxb <= -two_h:
                continue
            vb = mass / rho[b]
            k0 = int(np.ceil((z[b] - two_h) / dz))
            k1 = int(np.floor((z[b] + two_h) / dz))
            if k0 < 0:
                k0 = 0
            if k1 > nk - 1:
                k1 = nk - 1
            for k in range(k0, k1 + 1):
                dzb = k * dz - z[b]
                r = np.sqrt(dxb * dxb + dzb * dzb)
                frac[k] += vb * w_kernel(r, h_inv, alpha_d)


@jit
def surface_from_fraction(frac, dz):
    """Highest z where the fluid fraction falls through 1/2, linearly interpolated; -1 if none."""
    for k in range(frac.shape[0] - 2, -1, -1):
        if frac[k] >= 0.5 and frac[k + 1] < 0.5:
            return (k + (frac[k] - 0.5) / (frac[k] - frac[k + 1])) * dz
    return -1.0


@jit
def pressure_at(xp, zp, x, z, rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz,
                mass, h, alpha_d, rho0, B, gamma):
    """Pressure at (xp, zp): :func:`wavegym.sph.stages.build`'s ``pressure_at``."""
    return pressure_at_point(xp, zp, x, z, rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz,
                             mass, h, alpha_d, rho0, B, gamma)


@jit
def leaked_count(x, z, kind, piston_x, length):
    """Fluid particles found where no fluid can be: under the bottom, behind the piston or the far wall."""
    n = 0
    for i in range(x.shape[0]):
        if kind[i] == FLUID and (z[i] < 0.0 or x[i] < piston_x or x[i] > length):
            n += 1
    return n
