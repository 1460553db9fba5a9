"""The solver core against naive references written straight from the equations.

* The Wendland C2 kernel: unit integral over its support (2-D quadrature), the
  gradient factor F = (dW/dr)/r against finite differences of W, W and F zero
  at and beyond q = 2.
* One force evaluation -- continuity, density diffusion (none, Molteni-Colagrossi,
  Fourtakas), momentum, artificial viscosity and the viscous bound for dt --
  summed over all N^2 pairs in NumPy, without a cell list, against the cell-list
  CPU kernel and the CUDA kernels (in Numba's CUDA simulator, in a subprocess:
  this file run as a script), on a jittered state of ~300 particles with a
  bottom, a far wall, a moving piston and a free surface.  Relative tolerance
  1e-10 of the largest |value|.  The CUDA side runs with float64 rates here; the
  shipped CudaSolver stores the rates in float32, which tests/test_gpu_parity.py
  compares at 1e-6.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wavegym.sph import kernels as K

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = ("none", "molteni", "fourtakas")
RTOL = 1e-10
H = 0.017  # m, a smoothing length of the usual size


# ------------------------------------------------------------------------------
# the Wendland C2 kernel
# ------------------------------------------------------------------------------
def _w(r):
    return np.array([K.wendland_w(float(v), 1.0 / H, K.alpha_d_2d(H)) for v in np.ravel(r)]).reshape(np.shape(r))


def _f(r):
    return np.array([K.wendland_grad_factor(float(v), 1.0 / H, K.alpha_d_2d(H)) for v in np.ravel(r)])


def test_wendland_integrates_to_one_over_its_support():
    # polar: 2 pi int_0^2h W(r) r dr, Gauss-Legendre (W r is a polynomial of degree 6 in r: exact)
    t, wt = np.polynomial.legendre.leggauss(8)
    r = H * (t + 1.0)  # [0, 2h]
    polar = 2.0 * math.pi * H * np.sum(wt * _w(r) * r)
    assert polar == pytest.approx(1.0, abs=1e-13)
    # Cartesian: midpoint rule on a 600 x 600 grid over [-2h, 2h]^2
    n = 600
    c = (np.arange(n) + 0.5) * (4.0 * H / n) - 2.0 * H
    gx, gz = np.meshgrid(c, c)
    cart = _w(np.hypot(gx, gz)).sum() * (4.0 * H / n) ** 2
    assert cart == pytest.approx(1.0, abs=1e-10)


def test_wendland_gradient_factor_is_dw_dr_over_r():
    r = np.linspace(0.02, 1.98, 50) * H
    eps = 1e-6 * H
    fd = (_w(r + eps) - _w(r - eps)) / (2.0 * eps) / r
    assert np.allclose(_f(r), fd, rtol=1e-7, atol=0.0)
    assert np.all(_f(r) < 0.0)  # W falls monotonically inside the support


def test_wendland_vanishes_at_and_beyond_the_support():
    for q in (2.0, 2.0 + 1e-12, 2.5, 4.0, 100.0):
        assert K.wendland_w(q * H, 1.0 / H, K.alpha_d_2d(H)) == 0.0
        assert K.wendland_grad_factor(q * H, 1.0 / H, K.alpha_d_2d(H)) == 0.0
    # and reaches zero smoothly from inside: W ~ (1 - q/2)^4, F ~ (1 - q/2)^3
    assert 0.0 < _w(np.array([1.999 * H]))[0] < 1e-11 * K.alpha_d_2d(H)
    assert K.wendland_w(0.0, 1.0 / H, K.alpha_d_2d(H)) == K.alpha_d_2d(H)


# ------------------------------------------------------------------------------
# one force evaluation, all pairs, from the equations
# ------------------------------------------------------------------------------
def reference_rates(x, z, u, w, rho, kind, C):
    """(drho, ax, az, visc_max) of every particle, summed over every pair.

    With r_ab = r_a - r_b, u_ab = u_a - u_b and grad_a W_ab = F_ab r_ab (Wendland C2,
    F = -5 aD (1 - q/2)^3 / h^2 for q = r/h < 2, else 0), V_b = m / rho_b:

    * continuity: drho_a/dt = sum_b m u_ab . grad_a W_ab over all b for a fluid a,
      over fluid b only for a boundary a (dynamic boundary particles);
    * density diffusion, fluid a and b only: + 2 delta h c0 sum_b (rho_a - rho_b - D_ab) F_ab V_b,
      D_ab = 0 (Molteni-Colagrossi) or rho0 g (z_b - z_a) / c0^2 (Fourtakas, the hydrostatic part);
    * momentum, fluid a only: du_a/dt = -sum_b m ((P_a + P_b)/(rho_a rho_b) + Pi_ab) grad_a W_ab - g e_z,
      P = B ((rho/rho0)^gamma - 1);
    * artificial viscosity: Pi_ab = -alpha c_ab mu_ab / rho_ab with mu_ab = h min(u_ab.r_ab, 0) / (r^2 + 0.01 h^2),
      c_ab, rho_ab the pair means, c = c0 (rho/rho0)^((gamma - 1)/2);
    * visc_max_a = max_b -mu_ab over the pairs in the support (fluid a; 0 for boundary a).
    """
    from wavegym.sph.state import FLUID, FOURTAKAS, NO_DIFFUSION

    h, m = C.h, C.mass
    fluid = kind == FLUID
    dx = x[:, None] - x[None, :]
    dz = z[:, None] - z[None, :]
    r2 = dx * dx + dz * dz
    q = np.sqrt(r2) / h
    F = np.where(r2 < 4.0 * h * h, -5.0 * C.alpha_d * np.clip(1.0 - 0.5 * q, 0.0, None) ** 3 / h ** 2, 0.0)
    u_dot_r = (u[:, None] - u[None, :]) * dx + (w[:, None] - w[None, :]) * dz
    pairs = fluid[:, None] | fluid[None, :]  # a fluid: every b; a boundary: fluid b
    drho = np.sum(m * F * u_dot_r * pairs, axis=1)
    if C.diffusion != NO_DIFFUSION:
        hydro = C.rho0 * C.g * (z[None, :] - z[:, None]) / C.c0 ** 2 if C.diffusion == FOURTAKAS else 0.0
        both = fluid[:, None] & fluid[None, :]
        drho += 2.0 * C.delta * h * C.c0 * np.sum(
            (rho[:, None] - rho[None, :] - hydro) * F * (m / rho[None, :]) * both, axis=1)
    p = C.B * ((rho / C.rho0) ** C.gamma - 1.0)
    c = C.c0 * (rho / C.rho0) ** (0.5 * (C.gamma - 1.0))
    mu = h * np.minimum(u_dot_r, 0.0) / (r2 + 0.01 * h * h)
    pi = -C.alpha * 0.5 * (c[:, None] + c[None, :]) * mu / (0.5 * (rho[:, None] + rho[None, :]))
    coef = -m * F * ((p[:, None] + p[None, :]) / (rho[:, None] * rho[None, :]) + pi)
    ax = np.where(fluid, np.sum(coef * dx, axis=1), 0.0)
    az = np.where(fluid, np.sum(coef * dz, axis=1) - C.g, 0.0)
    visc = np.where(fluid, np.max(np.where(F != 0.0, -mu, 0.0), axis=1), 0.0)
    return drho, ax, az, visc


def _config(diffusion):
    from wavegym.sph.config import SPHConfig

    return SPHConfig(length=0.2, depth=0.1, dp=0.01, boundary_layers=2, wall_height=0.12, piston_travel=0.02,
                     settle_time=0.0, diffusion=diffusion, alpha=0.05)


def _jittered_state(tank):
    """The tank's particles moved up to 0.3 dp, moving (the piston at 0.3 m/s), densities off hydrostatic."""
    from wavegym.sph.state import FLUID, PISTON

    s = tank._snapshot()
    rng = np.random.default_rng(11)
    fluid = s["kind"] == FLUID
    nf = int(fluid.sum())
    dp = tank.config.dp
    s["x"][fluid] += 0.3 * dp * rng.uniform(-1, 1, nf)
    s["z"][fluid] += 0.3 * dp * rng.uniform(-1, 1, nf)
    s["u"][fluid] = 0.2 * rng.standard_normal(nf)
    s["w"][fluid] = 0.2 * rng.standard_normal(nf)
    s["u"][s["kind"] == PISTON] = 0.3
    s["rho"] *= 1.0 + 2e-3 * rng.uniform(-1, 1, s["rho"].shape[0])
    return s


