"""Hermetic test runs: every cache and configuration folder points into one temporary
directory for the whole session, so nothing in the user's home is read or written and no
number a test checks depends on what an earlier run left behind; the throughput a run measures
for the next plan's cost is removed before every test.

Not isolated: Numba's compiled kernels (``cache=True``), which live in the package's
``__pycache__`` folders.  They are keyed by the source files and the machine, so they
change how long a run takes to start, never what it computes; a fresh clone compiles
everything once (most of the default run's first minutes)."""
from __future__ import annotations

import os
import shutil
import signal
import tempfile

import pytest

#: the variables pointed into the session's folder: wavegym's cache, and the XDG and
#: matplotlib folders that libraries the tests load would otherwise create under ~
HERMETIC_VARIABLES = ("WAVEGYM_CACHE", "XDG_CACHE_HOME", "XDG_CONFIG_HOME", "MPLCONFIGDIR")

_saved: dict = {}
_root = None


def pytest_configure(config):
    global _root
    _root = tempfile.mkdtemp(prefix="wavegym-tests-")
    for name in HERMETIC_VARIABLES:
        _saved[name] = os.environ.get(name)
        folder = os.path.join(_root, name.lower())
        os.makedirs(folder)
        os.environ[name] = folder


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


def pytest_unconfigure(config):
    for name, value in _saved.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    if _root is not None:
        shutil.rmtree(_root, ignore_errors=True)
