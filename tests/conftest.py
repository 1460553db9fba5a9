"""Hermetic test runs: every cache and configuration folder points into one temporary
directory for the whole session, so nothing in the user's home is read or written and no
number a test checks depends on what an earlier run left behind; the throughput a run measures
for the next plan's cost is removed before every test.

Numba's compiled kernels too: ``NUMBA_CACHE_DIR`` points into a folder the session's workers
share, so a run of the suite compiles the solver from nothing (the kernels a user's runs keep in
the package's ``__pycache__`` are neither read nor written).  The solver is compiled once, by
``compile_solver.py`` started here, while the tests that need no solver run (see that file).

Each test process runs Numba's parallel loops on one thread: the suite runs a worker per core, and
a worker's second thread would take a core another worker is using (the solver's numbers do not
depend on its thread count: docs/notes/reproducibility.md).  A test of the solver's team of threads
asks for two with the ``two_threads`` fixture."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

import compile_solver

#: the variables pointed into the session's folder: wavegym's cache, and the XDG and
#: matplotlib folders that libraries the tests load would otherwise create under ~
HERMETIC_VARIABLES = ("WAVEGYM_CACHE", "XDG_CACHE_HOME", "XDG_CONFIG_HOME", "MPLCONFIGDIR")

#: the math libraries' own thread pools (torch's, OpenBLAS's) on one thread in every process of the
#: session, as Numba's: a pool of two on each of two workers spins on the core the other is using
ONE_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

#: the modules that never run the compiled solver, longest first: xdist's workers take them first,
#: while the solver is compiled, then the rest of the modules as collected.  The order changes only
#: when a test runs (a module that turns out to need the solver waits for the compile, and may run
#: anywhere in the list)
SOLVER_FREE_FIRST = ("test_agents", "test_tasks", "test_table5_auto", "test_kinematics", "test_reflecting",
                     "test_packaging", "test_linear", "test_presets", "test_sph_backends", "test_calibration",
                     "test_outputs", "test_analysis", "test_obstacle_tiers", "test_plan", "test_scene",
                     "test_layers", "test_theory", "test_motion", "test_records", "test_docs_figures",
                     "test_throughput", "test_numerics")
#: then the modules that run the solver longest, so that no long one is left to run alone at the end
SOLVER_LONGEST_FIRST = ("test_validation", "test_robustness", "test_sph_physics", "test_decay", "test_gpu_parity",
                        "test_coupled", "test_sph_cache", "test_sph_failure", "test_env", "test_replay")
#: how much lower the tests' scheduling priority is than the solver's compile, which they wait for
TESTS_NICER = 5

_saved: dict = {}
_root = None
#: the session's compile of the solver, in the session's first process only
_compiling = None


def pytest_configure(config):
    global _root
    _root = tempfile.mkdtemp(prefix="wavegym-tests-")
    for name in HERMETIC_VARIABLES:
        _saved[name] = os.environ.get(name)
        folder = os.path.join(_root, name.lower())
        os.makedirs(folder)
        os.environ[name] = folder
    missing = [m for m in SOLVER_FREE_FIRST + SOLVER_LONGEST_FIRST if not (Path(__file__).parent / f"{m}.py").is_file()]
    if missing:  # a renamed module would silently lose its place in the schedule
        raise pytest.UsageError(f"tests/conftest.py schedules {', '.join(missing)}, not in tests/")
    if getattr(config.option, "loadscopereorder", False):
        config.option.loadscopereorder = False
    if not os.environ.get(compile_solver.SESSION):
        _start_compiling_the_solver()
    _wait_for_the_solver_before_loading_its_kernels()
    import numba

    numba.set_num_threads(1)


def pytest_collection_modifyitems(config, items):
    """The solver-free modules first, then the longest of the others, then the rest; and xdist told to
    keep this order (by default it hands out the modules with the most tests first)."""
    first = {name: i for i, name in enumerate(SOLVER_FREE_FIRST + SOLVER_LONGEST_FIRST)}
    rank = {item: first.get(item.module.__name__ if item.module else "", len(first)) for item in items}
    items.sort(key=rank.__getitem__)  # stable: the collected order otherwise


def _start_compiling_the_solver():
    """The session's first process (pytest, or xdist's controller before it starts the workers): a
    shared folder with the session's Numba cache, and the solver compiled into it in the background.
    Every process below inherits both; a pytest run inside a test (one exists) starts no second one."""
    global _compiling
    for name in (compile_solver.SESSION, "NUMBA_CACHE_DIR") + ONE_THREAD_VARIABLES:
        _saved[name] = os.environ.get(name)
    for name in ONE_THREAD_VARIABLES:
        os.environ[name] = "1"
    shared = os.path.join(_root, "session")
    os.makedirs(shared)
    os.environ[compile_solver.SESSION] = shared
    os.environ["NUMBA_CACHE_DIR"] = os.path.join(shared, "numba")
    here = Path(__file__).resolve().parent
    env = dict(os.environ, WAVEGYM_CACHE=os.path.join(shared, "compile_solver_cache"),
               PYTHONPATH=os.pathsep.join([str(here.parent), os.environ.get("PYTHONPATH", "")]))
    with open(os.path.join(shared, "compile_solver.log"), "wb") as log:
        _compiling = subprocess.Popen([sys.executable, str(here / "compile_solver.py"),
                                       os.path.join(shared, compile_solver.DONE_FILE)],
                                      env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    with open(os.path.join(shared, compile_solver.PID_FILE), "w", encoding="ascii") as f:
        f.write(str(_compiling.pid))
    try:  # the tests (and xdist's workers, started after this) yield the cores to the compile
        os.nice(TESTS_NICER)
    except OSError:
        pass


def _wait_for_the_solver_before_loading_its_kernels():
    """A solver kernel looked up in Numba's cache waits for the session's compile first, so a test that
    starts while the solver is being compiled loads it when it is ready instead of compiling it again.
    (Numba's cache lookup, ``Cache.load_overload``, is internal: without it a test compiles what it needs
    itself, which changes only how long the suite takes.)"""
    try:
        from numba.core.caching import Cache
    except ImportError:
        return
    load = getattr(Cache, "load_overload", None)
    if load is None or getattr(load, "waits_for_the_session", False):
        return

    def load_overload(self, sig, target_context):
        if not getattr(getattr(self, "_py_func", None), "__module__", "").startswith("wavegym.sph."):
            return load(self, sig, target_context)
        compile_solver.wait(compile_solver.ONE_THREAD_FILE)
        compiled = load(self, sig, target_context)
        if compiled is None:  # not in the script's first part
            compile_solver.wait()
            compiled = load(self, sig, target_context)
        return compiled

    load_overload.waits_for_the_session = True
    Cache.load_overload = load_overload


@pytest.fixture
def two_threads():
    """Numba's parallel loops on two threads for one test (on a machine that has them), then one again."""
    import numba

    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    yield numba.get_num_threads()
    numba.set_num_threads(1)