def _cpu_case(diffusion):
    """(sorted state, the CPU kernel's rates, the tank) for one diffusion variant."""
    from wavegym.sph.tank import SPHTank

    tank = SPHTank(_config(diffusion), cache_dir=False)
    tank._restore(_jittered_state(tank))
    tank._interact()
    s = tank.solver
    state = {k: np.array(getattr(s, k)) for k in ("x", "z", "u", "w", "rho", "kind", "pid", "cell_start")}
    rates = tuple(np.array(a) for a in (s.drho, s.ax, s.az, s.visc))
    return state, rates, tank


def _assert_close(got, ref, what):
    for name, g, r in zip(("drho", "ax", "az", "visc_max"), got, ref):
        scale = np.abs(r).max()
        assert scale > 0, f"{what} {name}: the reference is zero, the state exercises nothing"
        err = np.abs(np.asarray(g, float) - r).max() / scale
        assert err <= RTOL, f"{what} {name}: relative difference {err:.2e}"


@pytest.fixture(scope="module")
def cases():
    return {d: _cpu_case(d) for d in VARIANTS}


def test_the_reference_state_has_walls_a_moving_piston_and_a_free_surface(cases):
    from wavegym.sph.state import FLUID, PISTON, WALL

    state, (drho, ax, az, visc), tank = cases["fourtakas"]
    kind = state["kind"]
    assert 250 <= kind.size <= 400
    assert np.count_nonzero(kind == WALL) > 50 and np.count_nonzero(kind == PISTON) >= 20
    # boundary particles gain density from the fluid moving against them; the piston moves
    assert np.abs(drho[kind == WALL]).max() > 0 and np.all(state["u"][kind == PISTON] == 0.3)
    # the free surface: fluid particles near the top have fewer neighbours than those below
    fluid = kind == FLUID
    top = fluid & (state["z"] > tank.config.depth - 0.5 * tank.config.dp)
    assert top.sum() >= 10 and np.all(state["z"][fluid] < tank.config.depth + 0.5 * tank.config.dp)
    assert np.max(visc) > 0


