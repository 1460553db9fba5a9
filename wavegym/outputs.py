"""What a run leaves behind: probes.csv, summary.json, a plot, particle snapshots.

``probes.csv`` and ``summary.json`` are an interface: ``wavegym run`` and
``wavegym replay`` write them the same way and other tools read them.

* probes.csv: header ``t [s]`` then one column per probe, ``name [unit]``
  (m for elevation, Pa for gauge pressure), each pressure probe followed by its
  dynamic pressure ``name dynamic [Pa]``, and last ``piston position [m]``.
  Rows are appended as a run goes, so an interrupted run keeps what it wrote.
  The sidecar probes.json describes each column (kind, x, z).
  :func:`read_probes_csv` also reads the layout without units (``t,eta,...``).
* summary.json: at least ``depth`` (m) and ``probes`` (a list of objects with
  ``name``, ``kind``, ``x``, ``z``); a run adds the plan, the steady
  amplitudes, the cost, the versions and whether it stopped early.

* particle snapshots: ``vtk/particles_NNNNN.vtu`` (VTK XML, written with
  meshio: the ``vtk`` extra) and ``vtk/particles.pvd``, the collection ParaView
  opens, with each snapshot's simulated time.

Matplotlib is imported only by the plotting functions (Agg backend).
"""
from __future__ import annotations

import csv
import functools
import io
import json
import math
import os
import platform
import sys
from pathlib import Path
from typing import Iterable, Mapping, Optional, Sequence

import numpy as np

from .files import temp_beside, unlink_quietly, write_text_atomic
from .probes import ELEVATION, PRESSURE, Probe
from .theory import G, RHO_WATER

UNITS = {ELEVATION: "m", PRESSURE: "Pa"}


# --- probes.csv -----------------------------------------------------------------------
#: the column of the piston's displacement from rest (a space: never a probe's name)
PISTON_COLUMN = "piston position"
#: the suffix of a pressure probe's dynamic-pressure column, p - rho g (h - z)
DYNAMIC_SUFFIX = " dynamic"


def column(name: str, unit: str) -> str:
    """A probes.csv column heading: ``eta [m]``."""
    return f"{name} [{unit}]"


def split_column(heading: str) -> tuple[str, Optional[str]]:
    """(name, unit) of a heading ``eta [m]``; (heading, None) for one without a unit (``eta``)."""
    h = heading.strip()
    if h.endswith("]") and " [" in h:
        name, unit = h[:-1].rsplit(" [", 1)
        return name.strip(), unit.strip()
    return h, None


def probe_header(probes: Sequence[Probe]) -> list[str]:
    """t, each probe (a pressure probe followed by its dynamic pressure), then the piston."""
    out = [column("t", "s")]
    for p in probes:
        out.append(column(p.name, UNITS[p.kind]))
        if p.kind == PRESSURE:
            out.append(column(p.name + DYNAMIC_SUFFIX, "Pa"))
    out.append(column(PISTON_COLUMN, "m"))
    return out


