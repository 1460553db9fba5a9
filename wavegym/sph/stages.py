"""The solver's per-particle work, written once and compiled for each backend.

:func:`build` compiles these functions with the backend's decorator --
``numba.njit`` in :mod:`~wavegym.sph.cpu` and ``cuda.jit(device=True)`` in
:mod:`~wavegym.sph.gpu` -- so the CPU and CUDA twins evaluate the same lines:
the pair interaction of a particle (continuity, density diffusion, momentum,
artificial viscosity), the equation of state, the time integration, the
probes' interpolation, the step's limits and the cell of a position.  What stays per backend is only what suits the device:
how the particles are shared out, the sort by cell and the reductions.

A stage runs over the particles (or probe heights) ``lo, lo + stride, ... < hi``:
a GPU thread calls it with its grid-stride range (``cuda.grid(1)``,
``cuda.gridsize(1)``), a CPU ``prange`` iteration with a contiguous chunk.

Every function takes the named tuples of :mod:`wavegym.sph.state`; the scalar
physics it calls is :mod:`wavegym.sph.kernels`.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from numba import uint64

from . import kernels as K
from .state import FLUID, FOURTAKAS, NO_DIFFUSION, PISTON


def neighbour_window(xi, zi, G):
    """The cells around (xi, zi) that hold its neighbours: columns cx_lo <= ccx < cx_hi and,
    in each column, rows z_lo..z_hi (one contiguous index range of the sorted particles).
    A position off the grid is clamped into it."""
    reach = G.reach
    cx = min(max(int((xi - G.xmin) * G.inv_cell), 0), G.ncx - 1)
    cz = min(max(int((zi - G.zmin) * G.inv_cell), 0), G.ncz - 1)
    return max(cx - reach, 0), min(cx + reach + 1, G.ncx), max(cz - reach, 0), min(cz + reach, G.ncz - 1)
def symmetric_window(a, cell, G):
    """The cells whose particles pair with particle a in the pair-once loop: columns cx <= ccx < cx_hi
    (its own and the ``reach`` to its right), rows z_lo..z_hi in each; in its own column only the
    particles after a.  ``cell[a]`` is the cell a was sorted into, so every pair is met from exactly
    one side however the particles moved since the sort."""
    ncz = G.ncz
    cx = cell[a] // ncz
    cz = cell[a] - cx * ncz
    return cx, min(cx + G.reach + 1, G.ncx), max(cz - G.reach, 0), min(cz + G.reach, ncz - 1)


def diffusion_factors(C):
    """(2 delta h c0, rho0 g / c0^2): the density diffusion's factor (0 without diffusion) and the
    hydrostatic density gradient Fourtakas et al. (2019) subtract (0 for Molteni & Colagrossi)."""
    dif = 2.0 * C.delta * C.h * C.c0 if C.diffusion != NO_DIFFUSION else 0.0
    hyd = C.rho0 * C.g / (C.c0 * C.c0) if C.diffusion == FOURTAKAS else 0.0
    return dif, hyd


def _pair_once(compile):
    """The terms of one pair for the pair-once loops, and what they read and write of particle a,
    compiled with ``compile`` (inlined)."""
    grad_factor = compile(K.wendland_grad_factor)
    viscous_rate = compile(K.viscous_rate)
    viscosity = compile(K.monaghan_viscosity)
    laminar = compile(K.laminar_viscosity)
    factors = compile(diffusion_factors)

    def terms(b, dx, dz, r2, za, ua, wa, ra, pra, ia, ca, fa, fb, P, C, h_inv, eta2, dif, hyd):
        """The pair (a, b) at r2 < 4 h^2, a's values given: a's terms (ax, az, drho, -mu) and b's
        (ax, az, drho, -mu), written once for every loop.  The pair forces are equal and opposite
        (Monaghan 1992's symmetric pressure term with his artificial viscosity Pi_ab, Lo & Shao's
        laminar term), continuity (m_b u_ab.grad W) is the same sum both ways, and the density
        diffusion (Molteni & Colagrossi 2009; Fourtakas et al. 2019 less the hydrostatic part) acts
        between fluid particles only and changes sign; fa, fb are 1 for fluid and 0 for a wall
        (which takes continuity alone: the dynamic boundary condition)."""
        F = grad_factor(math.sqrt(r2), h_inv, C.alpha_d)
        du = ua - P.u[b]
        dw = wa - P.w[b]
        dot_ur = du * dx + dw * dz
        rb = P.rho[b]
        ib = P.inv_rho[b]
        mF = C.mass * F
        # continuity m_b u_ab.gradW, plus 2 delta h c0 (rho_a - rho_b - hydrostatic) F V_b
        diff = dif * fa * fb * (ra - rb - hyd * (P.z[b] - za))
        # (P_a + P_b)/(rho_a rho_b) written with per-particle P/rho and 1/rho, plus Pi_ab
        mu = viscous_rate(dot_ur, r2, C.h, eta2)
        pterm = pra * ib + P.p_rho[b] * ia + viscosity(mu, 0.5 * (ca + P.csound[b]), 0.5 * (ra + rb), C.alpha)
        coef = -mF * pterm
        fx = coef * dx
        fz = coef * dz
        # laminar viscosity (symmetric in a and b), 0 when switched off
        lam = C.mass * laminar(F, r2, eta2, C.nu, ra + rb)
        return (fa * (fx + lam * du), fa * (fz + lam * dw), mF * (dot_ur + diff * ib), -fa * mu,
                -fb * (fx + lam * du), -fb * (fz + lam * dw), mF * (dot_ur - diff * ia), -fb * mu)

    def pair(b, dx, dz, r2, za, ua, wa, ra, pra, ia, ca, fa, fb, P, C, R, h_inv, eta2, dif, hyd):
        """The pair-once loops' pair: b's terms added to R[b], a's returned as (ax, az, drho, -mu)."""
        dax, daz, ddr, dmu, bax, baz, bdr, bmu = terms(b, dx, dz, r2, za, ua, wa, ra, pra, ia, ca, fa, fb, P, C,
                                                       h_inv, eta2, dif, hyd)
        R.drho[b] += bdr
        R.ax[b] += bax
        R.az[b] += baz
        R.visc_max[b] = max(R.visc_max[b], bmu)
        return dax, daz, ddr, dmu

    def own(a, P):
        """Particle a's values its pairs read: x, z, u, w, rho, P/rho, 1/rho, c (float64 even where
        it is stored in float32), 1 for fluid else 0."""
        return (P.x[a], P.z[a], P.u[a], P.w[a], P.rho[a], P.p_rho[a], P.inv_rho[a], float(P.csound[a]),
                1.0 if P.kind[a] == FLUID else 0.0)

    def add_own(a, R, sax, saz, sdr, vmax):
        """Add particle a's sums over its pairs to what its neighbours' pairs gave it."""
        R.drho[a] += sdr
        R.ax[a] += sax
        R.az[a] += saz
        R.visc_max[a] = max(R.visc_max[a], vmax)

    def pair_constants(C):
        """(1/h, eta^2 = 0.01 h^2, (2h)^2, 2 delta h c0, Fourtakas' rho0 g / c0^2)."""
        dif, hyd = factors(C)
        return 1.0 / C.h, 0.01 * C.h * C.h, 4.0 * C.h * C.h, dif, hyd

    terms = compile(terms)
    return compile(pair), compile(own), compile(add_own), compile(pair_constants), terms


