"""Robust under real use: vector envs across start methods, the planner's refusals, signals,
output-folder checks, the shipped scenes' own compressibility rule, cache writers and readers,
hermetic tests, strict env input; and the fault-injection set (SIGINT/SIGTERM while settling,
running and writing; concurrent cache writers; damaged and well-formed-but-wrong caches)."""
from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import compile_solver
import wavegym  # noqa: F401  (registers WaveTank-v0)
from fault_injection import kill_self, linear_model_that
from wavegym import cli
from wavegym.outputs import read_probes_csv
from wavegym.plan import plan
from wavegym.scene import load_scene, parse_scene

ROOT = Path(__file__).resolve().parents[1]


def run_cli(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def python(code: str, timeout: float = 600, env=None, cwd=None) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter with this checkout first on the path, once the session's solver
    is compiled (the interpreter loads it from the session's cache)."""
    compile_solver.wait()
    full = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
            **(env or {})}
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=timeout, env=full, cwd=cwd)


# --- 1. vector envs of the SPH tier ----------------------------------------------------------
VECTOR_SCRIPT = """
    import sys, multiprocessing as mp
    import gymnasium as gym, numpy as np, wavegym
    method = sys.argv[1] if len(sys.argv) > 1 else None
    kw = {} if method == "default" else {"vector_kwargs": {"context": method}}
    env = gym.make_vec("WaveTank-v0", num_envs=2, vectorization_mode="async", scene="tiny", model="sph",
                       episode_seconds=0.4, **kw)
    obs, info = env.reset(seed=0)
    for _ in range(2):
        obs, r, term, trunc, info = env.step(np.zeros((2, 1), np.float32))
    env.close()
    print("ok", obs.shape, np.isfinite(obs).all(), sorted(set(info["tier"])))
    if method == "default":  # each worker's env against the same env built here, seeded alike
        alone = []
        for i in range(2):
            single = gym.make("WaveTank-v0", scene="tiny", model="sph", episode_seconds=0.4)
            o, _ = single.reset(seed=i)
            for _ in range(2):
                o, *_ = single.step(np.zeros(1, np.float32))
            alone.append(o)
            single.close()
        print("alone", float(np.abs(np.stack(alone) - obs).max()), float(np.abs(obs).max()))
"""


@pytest.mark.parametrize("method", ["default", "forkserver", "spawn"])
def test_async_vector_env_of_sph_envs_runs_under_every_start_method(method):
    """Gymnasium's default (fork on Linux) used to abort: the dummy env built in the parent ran a
    parallel kernel, and GNU OpenMP cannot run in a forked child.  spawn is macOS's default."""
    r = python(VECTOR_SCRIPT.replace("sys.argv[1] if len(sys.argv) > 1 else None", repr(method)))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "ok (2, 37) True ['sph']" in r.stdout
    assert "GNU OpenMP" not in r.stderr
    if method == "default":
        # the vector env's observations are the single envs' (the solver repeats bitwise:
        # docs/notes/reproducibility.md), and not all zero
        diff, scale = (float(v) for v in r.stdout.split("alone ")[1].split()[:2])
        assert diff == 0.0 and scale > 0.01, r.stdout


def test_sb3_subproc_vec_env_with_its_default_start_method():
    pytest.importorskip("stable_baselines3")
    r = python("""
        import gymnasium as gym, numpy as np, wavegym
        from stable_baselines3.common.vec_env import SubprocVecEnv
        if __name__ == "__main__":
            # "wavegym:" imports the package in each worker: SB3's default start method (forkserver)
            # starts fresh interpreters that have not registered WaveTank-v0
            env = SubprocVecEnv([lambda: gym.make("wavegym:WaveTank-v0", scene="tiny", model="sph",
                                                  episode_seconds=0.4)] * 2)
            obs = env.reset()
            for _ in range(2):
                obs, r, done, info = env.step(np.zeros((2, 1), np.float32))
            threads = env.env_method("solver_threads")
            env.close()
            print("ok", obs.shape, threads)
    """)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "ok (2, 37) [1, 1]" in r.stdout  # one solver thread per worker: N envs on N cores