class ProbeCSV:
    """probes.csv written as the run goes: each :meth:`write` appends rows and flushes.

    Columns (units in the header): ``t [s]``, each probe (``eta [m]``, gauge
    pressure ``p_bottom [Pa]`` followed by its dynamic pressure
    ``p_bottom dynamic [Pa]`` = p - rho g (h - z)), and ``piston position [m]``
    (the piston's displacement from rest, from ``motion``; NaN-free, 0 without one).
    A sidecar ``probes.json`` beside it lists every column with the probe's
    position and kind.  ``append=True`` continues an existing file (its header must match).
    """

    def __init__(self, path, probes: Sequence[Probe], append: bool = False, *, depth: Optional[float] = None,
                 rho: float = RHO_WATER, g: float = G, motion=None):
        self.path = Path(path)
        self.probes = tuple(probes)
        self.header = probe_header(self.probes)
        self.depth, self.rho, self.g, self.motion = depth, float(rho), float(g), motion
        self._static = np.array([self.rho * self.g * ((depth if depth is not None else 0.0) - p.z)
                                 for p in self.probes if p.kind == PRESSURE])
        self._pressure = [j for j, p in enumerate(self.probes) if p.kind == PRESSURE]
        self.rows = 0
        self.last_time = -math.inf
        exists = self.path.is_file() and self.path.stat().st_size > 0
        if append and exists:
            with self.path.open(newline="") as f:
                first = next(csv.reader(f), None)
            if first != self.header:
                raise ValueError(f"{self.path}: header {first} does not match the probes {self.header}")
            self._f = self.path.open("a", newline="")
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._f = self.path.open("w", newline="")
            self._f.write(",".join(self.header) + "\n")
            self._f.flush()
            write_sidecar(self.path.with_suffix(".json"), self.probes, depth, self.rho, self.g)

    def _rows(self, t: np.ndarray, values: np.ndarray) -> np.ndarray:
        cols = [t[:, None]]
        k = 0
        for j, p in enumerate(self.probes):
            cols.append(values[:, j:j + 1])
            if p.kind == PRESSURE:
                cols.append(values[:, j:j + 1] - self._static[k])
                k += 1
        piston = np.zeros(len(t))
        if self.motion is not None:
            piston = np.asarray(self.motion.position(t), dtype=float).reshape(len(t))
        cols.append(piston[:, None])
        return np.hstack(cols)

    def write(self, t, values) -> int:
        """Append rows t[i], values[i, :] (one value per probe); returns how many were written."""
        t = np.asarray(t, dtype=float).reshape(-1)
        values = np.asarray(values, dtype=float).reshape(len(t), len(self.probes))
        if len(t) == 0:
            return 0
        buf = io.StringIO()
        np.savetxt(buf, self._rows(t, values), fmt="%.9g", delimiter=",")
        self._f.write(buf.getvalue())
        self._f.flush()
        self.rows += len(t)
        self.last_time = float(t[-1])
        return len(t)

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def write_sidecar(path, probes: Sequence[Probe], depth: Optional[float], rho: float, g: float) -> Path:
    """probes.json: each probes.csv column with its unit, and the probe's kind and position."""
    cols = [{"column": column("t", "s"), "quantity": "time", "unit": "s"}]
    for p in probes:
        what = "free-surface elevation above still water" if p.kind == ELEVATION else "gauge pressure"
        cols.append({"column": column(p.name, UNITS[p.kind]), "probe": p.name, "quantity": what,
                     "unit": UNITS[p.kind], **p.as_dict()})
        if p.kind == PRESSURE:
            cols.append({"column": column(p.name + DYNAMIC_SUFFIX, "Pa"), "probe": p.name,
                         "quantity": "dynamic pressure: gauge pressure - rho g (depth - z)", "unit": "Pa",
                         **p.as_dict()})
    cols.append({"column": column(PISTON_COLUMN, "m"), "quantity": "piston displacement from rest", "unit": "m"})
    data = {"columns": cols, "depth": depth, "rho": rho, "g": g,
            "axes": "x from the piston's rest position, z up from the tank bottom (m)"}
    return _write_json_atomic(Path(path), data)


def write_probes_csv(path, t, values, probes: Sequence[Probe], append: bool = False, **kw) -> Path:
    """Write (or with ``append=True`` continue) a probes.csv with these samples."""
    with ProbeCSV(path, probes, append=append, **kw) as w:
        w.write(t, values)
    return Path(path)


def read_probes_csv(path) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(probe names, t, values[n, nprobe]) of a probes.csv.

    Reads both layouts: ``t,eta,p_bottom`` (names only) and the one with units
    (``t [s],eta [m],p_bottom [Pa],p_bottom dynamic [Pa],piston position [m]``),
    whose derived columns (names with a space) are left out of the result.
    """
    path = Path(path)
    with path.open(newline="") as f:
        header = next(csv.reader(f), [])
    parsed = [split_column(h) for h in header]
    if not parsed or parsed[0][0] != "t":
        raise ValueError(f"{path}: the first column must be 't', got {header[:1]}")
    keep = [j for j, (name, _) in enumerate(parsed) if j > 0 and " " not in name]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.size == 0:
        data = np.empty((0, len(header)))
    return [parsed[j][0] for j in keep], data[:, 0].copy(), data[:, keep].copy()


def finite_rows(t, values) -> int:
    """How many leading rows are entirely finite (a diverged run never writes NaN)."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    ok = np.isfinite(np.asarray(t, dtype=float)) & np.all(np.isfinite(values), axis=1)
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if bad.size else int(len(ok))