@pytest.mark.parametrize("diffusion", VARIANTS)
def test_cell_list_cpu_kernel_matches_all_pairs(cases, diffusion):
    state, rates, tank = cases[diffusion]
    ref = reference_rates(*(state[k] for k in ("x", "z", "u", "w", "rho", "kind")), tank.constants)
    _assert_close(rates, ref, f"cpu/{diffusion}")


def test_the_diffusion_variants_differ(cases):
    """Each variant's comparison means something: their density rates differ far beyond RTOL."""
    d = {v: cases[v][1][0] for v in VARIANTS}
    scale = np.abs(d["none"]).max()
    assert np.abs(d["molteni"] - d["none"]).max() > 1e-3 * scale
    assert np.abs(d["fourtakas"] - d["molteni"]).max() > 1e-3 * scale


# ------------------------------------------------------------------------------
# the CUDA kernels in the simulator (python tests/test_sph_reference.py IN.npz OUT.npz)
# ------------------------------------------------------------------------------
def _cuda_main(inp, out):
    """The CUDA solver (float64 rates) on each variant's state: sort on the device, one force evaluation."""
    from wavegym.sph import gpu
    from wavegym.sph.state import Constants, Grid

    class Float64Rates(gpu.CudaSolver):
        rate_dtype = np.float64

    res = {}
    with np.load(inp) as f:
        d = {k: f[k] for k in f.files}
    for v in VARIANTS:
        C = Constants(*(float(a) for a in d[f"{v}_constants"]))._replace(diffusion=int(d[f"{v}_constants"][9]))
        shape = Grid(None, *(float(a) for a in d["grid"][:3]), *(int(a) for a in d["grid"][3:]))
        s = Float64Rates(d["x"], d["z"], d["rho"], d["kind"], shape, C, 4)
        s.write({"u": d["u"], "w": d["w"]})
        assert s.sort() == 0
        s.interact()
        res[f"{v}_pid"] = s.pid.copy_to_host()
        for name in ("drho", "ax", "az", "visc"):
            res[f"{v}_{name}"] = s._to_host(getattr(s, name))
        res[f"{v}_dtype"] = np.array(str(s.ax.dtype))
    np.savez(out, **res)


def test_cuda_kernels_match_all_pairs(cases, tmp_path):
    inp, out = tmp_path / "state.npz", tmp_path / "rates.npz"
    state, _, tank = cases["none"]
    order = np.argsort(state["pid"])  # every variant's tank holds the same particles (same seed)
    g = tank.solver.shape
    data = {k: state[k][order] for k in ("x", "z", "u", "w", "rho", "kind")}
    data["grid"] = np.array([g.xmin, g.zmin, g.inv_cell, g.ncx, g.ncz, g.reach], float)
    for v in VARIANTS:
        data[f"{v}_constants"] = np.array(cases[v][2].constants, float)
    np.savez(inp, **data)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               NUMBA_ENABLE_CUDASIM="1")
    import compile_solver

    compile_solver.wait()
    r = subprocess.run([sys.executable, __file__, str(inp), str(out)], env=env, cwd=str(ROOT),
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, f"CUDA-simulator subprocess failed:\n{r.stdout[-3000:]}\n{r.stderr[-6000:]}"
    with np.load(out) as f:
        res = {k: f[k] for k in f.files}
    for v in VARIANTS:
        assert str(res[f"{v}_dtype"]) == "float64"
        ref = reference_rates(*(data[k] for k in ("x", "z", "u", "w", "rho", "kind")), cases[v][2].constants)
        by_pid = np.argsort(res[f"{v}_pid"])  # the device sorted its own copy by cell
        assert np.array_equal(res[f"{v}_pid"][by_pid], np.arange(by_pid.size))
        _assert_close(tuple(res[f"{v}_{n}"][by_pid] for n in ("drho", "ax", "az", "visc")), ref, f"cuda/{v}")


if __name__ == "__main__":
    _cuda_main(sys.argv[1], sys.argv[2])
