"""The benchmark's measured solver throughput, kept for the planner's cost estimates.

One JSON file in the user cache: the CPU's figure at the top level and other
backends' under ``"backends"``::

    {"particle_steps_per_s": 2.3e6, "backend": "cpu", "threads": 2, "measured": "...",
     "backends": {"cuda": {"particle_steps_per_s": 3e8, "backend": "cuda", ...}}}

``wavegym bench`` writes it (:func:`record`), the planner reads it (:func:`read`).
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Optional

from .cachedir import cache_dir
from .files import write_text_atomic

KEY = "particle_steps_per_s"
#: the smoothing length (coefh) of the benchmark's tanks: its figure is per particle-step at this
#: coefh, and the work of a step is its pairs', which grow as coefh^2
BENCH_COEFH = math.sqrt(2.0)


def path() -> Path:
    """Where ``wavegym bench`` leaves its measured throughput."""
    return cache_dir() / "throughput.json"


#: what measured a figure: the benchmark, or a run (whose figure never replaces the benchmark's)
BENCH_SOURCE = "wavegym bench"


def record(backend: str, particle_steps_per_s: float, threads: int, where: Optional[Path] = None,
           source: str = BENCH_SOURCE) -> Path:
    """Store a backend's figure, keeping the other backends' (atomically: temporary file, then rename).
    ``source`` says what measured it (``wavegym bench``, or the run of a scene)."""
    f = path() if where is None else Path(where)
    entry = {KEY: float(particle_steps_per_s), "backend": backend, "threads": int(threads),
             "measured": time.strftime("%Y-%m-%dT%H:%M:%S"), "source": source}
    try:
        data = json.loads(f.read_text(encoding="utf-8"))
        data = data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        data = {}
    if backend == "cpu":
        data.update(entry)
    else:
        if not isinstance(data.get("backends"), dict):
            data["backends"] = {}
        data["backends"][backend] = entry
    # a temporary file of this writer's own (threads of one process too), then a rename
    return write_text_atomic(f, json.dumps(data))


def read(backend: str, where: Optional[Path] = None) -> Optional[float]:
    """The measured particle-steps/s of ``backend``; None if none is recorded.

    Raises ValueError (saying what is wrong) for a file that is not what :func:`record` writes.
    """
    entry = read_entry(backend, where)
    return None if entry is None else entry[0]


def read_entry(backend: str, where: Optional[Path] = None) -> Optional[tuple[float, str]]:
    """(particle-steps/s, what measured it) of ``backend``; None if none is recorded.  ValueError as
    :func:`read`."""
    f = path() if where is None else Path(where)
    if not f.is_file():
        return None
    try:
        data = json.loads(f.read_text(encoding="utf-8"))
    except OSError as e:
        raise ValueError(str(e)) from e
    if not isinstance(data, dict):
        raise ValueError("not a JSON object")
    entry = None
    per_backend = data.get("backends")
    if per_backend is not None:
        if not isinstance(per_backend, dict):
            raise ValueError("'backends' is not an object")
        entry = per_backend.get(backend)
    if entry is None and data.get("backend", "cpu") == backend and KEY in data:
        entry = data
    if entry is None:
        return None
    value = entry.get(KEY) if isinstance(entry, dict) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{KEY} must be a positive number, got {value!r}")
    source = entry.get("source", BENCH_SOURCE)
    return float(value), source if isinstance(source, str) else BENCH_SOURCE


def record_from_run(backend: str, particle_steps_per_s: float, threads: int, scene: str,
                    where: Optional[Path] = None) -> bool:
    """Keep a run's measured figure where no benchmark has measured this backend (a benchmark's figure
    stays); True when it was kept."""
    try:
        entry = read_entry(backend, where)
    except ValueError:
        entry = None
    if entry is not None and entry[1] == BENCH_SOURCE:
        return False
    record(backend, particle_steps_per_s, threads, where, source=f"the run of scene {scene!r}")
    return True