def test_a_fork_after_the_parent_ran_openmp_kernels_says_what_to_do():
    """A parent that already ran SPH on GNU OpenMP cannot fork SPH workers: one clear error, no abort."""
    r = python("""
        import numba, gymnasium as gym, numpy as np, wavegym
        one = gym.make("WaveTank-v0", scene="tiny", model="sph", episode_seconds=0.2)
        one.reset(seed=0)  # the parent runs kernels
        if numba.threading_layer() != "omp":
            print("layer", numba.threading_layer()); raise SystemExit(0)
        env = gym.make_vec("WaveTank-v0", num_envs=2, vectorization_mode="async", scene="tiny", model="sph",
                           vector_kwargs={"context": "fork"})
        try:
            env.reset(seed=0)
        except Exception as e:
            print("error:", e)
    """)
    if "layer" in r.stdout:
        pytest.skip(f"Numba's threading layer here is not GNU OpenMP ({r.stdout.strip()})")
    assert "Terminating: fork()" not in r.stderr
    assert "forked from one that had already run SPH kernels" in r.stdout + r.stderr


def test_making_the_env_builds_no_model():
    env = gym.make("WaveTank-v0", scene="tiny", model="sph")
    base = env.unwrapped
    assert base._model is None  # spaces and the plan only: a vector env's parent runs no kernel
    assert base.observation_space.shape == (37,) and base.tier == "sph"
    base.reset(seed=0)
    assert base._model is not None
    assert base.model.n_particles == pytest.approx(base.plan.particles, rel=0.02)  # the planner's count


# --- 2. the planner refuses what cannot fit ---------------------------------------------------
def test_planner_refuses_a_run_that_cannot_fit_with_the_figures_and_the_ways_out(tmp_path, capsys):
    p = plan(load_scene("tiny"), dp=1e-5)
    assert p.memory_bytes > 100 * 2 ** 30  # 1.8e9 particles
    assert "memory" in p.refusal and "days" in p.refusal
    for way in ("--model linear", "--dp", "--backend cuda", "--force"):
        assert way in p.refusal
    out = tmp_path / "d"
    code, stdout, err = run_cli(capsys, "run", "tiny", "--dp", "1e-5", "--out", str(out), "-q")
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("wavegym: error: the sph run needs about")
    assert not out.exists()  # refused before any folder was made


def test_force_runs_what_the_planner_refuses():
    from wavegym.errors import SceneError

    p = plan(load_scene("tiny"), dp=1e-4)  # ~1.8e7 particles: days on a CPU
    assert p.refusal is not None and "days" in p.refusal
    with pytest.raises(SceneError, match="--force"):
        p.check_feasible()
    p.check_feasible(force=True)  # no error: the run goes ahead


def test_plan_of_a_feasible_scene_is_not_refused():
    for name in ("tiny", "training", "default"):
        p = plan(load_scene(name))
        assert p.refusal is None, (name, p.refusal)
        assert 0 < p.memory_bytes < 2 ** 30


FAR_PROBE = """
[scene]
name = "far"
[tank]
length = 2500.0
depth = 0.1
[piston]
stroke_limit = 0.05
velocity_limit = 0.3
acceleration_limit = 3.0
[[probes]]
name = "eta"
kind = "elevation"
x = {x}
[waves]
type = "regular"
period = 0.8
amplitude = 0.005
[output]
duration = 2.0
"""


def test_linear_tier_estimate_includes_its_filter_memory():
    import tracemalloc

    from wavegym.models.linear import LinearTank

    scene = parse_scene(FAR_PROBE.format(x=1500.0))
    p = plan(scene, model="linear")
    tracemalloc.start()
    tank = LinearTank(scene.probes, scene.depth, output_dt=scene.output.dt)
    tank.advance(0.5)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak > 20e6  # the filter of a probe 1.5 km away: ~260,000 taps
    assert peak <= p.memory_bytes <= 3 * peak
    assert any("taps" in r for r in p.reasons)


def test_replay_defaults_to_the_linear_tier(tmp_path, capsys):
    from wavegym.records import write_record

    t = np.arange(0, 6.0, 0.02)
    path = write_record(tmp_path / "rec.txt", (t, 0.01 * np.sin(2 * np.pi * t / 1.95) * np.minimum(t / 2, 1)),
                        units="m")
    code, out, err = run_cli(capsys, "replay", str(path), "--out", str(tmp_path / "d"), "-q", "--no-plot")
    assert code == 0, err
    s = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert s["tier"] == "linear" and s["scene"] == "kobe_T1.95_A33.0_h0.40"
    assert "linear tier" in out


