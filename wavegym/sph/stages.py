"""Per-particle stages that both backends run line for line.

:func:`build` compiles them with the backend's decorator -- ``numba.njit(inline=
"always")`` in :mod:`~wavegym.sph.cpu` (called from a ``prange`` loop) and
``cuda.jit(device=True)`` in :mod:`~wavegym.sph.gpu` (called from a grid-stride
loop) -- so the CPU and CUDA twins cannot drift apart in the time integration
or the pressure read-out.  The scalar physics they call is
:mod:`~wavegym.sph.kernels`.  What stays per backend is only the loop structure
that suits the device: the pair loop of the interaction (branch-free runs per
particle kind on the CPU, one branch per pair on the GPU) and the fluid-fraction
column (over particles on the CPU, one thread per height on the GPU).
"""
from __future__ import annotations

import math
from typing import NamedTuple

from . import kernels as K

FLUID, PISTON = 0, 2


class Stages(NamedTuple):
    predictor: object
    corrector: object
    verlet_kick_drift: object
    verlet_kick: object
    pressure_at: object


def build(compile) -> Stages:
    """The stages compiled by ``compile`` (unpack them into module-level names: Numba
    kernels can call a compiled function only through a global)."""
    sponge = compile(K.damping_factor)
    w_kernel = compile(K.wendland_w)
    tait = compile(K.tait_pressure)

    def boundary_update(i, x, u, rho, kind, piston_dx, piston_u, rho0):
        # dynamic boundary particles: density never below rho0; the piston's follow its motion
        if rho[i] < rho0:
            rho[i] = rho0
        if kind[i] == PISTON:
            x[i] = x[i] + piston_dx
            u[i] = piston_u

    boundary = compile(boundary_update)

    def predictor(i, x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt2, piston_dx, piston_u, rho0):
        """Symplectic half step: keep the state at n, move to n + 1/2."""
        x0[i] = x[i]
        z0[i] = z[i]
        u0[i] = u[i]
        w0[i] = w[i]
        r0[i] = rho[i]
        rho[i] = rho[i] + dt2 * drho[i]
        if kind[i] == FLUID:
            x[i] = x[i] + dt2 * u[i]
            z[i] = z[i] + dt2 * w[i]
            u[i] = u[i] + dt2 * ax[i]
            w[i] = w[i] + dt2 * az[i]
        else:
            boundary(i, x, u, rho, kind, piston_dx, piston_u, rho0)

    def corrector(i, x, z, u, w, rho, kind, ax, az, drho, x0, z0, u0, w0, r0, dt, piston_dx, piston_u, rho0,
                  damp_x0, damp_x1, beta):
        """Symplectic full step from n with the midpoint rates, then the sponge."""
        # rho^{n+1} = rho^n (2 - eps)/(2 + eps), eps = -(drho/rho)^{n+1/2} dt
        eps = -drho[i] / rho[i] * dt
        rho[i] = r0[i] * (2.0 - eps) / (2.0 + eps)
        if kind[i] == FLUID:
            un = u0[i] + dt * ax[i]
            wn = w0[i] + dt * az[i]
            x[i] = x0[i] + 0.5 * dt * (un + u0[i])
            z[i] = z0[i] + 0.5 * dt * (wn + w0[i])
            f = sponge(x[i], damp_x0, damp_x1, dt, beta)
            u[i] = un * f
            w[i] = wn * f
        else:
            boundary(i, x, u, rho, kind, piston_dx, piston_u, rho0)

    def verlet_kick_drift(i, x, z, u, w, rho, kind, ax, az, drho, dt, piston_dx, piston_u, rho0):
        """First half of a kick-drift-kick step: u += dt/2 a, x += dt u, rho += dt/2 drho."""
        rho[i] = rho[i] + 0.5 * dt * drho[i]
        if kind[i] == FLUID:
            u[i] = u[i] + 0.5 * dt * ax[i]
            w[i] = w[i] + 0.5 * dt * az[i]
            x[i] = x[i] + dt * u[i]
            z[i] = z[i] + dt * w[i]
        else:
            boundary(i, x, u, rho, kind, piston_dx, piston_u, rho0)

    def verlet_kick(i, u, w, rho, kind, x, ax, az, drho, dt, rho0, damp_x0, damp_x1, beta):
        """Second half: u += dt/2 a(new), rho += dt/2 drho(new), then the sponge."""
        rho[i] = rho[i] + 0.5 * dt * drho[i]
        if kind[i] == FLUID:
            f = sponge(x[i], damp_x0, damp_x1, dt, beta)
            u[i] = (u[i] + 0.5 * dt * ax[i]) * f
            w[i] = (w[i] + 0.5 * dt * az[i]) * f
        elif rho[i] < rho0:
            rho[i] = rho0

    def pressure_at(xp, zp, x, z, rho, kind, cell_start, xmin, zmin, inv_cell, ncx, ncz, mass, h, alpha_d,
                    rho0, B, gamma):
        """Pressure at (xp, zp) from the fluid particles: Shepard-normalised kernel
        interpolation with a first-order (linear moving-least-squares) correction,
        so that a sensor on a wall reads the wall's pressure rather than the
        average of the particles above it.  Falls back to plain Shepard where the
        correction is ill-posed; returns 0 (gauge) where no fluid is near."""
        h_inv = 1.0 / h
        two_h = 2.0 * h
        m00 = 0.0
        m01 = 0.0
        m02 = 0.0
        m11 = 0.0
        m12 = 0.0
        m22 = 0.0
        b0s = 0.0
        b1s = 0.0
        b2s = 0.0
        cx0 = int((xp - two_h - xmin) * inv_cell)
        cx1 = int((xp + two_h - xmin) * inv_cell)
        cz0 = max(int((zp - two_h - zmin) * inv_cell), 0)
        cz1 = min(int((zp + two_h - zmin) * inv_cell), ncz - 1)
        if cz1 < cz0:
            return 0.0
        for ccx in range(max(cx0, 0), min(cx1 + 1, ncx)):
            for b in range(cell_start[ccx * ncz + cz0], cell_start[ccx * ncz + cz1 + 1]):
                if kind[b] != FLUID:
                    continue
                dx = x[b] - xp
                dz = z[b] - zp
                r = math.sqrt(dx * dx + dz * dz)
                if r >= two_h:
                    continue
                wv = mass / rho[b] * w_kernel(r, h_inv, alpha_d)
                p = tait(rho[b], rho0, B, gamma)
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

    return Stages(*(compile(f) for f in (predictor, corrector, verlet_kick_drift, verlet_kick, pressure_at)))
