"""The velocity filter (``velocity_filter``): v -= eps R(R(v)), R(v) a particle's weighted
least-squares fit of its fluid neighbours' velocities (by 1, x, z, x^2 - z^2, x z) less its own.

Checked against a slow, obvious NumPy version of the same definition (each fit a weighted least-squares
solve); a linear velocity field, at a free surface and beside a wall too, is left as it is, and a
wave's potential flow within eps (kh)^4 there; the finest mode of the packing loses nearly eps of
itself a step while a wave-like mode keeps all but (kh)^4 of it.
"""
import numpy as np
import pytest

from wavegym.sph import cpu
from wavegym.sph.config import SPHConfig
from wavegym.sph.kernels import wendland_w
from wavegym.sph.state import FLUID
from wavegym.sph.tank import SPHTank

EPS = 0.3


def _tank(depth=0.12, **kw):
    cfg = SPHConfig(length=0.3, depth=depth, dp=0.01, settle_time=0.0, velocity_filter=10.0, **kw)
    tank = SPHTank(cfg, cache_dir=False)
    tank._sort()
    return tank


def _filtered(tank, u, w):
    """The CPU stages' velocities after one filter of EPS, from velocities u, w (solver order)."""
    s = tank.solver
    s.u[:] = u
    s.w[:] = w
    F = s.velocity_filter()._replace(eps=EPS)
    cpu.velocity_filter(s.state(), s.grid(), s.constants, F)
    return np.array(s.u), np.array(s.w), F


def _reference(tank, u, w):
    """The same filter by brute force: every pair, each fit a weighted least squares of
    [1, dx, dz, dx^2 - dz^2, dx dz]."""
    s, C = tank.solver, tank.solver.constants
    x, z, rho = np.asarray(s.x), np.asarray(s.z), np.asarray(s.rho)
    fluid = np.asarray(s.kind) == FLUID
    n = x.size
    vol = C.mass / rho
    fits = {}
    res = np.zeros((n, 2))
    for a in np.flatnonzero(fluid):
        r = np.hypot(x - x[a], z - z[a])
        nb = np.flatnonzero(fluid & (r < 2 * C.h))
        wt = vol[nb] * np.array([wendland_w(q, 1 / C.h, C.alpha_d) for q in r[nb]])
        dx, dz = (x[nb] - x[a]) / C.h, (z[nb] - z[a]) / C.h
        A = np.column_stack([np.ones(nb.size), dx, dz, dx * dx - dz * dz, dx * dz])
        M = A.T @ (wt[:, None] * A)
        if np.linalg.det(M[:3, :3]) <= 0.05 * M[0, 0] * M[1, 1] * M[2, 2]:
            continue
        fits[a] = (nb, wt, A, M)
        for k, v in enumerate((u, w)):
            coef = np.linalg.solve(M, A.T @ (wt * v[nb]))
            res[a, k] = coef[0] - v[a]
    out = np.array([u, w], dtype=float).T.copy()
    for a, (nb, wt, A, M) in fits.items():
        for k in range(2):
            coef = np.linalg.solve(M, A.T @ (wt * res[nb, k]))
            out[a, k] -= EPS * (coef[0] - res[a, k])
    return out[:, 0], out[:, 1]


def test_filter_matches_the_brute_force_definition():
    tank = _tank(lattice_jitter=0.2)
    rng = np.random.default_rng(3)
    n = tank.solver.n
    u, w = rng.normal(0.0, 0.1, n), rng.normal(0.0, 0.1, n)
    uf, wf, _ = _filtered(tank, u, w)
    ur, wr = _reference(tank, u, w)
    assert np.abs(uf - u).max() > 1e-3  # it did filter
    np.testing.assert_allclose(uf, ur, atol=1e-12)
    np.testing.assert_allclose(wf, wr, atol=1e-12)


def test_a_linear_velocity_field_is_left_as_it_is_at_the_surface_and_the_walls():
    tank = _tank(lattice_jitter=0.2)
    s = tank.solver
    x, z = np.asarray(s.x), np.asarray(s.z)
    u = 0.3 + 2.0 * x - 1.5 * z
    w = -0.1 + 0.7 * x + 3.0 * z
    uf, wf, F = _filtered(tank, u, w)
    fluid = np.asarray(s.kind) == FLUID
    filtered = fluid & (np.asarray(F.c0) != 0.0)
    assert filtered.sum() == fluid.sum()  # a settled tank has no particle too alone to fit
    assert np.abs(np.asarray(F.ru)[fluid]).max() < 1e-12 and np.abs(uf - u).max() < 1e-12
    assert np.abs(wf - w).max() < 1e-12