def _pair_loops(compile):
    """The pair-once loops over the cells (:func:`rates_symmetric`) and over a neighbour list
    (:func:`rates_listed`), compiled with ``compile`` as pure Python functions for the caller to
    compile as stages."""
    pair, own, add_own, pair_constants, _ = _pair_once(compile)
    sym_window = compile(symmetric_window)

    def rates_symmetric(lo, hi, stride, P, G, C, R, cell):
        """What :func:`rates` computes, each pair once: particle a (of lo, lo + stride, ...
        < hi) takes the pairs with the particles after it in its own grid column and
        all of those in the ``reach`` columns to its right, and adds each pair's
        terms to both (the pair forces are equal and opposite, continuity is the same
        sum, the diffusion changes sign).  Half the pairs of :func:`rates`, but it
        writes to neighbours: threads must not run columns less than ``reach`` apart
        at once (the CPU runs blocks of columns in two alternating sets), and the sums
        must start from :func:`clear_rates`.  A particle's cell is the one it was
        sorted into (``cell``), so that every pair is met from exactly one side
        however the particles moved since the sort (:func:`symmetric_window`); the
        pair's terms are :func:`_pair_once`'s.  Indices are unsigned: an index that
        cannot be negative needs no wrap-around test per load."""
        x = P.x
        z = P.z
        kind = P.kind
        cell_start = G.cell_start
        ncz = G.ncz
        h_inv, eta2, r_max2, dif, hyd = pair_constants(C)
        for a in range(lo, hi, stride):
            xa, za, ua, wa, ra, pra, ia, ca, fa = own(a, P)
            sax = 0.0
            saz = 0.0
            sdr = 0.0
            vmax = 0.0
            cx, cx_hi, z_lo, z_hi = sym_window(a, cell, G)
            for ccx in range(cx, cx_hi):
                base = ccx * ncz
                b0 = uint64(a + 1) if ccx == cx else uint64(cell_start[base + z_lo])
                b1 = uint64(cell_start[base + z_hi + 1])
                for b in range(b0, b1):
                    dx = xa - x[b]
                    dz = za - z[b]
                    r2 = dx * dx + dz * dz
                    if r2 >= r_max2:
                        continue
                    fb = 1.0 if kind[b] == FLUID else 0.0
                    if fa + fb == 0.0:
                        continue  # wall-wall: nothing
                    dax, daz, ddr, dmu = pair(b, dx, dz, r2, za, ua, wa, ra, pra, ia, ca, fa, fb, P, C, R, h_inv,
                                              eta2, dif, hyd)
                    sax += dax
                    saz += daz
                    sdr += ddr
                    vmax = max(vmax, dmu)
            add_own(a, R, sax, saz, sdr, vmax)

    def rates_listed(lo, hi, stride, P, C, R, start, nbr):
        """:func:`rates_symmetric` over the pairs of :func:`pairs_listed`: the same pairs, in the same
        order, wherever they are within 2h.  The same thread rule (blocks of columns of the sort the
        list was built on) and the same start from :func:`clear_rates`."""
        x = P.x
        z = P.z
        kind = P.kind
        h_inv, eta2, r_max2, dif, hyd = pair_constants(C)
        for a in range(lo, hi, stride):
            xa, za, ua, wa, ra, pra, ia, ca, fa = own(a, P)
            sax = 0.0
            saz = 0.0
            sdr = 0.0
            vmax = 0.0
            for k in range(uint64(start[a]), uint64(start[a + 1])):
                b = uint64(nbr[k])
                dx = xa - x[b]
                dz = za - z[b]
                r2 = dx * dx + dz * dz
                if r2 >= r_max2:
                    continue
                fb = 1.0 if kind[b] == FLUID else 0.0
                dax, daz, ddr, dmu = pair(b, dx, dz, r2, za, ua, wa, ra, pra, ia, ca, fa, fb, P, C, R, h_inv, eta2,
                                          dif, hyd)
                sax += dax
                saz += daz
                sdr += ddr
                vmax = max(vmax, dmu)
            add_own(a, R, sax, saz, sdr, vmax)

    return rates_symmetric, rates_listed


#: velocity filter: below this det M / (M_00 M_11 M_22) of a particle's fit (about 1 in a full, even
#: support) its neighbours nearly lie on a line or are too few: it is not filtered
FILTER_DET_MIN = 0.05


class Stages(NamedTuple):
    cell_of: object
    equation_of_state: object
    rates: object
    clear_rates: object
    rates_symmetric: object
    step_limits: object
    predictor: object
    corrector: object
    fluid_fraction: object
    pressure_at: object
    leaked: object
    relax: object