# --- summary.json ------------------------------------------------------------------------
#: the entry module whose sources (:func:`~wavegym.fingerprint.source_fingerprint`: it and every wavegym
#: module it reaches, the tiers and the solver among them) a summary's ``versions.sources`` hashes
RUN_ENTRY = "wavegym.run"


@functools.lru_cache(maxsize=1)
def _run_sources() -> str:
    """The hash of the sources this process runs, taken once (at its first summary, as its run starts): a
    run's later summaries name what it imported, not what the files became since."""
    from .fingerprint import source_fingerprint

    return source_fingerprint(RUN_ENTRY)


def versions() -> dict:
    """Versions of what produced the numbers (numba read from its metadata, not imported), and
    ``sources``: the hash of the wavegym sources a run's numbers come from."""
    from importlib import metadata

    from . import __version__

    out = {"wavegym": __version__, "numpy": np.__version__, "python": platform.python_version(),
           "platform": platform.platform(), "sources": _run_sources()}
    try:
        out["numba"] = metadata.version("numba")
    except metadata.PackageNotFoundError:
        out["numba"] = None
    return out


def _jsonable(obj):
    """numpy scalars/arrays, paths, dataclass-free containers -> JSON; NaN/inf -> null."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_jsonable(v) for v in obj.tolist()]
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, str):
        return obj
    if hasattr(obj, "to_dict"):
        return _jsonable(obj.to_dict())
    return str(obj)


def write_summary(path, summary: Mapping) -> Path:
    """Write ``summary`` as JSON; it must hold ``depth`` and a ``probes`` list
    (name, kind, x, z).  Non-finite numbers become null, never NaN."""
    if "depth" not in summary or "probes" not in summary:
        raise ValueError("a summary needs 'depth' and 'probes'")
    for p in summary["probes"]:
        if isinstance(p, Probe):
            continue
        missing = {"name", "kind", "x", "z"} - set(p)
        if missing:
            raise ValueError(f"summary probe {p!r} lacks {sorted(missing)}")
    data = {k: ([p.as_dict() if isinstance(p, Probe) else p for p in v] if k == "probes" else v)
            for k, v in summary.items()}
    return _write_json_atomic(Path(path), data)


def _atomic_target(path: Path, suffix: str = ".tmp"):
    """A temporary file of this writer's own beside ``path`` (fd, name)."""
    return temp_beside(path, suffix)


def _write_json_atomic(path: Path, data) -> Path:
    """JSON written to a temporary file, then renamed: a reader never sees half of it."""
    return write_text_atomic(path, json.dumps(_jsonable(data), indent=2, allow_nan=False) + "\n")


_unlink = unlink_quietly


