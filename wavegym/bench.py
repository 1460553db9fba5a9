"""Solver throughput benchmark: ``wavegym bench`` or ``python -m wavegym.bench``.

Prints particle-steps per second (one step = one full time step, i.e. two
force evaluations for the Symplectic scheme) for a still-water tank at a few
particle counts and for the reference piston tank (6 m x 0.4 m, dp 1 cm,
h = 2 dp, Wendland, Symplectic, Molteni-Colagrossi delta 0.1, 3 boundary
layers), with the thread count and the solver's memory per particle.  Each
case runs ``repeat`` times; the median is reported.

``--backend cuda`` runs the CUDA twin on the GPU over a scaling series of
still-water tanks from ~1e5 to ~2.4e6 particles and a moving-piston tank of
~2.4e6 particles (dp 1 mm), and reports the device and its memory per
particle.  Without a GPU it stops with a clear message (exit status 2).
``benchmarks/gpu_bench.sh`` runs it, and the parity tests on the real device,
in one go.

The env cases time what a user of ``WaveTank-v0`` with ``model="sph"`` waits
for, on the tiny and the default scene: the first reset without a settled state
on disk (the settle) and with one (loaded), and the env step (wall seconds per
control interval, solver steps per interval, particle-steps/s at that size),
with the share of the step spent outside the solver's compiled loop (the env,
the probes, the piston's table: Python).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

from . import throughput


class _Sine:
    """A plain piston sinusoid with a linear ramp (kept here so the benchmark
    depends on nothing but the solver)."""

    def __init__(self, period=1.0, amplitude=0.02, ramp=1.0):
        self.om, self.a, self.ramp = 2 * math.pi / period, amplitude, ramp

    def position(self, t):
        r = min(t / self.ramp, 1.0) if t > 0 else 0.0
        return self.a * r * math.sin(self.om * t)

    def velocity(self, t):
        if t <= 0:
            return 0.0
        if t < self.ramp:
            return self.a * (math.sin(self.om * t) / self.ramp + (t / self.ramp) * self.om * math.cos(self.om * t))
        return self.a * self.om * math.cos(self.om * t)


def _cases(quick: bool, backend: str = "cpu"):
    """(name, dict of SPHConfig fields, moving piston?)"""
    ref = dict(length=6.0, depth=0.4, dp=0.01, coefh=throughput.BENCH_COEFH, diffusion="molteni", delta=0.1,
               boundary_layers=3, cfl=0.2, alpha=0.01)
    cases = [("piston_tank_6m_dp1cm", ref, True)]
    if backend == "cuda":
        # scaling with particle count: ~1e5 .. 2.4e6 particles, then the target size with the piston moving
        for dp in ((0.0025, 0.001) if quick else (0.005, 0.0025, 0.0015, 0.001)):
            cases.append((f"still_water_6m_dp{dp * 1000:g}mm", dict(ref, dp=dp), False))
        cases.append(("piston_tank_6m_dp1mm", dict(ref, dp=0.001), True))
        return cases
    still_dps = (0.02, 0.01) if quick else (0.02, 0.01, 0.007)
    for dp in still_dps:
        cases.append((f"still_water_6m_dp{dp * 1000:g}mm", dict(ref, dp=dp), False))
    return cases


#: the scenes of the env cases (the quick run times the tiny one only)
ENV_SCENES = ("tiny", "default")
#: the default scene's vector-env case: this many envs of one solver thread each, in Gymnasium's async vector env
VECTOR_ENVS = 2


def run_env_case(scene: str, steps: int, repeat: int, backend: str = "cpu") -> dict:
    """Time the SPH env on one scene: first resets (settle, cached state) and env steps.

    ``steps`` control intervals are timed per repeat (after one untimed interval);
    the action is a fixed sinusoid of the stroke, so every repeat does the same work."""
    import tempfile

    import numba

    from .env.wave_tank import WaveTankEnv

    with tempfile.TemporaryDirectory(prefix="wavegym-bench-") as cache:
        def make():
            env = WaveTankEnv(scene=scene, model="sph", backend=backend)
            env.model.cache_dir = Path(cache)  # the bench's own cache: a first reset settles
            return env

        env = make()
        t0 = time.perf_counter()
        env.reset(seed=0)
        cold = time.perf_counter() - t0
        tank = env.model
        settle_steps = tank.settle_steps
        t0 = time.perf_counter()
        second = make()
        second.reset(seed=0)  # a second env, its settled state from the disk
        cached = time.perf_counter() - t0
        cached_steps = second.model.settle_steps
        # the time in the solver's loop, per call (what is outside is Python)
        solver = tank.solver
        inner = [0.0]
        advance = solver.advance

        def timed(*a):
            t = time.perf_counter()
            try:
                return advance(*a)
            finally:
                inner[0] += time.perf_counter() - t

        solver.advance = timed
        walls, per_interval, rates, outside = [], [], [], []
        k = 0

        def act():
            return [math.sin(2 * math.pi * k * env.control_interval / 1.0)]

        env.step(act())  # compilation of anything left, first touch
        k += 1
        for _ in range(repeat):
            s0, inner[0] = tank.steps, 0.0
            t0 = time.perf_counter()
            for _ in range(steps):
                _, _, _, truncated, info = env.step(act())
                k += 1
                if truncated:
                    raise RuntimeError(f"the {scene} scene's episode ended during the bench: {info}")
            el = time.perf_counter() - t0
            n = tank.steps - s0
            walls.append(el / steps)
            per_interval.append(n / steps)
            rates.append(tank.n_particles * n / el)
            outside.append((el - inner[0]) / el)
        del solver.advance
        return {
            "case": f"env_sph_{scene}",
            "backend": backend,
            "threads": numba.get_num_threads(),
            "threading_layer": _threading_layer(),
            "thread_wait": _thread_wait(),
            "team": _team(tank),
            "particles": tank.n_particles,
            "fluid_particles": tank.n_fluid,
            "control_interval": env.control_interval,
            "intervals": steps,
            "repeat": repeat,
            "seconds_per_interval": statistics.median(walls),
            "seconds_per_interval_min": min(walls),
            "seconds_per_interval_max": max(walls),
            "solver_steps_per_interval": statistics.median(per_interval),
            "particle_steps_per_s": statistics.median(rates),
            "outside_solver_fraction": statistics.median(outside),
            "first_reset_settle_s": cold,
            "settle_steps": settle_steps,
            "settle_time": tank.config.settle_time,
            "first_reset_cached_s": cached,
            "first_reset_cached_steps": cached_steps,
            "device": _device_name(backend),
        }


def _one_thread_env(scene: str, cache: str):
    """A vector env's worker: one solver thread, the bench's own settle cache."""
    import numba

    from .env.wave_tank import WaveTankEnv

    numba.set_num_threads(1)
    env = WaveTankEnv(scene=scene, model="sph")
    env.model.cache_dir = Path(cache)
    return env


def run_vector_env_case(scene: str, n_envs: int, steps: int, repeat: int) -> dict:
    """Time ``n_envs`` SPH envs of one scene in Gymnasium's async vector env, one solver thread each (what
    an agent's SPH training runs): env steps per second over all of them, to set against one env whose
    solver has every thread (the ``env_sph_SCENE`` case)."""
    import functools
    import tempfile

    import gymnasium as gym
    import numpy as np

    with tempfile.TemporaryDirectory(prefix="wavegym-bench-") as cache:
        vec = gym.vector.AsyncVectorEnv([functools.partial(_one_thread_env, scene, cache)] * n_envs,
                                        context="spawn")  # a forked OpenMP runtime can hang its child
        try:
            vec.reset(seed=0)
            k = 0

            def act():
                return np.full((n_envs, 1), math.sin(2 * math.pi * k * 0.1), dtype=np.float32)

            vec.step(act())  # the workers' first touch
            k += 1
            rates, walls = [], []
            for _ in range(repeat):
                t0 = time.perf_counter()
                for _ in range(steps):
                    _, _, _, truncated, _ = vec.step(act())
                    k += 1
                    if np.any(truncated):
                        raise RuntimeError(f"the {scene} scene's episode ended during the bench")
                el = time.perf_counter() - t0
                walls.append(el / steps)
                rates.append(n_envs * steps / el)
        finally:
            vec.close()
    return {"case": f"env_sph_{scene}_vector{n_envs}", "backend": "cpu", "threads": 1, "envs": n_envs,
            "threading_layer": _threading_layer(), "thread_wait": _thread_wait(), "intervals": steps,
            "repeat": repeat, "seconds_per_vector_step": statistics.median(walls),
            "env_steps_per_s": statistics.median(rates), "env_steps_per_s_min": min(rates),
            "env_steps_per_s_max": max(rates), "device": _device_name("cpu")}


def run_case(name, fields, moving, steps, repeat, backend="cpu", warmup_steps=None):
    import numba

    from .sph.config import SPHConfig
    from .sph.tank import SPHTank

    cfg = SPHConfig(settle_time=0.0, output_dt=1e9, **fields)
    tank = SPHTank(cfg, motion=_Sine() if moving else None, backend=backend, cache_dir=False)
    tank.settle()
    # warm up (compilation, first-touch of memory) and get past the piston's start
    if warmup_steps is None:
        tank.advance(0.02)
    else:  # fine tanks take thousands of steps for 0.02 s
        tank._run(tank.time + 1.0, moving=moving, max_steps=warmup_steps)
    sync = getattr(tank, "synchronize", lambda: None)  # the GPU runs ahead of the host
    sync()
    rates, secs, cpu_rates, busy = [], [], [], []
    evals = []
    for _ in range(repeat):
        s0, e0 = tank.steps, tank.force_evaluations
        c0 = time.process_time()  # every thread of the process: what a run costs the machine
        t0 = time.perf_counter()
        tank._run(tank.time + 1.0, moving=moving, max_steps=steps)
        sync()
        el = time.perf_counter() - t0
        cpu_el = time.process_time() - c0
        n_steps = tank.steps - s0
        secs.append(el)
        evals.append((tank.force_evaluations - e0) / n_steps)
        rates.append(tank.n_particles * n_steps / el)
        cpu_rates.append(tank.n_particles * n_steps / max(cpu_el, 1e-9))
        busy.append(cpu_el / el)
    return {
        "case": name,
        "backend": backend,
        "threads": numba.get_num_threads(),
        "threading_layer": _threading_layer(),
        "thread_wait": _thread_wait(),
        "team": _team(tank),
        "particles": tank.n_particles,
        "fluid_particles": tank.n_fluid,
        "steps": steps,
        "repeat": repeat,
        "seconds": statistics.median(secs),
        "particle_steps_per_s": statistics.median(rates),
        "particle_steps_per_s_min": min(rates),
        "particle_steps_per_s_max": max(rates),
        # per CPU-second of the whole process (all its threads), and the cores it kept busy on average
        "particle_steps_per_cpu_s": statistics.median(cpu_rates),
        "cores_busy": statistics.median(busy),
        # counted: 2 (the Symplectic step's start and midpoint)
        "force_evaluations_per_step": statistics.median(evals),
        "bytes_per_particle": tank.memory_bytes() / tank.n_particles,
        "dt": tank.dt_last,
        "device": _device_name(backend),
    }


def _head(r: dict) -> str:
    """A result line's start: case, backend, where it ran, particles."""
    where = f"device={r['device']}" if r["backend"] == "cuda" else f"threads={r['threads']}"
    if r.get("team", 1) > 1:
        where += " (team)"
    return f"{r['case']:32s} {r['backend']:4s} {where} N={r['particles']:7d}"


