"""The CUDA backend against the CPU backend, in Numba's CUDA simulator.

(WAVEGYM_PARITY_DEVICE=gpu runs the CUDA side on a real GPU instead, as
benchmarks/gpu_bench.sh does.)

The simulator must be switched on (NUMBA_ENABLE_CUDASIM=1) before numba.cuda
is first imported, and the other tests of this process import numba, so the
CUDA side runs in a subprocess: this file run as a script.  That subprocess
builds the same tiny tank (196 particles) on both backends, compares nothing
itself and writes every number to an npz; the tests below assert on them.

Tolerances (the CUDA twin stores the rates ax, az, drho, the sound speed and
the viscous bound in float32, everything else is float64; the CPU's pair loop
is compiled with fastmath, so sums are not bit-identical):

* sorting: permutation, cell_start and particle ids identical (integers);
* one force evaluation on a jittered, moving state: max |difference| at most
  1e-6 of the largest |value| for ax, az, drho and the viscous rate;
* after the run (SYMPLECTIC_STEPS steps, moving piston): same step count and time, positions within 1e-9 m
  (1e-7 dp), velocities within 1e-7 m/s, densities within 1e-5 kg/m^3,
  elevation probes within 1e-9 m, pressure probes within 1e-3 Pa;
* NaN and out-of-domain divergence: the same SimulationDiverged message;
* the slow LONG_STEPS run: the same with the run tolerances x10 (rounding
  differences grow with the particles' chaotic motion: 2e-11 m after 108
  steps, 4.5e-10 m after 410).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

#: every step sorts, so each run passes every kernel of a step this many times; the
#: simulator runs Python per thread (about 2 s a step on a 2-core machine): the long run is marked slow
SYMPLECTIC_STEPS = 20
#: the run with the velocity filter; its rate makes it run every few steps (FILTER_EPS / rate,
#: about 4 steps here)
FILTER_STEPS = 12
LONG_STEPS = 400

POS_TOL = 1e-9  # m
VEL_TOL = 1e-7  # m/s
RHO_TOL = 1e-5  # kg/m^3
ETA_TOL = 1e-9  # m
P_TOL = 1e-3  # Pa
RATE_RTOL = 1e-6  # of the largest |value|
#: m^2/s: the laminar term's share of ax is then ~1e-3 of the largest |ax| (above RATE_RTOL)
LAMINAR_NU = 1e-3

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------------------
# the subprocess (python tests/test_gpu_parity.py OUT.npz N_SYMPLECTIC N_FILTER)
# ------------------------------------------------------------------------------
#: the numerics of each run's tank
NUMERICS = {"sym": {}, "flt": dict(velocity_filter=200.0)}


def _config(**numerics):
    from wavegym.probes import Probe
    from wavegym.sph.config import SPHConfig

    return SPHConfig(length=0.12, depth=0.1, dp=0.01, boundary_layers=2, wall_height=0.1, piston_travel=0.02,
                     settle_time=0.0, output_dt=0.0008, cfl=0.4,
                     probes=(Probe("eta_6cm", "elevation", 0.06), Probe("p_bottom_6cm", "pressure", 0.06, 0.0),
                             Probe("p_wall", "pressure", 0.11, 0.03)), **numerics)


class _Piston:
    """x = a sin(om t) with a linear ramp over ``ramp`` s: the short runs' ramp is short, so that the
    fluid moves more than 0.05 dp within their few steps (a few ms) and the comparison means something."""

    def __init__(self, a=0.01, period=0.1, ramp=0.005):
        self.a, self.om, self.ramp = a, 2 * np.pi / period, ramp

    def position(self, t):
        return self.a * min(max(t, 0.0) / self.ramp, 1.0) * np.sin(self.om * t)

    def velocity(self, t):
        if t <= 0:
            return 0.0
        if t < self.ramp:
            return self.a * (np.sin(self.om * t) / self.ramp + t / self.ramp * self.om * np.cos(self.om * t))
        return self.a * self.om * np.cos(self.om * t)


def _run_pair(n_steps, out, tag):
    from wavegym.errors import SimulationDiverged
    from wavegym.sph.tank import SPHTank

    cfg = _config(**NUMERICS[tag])
    ramp = 0.1 if n_steps >= LONG_STEPS else 0.005  # the long run's gentle start, as docs/cuda.md records
    cpu = SPHTank(cfg, motion=_Piston(ramp=ramp), cache_dir=False)
    gpu = SPHTank(cfg, motion=_Piston(ramp=ramp), backend="cuda", cache_dir=False)
    out[f"{tag}_class"] = np.array(type(gpu.solver).__name__)
    out[f"{tag}_n"] = np.array(gpu.n_particles)
    # the sort of the initial (build-order) layout
    for name in ("perm", "cell_start", "pid"):
        out[f"{tag}_sort0_{name}_cpu"] = np.array(getattr(cpu.solver, name))
        out[f"{tag}_sort0_{name}_gpu"] = getattr(gpu.solver, name).copy_to_host()
    cpu.settle()
    gpu.settle()
    start = cpu._snapshot()
    if tag == "sym":
        # one force evaluation on a jittered state with velocities and density noise
        rng = np.random.default_rng(7)
        s = {k: v.copy() for k, v in start.items()}
        fluid = s["kind"] == 0
        nf = int(fluid.sum())
        s["x"][fluid] += 0.2 * cfg.dp * rng.uniform(-1, 1, nf)
        s["z"][fluid] += 0.2 * cfg.dp * rng.uniform(-1, 1, nf)
        s["u"][fluid] = 0.1 * rng.standard_normal(nf)
        s["w"][fluid] = 0.1 * rng.standard_normal(nf)
        s["rho"] *= 1.0 + 1e-3 * rng.uniform(-1, 1, s["rho"].shape[0])
        cpu._restore(s)
        gpu._restore(s)
        for name in ("perm", "cell_start", "pid"):
            out[f"{tag}_sort1_{name}_cpu"] = np.array(getattr(cpu.solver, name))
            out[f"{tag}_sort1_{name}_gpu"] = getattr(gpu.solver, name).copy_to_host()
        cpu._interact()
        gpu._interact()
        for name in ("ax", "az", "drho", "visc", "p_rho", "csound"):
            out[f"{tag}_rate_{name}_cpu"] = np.array(getattr(cpu.solver, name))
            out[f"{tag}_rate_{name}_gpu"] = getattr(gpu.solver, name).copy_to_host()
        # the same state with the laminar viscous term on (the shared pair loop's laminar_nu)
        for t in (cpu, gpu):
            t.solver.constants = t.constants._replace(nu=LAMINAR_NU)
            t._interact()
            t.solver.constants = t.constants
        for name in ("ax", "az"):
            out[f"{tag}_laminar_{name}_cpu"] = np.array(getattr(cpu.solver, name))
            out[f"{tag}_laminar_{name}_gpu"] = getattr(gpu.solver, name).copy_to_host()
        cpu._restore(start)
        gpu._restore(start)

    c0, w0 = time.process_time(), time.perf_counter()
    for tank, side in ((cpu, "cpu"), (gpu, "gpu")):
        t_end = 0.0
        while tank.steps < n_steps:
            t_end += cfg.output_dt
            tank.advance(t_end)
        if side == "gpu":
            out[f"{tag}_gpu_cpu_seconds"] = np.array(time.process_time() - c0)
            out[f"{tag}_gpu_wall_seconds"] = np.array(time.perf_counter() - w0)
        p = tank.particles()
        out[f"{tag}_steps_{side}"] = np.array(tank.steps)
        out[f"{tag}_time_{side}"] = np.array(tank.time)
        out[f"{tag}_piston_{side}"] = np.array(tank.piston_position)
        out[f"{tag}_probe_t_{side}"] = tank.recorder.times()
        out[f"{tag}_probe_v_{side}"] = tank.recorder.values()
        out[f"{tag}_leaked_{side}"] = np.array(tank.leaked)
        out[f"{tag}_maxdens_{side}"] = np.array(tank.max_density_variation)
        for k in ("id", "x", "z", "u", "w", "rho"):
            out[f"{tag}_p_{k}_{side}"] = p[k]
        c0, w0 = time.process_time(), time.perf_counter()
    out[f"{tag}_start_x"] = start["x"][np.argsort(start["pid"])]
    out[f"{tag}_start_z"] = start["z"][np.argsort(start["pid"])]

    if tag == "sym":
        # divergence: a NaN velocity, then a particle thrown out of the domain
        snap = cpu._snapshot()
        k_nan = int(np.flatnonzero(snap["kind"] == 0)[len(snap["kind"]) // 4])
        for fault in ("nan", "outside"):
            msgs = []
            for tank in (cpu, gpu):
                tank._restore(snap)
                s = tank._snapshot()
                if fault == "nan":
                    s["u"][k_nan] = np.nan
                else:
                    s["x"][k_nan] = 50.0
                tank.solver.write(s)  # without the sort, as a step would leave it
                try:
                    tank._step(tank.time + 1.0, moving=True)
                    msgs.append("no divergence")
                except SimulationDiverged as e:
                    msgs.append(f"{type(e).__name__}: {e}")
            out[f"{tag}_diverged_{fault}"] = np.array(msgs)


def _scan_check(out):
    """The device scan on a grid much larger than the test tank's (both scan levels span blocks)."""
    from numba import cuda

    from wavegym.sph import gpu

    rng = np.random.default_rng(3)
    ncell = 3 * gpu.SCAN_CHUNK * gpu.SCAN_CHUNK // 2 + 37 if gpu.SIMULATOR else 5_000_003
    counts = rng.integers(0, 4, ncell).astype(np.int32)
    d_counts = cuda.to_device(counts)
    d_start = cuda.device_array(ncell + 1, np.int32)
    d_cursor = cuda.device_array(ncell, np.int32)
    gpu.scan_cells(d_counts, d_start, d_cursor, *gpu.scan_scratch(ncell), int(counts.sum()))
    out["scan_counts"] = counts
    out["scan_start"] = d_start.copy_to_host()
    out["scan_cursor"] = d_cursor.copy_to_host()
    out["scan_chunk"] = np.array(gpu.SCAN_CHUNK)


