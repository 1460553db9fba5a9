"""Initial particle layout of a 2-D piston tank (numpy, runs once)."""
from __future__ import annotations

import numpy as np

from .config import SPHConfig
from .state import FLUID, PISTON, WALL


def hydrostatic_density(z, cfg: SPHConfig):
    """Density that makes the Tait pressure hydrostatic below the still-water level."""
    head = np.maximum(cfg.depth - np.asarray(z, dtype=float), 0.0)
    return cfg.rho0 * (1.0 + cfg.rho0 * cfg.gravity * head / cfg.B) ** (1.0 / cfg.gamma)


def fluid_lattice(length: float, depth: float, dp: float):
    """Fluid particle centres on a square lattice of spacing dp filling 0 < x < length, 0 < z < depth."""
    nx, nz = int(round(length / dp)), int(round(depth / dp))
    fx, fz = np.meshgrid((np.arange(nx) + 0.5) * dp, (np.arange(nz) + 0.5) * dp, indexing="ij")
    return fx.ravel(), fz.ravel()


def particle_mass(cfg: SPHConfig) -> float:
    """rho0 times the area dp^2 each fluid particle of the starting lattice stands for."""
    return cfg.rho0 * cfg.dp * cfg.dp


def build_particles(cfg: SPHConfig, piston_travel: float):
    """Fluid on the square starting lattice (jittered by ``cfg.lattice_jitter``), boundary particles in
    ``boundary_layers`` layers for the bottom, the far wall, the piston and the
    obstacle.  Returns x, z, kind (int8) arrays, fluid first."""
    dp = cfg.dp
    nl = cfg.boundary_layers
    fx, fz = fluid_lattice(cfg.fluid_length if cfg.fluid_length is not None else cfg.length, cfg.depth, dp)
    if cfg.lattice_jitter > 0:
        # a square lattice under load is an unstable equilibrium that round-off
        # tips over 0.5-1 s in; a small seeded jitter tips it at once, inside the settle
        rng = np.random.default_rng(20261214)
        amp = cfg.lattice_jitter * dp
        fx = fx + amp * rng.uniform(-1.0, 1.0, fx.size)
        fz = fz + amp * rng.uniform(-1.0, 1.0, fz.size)
    ob = cfg.obstacle
    if ob is not None:
        inside = (fx > ob.x0) & (fx < ob.x1) & (fz < ob.height)
        fx, fz = fx[~inside], fz[~inside]

    top = cfg.top
    n_top = int(np.ceil(top / dp))
    bx, bz, bk = [], [], []

    # bottom: under the whole travel of the piston and the far wall
    x_left = -piston_travel - nl * dp
    nxb = int(np.ceil((cfg.length + nl * dp - x_left) / dp))
    gx = x_left + (np.arange(nxb) + 0.5) * dp
    for k in range(nl):
        bx.append(gx)
        bz.append(np.full_like(gx, -(k + 0.5) * dp))
        bk.append(np.full(gx.shape, WALL, np.int8))
    # far wall at x = length (above the bottom layers)
    wz = (np.arange(n_top) + 0.5) * dp
    for k in range(nl):
        bx.append(np.full_like(wz, cfg.length + (k + 0.5) * dp))
        bz.append(wz)
        bk.append(np.full(wz.shape, WALL, np.int8))
    # obstacle: solid box, only the layers within nl*dp of its faces matter
    if ob is not None:
        ox = np.arange(ob.x0 + 0.5 * dp, ob.x1, dp)
        oz = np.arange(0.5 * dp, ob.height, dp)
        gx2, gz2 = np.meshgrid(ox, oz, indexing="ij")
        gx2, gz2 = gx2.ravel(), gz2.ravel()
        depth_in = np.minimum.reduce([gx2 - ob.x0, ob.x1 - gx2, ob.height - gz2])
        keep = depth_in < nl * dp
        bx.append(gx2[keep])
        bz.append(gz2[keep])
        bk.append(np.full(int(keep.sum()), WALL, np.int8))
    # piston: its face at x = 0 at rest, layers behind it
    for k in range(nl):
        bx.append(np.full_like(wz, -(k + 0.5) * dp))
        bz.append(wz)
        bk.append(np.full(wz.shape, PISTON, np.int8))

    x = np.concatenate([fx] + bx)
    z = np.concatenate([fz] + bz)
    kind = np.concatenate([np.full(fx.shape, FLUID, np.int8)] + bk)
    return x, z, kind