def build(compile, compile_stage=None, compile_pair=None) -> Stages:
    """The stages compiled for a backend (unpack them into module-level names: Numba
    kernels can call a compiled function only through a global).

    ``compile`` compiles the scalar physics (inlined into its callers),
    ``compile_stage`` the per-particle stages (default: ``compile``) and
    ``compile_pair`` the pair loop :func:`rates` (default: ``compile_stage``).
    """
    compile_stage = compile_stage or compile
    compile_pair = compile_pair or compile_stage
    sponge = compile(K.damping_factor)
    w_kernel = compile(K.wendland_w)
    tait = compile(K.tait_pressure)
    sound = compile(K.sound_speed)
    window = compile(neighbour_window)
    _, own, _, pair_constants, terms = _pair_once(compile)

    def cell_of(xi, zi, G):
        """(cell id, 1 if (xi, zi) is off the grid or NaN else 0); an off-grid
        position is clamped into the grid.  Compared as floats, so a huge or NaN
        coordinate never reaches int()."""
        if not (xi == xi and zi == zi):
            return 0, 1
        fx = (xi - G.xmin) * G.inv_cell
        fz = (zi - G.zmin) * G.inv_cell
        # int() truncates towards zero: inside iff -1 < f < n
        if fx > -1.0 and fx < G.ncx and fz > -1.0 and fz < G.ncz:
            return int(fx) * G.ncz + int(fz), 0
        cx = 0 if not fx > -1.0 else (G.ncx - 1 if not fx < G.ncx else int(fx))
        cz = 0 if not fz > -1.0 else (G.ncz - 1 if not fz < G.ncz else int(fz))
        return cx * G.ncz + cz, 1

    def equation_of_state(lo, hi, stride, P, C):
        """P/rho, sound speed and 1/rho of each particle (read by every pair it is in)."""
        for i in range(lo, hi, stride):
            r = P.rho[i]
            P.inv_rho[i] = 1.0 / r
            P.p_rho[i] = tait(r, C.rho0, C.B, C.gamma) / r
            P.csound[i] = sound(r, C.rho0, C.c0, C.gamma)

    def rates(lo, hi, stride, P, G, C, R):
        """Rates of change of each particle a from its neighbours, written to R[a]: a's side of
        :func:`_pair_once`'s terms summed over every neighbour within 2h, gravity on fluid.

        Boundary particles (kind != FLUID) get only continuity from fluid neighbours (dynamic
        boundary condition); fluid particles feel everything; wall-wall pairs are skipped.  The
        loops run over contiguous index ranges (the cells of one grid column) and branch only on
        the support and the wall-wall test: the self pair contributes exactly zero and a wall's
        terms are masked with a 0/1 factor.  The gather the CUDA twin runs; the CPU runs the
        pair-once loops of the same terms.
        """
        x = P.x
        z = P.z
        kind = P.kind
        cell_start = G.cell_start
        ncz = G.ncz
        h_inv, eta2, r_max2, dif, hyd = pair_constants(C)
        for a in range(lo, hi, stride):
            xa, za, ua, wa, ra, pra, ia, ca, fa = own(a, P)
            sax = 0.0
            saz = 0.0
            sdr = 0.0
            vmax = 0.0
            cx_lo, cx_hi, z_lo, z_hi = window(xa, za, G)
            for ccx in range(cx_lo, cx_hi):
                base = ccx * ncz
                b0 = cell_start[base + z_lo]
                b1 = cell_start[base + z_hi + 1]
                for b in range(b0, b1):
                    dx = xa - x[b]
                    dz = za - z[b]
                    r2 = dx * dx + dz * dz
                    if r2 >= r_max2:
                        continue
                    fb = 1.0 if kind[b] == FLUID else 0.0
                    if fa + fb == 0.0:
                        continue  # wall-wall: nothing
                    dax, daz, ddr, dmu, _, _, _, _ = terms(b, dx, dz, r2, za, ua, wa, ra, pra, ia, ca, fa, fb, P, C,
                                                           h_inv, eta2, dif, hyd)
                    sax += dax
                    saz += daz
                    sdr += ddr
                    vmax = max(vmax, dmu)
            R.drho[a] = sdr
            R.ax[a] = sax
            R.az[a] = saz - C.g * fa
            R.visc_max[a] = vmax

    def clear_rates(lo, hi, stride, P, C, R):
        """Zero the sums rates_symmetric adds to (gravity already in a fluid particle's az)."""
        for i in range(lo, hi, stride):
            R.ax[i] = 0.0
            R.az[i] = -C.g if P.kind[i] == FLUID else 0.0
            R.drho[i] = 0.0
            R.visc_max[i] = 0.0

    rates_symmetric = _pair_loops(compile)[0]

    def step_limits(lo, hi, stride, P, R, C):
        """The step's limits over particles lo, lo + stride, ... < hi: (max |a|^2 of fluid,
        max viscous rate, max |rho/rho0 - 1| of fluid, count of particles whose rates
        or density are NaN, which are left out of the maxima)."""
        amax = 0.0
        vmax = 0.0
        dmax = 0.0
        bad = 0.0
        for i in range(lo, hi, stride):
            ax = float(R.ax[i])
            az = float(R.az[i])
            a2 = ax * ax + az * az
            dr = float(R.drho[i])
            ri = P.rho[i]
            if not (a2 == a2) or not (dr == dr) or not (ri == ri):
                bad += 1.0
                continue
            if P.kind[i] == FLUID:
                amax = max(amax, a2)
                dmax = max(dmax, abs(ri / C.rho0 - 1.0))
            vmax = max(vmax, float(R.visc_max[i]))
        return amax, vmax, dmax, bad

    def boundary_update(i, P, C, S):
        # dynamic boundary particles: density never below rho0; the piston's follow its motion
        if P.rho[i] < C.rho0:
            P.rho[i] = C.rho0
        if P.kind[i] == PISTON:
            P.x[i] = P.x[i] + S.piston_dx
            P.u[i] = S.piston_u

    boundary = compile(boundary_update)

    def predictor(lo, hi, stride, P, R, S0, C, S):
        """Symplectic half step: keep the state at n in S0, move by S.dt (= dt/2)."""
        x = P.x
        z = P.z
        u = P.u
        w = P.w
        rho = P.rho
        for i in range(lo, hi, stride):
            S0.x[i] = x[i]
            S0.z[i] = z[i]
            S0.u[i] = u[i]
            S0.w[i] = w[i]
            S0.rho[i] = rho[i]
            rho[i] = rho[i] + S.dt * R.drho[i]
            if P.kind[i] == FLUID:
                x[i] = x[i] + S.dt * u[i]
                z[i] = z[i] + S.dt * w[i]
                u[i] = u[i] + S.dt * R.ax[i]
                w[i] = w[i] + S.dt * R.az[i]
            else:
                boundary(i, P, C, S)

    def corrector(lo, hi, stride, P, R, S0, C, S):
        """Symplectic full step of S.dt from S0 with the midpoint rates, then the sponge."""
        dt = S.dt
        x = P.x
        z = P.z
        u = P.u
        w = P.w
        rho = P.rho
        for i in range(lo, hi, stride):
            # rho^{n+1} = rho^n (2 - eps)/(2 + eps), eps = -(drho/rho)^{n+1/2} dt
            eps = -R.drho[i] / rho[i] * dt
            rho[i] = S0.rho[i] * (2.0 - eps) / (2.0 + eps)
            if P.kind[i] == FLUID:
                u0 = S0.u[i]
                w0 = S0.w[i]
                un = u0 + dt * R.ax[i]
                wn = w0 + dt * R.az[i]
                xn = S0.x[i] + 0.5 * dt * (un + u0)
                x[i] = xn
                z[i] = S0.z[i] + 0.5 * dt * (wn + w0)
                f = sponge(xn, S.damp_x0, S.damp_x1, dt, S.beta)
                u[i] = un * f
                w[i] = wn * f
            else:
                boundary(i, P, C, S)

    def fluid_fraction(lo, hi, stride, xp, dz, P, G, C, frac):
        """Kernel-interpolated fluid fraction frac[k] = sum_b V_b W at (xp, k dz), over
        the fluid particles in ascending order."""
        x = P.x
        z = P.z
        h_inv = 1.0 / C.h
        two_h = 2.0 * C.h
        ncz = G.ncz
        cx0 = max(int((xp - two_h - G.xmin) * G.inv_cell), 0)
        cx1 = min(int((xp + two_h - G.xmin) * G.inv_cell), G.ncx - 1)
        for k in range(lo, hi, stride):
            zk = k * dz
            cz0 = min(max(int((zk - two_h - G.zmin) * G.inv_cell) - 1, 0), ncz - 1)
            cz1 = min(max(int((zk + two_h - G.zmin) * G.inv_cell) + 1, 0), ncz - 1)
            s = 0.0
            for ccx in range(cx0, cx1 + 1):
                for b in range(G.cell_start[ccx * ncz + cz0], G.cell_start[ccx * ncz + cz1 + 1]):
                    if P.kind[b] != FLUID:
                        continue
                    dxb = xp - x[b]
                    if dxb >= two_h or dxb <= -two_h:
                        continue
                    dzb = zk - z[b]
                    if dzb >= two_h or dzb <= -two_h:
                        continue
                    r = math.sqrt(dxb * dxb + dzb * dzb)
                    s += C.mass / P.rho[b] * w_kernel(r, h_inv, C.alpha_d)
            frac[k] = s

    def pressure_at(xp, zp, P, G, C):
        """Pressure at (xp, zp) from the fluid particles: Shepard-normalised kernel
        interpolation with a first-order (linear moving-least-squares) correction,
        so that a sensor on a wall reads the wall's pressure rather than the
        average of the particles above it.  Falls back to plain Shepard where the
        correction is ill-posed; returns 0 (gauge) where no fluid is near."""
        x = P.x
        z = P.z
        rho = P.rho
        ncz = G.ncz
        h_inv = 1.0 / C.h
        two_h = 2.0 * C.h
        m00 = 0.0
        m01 = 0.0
        m02 = 0.0
        m11 = 0.0
        m12 = 0.0
        m22 = 0.0
        b0s = 0.0
        b1s = 0.0
        b2s = 0.0
        cx0 = int((xp - two_h - G.xmin) * G.inv_cell)
        cx1 = int((xp + two_h - G.xmin) * G.inv_cell)
        cz0 = max(int((zp - two_h - G.zmin) * G.inv_cell), 0)
        cz1 = min(int((zp + two_h - G.zmin) * G.inv_cell), ncz - 1)
        if cz1 < cz0:
            return 0.0
        for ccx in range(max(cx0, 0), min(cx1 + 1, G.ncx)):
            for b in range(G.cell_start[ccx * ncz + cz0], G.cell_start[ccx * ncz + cz1 + 1]):
                if P.kind[b] != FLUID:
                    continue
                dx = x[b] - xp
                dz = z[b] - zp
                r = math.sqrt(dx * dx + dz * dz)
                if r >= two_h:
                    continue
                wv = C.mass / rho[b] * w_kernel(r, h_inv, C.alpha_d)
                p = tait(rho[b], C.rho0, C.B, C.gamma)
                m00 += wv
                m01 += wv * dx
                m02 += wv * dz
                m11 += wv * dx * dx
                m12 += wv * dx * dz
                m22 += wv * dz * dz
                b0s += wv * p
                b1s += wv * p * dx
                b2s += wv * p * dz
        if m00 < 1e-3:
            return 0.0
        shepard = b0s / m00
        # solve the symmetric 3x3 system M [a, gx, gz] = b for the value a
        c00 = m11 * m22 - m12 * m12
        c01 = m02 * m12 - m01 * m22
        c02 = m01 * m12 - m02 * m11
        det = m00 * c00 + m01 * c01 + m02 * c02
        scale = m00 * (m11 + m22)
        if scale <= 0.0 or abs(det) < 1e-6 * scale * (m11 + m22) or m00 < 0.2:
            return shepard
        return (c00 * b0s + c01 * b1s + c02 * b2s) / det

    def relax(lo, hi, stride, P, pid, Z):
        """The generation zone: u += c (u_target - u) (and w) on the fluid with x < Z.x1, c = 1 - exp(-dt rate
        beta), beta(s) = (e^(s^3.5) - 1) / (e - 1) (Jacobsen et al. 2012), s = (x1 - x) / x1 clipped to 1: full
        strength at the inflow edge, fading to nothing at the inner edge.  As a rate, the zone's strength does
        not depend on the time step."""
        e1 = math.e - 1.0
        for i in range(lo, hi, stride):
            xi = P.x[i]
            if P.kind[i] != FLUID or not xi < Z.x1:
                continue
            s = min((Z.x1 - xi) / Z.x1, 1.0)
            c = 1.0 - math.exp(-Z.dt * Z.rate * (math.exp(s ** 3.5) - 1.0) / e1)
            j = pid[i]
            P.u[i] = P.u[i] + c * (Z.u[j] - P.u[i])
            P.w[i] = P.w[i] + c * (Z.w[j] - P.w[i])

    def leaked(lo, hi, stride, P, piston_x, length):
        """How many fluid particles are where no fluid can be: under the bottom, behind
        the piston or beyond the far wall."""
        n = 0
        for i in range(lo, hi, stride):
            if P.kind[i] == FLUID and (P.z[i] < 0.0 or P.x[i] < piston_x or P.x[i] > length):
                n += 1
        return n

    return Stages(compile(cell_of), compile_stage(equation_of_state), compile_pair(rates), compile_stage(clear_rates),
                  compile_pair(rates_symmetric),
                  *(compile_stage(f) for f in (step_limits, predictor, corrector,
                                               fluid_fraction, pressure_at, leaked, relax)))