# --- 3. SIGTERM and SIGINT on a real process ------------------------------------------------------
def _sigint_default():
    """In the child before exec: SIGINT back to its default, so that its Python raises KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _long_linear_run(tmp_path):
    scene = tmp_path / "far.toml"
    scene.write_text(FAR_PROBE.format(x=300.0).replace("duration = 2.0", "duration = 4000.0"))
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-m", "wavegym.cli", "run", str(scene), "--model", "linear",
                             "--out", str(out), "--no-plot"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, preexec_fn=_sigint_default)
    return proc, out


@pytest.mark.parametrize("sig, code, name", [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGINT, 130, "SIGINT")])
def test_a_signal_mid_run_leaves_a_summary_that_says_interrupted_and_up_to_when(tmp_path, sig, code, name):
    proc, out = _long_linear_run(tmp_path)
    deadline = time.time() + 300
    while time.time() < deadline:  # wait for rows beyond the header
        csv = out / "probes.csv"
        if csv.is_file() and csv.read_text().count("\n") > 5:
            break
        if proc.poll() is not None:
            pytest.fail(f"the run ended early: {proc.communicate()}")
        time.sleep(0.2)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr
    s = json.loads((out / "summary.json").read_text())
    _, t, v = read_probes_csv(out / "probes.csv")
    assert s["status"] == "interrupted" and s["stopped_early"] is True
    assert s["interrupted"]["signal"] == name
    assert s["simulated_time"] == pytest.approx(t[-1]) and t[-1] > 0
    assert s["interrupted"]["simulated_time"] == pytest.approx(t[-1])
    assert np.all(np.isfinite(v))


# --- fault injection in process: settling, running, writing ---------------------------------------
_linear_model_that, _kill_self = linear_model_that, kill_self


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_settling_marks_the_run_interrupted_at_zero(tmp_path, capsys, monkeypatch, sig, code):
    _linear_model_that(monkeypatch, settle=lambda: _kill_self(sig))
    out = tmp_path / "o"
    code_, _, err = run_cli(capsys, "run", "tiny", "--model", "linear", "--out", str(out), "-q")
    assert code_ == code
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["simulated_time"] == 0.0
    names, t, _ = read_probes_csv(out / "probes.csv")
    assert names == ["eta", "p_bottom"] and len(t) == 0
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the CLI's handler is gone again
    # the next run is correct
    monkeypatch.undo()
    assert cli.main(["run", "tiny", "--model", "linear", "--out", str(out), "-q", "--no-plot"]) == 0
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_the_outputs_are_written_waits_until_they_are_whole(tmp_path, capsys, monkeypatch, sig,
                                                                          code):
    import wavegym.run as run_module

    real = run_module.write_summary
    calls = []

    def write_summary(path, summary):
        calls.append(summary["status"])
        if summary["status"] == "completed" and len(calls) == 2:
            os.kill(os.getpid(), sig)  # arrives in the middle of writing the final summary
            time.sleep(0.2)
        return real(path, summary)

    monkeypatch.setattr(run_module, "write_summary", write_summary)
    out = tmp_path / "o"
    code_, _, err = run_cli(capsys, "run", "tiny", "--model", "linear", "--out", str(out), "-q", "--no-plot")
    assert code_ == code
    s = json.loads((out / "summary.json").read_text())  # whole, and it says how the run ended
    _, t, _ = read_probes_csv(out / "probes.csv")
    assert s["status"] == "completed" and s["simulated_time"] == pytest.approx(t[-1])
    assert t[-1] == pytest.approx(s["planned_duration"])
    assert not list(out.glob(".*tmp"))  # no temporary file left behind


def test_interrupted_while_running_in_process(tmp_path, capsys, monkeypatch):
    def hook(model):
        if model.time >= 1.0:
            _kill_self(signal.SIGTERM)

    _linear_model_that(monkeypatch, advance_hook=hook)
    out = tmp_path / "o"
    code, _, err = run_cli(capsys, "run", "tiny", "--model", "linear", "--out", str(out), "-q")
    assert code == 143 and "interrupted at t = " in err
    s = json.loads((out / "summary.json").read_text())
    _, t, _ = read_probes_csv(out / "probes.csv")
    assert s["status"] == "interrupted" and s["interrupted"] == {"signal": "SIGTERM", "phase": "run",
                                                                         "simulated_time": t[-1]}
    assert s["outputs"]["plot"] == "probes.png" and (out / "probes.png").is_file()


# --- 4. check_env as shipped -----------------------------------------------------------------------
def test_a_linear_env_passes_gymnasiums_check_env_and_times_only_on_request():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("WaveTank-v0", scene="tiny", model="linear", episode_seconds=2.0)
    assert "wall_time" not in env.reset(seed=0)[1]
    check_env(env.unwrapped, skip_render_check=True)
    timed = gym.make("WaveTank-v0", scene="tiny", model="linear", timing_info=True)
    t0 = time.perf_counter()
    wall = timed.reset(seed=0)[1]["wall_time"]
    assert 0.0 < wall <= time.perf_counter() - t0  # the reset's own time, inside the call's


# --- 5. one-line errors before anything runs ----------------------------------------------------------
def _no_plan_printed(out):
    assert "plan for scene" not in out


def test_a_binary_or_non_utf8_scene_file_is_one_line(tmp_path, capsys):
    for name, data in (("bin.toml", bytes(range(256))), ("latin1.toml", "name = 'caf\xe9'".encode("latin-1"))):
        path = tmp_path / name
        path.write_bytes(data)
        code, out, err = run_cli(capsys, "run", str(path), "--out", str(tmp_path / "o"))
        assert code == 2 and err.count("\n") == 1 and name in err and "not a text file" in err
        _no_plan_printed(out)


@pytest.mark.parametrize("where", ["a file", "under a file", "unwritable", "empty"])
def test_bad_output_folders_are_refused_before_the_plan(tmp_path, capsys, where):
    f = tmp_path / "file"
    f.write_text("x")
    out = {"a file": str(f), "under a file": str(f / "sub"), "unwritable": "/proc/1/wavegym-out",
           "empty": ""}[where]
    with pytest.raises(SystemExit) if where == "empty" else _nothing():
        code, stdout, err = run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out)
    if where != "empty":
        assert code == 2 and err.count("\n") == 1 and err.startswith("wavegym: error: ")
        _no_plan_printed(stdout)
    else:
        assert "--out: must name a folder" in capsys.readouterr().err
    assert not (Path.cwd() / "probes.csv").exists()


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_an_unwritable_animation_format_is_refused_before_the_run(tmp_path, capsys):
    code, out, err = run_cli(capsys, "run", "tiny", "--animate", str(tmp_path / "x.avi"), "--out", str(tmp_path / "o"))
    assert code == 2 and "x.avi: the animation must be a .gif or .mp4 file" in err
    _no_plan_printed(out)
    assert not (tmp_path / "o").exists()


def test_a_failed_build_leaves_no_folder(tmp_path, capsys, monkeypatch):
    def build(plan_, scene, backend=None):
        raise ValueError("no such backend in this build")

    monkeypatch.setattr("wavegym.plan.build_model", build)
    code, _, err = run_cli(capsys, "run", "tiny", "--model", "linear", "--out", str(tmp_path / "o"))
    assert code == 2 and "cannot build the linear model" in err
    assert not (tmp_path / "o").exists()


def test_a_rerun_removes_the_outputs_it_does_not_write_again(tmp_path, capsys):
    out = tmp_path / "o"
    assert cli.main(["run", "tiny", "--model", "linear", "--out", str(out), "-q"]) == 0
    assert (out / "probes.png").is_file()
    (out / "vtk").mkdir()
    (out / "vtk" / "particles_00000.vtu").write_text("old")
    (out / "vtk" / "particles.pvd").write_text("old")
    (out / "notes.txt").write_text("mine")  # not the run's: kept
    assert cli.main(["run", "tiny", "--model", "linear", "--out", str(out), "-q", "--no-plot"]) == 0
    assert not (out / "probes.png").exists() and not (out / "vtk").exists()
    assert (out / "notes.txt").read_text() == "mine"
    assert json.loads((out / "summary.json").read_text())["outputs"]["plot"] is None


# --- 6. the shipped scenes keep their own 1 % compressibility rule ------------------------------------
def predicted_density_variation(scene, numerics=None) -> float:
    """|rho/rho0 - 1| the weakly compressible model predicts at the bottom under a crest:
    (rho g (h + a)) / (rho0 c0^2) = (1 + a/h) / coefsound^2 (a: the wave's crest, H/2)."""
    c = scene.numerics.value("coefsound")
    wave = scene.wave_character()
    a = 0.5 * wave.height if wave is not None else 0.0
    return (1.0 + a / scene.depth) / c ** 2


def test_every_shipped_scene_predicts_less_than_one_percent_density_variation():
    from wavegym.scene import list_scenes
    from wavegym.sph.tank import COMPRESSIBILITY_WARNING

    worst = {name: predicted_density_variation(load_scene(name)) for name in list_scenes()}
    assert max(worst.values()) < COMPRESSIBILITY_WARNING, worst


@pytest.mark.parametrize("name", ["tiny", pytest.param("training", marks=pytest.mark.slow)])
def test_shipped_scene_runs_briefly_without_the_compressibility_warning(name, recwarn):
    from wavegym.plan import build_model
    from wavegym.sph.tank import COMPRESSIBILITY_WARNING

    scene = load_scene(name)
    p = plan(scene, model="sph", duration=0.6 if name == "tiny" else 0.3)
    model = build_model(p, scene)
    model.advance(p.duration)
    assert model.max_density_variation < COMPRESSIBILITY_WARNING
    assert model.warnings == []
    assert not [w for w in recwarn if "not trustworthy" in str(w.message)]
    t, v = model.samples()
    rho_g_h = 1000.0 * 9.81 * scene.depth
    # bottom pressure at rest (after the settle, before the piston's first wave reaches the sensor)
    assert np.mean(v[t <= 0.5, 1]) == pytest.approx(rho_g_h, rel=0.02)


# --- 7. caches: concurrent writers, well-formed but wrong data --------------------------------------------
def test_concurrent_writers_of_the_validation_and_throughput_caches_never_collide(tmp_path):
    from wavegym import throughput
    from wavegym.validation.cache import CaseCache as ResultCache

    cache = ResultCache(tmp_path / "v")
    errors, torn = [], []

    def writer(k):
        try:
            for i in range(40):
                cache.store("samekey", {"i": i, "writer": k, "pad": "x" * 2000}, {})
                throughput.record("cpu", 1e6 + i, 2, where=tmp_path / "throughput.json")
        except Exception as e:  # a collision: FileNotFoundError from the rename
            errors.append(repr(e))

    def reader():
        for _ in range(200):
            r, why = cache.load("samekey")
            if why is not None:
                torn.append(why)
            try:
                throughput.read("cpu", tmp_path / "throughput.json")
            except ValueError as e:
                torn.append(str(e))

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(4)] + [threading.Thread(target=reader)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert errors == [] and torn == []
    assert sorted(p.name for p in (tmp_path / "v").iterdir()) == ["samekey.json"]


def _tiny_tank(cache_dir):
    from wavegym.sph.config import SPHConfig
    from wavegym.sph.tank import SPHTank

    return SPHTank(SPHConfig(length=0.3, depth=0.1, dp=0.01, settle_time=0.05, lattice_jitter=0.0),
                   cache_dir=cache_dir)


def test_concurrent_settled_state_writers_leave_one_whole_file(tmp_path):
    first = _tiny_tank(tmp_path)
    first.settle()
    path = tmp_path / "settled" / f"{first.settle_key()}.npz"
    state = first._settled_state
    bad = []

    def writer():
        for _ in range(30):
            first._save_state(path, state)

    def reader():
        for _ in range(60):
            if first._load_state(path) is None:
                bad.append(1)

    threads = [threading.Thread(target=writer) for _ in range(3)] + [threading.Thread(target=reader)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert bad == []
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]


@pytest.mark.parametrize("damage", ["boundary moved", "kinds swapped", "fluid outside", "density", "speed"])
def test_a_well_formed_cache_with_the_right_key_and_wrong_data_is_rebuilt(tmp_path, damage):
    from wavegym.sph.state import FLUID

    first = _tiny_tank(tmp_path)
    first.settle()
    path = tmp_path / "settled" / f"{first.settle_key()}.npz"
    state = {k: v.copy() for k, v in first._settled_state.items()}
    fluid = np.flatnonzero(state["kind"] == FLUID)
    wall = np.flatnonzero(state["kind"] != FLUID)
    if damage == "boundary moved":
        state["x"][wall[5]] += 1e-3
    elif damage == "kinds swapped":
        state["kind"][fluid[0]], state["kind"][wall[0]] = state["kind"][wall[0]], state["kind"][fluid[0]]
    elif damage == "fluid outside":
        state["z"][fluid[3]] = -0.5
    elif damage == "density":
        state["rho"][fluid[7]] = 1.5 * first.config.rho0
    else:
        state["u"][fluid[2]] = 10 * first.config.c0
    first._save_state(path, state)  # the right key, well formed
    second = _tiny_tank(tmp_path)
    assert second._load_state(path) is None
    second.settle()
    assert second.settle_steps > 0  # settled again rather than used
    third = _tiny_tank(tmp_path)
    third.settle()
    assert third.settle_steps == 0  # and the rebuilt state is the one used next time
    a, b = second.particles(), third.particles()
    assert np.array_equal(a["x"], b["x"]) and np.array_equal(a["rho"], b["rho"])


def test_an_interrupted_cache_write_leaves_no_temporary_file(tmp_path, monkeypatch):
    tank = _tiny_tank(tmp_path)
    tank.settle()
    path = tmp_path / "settled" / "other.npz"

    def savez(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", savez)
    with pytest.raises(KeyboardInterrupt):
        tank._save_state(path, tank._settled_state)
    assert not path.exists() and not list(path.parent.glob(".*tmp*"))


# --- 8. the test run is hermetic ------------------------------------------------------------------------
def test_writes_go_to_the_session_cache(monkeypatch):
    """Run by the next test in a fresh pytest with HOME empty: wavegym's and matplotlib's caches."""
    from wavegym import throughput
    from wavegym.cachedir import cache_dir

    assert str(cache_dir()) == os.environ["WAVEGYM_CACHE"]  # the session's folder (conftest.py)
    saved = throughput.path().read_bytes() if throughput.path().exists() else None
    throughput.record("cpu", 2e6, 2)
    assert throughput.read("cpu") == 2e6
    # no later plan of this session reads the figure written here
    if saved is None:
        throughput.path().unlink()
    else:
        throughput.path().write_bytes(saved)
    import matplotlib.pyplot as plt

    plt.figure()
    plt.close("all")
    assert not str(cache_dir()).startswith(os.path.expanduser("~"))


def test_a_test_run_leaves_home_empty(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("WAVEGYM_CACHE", "XDG_CACHE_HOME", "XDG_CONFIG_HOME",
                                                             "MPLCONFIGDIR")}
    env.update(HOME=str(home), PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        f"{Path(__file__).name}::test_writes_go_to_the_session_cache"], cwd=Path(__file__).parent,
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert sorted(p.relative_to(home).as_posix() for p in home.rglob("*")) == []


# --- 9. env input ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("action", ["0.5", 0.5 + 0j, True, np.array([True]), None, np.array(["0.5"]), [None]])
def test_actions_that_are_not_real_numbers_are_refused(action):
    env = gym.make("WaveTank-v0", scene="tiny", model="linear").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError) as e:
        env.step(action)
    msg = str(e.value)
    assert msg.startswith("action must be a real number") and "\n" not in msg and "nan" not in msg


@pytest.mark.parametrize("options", [[1, 2], "target_height", 3])
def test_reset_options_that_are_not_a_dict_are_refused(options):
    env = gym.make("WaveTank-v0", scene="tiny", model="linear").unwrapped
    with pytest.raises(ValueError, match=r"^options must be None or a dict"):
        env.reset(seed=0, options=options)


def test_env_num_threads_is_checked():
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="num_threads"):
            gym.make("WaveTank-v0", scene="tiny", model="linear", num_threads=bad)


