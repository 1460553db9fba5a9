"""The contract every model tier keeps (SPH tank, linear wave-maker theory).

A model owns a tank with a piston at x = 0 (rest position), still water of
depth ``depth`` and a set of probes.  Time t = 0 is the moment the piston may
start moving; anything done before (settling the particles) is not on this
clock.  Callers:

* give the piston a motion source with :meth:`WaveModel.set_motion`
  (anything with ``position(t)`` and ``velocity(t)``, t in s, result in m and m/s),
* call :meth:`WaveModel.advance` to integrate up to a time,
* read what the probes recorded with :meth:`WaveModel.samples`, sampled at the
  fixed ``output_dt`` regardless of the solver's own step.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from .probes import Probe


@runtime_checkable
class Motion(Protocol):
    """Piston motion: displacement from rest (m) and velocity (m/s) at time t."""

    def position(self, t): ...

    def velocity(self, t): ...


class ProbeRecorder:
    """Grows a (time, probe) table without reallocating on every sample."""

    def __init__(self, n_probes: int, capacity: int = 1024):
        self.n_probes = int(n_probes)
        self._t = np.empty(capacity)
        self._v = np.empty((capacity, self.n_probes))
        self.n = 0

    def append(self, t: float, values: np.ndarray) -> None:
        if self.n == self._t.shape[0]:
            cap = 2 * self._t.shape[0]
            self._t = np.resize(self._t, cap)
            v = np.empty((cap, self.n_probes))
            v[: self.n] = self._v[: self.n]
            self._v = v
        self._t[self.n] = t
        self._v[self.n] = values
        self.n += 1

    def times(self) -> np.ndarray:
        return self._t[: self.n].copy()

    def values(self) -> np.ndarray:
        return self._v[: self.n].copy()

    def last(self) -> np.ndarray:
        """The last row recorded (a view, no copy: a control loop reads it every step)."""
        return self._v[self.n - 1]

    def truncate(self, n: int) -> None:
        self.n = min(self.n, int(n))

    def clear(self) -> None:
        self.n = 0


class WaveModel(ABC):
    """One interface for all tiers: advance the piston, read the probes."""

    #: "sph" or "linear"
    tier: str = ""

    def __init__(self, probes: Sequence[Probe], depth: float, output_dt: float):
        if output_dt <= 0:
            raise ValueError(f"output_dt must be > 0, got {output_dt}")
        names = [p.name for p in probes]
        if len(set(names)) != len(names):
            raise ValueError(f"probe names must be unique, got {names}")
        self.probes = tuple(probes)
        self.depth = float(depth)
        self.output_dt = float(output_dt)
        self.recorder = ProbeRecorder(len(self.probes))

    # --- the contract -------------------------------------------------------
    @property
    @abstractmethod
    def time(self) -> float:
        """Simulated time since the piston was allowed to move (s)."""

    @abstractmethod
    def set_motion(self, motion: Motion) -> None:
        """Drive the piston from ``motion`` from the current time on."""

    @abstractmethod
    def advance(self, t_end: float) -> None:
        """Integrate to ``t_end`` (s), recording probes every ``output_dt``."""

    @abstractmethod
    def reset(self) -> None:
        """Back to t = 0, still water, piston at rest, no samples recorded."""

    @property
    def n_particles(self) -> int:
        return 0

    @property
    def steps(self) -> int:
        """Solver steps taken since t = 0."""
        return 0

    @property
    def piston_position(self) -> float:
        return 0.0

    # --- shared helpers -----------------------------------------------------
    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """(t, values) with values[i, j] the reading of probe j at t[i] (m or Pa)."""
        return self.recorder.times(), self.recorder.values()

    def probe_series(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        j = [p.name for p in self.probes].index(name)
        t, v = self.samples()
        return t, v[:, j]

    def next_sample_time(self) -> float:
        return self.recorder.n * self.output_dt