def build_listed(compile, compile_stage=None, compile_pair=None):
    """The pair-once loop over a neighbour list kept over several steps (the CPU's), compiled for a
    backend: ``pairs_listed(lo, hi, stride, P, G, cell, r_list2, start, nbr, fill)`` builds it and
    ``rates_listed(lo, hi, stride, P, C, R, start, nbr)`` is :func:`rates_symmetric` over it."""
    compile_stage = compile_stage or compile
    compile_pair = compile_pair or compile_stage
    sym_window = compile(symmetric_window)

    def pairs_listed(lo, hi, stride, P, G, cell, r_list2, start, nbr, fill):
        """The pairs of :func:`rates_symmetric` closer than sqrt(r_list2) (wall-wall pairs left out), in
        the order it meets them: fill = 0 counts particle a's into start[a + 1]; fill = 1 writes them to
        nbr[start[a]:start[a + 1]] (start then holds the running sums of the counts)."""
        x = P.x
        z = P.z
        kind = P.kind
        cell_start = G.cell_start
        ncz = G.ncz
        for a in range(lo, hi, stride):
            xa = x[a]
            za = z[a]
            wall_a = kind[a] != FLUID
            k = start[a] if fill else 0
            cx, cx_hi, z_lo, z_hi = sym_window(a, cell, G)
            for ccx in range(cx, cx_hi):
                base = ccx * ncz
                b0 = uint64(a + 1) if ccx == cx else uint64(cell_start[base + z_lo])
                b1 = uint64(cell_start[base + z_hi + 1])
                for b in range(b0, b1):
                    dx = xa - x[b]
                    dz = za - z[b]
                    if dx * dx + dz * dz >= r_list2 or (wall_a and kind[b] != FLUID):
                        continue
                    if fill:
                        nbr[k] = b
                    k += 1
            if not fill:
                start[a + 1] = k

    rates_listed = _pair_loops(compile)[1]

    return compile_stage(pairs_listed), compile_pair(rates_listed)


