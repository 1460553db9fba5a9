"""What the bed-sensor benchmarks share: a planned SPH run read at every output sample, and the first
harmonic of a read-out over whole periods."""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

import wavegym.sph.tank as tank_module


def first_harmonic(t: np.ndarray, y: np.ndarray, omega: float) -> float:
    """The amplitude of y's cos/sin part at omega, fitted with a constant."""
    a = np.column_stack([np.cos(omega * t), np.sin(omega * t), np.ones_like(t)])
    c = np.linalg.lstsq(a, y, rcond=None)[0]
    return math.hypot(c[0], c[1])


def run_reading(model, duration: float, read: Callable) -> np.ndarray:
    """Settle ``model`` (an SPH tank of ``build_model``) and run it to ``duration``, calling ``read(tank)``
    after each output sample; the rows it returned, as an array."""
    rows = []
    sample = tank_module.SPHTank._sample

    def sample_and_read(self):
        sample(self)
        rows.append(read(self))

    tank_module.SPHTank._sample = sample_and_read
    try:
        model.settle()
        model.advance(duration)
    finally:
        tank_module.SPHTank._sample = sample
    return np.array(rows)