def steady_amplitudes(t, values, probes: Sequence[Probe], windows: Iterable, linear: Optional[Mapping] = None) -> dict:
    """Steady amplitude of each probe's record over its window (from the plan).

    ``windows``: objects with ``probe``, ``t_start``, ``t_end``; ``linear``:
    first-order amplitudes by probe name to compare against.  Returns
    {name: {kind, unit, amplitude, t_start, t_end, linear_theory, ratio_to_theory}}
    with amplitude None where the record does not cover the window.
    """
    from .analysis import NotEnoughWaves, steady_amplitude

    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float)
    linear = dict(linear or {})
    index = {p.name: j for j, p in enumerate(probes)}
    out = {}
    for w in windows:
        j = index[w.probe]
        p = probes[j]
        entry = {"kind": p.kind, "unit": UNITS[p.kind], "t_start": w.t_start, "t_end": w.t_end,
                 "amplitude": None, "linear_theory": linear.get(p.name), "ratio_to_theory": None}
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
        covered = len(t) > 1 and t[-1] >= w.t_end - dt - 1e-9 and t[0] <= w.t_start
        if not covered:
            entry["note"] = "the record does not cover the steady window"
        else:
            # zero crossings about the window's mean: a pressure record's hydrostatic part drops out
            try:
                res = steady_amplitude(t, values[:, j], w.t_start, w.t_end)
            except NotEnoughWaves as e:
                entry["note"] = str(e)
            else:
                entry["amplitude"] = res.amplitude if math.isfinite(res.amplitude) else None
                entry["n_waves"] = res.n_waves
                entry["period"] = res.period
                ref = entry["linear_theory"]
                if entry["amplitude"] is not None and ref:
                    entry["ratio_to_theory"] = entry["amplitude"] / ref
        out[p.name] = entry
    return out


def make_summary(scene, plan, *, t, values, wall_seconds: float, steps: int, particles: int,
                 stopped_early: bool = False, diverged: Optional[str] = None, model: str = "",
                 extra: Optional[Mapping] = None, cpu_seconds: Optional[float] = None) -> dict:
    """The run's summary.json content: scene, plan, steady amplitudes, cost, versions."""
    try:
        steady = steady_amplitudes(t, values, scene.probes, plan.steady_windows, plan.linear_amplitudes)
    except ImportError as e:  # the analysis module is missing in this install
        steady = {"error": f"no steady amplitudes: {e}"}
    simulated = float(t[-1]) if len(t) else 0.0
    particle_steps = float(particles) * float(steps)
    summary = {
        "scene": scene.name,
        "depth": scene.depth,
        "probes": [p.as_dict() for p in scene.probes],
        "units": {"t": "s", ELEVATION: "m", PRESSURE: "Pa"},
        "tier": plan.tier,
        "model": model or plan.tier,
        "stopped_early": bool(stopped_early),
        "diverged": diverged,
        "simulated_time": simulated,
        "planned_duration": plan.duration,
        "steady_amplitudes": steady,
        "cost": {
            "wall_seconds": wall_seconds,
            # the process's CPU time over the run (every thread; the settle and compilation included)
            "cpu_seconds": cpu_seconds,
            "steps": int(steps),
            "particles": int(particles),
            "particle_steps": particle_steps,
            "particle_steps_per_s": particle_steps / wall_seconds if wall_seconds > 0 and particles else None,
            "estimated_seconds": plan.est_seconds,
        },
        "plan": plan.to_dict(),
        "scene_definition": scene.to_dict(),
        "versions": versions(),
        "command": sys.argv,
    }
    if extra:
        summary.update(extra)
    return summary


# --- plots ---------------------------------------------------------------------------
def save_figure(fig, path, dpi: int) -> Path:
    """Lay out, write (creating the folder) and close a figure; returns the path."""
    fig.tight_layout()
    path = Path(path)
    fd, tmp = _atomic_target(path)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
        os.replace(tmp, path)  # an interrupted plot leaves no half-written image
    except BaseException:
        _unlink(tmp)
        raise
    finally:
        _pyplot().close(fig)
    return path