def _device_name(backend):
    if backend != "cuda":
        return "cpu"
    try:
        from numba import cuda

        dev = cuda.get_current_device()
        name = dev.name
        return name.decode() if isinstance(name, bytes) else str(name)
    except Exception:
        return "unknown GPU"


def _cuda_problem():
    """Why the cuda backend cannot be benchmarked here, or None."""
    from .sph.backends import cuda_status

    ok, why = cuda_status()
    if not ok:
        return (f"--backend cuda needs an NVIDIA GPU: {why}. Run `wavegym bench --backend cpu` here, or run "
                f"benchmarks/gpu_bench.sh on a machine with a GPU.")
    if "simulator" in why:
        return ("the CUDA simulator is switched on (NUMBA_ENABLE_CUDASIM=1): it runs every GPU thread in Python, "
                "so its timings mean nothing; unset it, or use --backend cpu")
    return None


def _threading_layer():
    import numba

    try:
        return numba.threading_layer()
    except ValueError:
        return "not yet initialised"


def _team(tank) -> int:
    """The threads the CPU solver's runs of steps keep as a team (1: a parallel region per pass instead)."""
    members = getattr(tank.solver, "team_members", None)
    return members() if members is not None else 1


def _thread_wait() -> dict:
    """How the OpenMP threads wait between parallel regions (sleeping or spinning changes the timings)."""
    return {k: os.environ.get(k) for k in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}