# --- conventions users already have ------------------------------------------------------------------
def test_help_gives_examples_and_the_exit_codes(capsys):
    for command in ("run", "replay", "plan"):
        with pytest.raises(SystemExit) as info:
            cli.main([command, "--help"])
        assert info.value.code == 0
        text = capsys.readouterr().out
        assert "examples:\n  wavegym " + command in text
        assert "exit status:" in text and "143  terminated (SIGTERM)" in text and "--force" in text
        assert "--numerics" in text


def test_run_takes_numerics_as_the_scene_docs_say(tmp_path, capsys):
    doubled = 2 * load_scene("tiny").numerics.value("coefsound")
    code, out, err = run_cli(capsys, "plan", "tiny", "--model", "sph", "--numerics", f"coefsound={doubled:g}", "--json")
    assert code == 0
    fine = json.loads(out)
    code, out, err = run_cli(capsys, "plan", "tiny", "--model", "sph", "--json")
    base = json.loads(out)
    # the time step follows the sound speed: twice the speed, twice the steps for the same run
    assert fine["est_steps"] == pytest.approx(2 * base["est_steps"], rel=0.05)
    code, out, err = run_cli(capsys, "run", "tiny", "--numerics", "coefsound=-1", "--out", str(tmp_path / "o"))
    assert code == 2 and err.count("\n") == 1 and "--numerics" in err and "coefsound" in err
    assert not (tmp_path / "o").exists()


