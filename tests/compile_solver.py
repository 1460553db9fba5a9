"""The CPU solver compiled once per test session, in one process, into the session's Numba cache.

A cold Numba cache costs a process about 100 s of one core to compile the solver.  Left alone, each
test worker and each interpreter a test starts (vector envs, ``python -c`` runs) compiles it at the
same time, side by side on the same cores.  Instead conftest.py points ``NUMBA_CACHE_DIR`` into the
session's folder and starts this file as a script, which runs the kernels' usual entry points on the
tiny tank (the step loop on one thread and in a team of two, through the run engine and through the
env).  Meanwhile the tests that need no solver run; a test that loads a solver kernel from the cache
first waits for the script's first part, the solver on one thread (:func:`wait`), and for the whole
script if the kernel is not there yet (the team of two threads'), so it loads what the script
compiled instead of compiling it again.  Only the time a test starts changes: a kernel the script
did not compile is compiled by the test as before.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time

#: the session's shared folder, set by the session's first process and inherited by its workers and
#: by every interpreter a test starts
SESSION = "WAVEGYM_TEST_SESSION"
#: in the session's folder: the script's process id; the mark that the solver on one thread is compiled
#: (what most tests run: conftest.py gives each test process one thread); then the script's exit status
#: and duration once it has finished (the team of two threads compiled too)
PID_FILE, ONE_THREAD_FILE, DONE_FILE = "compile_solver.pid", "compile_solver.one_thread", "compile_solver.done"
#: the longest a test waits for the script (a hung compile must not hang the suite)
WAIT_AT_MOST = 900.0


def _alive(pid: int) -> bool:
    if sys.platform == "win32":  # os.kill(pid, 0) is not a probe there: rely on the mark and WAIT_AT_MOST
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def wait(mark: str = DONE_FILE) -> None:
    """Return once the session's script has written ``mark`` (by default: has finished), or has died,
    or has been waited for WAIT_AT_MOST."""
    folder = os.environ.get(SESSION)
    if not folder:
        return
    done, pid_file = os.path.join(folder, mark), os.path.join(folder, PID_FILE)
    start = time.monotonic()
    while not os.path.exists(done) and time.monotonic() - start < WAIT_AT_MOST:
        try:
            with open(pid_file, encoding="ascii") as f:
                pid = int(f.read())
        except (OSError, ValueError):
            return  # no script was started
        if not _alive(pid) and not os.path.exists(done):
            return
        time.sleep(0.1)


def seconds(done: str):
    """How long the script took, if it finished well."""
    try:
        with open(done, encoding="ascii") as f:
            status, took = f.read().split()
    except (OSError, ValueError):
        return None
    return float(took) if status == "0" else None


def main(done: str) -> int:
    start = time.monotonic()
    import numba
    import numpy as np
    import gymnasium as gym

    import wavegym  # noqa: F401  (registers WaveTank-v0)
    from wavegym.cli import main as cli

    status = 1
    try:
        with tempfile.TemporaryDirectory(prefix="compile-solver-") as out:
            for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
                numba.set_num_threads(threads)
                assert cli(["run", "tiny", "--model", "sph", "--duration", "0.05", "--out",
                            os.path.join(out, f"run{threads}"), "--no-plot", "-q"]) == 0
                env = gym.make("WaveTank-v0", scene="tiny", model="sph", episode_seconds=0.1, num_threads=threads)
                env.reset(seed=0)
                env.step(np.zeros(1, np.float32))
                env.close()
                if threads == 1:
                    _mark(os.path.join(os.path.dirname(done), ONE_THREAD_FILE), "0")
        status = 0
    finally:
        _mark(done, f"{status} {time.monotonic() - start:.1f}")
    return status


def _mark(path: str, text: str) -> None:
    with open(path + ".part", "w", encoding="ascii") as f:
        f.write(text)
    os.replace(path + ".part", path)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