def filter_fit_row(m00, m01, m02, m11, m12, m22):
    """The first row (c0, c1, c2) of the inverse of a symmetric 3 x 3 moment matrix M: the fit's value
    at the particle is c0 S0 + c1 S1 + c2 S2 of the velocity's sums.  (0, 0, 0) where det M <=
    FILTER_DET_MIN M00 M11 M22 (neighbours nearly on a line, or too few): the particle is not filtered."""
    k00 = m11 * m22 - m12 * m12
    k01 = m02 * m12 - m01 * m22
    k02 = m01 * m12 - m02 * m11
    det = m00 * k00 + m01 * k01 + m02 * k02
    if not det > FILTER_DET_MIN * m00 * m11 * m22:
        return 0.0, 0.0, 0.0
    return k00 / det, k01 / det, k02 / det


def build_fit_row_harmonic(compile):
    """``filter_fit_row_harmonic(n0, nx, nz, nxx, nxz, nzz, nxxx, nxxz, nxzz, nzzz, nxxxx, nxxxz, nxxzz, nxzzz,
    nzzzz)`` compiled for a backend (``compile``; the identity gives plain Python)."""
    fit_plane = compile(filter_fit_row)

    def filter_fit_row_harmonic(n0, nx, nz, nxx, nxz, nzz, nxxx, nxxz, nxzz, nzzz, nxxxx, nxxxz, nxxzz, nxzzz,
                                nzzzz):
        """The first row (c0 .. c4) of the inverse of the moment matrix of the basis (1, x, z, x^2 - z^2, x z)
        from the weighted moments n_{x^i z^j} (positions in units of h), by the Schur complement of its
        harmonic block: the quadratic coefficients are eliminated, the 3 x 3 complement goes to
        :func:`filter_fit_row`.  Where the quadratic block is singular (too few neighbours) the plane's fit."""
        # the blocks: A (1, x, z) x (1, x, z) from n0 .. nzz; B (1, x, z) x (q1 = x^2 - z^2, q2 = x z); D (q, q)
        b00 = nxx - nzz
        b01 = nxz
        b10 = nxxx - nxzz
        b11 = nxxz
        b20 = nxxz - nzzz
        b21 = nxzz
        d00 = nxxxx - 2.0 * nxxzz + nzzzz
        d01 = nxxxz - nxzzz
        d11 = nxxzz
        det_d = d00 * d11 - d01 * d01
        if not det_d > FILTER_DET_MIN * d00 * d11:
            c0, c1, c2 = fit_plane(n0, nx, nz, nxx, nxz, nzz)
            return c0, c1, c2, 0.0, 0.0
        e00 = d11 / det_d
        e01 = -d01 / det_d
        e11 = d00 / det_d
        # B D^-1, row by row
        g00 = b00 * e00 + b01 * e01
        g01 = b00 * e01 + b01 * e11
        g10 = b10 * e00 + b11 * e01
        g11 = b10 * e01 + b11 * e11
        g20 = b20 * e00 + b21 * e01
        g21 = b20 * e01 + b21 * e11
        c0, c1, c2 = fit_plane(n0 - g00 * b00 - g01 * b01, nx - g00 * b10 - g01 * b11, nz - g00 * b20 - g01 * b21,
                                    nxx - g10 * b10 - g11 * b11, nxz - g10 * b20 - g11 * b21,
                                    nzz - g20 * b20 - g21 * b21)
        if c0 == 0.0:
            return 0.0, 0.0, 0.0, 0.0, 0.0
        # the quadratic coefficients: -(B D^-1)^T (c0, c1, c2)
        return c0, c1, c2, -(g00 * c0 + g10 * c1 + g20 * c2), -(g01 * c0 + g11 * c1 + g21 * c2)

    return compile(filter_fit_row_harmonic)