class _SettlingModel:
    """A model whose clock runs from -settle_time to 0 while it settles, as the SPH tank's does."""

    def __init__(self, settle_time):
        self.time = -settle_time
        self.settle_time = settle_time

    def settle(self):
        for _ in range(10):
            time.sleep(0.03)
            self.time += self.settle_time / 10


def test_the_settle_prints_progress_and_no_negative_percentages(capsys):
    from wavegym.run import Progress

    progress = Progress(duration=4.0, particles=1000)
    model = _SettlingModel(2.0)
    with progress.settling(model, 2.0, every=0.05):
        model.settle()
    progress.update(-0.5, 10, force=True)  # the clock still before t = 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("settling:")]
    assert len(lines) >= 3
    done = [float(ln.split()[1]) for ln in lines]
    assert done == sorted(done) and 0.0 <= done[0] and done[-1] <= 2.0
    assert not re.search(r"-\s*\d", err)  # no negative time or percentage
    assert "t =    0.00 / 4.00 s    0.0 %" in err


def test_record_video_works_from_the_video_extra(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("WaveTank-v0", scene="tiny", model="linear", episode_seconds=1.0,
                               render_mode="rgb_array"), str(tmp_path), episode_trigger=lambda i: True,
                      disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.array([0.5], np.float32))
        done = term or trunc
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