def _subprocess_main(argv):
    sys.setswitchinterval(1e-3)  # the simulator's thread polling is cheaper with short switches
    path, n_sym, n_filter = argv[0], int(argv[1]), int(argv[2])
    out = {}
    c0, w0 = time.process_time(), time.perf_counter()
    _scan_check(out)
    _run_pair(n_sym, out, "sym")
    if n_filter > 0:
        _run_pair(n_filter, out, "flt")
    out["total_cpu_seconds"] = np.array(time.process_time() - c0)
    out["total_wall_seconds"] = np.array(time.perf_counter() - w0)
    np.savez(path, **out)


def _kernel_signatures():
    """Argument types of every kernel as CudaSolver launches them: float64 state, float32
    rates and sound speed, int32 grid arrays; Python floats and ints arrive as float64
    and int64, the named tuples of wavegym.sph.state as Numba named tuples."""
    from numba import typeof
    from numba import types as T

    from wavegym.sph.state import Constants, Grid, Particles, Rates, Start, Step, VelocityFilter

    def a(dtype):
        return np.zeros(1, dtype)

    f8, i8 = T.float64, T.int64
    F8, I8, I4, I1 = (T.Array(t, 1, "C") for t in (T.float64, T.int64, T.int32, T.int8))
    P = typeof(Particles(*(a(np.float64) for _ in range(6)), a(np.float32), a(np.float64), a(np.int8)))
    R = typeof(Rates(*(a(np.float32) for _ in range(4))))
    S0 = typeof(Start(*(a(np.float64) for _ in range(5))))
    G = typeof(Grid(a(np.int32), 0.0, 0.0, 1.0, 1, 1, 2))
    C = typeof(Constants(1.0, 1.0, 1.0, 1000.0, 20.0, 1.0, 7.0, 0.01, 0.1, 2, 9.81))
    S = typeof(Step(*(0.0 for _ in range(6))))
    Vf = typeof(VelocityFilter(*(a(np.float64) for _ in range(8)), 10.0, 1e-3))
    return {
        "_fill_i32": (I4, i8),
        "_reset_flags": (F8, i8, i8),
        "_cell_ids": (F8, F8, G, I4, I4, F8),
        "_scan_chunks": (I4, i8, I4, I4),
        "_scan_chunk_sums": (I4, i8),
        "_add_offsets": (I4, I4, i8),
        "_add_chunk_offsets": (I4, I4, i8, i8, I4),
        "_scatter": (I4, I4, I4),
        "_order_cells": (I4, i8, I4),
        "_gather": (I4, F8, F8, F8, F8, F8, I8, I1, F8, F8, F8, F8, F8, I8, I1),
        "_equation_of_state": (P, C),
        "_interact": (P, G, C, R),
        "_step_limits": (P, R, C, F8),
        "_predictor": (P, R, S0, C, S),
        "_corrector": (P, R, S0, C, S),
        "_fluid_fraction_column": (f8, f8, P, G, C, F8),
        "_pressure_at": (f8, f8, P, G, C, F8),
        "_leaked_count": (P, f8, f8, F8),
        "_filter_fit": (P, G, C, Vf),
        "_filter_apply": (P, G, C, Vf),
    }