def build_velocity_filter(compile, compile_stage=None):
    """The velocity filter stages compiled for a backend: ``filter_fit(lo, hi, stride, P, G, C, F)`` and
    ``filter_apply(lo, hi, stride, P, G, C, F)``, F a :class:`~wavegym.sph.state.VelocityFilter`.

    A fluid particle's velocity v_a is fitted over its fluid neighbours (weighted least squares,
    weights V_b W_ab, a itself among them) by the plane and the two harmonic quadratics, x^2 - z^2 and
    x z; R(v)_a = fit_a - v_a vanishes for any such field, also where the support is cut (the surface,
    a wall), and is about -v for the finest mode of the packing.  The filter takes R applied twice, v_a
    -= eps R(R(v))_a: a mode whose fit keeps a fraction s of it loses eps (1 - s)^2 of it a step.  A wave's
    potential flow is harmonic: in a full support its R is O((kh)^4), and where the support is cut
    O((kh)^3), where a plane alone would leave the flow's curvature, O((kh)^2), and R(R(v)) would drive
    the wave's own motion at the surface and the bed.  A fourth-order (bi-Laplacian) dissipation where a
    viscosity is a second-order one."""
    compile_stage = compile_stage or compile
    kernel = compile(K.wendland_w)
    window = compile(neighbour_window)
    fit_row = build_fit_row_harmonic(compile)

    def filter_fit(lo, hi, stride, P, G, C, F):
        """Each fluid particle's fit coefficients (F.c0 .. c4) and residual (F.ru, F.rw); zero for a
        boundary particle and for a particle too nearly alone to fit a plane."""
        x = P.x
        z = P.z
        ncz = G.ncz
        h_inv = 1.0 / C.h
        r_max2 = 4.0 * C.h * C.h
        for a in range(lo, hi, stride):
            F.c0[a] = 0.0
            F.c1[a] = 0.0
            F.c2[a] = 0.0
            F.c3[a] = 0.0
            F.c4[a] = 0.0
            F.ru[a] = 0.0
            F.rw[a] = 0.0
            if P.kind[a] != FLUID:
                continue
            xa = x[a]
            za = z[a]
            n0 = nx = nz = nxx = nxz = nzz = 0.0
            nxxx = nxxz = nxzz = nzzz = nxxxx = nxxxz = nxxzz = nxzzz = nzzzz = 0.0
            u0 = u1 = u2 = u3 = u4 = w0 = w1 = w2 = w3 = w4 = 0.0
            cx_lo, cx_hi, z_lo, z_hi = window(xa, za, G)
            for ccx in range(cx_lo, cx_hi):
                base = ccx * ncz
                for b in range(G.cell_start[base + z_lo], G.cell_start[base + z_hi + 1]):
                    if P.kind[b] != FLUID:
                        continue
                    dx = x[b] - xa
                    dz = z[b] - za
                    r2 = dx * dx + dz * dz
                    if r2 >= r_max2:
                        continue
                    wt = C.mass / P.rho[b] * kernel(math.sqrt(r2), h_inv, C.alpha_d)
                    dx *= h_inv
                    dz *= h_inv
                    xx = dx * dx
                    xz = dx * dz
                    zz = dz * dz
                    q1 = xx - zz
                    n0 += wt
                    nx += wt * dx
                    nz += wt * dz
                    nxx += wt * xx
                    nxz += wt * xz
                    nzz += wt * zz
                    nxxx += wt * xx * dx
                    nxxz += wt * xx * dz
                    nxzz += wt * zz * dx
                    nzzz += wt * zz * dz
                    nxxxx += wt * xx * xx
                    nxxxz += wt * xx * xz
                    nxxzz += wt * xx * zz
                    nxzzz += wt * xz * zz
                    nzzzz += wt * zz * zz
                    ub = wt * P.u[b]
                    wb = wt * P.w[b]
                    u0 += ub
                    u1 += ub * dx
                    u2 += ub * dz
                    u3 += ub * q1
                    u4 += ub * xz
                    w0 += wb
                    w1 += wb * dx
                    w2 += wb * dz
                    w3 += wb * q1
                    w4 += wb * xz
            c0, c1, c2, c3, c4 = fit_row(n0, nx, nz, nxx, nxz, nzz, nxxx, nxxz, nxzz, nzzz, nxxxx, nxxxz, nxxzz,
                                         nxzzz, nzzzz)
            if c0 == 0.0:
                continue
            F.c0[a] = c0
            F.c1[a] = c1
            F.c2[a] = c2
            F.c3[a] = c3
            F.c4[a] = c4
            F.ru[a] = c0 * u0 + c1 * u1 + c2 * u2 + c3 * u3 + c4 * u4 - P.u[a]
            F.rw[a] = c0 * w0 + c1 * w1 + c2 * w2 + c3 * w3 + c4 * w4 - P.w[a]

    def filter_apply(lo, hi, stride, P, G, C, F):
        """v_a -= eps R(R(v))_a from the residuals filter_fit left (the velocities are written, not read)."""
        x = P.x
        z = P.z
        ncz = G.ncz
        h_inv = 1.0 / C.h
        r_max2 = 4.0 * C.h * C.h
        for a in range(lo, hi, stride):
            c0 = F.c0[a]
            c1 = F.c1[a]
            c2 = F.c2[a]
            c3 = F.c3[a]
            c4 = F.c4[a]
            if c0 == 0.0:
                continue
            xa = x[a]
            za = z[a]
            su = 0.0
            sw = 0.0
            cx_lo, cx_hi, z_lo, z_hi = window(xa, za, G)
            for ccx in range(cx_lo, cx_hi):
                base = ccx * ncz
                for b in range(G.cell_start[base + z_lo], G.cell_start[base + z_hi + 1]):
                    if P.kind[b] != FLUID:
                        continue
                    dx = x[b] - xa
                    dz = z[b] - za
                    r2 = dx * dx + dz * dz
                    if r2 >= r_max2:
                        continue
                    wt = C.mass / P.rho[b] * kernel(math.sqrt(r2), h_inv, C.alpha_d)
                    dx *= h_inv
                    dz *= h_inv
                    wt *= c0 + c1 * dx + c2 * dz + c3 * (dx * dx - dz * dz) + c4 * dx * dz
                    su += wt * F.ru[b]
                    sw += wt * F.rw[b]
            P.u[a] = P.u[a] - F.eps * (su - F.ru[a])
            P.w[a] = P.w[a] - F.eps * (sw - F.rw[a])

    return compile_stage(filter_fit), compile_stage(filter_apply)