@pytest.fixture
def lossy_wave_decay(monkeypatch):
    """The wave preset's decay model with the figures of the velocity filter's former plane fit, whose
    loss sizes dp over a few wavelengths: for the tests of how the planner uses a model that binds."""
    import dataclasses

    from wavegym import plan as planmod

    key = (1.5, "fourtakas", True)
    fitted = planmod.DECAY_MODELS[key]
    lossy = dataclasses.replace(fitted, d_ref=0.0444, p=2.15, g_ref=0.0374, q=2.46, d_floor=0.0078, g_floor=0.0138)
    monkeypatch.setitem(planmod.DECAY_MODELS, key, lossy)
    return lossy


@pytest.fixture(autouse=True)
def _no_measured_throughput():
    """A completed SPH run (and the benchmark) keeps the throughput it measured for the next plan's cost:
    every test starts without one, so no plan a test checks depends on which tests ran before it."""
    path = os.path.join(os.environ.get("WAVEGYM_CACHE", _root or ""), "throughput.json")
    if os.path.exists(path):
        os.remove(path)
    yield


@pytest.fixture(autouse=True)
def _sigint_raises_keyboardinterrupt():
    """SIGINT as an interactive Python has it, however the suite was started: a shell starts a background
    job (nohup, &) with SIGINT ignored, which a run under test then rightly keeps ignoring."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def pytest_terminal_summary(terminalreporter):
    """How long the session's compile of the solver took (it is part of every run of the suite), or, if it
    failed, the end of its log (the session's folder is removed when the run ends)."""
    if _compiling is None:
        return
    shared = os.environ[compile_solver.SESSION]
    done = os.path.join(shared, compile_solver.DONE_FILE)
    took = compile_solver.seconds(done)
    if took is not None:
        terminalreporter.write_line(f"the CPU solver compiled once for the session, in {took:.0f} s "
                                    "(tests/compile_solver.py)")
    elif os.path.exists(done) or _compiling.poll() not in (None, 0):
        with open(os.path.join(shared, "compile_solver.log"), encoding="utf-8", errors="replace") as f:
            tail = f.read().splitlines()[-20:]
        terminalreporter.write_line("the session's compile of the solver failed (tests/compile_solver.py); "
                                    "each test compiled what it needed. Its log ends:")
        for line in tail:
            terminalreporter.write_line("  " + line)


def pytest_unconfigure(config):
    if _compiling is not None and _compiling.poll() is None:
        _compiling.kill()  # a short session (one test) need not wait for it
        _compiling.wait()
    for name, value in _saved.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    if _root is not None:
        shutil.rmtree(_root, ignore_errors=True)