def _ptx_main(path):
    """Compile every kernel for a real GPU (compute capability 8.0) without one:
    the simulator runs Python, so only this shows that the CUDA target types and
    lowers them.  Needs NVVM and NVRTC (the CUDA toolkit), not a driver."""
    import types

    import numba.cuda.dispatcher as dispatcher
    from numba import cuda

    from wavegym.sph import gpu

    # device functions ask the (absent) current device for its compute capability
    dispatcher.get_current_device = lambda: types.SimpleNamespace(compute_capability=(8, 0))
    res = {}
    for name, sig in _kernel_signatures().items():
        try:
            ptx, _ = cuda.compile_ptx(getattr(gpu, name).py_func, sig, cc=(8, 0))
        except Exception as e:
            kind = type(e).__name__
            if kind in ("DynamicLibNotFoundError", "NvvmSupportError", "CudaSupportError", "OSError") and not res:
                Path(path).write_text(json.dumps({"skipped": f"{kind}: {str(e)[:300]}"}))
                return
            res[name] = {"error": f"{kind}: {str(e)[:2000]}"}
            continue
        res[name] = {"ptx_chars": len(ptx), "st_f32": ptx.count("st.global.f32"),
                     "st_f64": ptx.count("st.global.f64"), "fma_f64": ptx.count("fma.rn.f64"),
                     "sqrt_f64": ptx.count("sqrt.rn.f64"), "atom": ptx.count("atom.")}
    Path(path).write_text(json.dumps(res))


