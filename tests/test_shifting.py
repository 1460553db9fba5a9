"""Fickian shifting (``shifting = "fickian"``): dr = -A h |u| dt grad C, along the free surface only there.

On a perfect lattice every interior particle sees grad C = 0 and stays; a particle pushed off its
site is shifted back towards it (against the push); the top row, whose support the surface cuts,
keeps no part of its shift normal to the surface (without the treatment it would be pushed up, out
of the water).
"""
import numpy as np

from wavegym.sph import cpu
from wavegym.sph.config import SPHConfig
from wavegym.sph.state import FLUID, Shifting
from wavegym.sph.tank import SPHTank

DT = 1e-3


def _shifts(tank):
    s = tank.solver
    tank._sort()
    S = Shifting(np.zeros(s.n), np.zeros(s.n), tank.config.shifting_coef, DT, tank.config.shifting_surface)
    x0, z0 = np.array(s.x), np.array(s.z)
    cpu.shift(s.state(), s.grid(), s.constants, S)
    assert np.allclose(np.asarray(s.x) - x0, S.dx, atol=1e-15) and np.allclose(np.asarray(s.z) - z0, S.dz, atol=1e-15)
    return S.dx, S.dz


def test_shifting_leaves_a_lattice_and_pulls_a_displaced_particle_back():
    cfg = SPHConfig(length=0.4, depth=0.2, dp=0.01, shifting="fickian", lattice_jitter=0.0, settle_time=0.0)
    tank = SPHTank(cfg, cache_dir=False)
    s = tank.solver
    kind = np.asarray(s.kind)
    fluid = kind == FLUID
    x, z = np.array(s.x), np.array(s.z)
    s.u[:] = np.where(fluid, 0.5, 0.0)  # |u| = 0.5 m/s everywhere
    s.rho[:] = cfg.rho0  # equal volumes: a perfect lattice is a uniform concentration
    # one particle mid-tank pushed 0.2 dp to the right
    moved = int(np.flatnonzero(fluid & np.isclose(x, 0.205) & np.isclose(z, 0.105))[0])
    s.x[moved] += 0.2 * cfg.dp
    pid_moved = int(np.asarray(s.pid)[moved])
    dx, dz = _shifts(tank)
    pid = np.asarray(s.pid)
    xs, zs = np.asarray(s.x) - dx, np.asarray(s.z) - dz
    k = int(np.flatnonzero(pid == pid_moved)[0])
    # back towards its site, by a fraction of the push, and not sideways
    assert -0.2 * cfg.dp < dx[k] < -1e-3 * 0.2 * cfg.dp and abs(dz[k]) < 1e-12
    fl = np.asarray(s.kind) == FLUID
    far = fl & (np.hypot(xs - 0.205, zs - 0.105) > 2 * tank.h + cfg.dp)
    inner = far & (zs < cfg.depth - 2 * tank.h) & (xs > 2 * tank.h) & (xs < cfg.length - 2 * tank.h)
    assert inner.sum() > 100 and np.abs(dx[inner]).max() < 1e-12 * cfg.dp and np.abs(dz[inner]).max() < 1e-12 * cfg.dp
    top = far & np.isclose(zs, cfg.depth - 0.5 * cfg.dp) & (xs > 2 * tank.h) & (xs < cfg.length - 2 * tank.h)
    assert top.sum() > 10 and np.abs(dz[top]).max() < 1e-12 * cfg.dp