PPO_SCRIPT = """
    import time, gymnasium as gym, numpy as np, wavegym
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv
    if __name__ == "__main__":
        start = time.perf_counter()
        venv = make_vec_env("wavegym:WaveTank-v0", n_envs=4, vec_env_cls=SubprocVecEnv,
                            env_kwargs=dict(scene="tiny", model="sph", episode_seconds=2.0, control_interval=0.04))
        model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
        model.learn(total_timesteps=256)
        venv.close()
        gv = gym.make_vec("WaveTank-v0", num_envs=4, vectorization_mode="async", scene="tiny", model="sph",
                          episode_seconds=2.0, control_interval=0.04)
        obs, _ = gv.reset(seed=0)
        for _ in range(25):
            obs, r, term, trunc, info = gv.step(model.predict(obs, deterministic=True)[0])
        gv.close()
        print("ok", model.num_timesteps, np.isfinite(obs).all(), f"{time.perf_counter() - start:.0f} s")
"""


@pytest.mark.slow
def test_ppo_on_four_async_sph_envs_runs_a_few_hundred_steps():
    """The README's vectorised-training command: SB3's SubprocVecEnv with its default start method
    (forkserver) and Gymnasium's async make_vec (fork on Linux), four SPH tiny tanks each: 256 PPO
    steps, then 4 x 25 steps of the async env."""
    pytest.importorskip("stable_baselines3")
    r = python(PPO_SCRIPT, timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "ok 256 True" in r.stdout, r.stdout