def _run_subprocess(tmp_path_factory, n_sym, n_filter=0):
    import compile_solver

    # the CPU run it compares with runs on one thread (its numbers do not depend on the count) and loads
    # the session's kernels
    compile_solver.wait(compile_solver.ONE_THREAD_FILE)
    path = tmp_path_factory.mktemp("cudasim") / "parity.npz"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               NUMBA_NUM_THREADS="1")
    if os.environ.get("WAVEGYM_PARITY_DEVICE") == "gpu":  # benchmarks/gpu_bench.sh: the real device
        env.pop("NUMBA_ENABLE_CUDASIM", None)
    else:
        env["NUMBA_ENABLE_CUDASIM"] = "1"
    r = subprocess.run([sys.executable, __file__, str(path), str(n_sym), str(n_filter)], env=env,
                       cwd=str(ROOT),
                       capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, f"CUDA-simulator subprocess failed:\n{r.stdout[-3000:]}\n{r.stderr[-6000:]}"
    with np.load(path) as f:
        return {k: f[k] for k in f.files}


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    return _run_subprocess(tmp_path_factory, SYMPLECTIC_STEPS, FILTER_STEPS)


# ------------------------------------------------------------------------------
# parity
# ------------------------------------------------------------------------------
def test_the_subprocess_ran_the_cuda_twin(sim):
    assert str(sim["sym_class"]) == "CudaSolver"
    assert 150 <= int(sim["sym_n"]) <= 300


@pytest.mark.parametrize("which", ["sort0", "sort1"])
def test_sort_by_cell_is_the_cpu_sort(sim, which):
    for name in ("perm", "cell_start", "pid"):
        a, b = sim[f"sym_{which}_{name}_cpu"], sim[f"sym_{which}_{name}_gpu"]
        assert a.shape == b.shape
        assert np.array_equal(a.astype(np.int64), b.astype(np.int64)), name
    if which == "sort0":
        # the build order is not the cell order: the sort had work to do
        assert not np.array_equal(sim["sym_sort0_perm_cpu"], np.arange(sim["sym_sort0_perm_cpu"].shape[0]))
    cs = sim[f"sym_{which}_cell_start_cpu"]
    assert cs[-1] == int(sim["sym_n"]) and np.all(np.diff(cs) >= 0)


def test_device_scan_is_the_prefix_sum(sim):
    counts, start, chunk = sim["scan_counts"].astype(np.int64), sim["scan_start"], int(sim["scan_chunk"])
    assert counts.shape[0] > chunk * chunk  # the second level spans more than one block
    expect = np.concatenate([[0], np.cumsum(counts)])
    assert np.array_equal(start, expect)
    assert np.array_equal(sim["scan_cursor"], expect[:-1])


def test_one_force_evaluation_agrees(sim):
    for name in ("ax", "az", "drho", "visc", "p_rho", "csound"):
        a, b = sim[f"sym_rate_{name}_cpu"], sim[f"sym_rate_{name}_gpu"].astype(np.float64)
        scale = np.abs(a).max()
        assert scale > 0, name  # a jittered, moving state: every term is exercised
        err = np.abs(a - b).max() / scale
        assert err <= RATE_RTOL, f"{name}: relative difference {err:.2e}"


def test_laminar_viscosity_agrees(sim):
    for name in ("ax", "az"):
        a, b = sim[f"sym_laminar_{name}_cpu"], sim[f"sym_laminar_{name}_gpu"].astype(np.float64)
        scale = np.abs(a).max()
        # the term is there: the rates differ from those without it by more than the tolerance
        assert np.abs(a - sim[f"sym_rate_{name}_cpu"]).max() > 10 * RATE_RTOL * scale, name
        err = np.abs(a - b).max() / scale
        assert err <= RATE_RTOL, f"{name}: relative difference {err:.2e}"


def _check_run(sim, tag, n_steps, loosen=1.0):
    assert int(sim[f"{tag}_steps_cpu"]) == int(sim[f"{tag}_steps_gpu"]) >= n_steps
    assert abs(float(sim[f"{tag}_time_cpu"]) - float(sim[f"{tag}_time_gpu"])) <= 1e-12
    assert float(sim[f"{tag}_piston_cpu"]) == float(sim[f"{tag}_piston_gpu"])
    assert np.array_equal(sim[f"{tag}_p_id_cpu"], sim[f"{tag}_p_id_gpu"])
    # the comparison means something: the fluid moved
    moved = np.hypot(sim[f"{tag}_p_x_cpu"] - sim[f"{tag}_start_x"], sim[f"{tag}_p_z_cpu"] - sim[f"{tag}_start_z"])
    assert moved.max() > 5e-4  # 0.05 dp
    assert np.abs(sim[f"{tag}_p_u_cpu"]).max() > 0.05
    assert np.abs(sim[f"{tag}_p_x_cpu"] - sim[f"{tag}_p_x_gpu"]).max() <= POS_TOL * loosen
    assert np.abs(sim[f"{tag}_p_z_cpu"] - sim[f"{tag}_p_z_gpu"]).max() <= POS_TOL * loosen
    assert np.abs(sim[f"{tag}_p_u_cpu"] - sim[f"{tag}_p_u_gpu"]).max() <= VEL_TOL * loosen
    assert np.abs(sim[f"{tag}_p_w_cpu"] - sim[f"{tag}_p_w_gpu"]).max() <= VEL_TOL * loosen
    assert np.abs(sim[f"{tag}_p_rho_cpu"] - sim[f"{tag}_p_rho_gpu"]).max() <= RHO_TOL * loosen
    assert np.array_equal(sim[f"{tag}_probe_t_cpu"], sim[f"{tag}_probe_t_gpu"])
    vc, vg = sim[f"{tag}_probe_v_cpu"], sim[f"{tag}_probe_v_gpu"]
    assert vc.shape == vg.shape and vc.shape[0] >= 4  # t = 0 and at least 3 samples after it
    assert np.abs(vc[:, 0] - vg[:, 0]).max() <= ETA_TOL * loosen
    assert np.abs(vc[:, 1:] - vg[:, 1:]).max() <= P_TOL * loosen
    assert np.abs(vc[:, 1]).max() > 500.0  # the bottom sensor reads about rho g depth
    assert int(sim[f"{tag}_leaked_cpu"]) == int(sim[f"{tag}_leaked_gpu"])
    assert abs(float(sim[f"{tag}_maxdens_cpu"]) - float(sim[f"{tag}_maxdens_gpu"])) <= 1e-8


def test_symplectic_run_agrees(sim):
    _check_run(sim, "sym", SYMPLECTIC_STEPS)


def test_velocity_filter_run_agrees(sim):
    _check_run(sim, "flt", FILTER_STEPS)


@pytest.mark.parametrize("fault,text", [("nan", "NaN/inf in"), ("outside", "left the domain")])
def test_divergence_is_detected_alike(sim, fault, text):
    cpu_msg, gpu_msg = (str(m) for m in sim[f"sym_diverged_{fault}"])
    assert cpu_msg.startswith("SimulationDiverged") and text in cpu_msg
    assert gpu_msg == cpu_msg


@pytest.mark.slow
def test_long_symplectic_run_agrees(tmp_path_factory):
    long = _run_subprocess(tmp_path_factory, LONG_STEPS, 0)
    # rounding differences grow with the particles' chaotic motion (x10 over 300 more steps)
    _check_run(long, "sym", LONG_STEPS, loosen=10.0)


def test_kernels_compile_for_a_real_gpu(tmp_path):
    path = tmp_path / "ptx.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("NUMBA_ENABLE_CUDASIM", None)
    r = subprocess.run([sys.executable, __file__, "--ptx", str(path)], env=env, cwd=str(ROOT),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-4000:]
    res = json.loads(path.read_text())
    if "skipped" in res:
        pytest.skip(f"no CUDA toolkit to compile with ({res['skipped']})")
    failed = {k: v["error"] for k, v in res.items() if "error" in v}
    assert not failed, failed
    assert set(res) == set(_kernel_signatures())
    # the interaction: float64 pair arithmetic (sqrt.rn.f64), float32 stores of ax, az, drho, visc only
    assert res["_interact"]["sqrt_f64"] >= 1 and res["_interact"]["fma_f64"] >= 5
    assert res["_interact"]["st_f32"] >= 4 and res["_interact"]["st_f64"] == 0
    # the sort and the reductions really use atomics
    for name in ("_cell_ids", "_scatter", "_step_limits", "_leaked_count"):
        assert res[name]["atom"] >= 1, name


# ------------------------------------------------------------------------------
# backend selection without a GPU (this process: no simulator)
# ------------------------------------------------------------------------------
def _no_gpu_here():
    if os.environ.get("NUMBA_ENABLE_CUDASIM") == "1":
        return "the CUDA simulator is switched on in this process"
    from wavegym.sph.backends import cuda_status

    ok, _ = cuda_status()
    return "a GPU is present" if ok else ""


def _tiny():
    from wavegym.sph.config import SPHConfig

    return SPHConfig(length=0.12, depth=0.1, dp=0.01, settle_time=0.0)


def test_cuda_without_gpu_is_a_clear_error():
    why = _no_gpu_here()
    if why:
        pytest.skip(why)
    from wavegym.sph.backends import BackendUnavailable
    from wavegym.sph.tank import SPHTank

    with pytest.raises(BackendUnavailable, match=r"backend='cuda' needs an NVIDIA GPU.*backend='cpu'"):
        SPHTank(_tiny(), backend="cuda", cache_dir=False)
    assert issubclass(BackendUnavailable, ValueError)  # the CLI reports ValueErrors as usage errors


def test_auto_falls_back_to_the_cpu_and_says_so():
    why = _no_gpu_here()
    if why:
        pytest.skip(why)
    from wavegym.sph.tank import SPHTank

    with pytest.warns(RuntimeWarning, match="running the SPH tank on the CPU"):
        tank = SPHTank(_tiny(), backend="auto", cache_dir=False)
    assert type(tank).__name__ == "SPHTank" and tank.backend == "cpu"
    assert tank.n_particles > 100


def test_unknown_backend_is_rejected():
    from wavegym.sph.tank import SPHTank

    with pytest.raises(ValueError, match="backend must be one of cpu, cuda, auto"):
        SPHTank(_tiny(), backend="gpu", cache_dir=False)


def test_bench_cuda_without_gpu_fails_clearly(capsys):
    why = _no_gpu_here()
    if why:
        pytest.skip(why)
    from wavegym import bench

    code = bench.main(["--backend", "cuda", "--quick", "--no-record", "--steps", "1", "--repeat", "1"])
    err = capsys.readouterr().err
    assert code == 2
    assert "needs an NVIDIA GPU" in err and "--backend cpu" in err


if __name__ == "__main__":
    if sys.argv[1] == "--ptx":
        _ptx_main(sys.argv[2])
    else:
        _subprocess_main(sys.argv[1:])