def configure(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--json", action="store_true", help="print a JSON list, one object per case")
    ap.add_argument("--steps", type=int, default=100, help="time steps per timed repeat (default 100)")
    ap.add_argument("--repeat", type=int, default=5, help="timed repeats per case; the median is reported")
    ap.add_argument("--quick", action="store_true", help="fewer cases")
    ap.add_argument("--backend", default="cpu", choices=["cpu", "cuda"],
                    help="solver backend; cuda times a scaling series up to ~2.4 M particles on the GPU")
    ap.add_argument("--warmup-steps", type=int, default=None,
                    help="warm-up steps before timing (default: 0.02 s of simulated time on the cpu, 20 steps "
                         "on cuda)")
    ap.add_argument("--cases", default="all", choices=["all", "solver", "env"],
                    help="the solver's throughput cases, the SPH env cases (first reset, env step), or both")
    ap.add_argument("--intervals", type=int, default=5,
                    help="env control intervals per timed repeat of an env case (default 5)")
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON list to this file")
    ap.add_argument("--no-record", action="store_true",
                    help="do not store the piston-tank figure for the planner's cost estimates")


def run(args: argparse.Namespace) -> int:
    if args.steps < 1 or args.repeat < 1:
        raise SystemExit("wavegym bench: --steps and --repeat must be >= 1")
    warmup = getattr(args, "warmup_steps", None)
    if args.backend == "cuda":
        problem = _cuda_problem()
        if problem:
            print(f"wavegym bench: error: {problem}", file=sys.stderr)
            return 2
        if warmup is None:
            warmup = 20
    if getattr(args, "intervals", 5) < 1:
        raise SystemExit("wavegym bench: --intervals must be >= 1")
    which = getattr(args, "cases", "all")
    results = []
    solver_cases = _cases(args.quick, args.backend) if which in ("all", "solver") else []
    for name, fields, moving in solver_cases:
        r = run_case(name, fields, moving, args.steps, args.repeat, backend=args.backend, warmup_steps=warmup)
        results.append(r)
        if not args.json:
            print(f"{_head(r)} {r['particle_steps_per_s'] / 1e6:6.2f} M particle-steps/s (median of {r['repeat']}, "
                  f"min {r['particle_steps_per_s_min'] / 1e6:.2f}, max {r['particle_steps_per_s_max'] / 1e6:.2f}), "
                  f"{r['particle_steps_per_cpu_s'] / 1e6:.2f} M per CPU-second ({r['cores_busy']:.2f} cores busy), "
                  f"{r['bytes_per_particle']:.0f} B/particle", flush=True)
    if which in ("all", "env"):
        for scene in ENV_SCENES[:1] if args.quick else ENV_SCENES:
            r = run_env_case(scene, getattr(args, "intervals", 5), args.repeat, backend=args.backend)
            results.append(r)
            if not args.json:
                print(f"{_head(r)} {r['seconds_per_interval']:.3f} s per {r['control_interval']:g} s interval "
                      f"({r['solver_steps_per_interval']:.0f} steps, {r['particle_steps_per_s'] / 1e6:.2f} M "
                      f"particle-steps/s, {100 * r['outside_solver_fraction']:.1f} % outside the solver loop; "
                      f"median of {r['repeat']}); first reset {r['first_reset_settle_s']:.1f} s settling "
                      f"({r['settle_steps']} steps), {r['first_reset_cached_s']:.2f} s from the cache",
                      flush=True)
        one = next((r for r in results if r["case"] == "env_sph_default"), None)
        if one is not None and args.backend == "cpu" and not args.quick:
            r = run_vector_env_case("default", VECTOR_ENVS, getattr(args, "intervals", 5), args.repeat)
            r["ratio_to_one_env"] = r["env_steps_per_s"] * one["seconds_per_interval"]
            r["one_env_threads"] = one["threads"]
            r["particles"] = one["particles"]  # the same scene, each env its own tank
            results.append(r)
            if not args.json:
                print(f"{_head(r)} {r['env_steps_per_s']:.2f} env steps/s over {r['envs']} envs of one thread "
                      f"(median of {r['repeat']}): {r['ratio_to_one_env']:.2f} x one env with {one['threads']} "
                      f"threads", flush=True)
    if args.backend == "cuda" and not args.json and len(results) > 1:
        print("scaling (particles -> M particle-steps/s): " + ", ".join(
            f"{r['particles']:,} -> {r['particle_steps_per_s'] / 1e6:.1f}" for r in results), flush=True)
    if args.json:
        print(json.dumps(results, indent=2))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=2))
    if not args.no_record:
        ref = [r for r in results if r["case"] == "piston_tank_6m_dp1cm"]
        if ref:
            try:
                throughput.record(args.backend, ref[0]["particle_steps_per_s"], ref[0]["threads"])
            except OSError:
                pass  # the planner then uses its shipped estimate
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(prog="wavegym bench", description=__doc__.split("\n\n")[0])
    configure(ap)
    return run(ap.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
