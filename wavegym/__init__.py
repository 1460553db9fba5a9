"""wavegym: a 2-D delta-SPH numerical wave tank driven from Python.

``import wavegym`` registers the Gymnasium environment ``WaveTank-v0``.
"""
from __future__ import annotations

__version__ = "0.1.0"

import os as _os

# Numba's OpenMP threads spin while they wait for work; on a small shared
# machine a spinning thread holds a core another process needs, and a 2-thread
# run of a 4,500-particle tank went 4x slower in CPU time (and 3x in wall time)
# than with sleeping threads.  (Below 32,768 particles the CPU solver keeps its
# threads through a run of steps and they yield their core: sph/team.py.)  Must be
# set before the OpenMP runtime loads; a value the user set wins.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from .errors import SceneError, SimulationDiverged  # noqa: E402
from .probes import Probe  # noqa: E402

__all__ = ["__version__", "Probe", "SceneError", "SimulationDiverged"]


def _register_envs() -> None:
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # gymnasium is a dependency; stay importable without it
        return
    if "WaveTank-v0" not in registry:
        register(id="WaveTank-v0", entry_point="wavegym.env.tasks:make", max_episode_steps=None)


_register_envs()