@pytest.mark.parametrize("mode", ["finest", "wave"])
def test_the_finest_mode_loses_eps_and_a_long_one_keeps_all_but_kh4(mode):
    """On the square lattice (no jitter) in the interior: the checkerboard u = (-1)^(i+j) keeps
    1 - eps (1 - s)^2 with its fit's s ~ 0, a mode of wavelength 40 dp all but ~(kh)^4 of eps."""
    tank = _tank(depth=0.2, lattice_jitter=0.0)
    s = tank.solver
    x, z = np.asarray(s.x), np.asarray(s.z)
    dp, h = tank.config.dp, tank.h
    i, j = np.round(x / dp - 0.5).astype(int), np.round(z / dp - 0.5).astype(int)
    if mode == "finest":
        u = (-1.0) ** (i + j)
    else:
        k = 2 * np.pi / (40 * dp)
        u = np.cos(k * x)
    uf, _, _ = _filtered(tank, u, np.zeros_like(u))
    fluid = np.asarray(s.kind) == FLUID
    inner = fluid & (x > 4 * h) & (x < tank.config.length - 4 * h) & (z > 4 * h) & (z < tank.config.depth - 4 * h)
    assert inner.sum() >= 50
    kept = uf[inner] / u[inner]
    if mode == "finest":
        assert np.all((kept > 1 - 1.2 * EPS) & (kept < 1 - 0.8 * EPS)), kept
    else:
        kh = 2 * np.pi / (40 * dp) * h
        assert np.all(np.abs(1 - kept) < EPS * kh ** 4), (kept, kh ** 4)


def test_the_filter_over_the_neighbour_list_is_the_filter_from_the_cells():
    """Over the pair-once list kept over steps (each pair's terms added to both particles, the blocks of
    columns in two alternating sets) the filter is the brute-force definition's to round-off, after the
    particles moved since the list was built (it is not sorted again); twice in a row (its sums are left
    zero for the next run)."""
    tank = _tank(lattice_jitter=0.2, neighbour_skin=0.3)
    s = tank.solver
    N = s._neighbours
    assert N.on == 1
    s._neighbours = N = N._replace(pairs=np.zeros(200_000, np.uint32))
    assert cpu.build_neighbours(s.state(), s.grid(), s.cell, N) == 0
    rng = np.random.default_rng(5)
    # moved since the build by up to a quarter of the skin (the list is kept to half of it)
    step = 0.25 * 0.3 * tank.h / np.sqrt(2.0)
    s.x[:] += rng.uniform(-step, step, s.n) * (np.asarray(s.kind) == FLUID)
    s.z[:] += rng.uniform(-step, step, s.n) * (np.asarray(s.kind) == FLUID)
    n = s.n
    for round_ in range(2):
        u, w = rng.normal(0.0, 0.1, n), rng.normal(0.0, 0.1, n)
        ur, wr = _reference(tank, u, w)
        s.u[:] = u
        s.w[:] = w
        F = s.velocity_filter()._replace(eps=EPS)
        W = s.arrays()
        cpu.filter_listed(W.P, W.C, F, W.Fs, W.G, W.blocks, W.nblocks[0], W.N)
        assert W.nblocks[0] >= 2  # both sets of blocks ran
        assert np.abs(np.asarray(s.u) - u).max() > 1e-3, round_
        np.testing.assert_allclose(s.u, ur, atol=1e-12)
        np.testing.assert_allclose(s.w, wr, atol=1e-12)
        assert not np.asarray(W.Fs.S).any() and not np.asarray(W.Fs.S2).any()


@pytest.mark.parametrize("wavelength_dp", [40, 200])
def test_a_waves_potential_flow_is_kept_at_the_surface_and_the_bed(wavelength_dp):
    """A wave's flow is harmonic: u = cosh(kz) cos(kx), w = sinh(kz) sin(kx) over the bed z = 0.  The
    fit's harmonic quadratics keep it within eps (kh)^4 everywhere, the rows the surface and the bed cut
    included.  A plane alone left it O(eps (kh)^2) there, a push on the wave's own motion (at 200 dp per
    wavelength 7 times the bound)."""
    tank = _tank(depth=0.2, lattice_jitter=0.1, coefh=1.5)
    s = tank.solver
    x, z = np.asarray(s.x), np.asarray(s.z)
    k = 2 * np.pi / (wavelength_dp * tank.config.dp)
    u, w = np.cosh(k * z) * np.cos(k * x), np.sinh(k * z) * np.sin(k * x)
    uf, wf, F = _filtered(tank, u, w)
    fluid = np.asarray(s.kind) == FLUID
    away = fluid & (x > 4 * tank.h) & (x < tank.config.length - 4 * tank.h) & (np.asarray(F.c0) != 0.0)
    assert away.sum() >= 100
    change = np.hypot(uf - u, wf - w)[away] / np.hypot(u, w)[away]
    assert change.max() < EPS * (k * tank.h) ** 4, (change.max() / EPS, (k * tank.h) ** 4)