def probe_where(p) -> str:
    """'x = .. m' for an elevation gauge, 'x = .. m, z = .. m' for a pressure probe."""
    return f"x = {p.x:g} m" + (f", z = {p.z:g} m" if p.kind == PRESSURE else "")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def plot_probes(path, t, values, probes: Sequence[Probe], theory=None, title: str = "",
                windows: Iterable = (), label: str = "model") -> Path:
    """PNG of each probe's record, one panel per probe, with ``theory`` = (t, values)
    of the linear tier (same probe columns) overlaid and the steady windows shaded."""
    plt = _pyplot()
    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float).reshape(len(t), len(probes))
    windows = {w.probe: w for w in windows}
    fig, axes = plt.subplots(len(probes), 1, figsize=(10, 2.6 * len(probes) + 0.6), sharex=True, squeeze=False)
    for j, (p, ax) in enumerate(zip(probes, axes[:, 0])):
        scale, unit = (1e3, "mm") if p.kind == ELEVATION else (1.0, "Pa")
        what = "eta" if p.kind == ELEVATION else "p"
        if p.name in windows:
            w = windows[p.name]
            ax.axvspan(w.t_start, w.t_end, color="0.92", zorder=0, label="steady window")
        if theory is not None:
            tt, tv = theory
            tv = np.asarray(tv, dtype=float).reshape(len(tt), len(probes))
            ax.plot(tt, tv[:, j] * scale, color="tab:orange", lw=1.0, ls="--", label="linear theory")
        ax.plot(t, values[:, j] * scale, color="tab:blue", lw=1.0, label=label)
        where = probe_where(p)
        ax.set_ylabel(f"{what} ({unit})")
        ax.set_title(f"{p.name} ({p.kind}, {where})", fontsize=9, loc="left")
        ax.grid(alpha=0.3)
        if j == 0:
            ax.legend(loc="upper left", fontsize=8)
    axes[-1, 0].set_xlabel("t (s)")
    if title:
        fig.suptitle(title, fontsize=10)
    return save_figure(fig, path, dpi=110)


# --- particle snapshots -----------------------------------------------------------------
_VTK_SKIP = {"x", "z", "u", "w"}
#: what installs the snapshot writer
VTK_EXTRA = "pip install 'wavegym[vtk]'"


def vtk_available() -> Optional[str]:
    """None when particle snapshots can be written, else why not (one line, with the install)."""
    try:
        import meshio  # noqa: F401
    except ImportError:
        return f"particle snapshots (--vtk-every) need meshio: {VTK_EXTRA}"
    return None


def write_vtu(path, particles: Mapping[str, np.ndarray]) -> Path:
    """Particles as a VTK XML unstructured grid (.vtu, ParaView, VisIt, meshio): points
    (x, 0, z), one vertex cell each, ``velocity`` = (u, 0, w) and every other 1-D
    array as point data (booleans as int8)."""
    import meshio

    x = np.asarray(particles["x"], dtype=float)
    z = np.asarray(particles["z"], dtype=float)
    n = x.shape[0]
    u = np.asarray(particles.get("u", np.zeros(n)), dtype=float)
    w = np.asarray(particles.get("w", np.zeros(n)), dtype=float)
    data = {"velocity": np.column_stack([u, np.zeros(n), w])}
    for name, arr in particles.items():
        arr = np.asarray(arr)
        if name in _VTK_SKIP or arr.ndim != 1 or arr.shape[0] != n:
            continue
        data[name] = arr.astype(np.int8) if arr.dtype == bool else arr
    mesh = meshio.Mesh(np.column_stack([x, np.zeros(n), z]), [("vertex", np.arange(n).reshape(-1, 1))],
                       point_data=data)
    path = Path(path)
    fd, tmp = temp_beside(path, suffix=".vtu")
    os.close(fd)
    try:  # a snapshot appears only when whole
        meshio.write(tmp, mesh, file_format="vtu", binary=True)
        os.replace(tmp, path)
    except BaseException:
        unlink_quietly(tmp)
        raise
    return path


