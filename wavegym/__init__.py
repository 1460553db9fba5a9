"""wavegym: a 2-D delta-SPH numerical wave tank driven from Python.

``import wavegym`` registers the Gymnasium environment ``WaveTank-v0``.
"""
from __future__ import annotations

__version__ = "0.1.0"

from .errors import SceneError, SimulationDiverged  # noqa: E402
from .probes import Probe  # noqa: E402

__all__ = ["__version__", "Probe", "SceneError", "SimulationDiverged"]


def _register_envs() -> None:
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # gymnasium is a dependency; stay importable without it
        return
    if "WaveTank-v0" not in registry:
        register(id="WaveTank-v0", entry_point="wavegym.env.wave_tank:WaveTankEnv", max_episode_steps=None)


_register_envs()