#: the velocity filter's pair-once sums per particle (columns of ``S``): the 15 moments n_{x^i z^j},
#: i + j <= 4, in the order of :func:`filter_fit_row_harmonic`, then the velocities' U0 .. U4 and
#: W0 .. W4 (weights 1, x, z, x^2 - z^2, x z); the second pass reuses columns 0 and 1
FILTER_SUMS = 25


def build_velocity_filter_listed(compile, compile_stage=None):
    """The velocity filter of :func:`build_velocity_filter` over the pair-once neighbour list (the CPU's):
    ``filter_fit_listed(lo, hi, stride, P, C, S, start, nbr)`` adds each listed fluid pair's moments to
    both particles' sums in S (n x FILTER_SUMS; the blocks of columns and the two alternating sets of
    :func:`rates_listed`: the odd blocks into S2), ``filter_fit_finish(lo, hi, stride, P, C, F, S, S2)``
    turns each particle's sums and its own term into its fit and residual,
    ``filter_apply_listed(lo, hi, stride, P, C, F, S, start, nbr)`` sums the residuals' fits the same
    way and ``filter_apply_finish(lo, hi, stride, P, C, F, S, S2)`` takes eps R(R(v)) off each fluid
    velocity and leaves S and S2 zero for the next run.  The same sums as the gather, in another order
    (round-off); no sort needed: the list holds every pair within 2h (``Neighbours``).  Seen from b the
    offset is -dx: the odd moments and weights change sign, the even ones do not."""
    compile_stage = compile_stage or compile
    kernel = compile(K.wendland_w)
    fit_row = build_fit_row_harmonic(compile)

    def fluid_pair(xa, za, b, P, C):
        """(dx / h, dz / h, W_ab) from (xa, za) to particle b; W = 0 where b is a wall or 2h or more away."""
        if P.kind[b] != FLUID:
            return 0.0, 0.0, 0.0
        dx = P.x[b] - xa
        dz = P.z[b] - za
        r2 = dx * dx + dz * dz
        if r2 >= 4.0 * C.h * C.h:
            return 0.0, 0.0, 0.0
        h_inv = 1.0 / C.h
        return dx * h_inv, dz * h_inv, kernel(math.sqrt(r2), h_inv, C.alpha_d)

    pair_of = compile(fluid_pair)

    def filter_fit_listed(lo, hi, stride, P, C, S, start, nbr):
        """For pair (a, b), b's velocity weighted V_b W_ab into a's sums at dx = (x_b - x_a) / h, a's
        weighted V_a W_ab into b's at -dx."""
        for a in range(lo, hi, stride):
            if P.kind[a] != FLUID:
                continue
            xa = P.x[a]
            za = P.z[a]
            ua = P.u[a]
            wa = P.w[a]
            va = C.mass / P.rho[a]
            n0 = nx = nz = nxx = nxz = nzz = 0.0
            nxxx = nxxz = nxzz = nzzz = nxxxx = nxxxz = nxxzz = nxzzz = nzzzz = 0.0
            u0 = u1 = u2 = u3 = u4 = w0 = w1 = w2 = w3 = w4 = 0.0
            for k in range(uint64(start[a]), uint64(start[a + 1])):
                b = uint64(nbr[k])
                dx, dz, wk = pair_of(xa, za, b, P, C)
                if wk == 0.0:
                    continue
                tb = C.mass / P.rho[b] * wk
                ta = va * wk
                xx = dx * dx
                xz = dx * dz
                zz = dz * dz
                q1 = xx - zz
                o3x = xx * dx
                o3y = xx * dz
                o3z = zz * dx
                o3w = zz * dz
                e40 = xx * xx
                e31 = xx * xz
                e22 = xx * zz
                e13 = xz * zz
                e04 = zz * zz
                ub = P.u[b]
                wb = P.w[b]
                n0 += tb
                nx += tb * dx
                nz += tb * dz
                nxx += tb * xx
                nxz += tb * xz
                nzz += tb * zz
                nxxx += tb * o3x
                nxxz += tb * o3y
                nxzz += tb * o3z
                nzzz += tb * o3w
                nxxxx += tb * e40
                nxxxz += tb * e31
                nxxzz += tb * e22
                nxzzz += tb * e13
                nzzzz += tb * e04
                u0 += tb * ub
                u1 += tb * ub * dx
                u2 += tb * ub * dz
                u3 += tb * ub * q1
                u4 += tb * ub * xz
                w0 += tb * wb
                w1 += tb * wb * dx
                w2 += tb * wb * dz
                w3 += tb * wb * q1
                w4 += tb * wb * xz
                S[b, 0] += ta
                S[b, 1] -= ta * dx
                S[b, 2] -= ta * dz
                S[b, 3] += ta * xx
                S[b, 4] += ta * xz
                S[b, 5] += ta * zz
                S[b, 6] -= ta * o3x
                S[b, 7] -= ta * o3y
                S[b, 8] -= ta * o3z
                S[b, 9] -= ta * o3w
                S[b, 10] += ta * e40
                S[b, 11] += ta * e31
                S[b, 12] += ta * e22
                S[b, 13] += ta * e13
                S[b, 14] += ta * e04
                S[b, 15] += ta * ua
                S[b, 16] -= ta * ua * dx
                S[b, 17] -= ta * ua * dz
                S[b, 18] += ta * ua * q1
                S[b, 19] += ta * ua * xz
                S[b, 20] += ta * wa
                S[b, 21] -= ta * wa * dx
                S[b, 22] -= ta * wa * dz
                S[b, 23] += ta * wa * q1
                S[b, 24] += ta * wa * xz
            S[a, 0] += n0
            S[a, 1] += nx
            S[a, 2] += nz
            S[a, 3] += nxx
            S[a, 4] += nxz
            S[a, 5] += nzz
            S[a, 6] += nxxx
            S[a, 7] += nxxz
            S[a, 8] += nxzz
            S[a, 9] += nzzz
            S[a, 10] += nxxxx
            S[a, 11] += nxxxz
            S[a, 12] += nxxzz
            S[a, 13] += nxzzz
            S[a, 14] += nzzzz
            S[a, 15] += u0
            S[a, 16] += u1
            S[a, 17] += u2
            S[a, 18] += u3
            S[a, 19] += u4
            S[a, 20] += w0
            S[a, 21] += w1
            S[a, 22] += w2
            S[a, 23] += w3
            S[a, 24] += w4

    def filter_fit_finish(lo, hi, stride, P, C, F, S, S2):
        """Each fluid particle's fit (F.c0 .. c4) and residual (F.ru, F.rw) from S + S2 and its own
        term (a is among its neighbours, at dx = 0); zero for a wall and a particle too alone to fit.
        Columns 0 and 1 are cleared for the second pass's sums."""
        w_own = kernel(0.0, 1.0 / C.h, C.alpha_d)
        for a in range(lo, hi, stride):
            F.c0[a] = 0.0
            F.c1[a] = 0.0
            F.c2[a] = 0.0
            F.c3[a] = 0.0
            F.c4[a] = 0.0
            F.ru[a] = 0.0
            F.rw[a] = 0.0
            if P.kind[a] == FLUID:
                t = C.mass / P.rho[a] * w_own
                c0, c1, c2, c3, c4 = fit_row(
                    S[a, 0] + S2[a, 0] + t, S[a, 1] + S2[a, 1], S[a, 2] + S2[a, 2], S[a, 3] + S2[a, 3],
                    S[a, 4] + S2[a, 4], S[a, 5] + S2[a, 5], S[a, 6] + S2[a, 6], S[a, 7] + S2[a, 7],
                    S[a, 8] + S2[a, 8], S[a, 9] + S2[a, 9], S[a, 10] + S2[a, 10], S[a, 11] + S2[a, 11],
                    S[a, 12] + S2[a, 12], S[a, 13] + S2[a, 13], S[a, 14] + S2[a, 14])
                if c0 != 0.0:
                    F.c0[a] = c0
                    F.c1[a] = c1
                    F.c2[a] = c2
                    F.c3[a] = c3
                    F.c4[a] = c4
                    ua = P.u[a]
                    wa = P.w[a]
                    F.ru[a] = (c0 * (S[a, 15] + S2[a, 15] + t * ua) + c1 * (S[a, 16] + S2[a, 16])
                               + c2 * (S[a, 17] + S2[a, 17]) + c3 * (S[a, 18] + S2[a, 18])
                               + c4 * (S[a, 19] + S2[a, 19]) - ua)
                    F.rw[a] = (c0 * (S[a, 20] + S2[a, 20] + t * wa) + c1 * (S[a, 21] + S2[a, 21])
                               + c2 * (S[a, 22] + S2[a, 22]) + c3 * (S[a, 23] + S2[a, 23])
                               + c4 * (S[a, 24] + S2[a, 24]) - wa)
            S[a, 0] = 0.0
            S[a, 1] = 0.0
            S2[a, 0] = 0.0
            S2[a, 1] = 0.0

    def filter_apply_listed(lo, hi, stride, P, C, F, S, start, nbr):
        """For pair (a, b), b's residual weighted by a's fit at b into a's sums (columns 0, 1), a's by
        b's fit at a into b's; an unfiltered particle's fit (and residual) is zero."""
        for a in range(lo, hi, stride):
            ca0 = F.c0[a]
            if P.kind[a] != FLUID:
                continue
            xa = P.x[a]
            za = P.z[a]
            ca1 = F.c1[a]
            ca2 = F.c2[a]
            ca3 = F.c3[a]
            ca4 = F.c4[a]
            rua = F.ru[a]
            rwa = F.rw[a]
            va = C.mass / P.rho[a]
            su = 0.0
            sw = 0.0
            for k in range(uint64(start[a]), uint64(start[a + 1])):
                b = uint64(nbr[k])
                dx, dz, wk = pair_of(xa, za, b, P, C)
                if wk == 0.0:
                    continue
                q1 = dx * dx - dz * dz
                q2 = dx * dz
                tb = C.mass / P.rho[b] * wk * (ca0 + ca1 * dx + ca2 * dz + ca3 * q1 + ca4 * q2)
                su += tb * F.ru[b]
                sw += tb * F.rw[b]
                ta = va * wk * (F.c0[b] - F.c1[b] * dx - F.c2[b] * dz + F.c3[b] * q1 + F.c4[b] * q2)
                S[b, 0] += ta * rua
                S[b, 1] += ta * rwa
            S[a, 0] += su
            S[a, 1] += sw

    def filter_apply_finish(lo, hi, stride, P, C, F, S, S2):
        """v_a -= eps (fit of the residuals at a - R_a) for each filtered particle; S, S2 left zero."""
        w_own = kernel(0.0, 1.0 / C.h, C.alpha_d)
        for a in range(lo, hi, stride):
            c0 = F.c0[a]
            if c0 != 0.0:
                t = C.mass / P.rho[a] * w_own * c0
                P.u[a] = P.u[a] - F.eps * (S[a, 0] + S2[a, 0] + t * F.ru[a] - F.ru[a])
                P.w[a] = P.w[a] - F.eps * (S[a, 1] + S2[a, 1] + t * F.rw[a] - F.rw[a])
            for j in range(FILTER_SUMS):
                S[a, j] = 0.0
                S2[a, j] = 0.0

    return (compile_stage(filter_fit_listed), compile_stage(filter_fit_finish), compile_stage(filter_apply_listed),
            compile_stage(filter_apply_finish))