class SnapshotSeries:
    """Particle snapshots ``particles_00000.vtu``, ... in ``folder`` and the ParaView collection
    ``particles.pvd`` that gives each its simulated time (rewritten after every snapshot, so an
    interrupted run's collection lists the snapshots it wrote)."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.entries: list[tuple[float, str]] = []

    @property
    def index(self) -> Path:
        return self.folder / "particles.pvd"

    def __len__(self) -> int:
        return len(self.entries)

    def add(self, t: float, particles: Mapping[str, np.ndarray]) -> Path:
        name = f"particles_{len(self.entries):05d}.vtu"
        path = write_vtu(self.folder / name, particles)
        self.entries.append((float(t), name))
        self._write_index()
        return path

    def _write_index(self) -> None:
        lines = ['<?xml version="1.0"?>',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
        lines += [f'    <DataSet timestep="{t:.9g}" group="" part="0" file="{name}"/>' for t, name in self.entries]
        lines += ["  </Collection>", "</VTKFile>", ""]
        fd, tmp = _atomic_target(self.index)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write("\n".join(lines))
            os.replace(tmp, self.index)
        except BaseException:
            _unlink(tmp)
            raise


def read_series(index) -> list[tuple[float, Path]]:
    """(time, file) of each snapshot a .pvd collection lists."""
    import xml.etree.ElementTree as ET

    index = Path(index)
    root = ET.parse(index).getroot()
    return [(float(d.get("timestep")), index.parent / d.get("file")) for d in root.iter("DataSet")]


class AnimationFrames:
    """Fluid particle frames kept in memory (float32) for :func:`animate`."""

    def __init__(self):
        self.frames: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []

    def add(self, t: float, particles: Mapping[str, np.ndarray]) -> None:
        fluid = np.asarray(particles.get("fluid", np.ones(len(particles["x"]), bool)))
        speed = np.hypot(particles["u"], particles["w"])[fluid]
        self.frames.append((float(t), np.asarray(particles["x"])[fluid].astype(np.float32),
                            np.asarray(particles["z"])[fluid].astype(np.float32), speed.astype(np.float32)))

    def __len__(self) -> int:
        return len(self.frames)


ANIMATION_FORMATS = (".gif", ".mp4")


def animation_problem(path) -> Optional[str]:
    """Why an animation cannot be written to ``path`` (its format, a missing writer), or None;
    cheap, so that a run can refuse before it starts."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        return f"{path}: the animation must be a .gif or .mp4 file, got {suffix or 'no suffix'!r}"
    try:
        from matplotlib import animation
    except ImportError:
        return f"{path}: animations need matplotlib: pip install 'wavegym[plots]'"
    if suffix == ".gif":
        try:
            import PIL  # noqa: F401
        except ImportError:
            return f"{path}: GIF animations need pillow: pip install 'wavegym[plots]'"
    elif not animation.writers.is_available("ffmpeg"):
        return f"{path}: MP4 needs ffmpeg on the PATH; write a .gif instead"
    return None


def animate(path, frames: AnimationFrames, depth: float, fps: int = 10, title: str = "") -> Path:
    """GIF (pillow) or MP4 (ffmpeg, if installed) of the fluid particles coloured by speed."""
    if not len(frames):
        raise ValueError("no frames to animate")
    plt = _pyplot()
    from matplotlib import animation

    path = Path(path)
    problem = animation_problem(path)
    if problem:
        raise ValueError(problem)
    writer = animation.PillowWriter(fps=fps) if path.suffix.lower() == ".gif" else animation.FFMpegWriter(fps=fps)
    xs = np.concatenate([f[1] for f in frames.frames])
    vmax = max(float(np.percentile(np.concatenate([f[3] for f in frames.frames]), 99)), 1e-6)
    fig, ax = plt.subplots(figsize=(10, 3))
    t0, x0, z0, s0 = frames.frames[0]
    sc = ax.scatter(x0, z0, c=s0, s=2, cmap="viridis", vmin=0, vmax=vmax, linewidths=0)
    ax.set_xlim(float(xs.min()), float(xs.max()))
    ax.set_ylim(0, 1.6 * depth)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    fig.colorbar(sc, ax=ax, label="speed (m/s)")
    label = ax.set_title("")

    def draw(i):
        t, x, z, s = frames.frames[i]
        sc.set_offsets(np.column_stack([x, z]))
        sc.set_array(s)
        label.set_text(f"{title}  t = {t:.2f} s".strip())
        return sc, label

    anim = animation.FuncAnimation(fig, draw, frames=len(frames), blit=False)
    fd, tmp = _atomic_target(path, suffix=path.suffix)
    os.close(fd)
    try:  # the file appears only when whole: an interrupted animation never replaces one
        anim.save(tmp, writer=writer)
        os.replace(tmp, path)
    except BaseException:
        _unlink(tmp)
        raise
    finally:
        plt.close(fig)
    return path
