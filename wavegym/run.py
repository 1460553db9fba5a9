"""Running a planned model to its end: the engine behind ``wavegym run``, ``wavegym replay`` and the validation.

:func:`run_planned` builds the model a :class:`~wavegym.plan.Plan` describes,
advances it in chunks with a progress line on stderr, and keeps probes.csv and
summary.json current as it goes, so that Ctrl-C or a divergence leaves a
consistent record (never a NaN) and a summary that says how the run ended.
It returns a :class:`RunResult`: how the run ended, its samples, what it cost
and where its files are.  It prints nothing on stdout; the caller reports.
"""
from __future__ import annotations

import math
import os
import shutil
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from . import plan as planner
from .errors import EXIT_DIVERGED, EXIT_INTERRUPTED, EXIT_OK, SceneError, SimulationDiverged
from .interrupts import signal_name, signals_held
from .outputs import (AnimationFrames, ProbeCSV, SnapshotSeries, animate, animation_problem, finite_rows,
                      make_summary, plot_probes, vtk_available, write_summary)
from .scene import NoWaves
from .theory import G, RHO_WATER
from .throughput import record_from_run

COMPLETED, INTERRUPTED, DIVERGED = "completed", "interrupted", "diverged"
#: the files of a run's folder that a run writes, and replaces when it completes or gets further than
#: the run it finds there (an earlier run's plot or snapshots never stay beside new data)
OWNED_FILES = ("probes.csv", "probes.json", "summary.json", "probes.png")
#: the snapshots a run writes into its folder's ``vtk/`` (other files there are left alone)
SNAPSHOT_FOLDER = "vtk"
OWNED_SNAPSHOTS = ("particles_*.vtu", "particles_*.vtk", "particles.pvd")
#: where a run writes while its folder holds an earlier run (see :func:`run_planned`)
INCOMPLETE = "incomplete"
#: a run keeps its measured throughput for the next plan only when it timed at least this many
#: particle-steps after its first (compiling) chunk: a second or two of a 2-core machine
MIN_TIMED_PARTICLE_STEPS = 2e6


def output_problem(out) -> Optional[str]:
    """Why ``out`` cannot be a run's output folder (empty, a file, unwritable, a link where the run
    writes its outputs), or None.

    Creates nothing: the folder is made once the model is built."""
    if out is None or str(out) == "":
        return "the output folder is empty: name a folder (--out DIR)"
    out = Path(out)
    if out.exists() and not out.is_dir():
        return f"{out}: exists and is not a folder"
    base = out
    while not base.exists():
        if base.parent == base:
            break
        base = base.parent
    if not base.is_dir():
        return f"{out}: {base} is a file, so no folder can be made there"
    if out.is_dir():
        for name in (*OWNED_FILES, SNAPSHOT_FOLDER, INCOMPLETE):
            if (out / name).is_symlink():
                return (f"{out / name}: is a symbolic link; a run writes and replaces its outputs there and "
                        "follows no link: remove the link or choose another --out")
        for folder in (out / SNAPSHOT_FOLDER, out / INCOMPLETE, out / INCOMPLETE / SNAPSHOT_FOLDER):
            if folder.is_dir():
                for f in _owned_in(folder, OWNED_SNAPSHOTS if folder.name == SNAPSHOT_FOLDER else OWNED_FILES):
                    if f.is_symlink():
                        return f"{f}: is a symbolic link; a run replaces this file and follows no link"
        if (out / INCOMPLETE).exists() and not (out / INCOMPLETE).is_dir():
            return f"{out / INCOMPLETE}: exists and is not a folder (a run writes there while {out} holds an earlier run)"
    try:  # root passes every permission check: try it
        fd, tmp = tempfile.mkstemp(prefix=".wavegym-write-test.", dir=base)
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        return f"{out}: cannot write in {base} ({e.strerror or e})"
    return None


def _owned_in(folder: Path, patterns) -> list[Path]:
    """The files of ``folder`` whose names a run owns (exact names or glob patterns)."""
    out = []
    for pattern in patterns:
        out.extend(sorted(folder.glob(pattern)))
    return out


def holds_run(folder: Path) -> bool:
    """Whether ``folder`` holds outputs of an earlier run."""
    folder = Path(folder)
    return (any((folder / name).exists() for name in OWNED_FILES)
            or bool((folder / SNAPSHOT_FOLDER).is_dir() and _owned_in(folder / SNAPSHOT_FOLDER, OWNED_SNAPSHOTS)))


def simulated_extent(folder: Path) -> float:
    """How far (simulated s) the run in ``folder`` got: the later of its summary's time and its
    probes.csv's last row (a run killed outright leaves a summary that still says 0), else 0."""
    import json

    folder = Path(folder)
    extent = 0.0
    try:
        v = json.loads((folder / "summary.json").read_text(encoding="utf-8")).get("simulated_time")
        if isinstance(v, (int, float)) and math.isfinite(v):
            extent = float(v)
    except (OSError, ValueError, AttributeError):
        pass
    try:
        with (folder / "probes.csv").open("rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 4096))
            last = f.read().decode("utf-8", "replace").strip().splitlines()[-1]
        t = float(last.split(",")[0])
        if math.isfinite(t):
            extent = max(extent, t)
    except (OSError, ValueError, IndexError):
        pass
    return extent


def _move_owned(src: Path, dst: Path) -> None:
    """Move a run's own files (and its snapshots) from folder ``src`` into folder ``dst``; other files stay."""
    dst.mkdir(parents=True, exist_ok=True)
    for f in _owned_in(src, OWNED_FILES):
        os.replace(f, dst / f.name)
    vtk = src / SNAPSHOT_FOLDER
    if vtk.is_dir() and not vtk.is_symlink():
        snaps = _owned_in(vtk, OWNED_SNAPSHOTS)
        if snaps:
            (dst / SNAPSHOT_FOLDER).mkdir(exist_ok=True)
        for f in snaps:
            os.replace(f, dst / SNAPSHOT_FOLDER / f.name)
        try:
            vtk.rmdir()  # only if nothing else is in it
        except OSError:
            pass


def preflight(out, *, vtk_every=None, animation=None) -> None:
    """Check what a run will write before anything is computed; :class:`SceneError` with one line."""
    problem = output_problem(out)
    if problem is None and vtk_every:
        problem = vtk_available()
    if problem is None and animation is not None:
        problem = animation_problem(animation)
        if problem is None:
            problem = output_problem(Path(animation).parent if str(Path(animation).parent) else ".")
    if problem:
        raise SceneError(problem)


@dataclass
class RunResult:
    """How a run ended and what it left."""

    #: "completed", "interrupted" (Ctrl-C) or "diverged"
    status: str
    #: the finite samples recorded: times (s) and one column per probe (SI units)
    t: np.ndarray
    values: np.ndarray
    steps: int
    particles: int
    wall_seconds: float
    csv_path: Path
    summary_path: Path
    #: files written besides the two above (None: not written)
    plot_path: Optional[Path] = None
    vtk_dir: Optional[Path] = None
    n_vtk: int = 0
    animation: Optional[Path] = None
    #: the solver's reason and where it stopped, for a diverged run
    diverged: Optional[str] = None
    diverged_at: Optional[dict] = None
    #: what the run could not do as asked (no plot without matplotlib, ...)
    notes: list = field(default_factory=list)
    #: the signal that interrupted the run ("SIGINT", "SIGTERM"), if one did
    signal: Optional[str] = None

    @property
    def exit_code(self) -> int:
        """The exit status of ``wavegym run`` for this ending."""
        return {COMPLETED: EXIT_OK, INTERRUPTED: EXIT_INTERRUPTED, DIVERGED: EXIT_DIVERGED}[self.status]

    @property
    def simulated_time(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def report(self) -> list[str]:
        """The files written, one line each, as ``wavegym run`` prints them."""
        lines = [f"probes:  {self.csv_path} ({len(self.t)} samples to t = {self.simulated_time:.2f} s)",
                 f"summary: {self.summary_path}"]
        if self.plot_path is not None:
            lines.append(f"plot:    {self.plot_path}")
        if self.n_vtk:
            lines.append(f"vtk:     {self.vtk_dir}/particles.pvd ({self.n_vtk} snapshots, .vtu)")
        if self.animation is not None:
            lines.append(f"animation: {self.animation}")
        return lines


class Progress:
    """One line on stderr: simulated time, steps, particle-steps/s, ETA.

    Rewritten in place on a terminal; on a pipe (logs, tests) a line every 10 s.
    """

    def __init__(self, duration: float, particles: int, enabled: bool = True):
        self.duration = duration
        self.particles = particles
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.last_print = -math.inf
        self.dirty = False
        self.restart(0.0, 0)

    def restart(self, t: float, steps: int) -> None:
        """Measure rates from here on (after settling and the first, compiling, chunk)."""
        self.mark = (time.perf_counter(), t, steps)

    def update(self, t: float, steps: int, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and not self.tty and now - self.last_print < 10.0:
            return
        wall0, t0, steps0 = self.mark
        wall = max(now - wall0, 1e-9)
        rate = self.particles * (steps - steps0) / wall
        eta = (self.duration - t) * wall / (t - t0) if t > t0 else math.inf
        t = max(t, 0.0)  # the settle runs before t = 0 and has its own line
        line = (f"t = {t:7.2f} / {self.duration:.2f} s  {100 * t / self.duration:5.1f} %  steps {steps:,}  "
                + (f"{rate:.3g} particle-steps/s  " if self.particles else "")
                + f"ETA {_clock(eta)}")
        if self.tty:
            sys.stderr.write("\r" + line + "\033[K")
            self.dirty = True
        else:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()
        self.last_print = now

    def note(self, text: str) -> None:
        if not self.enabled:
            return
        self.finish()
        sys.stderr.write(text + "\n")
        sys.stderr.flush()

    def finish(self) -> None:
        if self.dirty:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self.dirty = False

    @contextmanager
    def settling(self, model, settle_time: float, every: Optional[float] = None):
        """A line every ``every`` s (1 s on a terminal, 10 s on a pipe) while ``model`` settles:
        the settle's simulated seconds done (the model's clock runs from -settle_time to 0)."""
        if not self.enabled or settle_time <= 0:
            yield
            return
        every = every if every is not None else (1.0 if self.tty else 10.0)
        stop = threading.Event()
        wall0 = time.perf_counter()

        def tick():
            while not stop.wait(every):
                done = min(max(settle_time + float(model.time), 0.0), settle_time)
                line = (f"settling: {done:5.2f} / {settle_time:g} s  {100 * done / settle_time:5.1f} %  "
                        f"elapsed {_clock(time.perf_counter() - wall0)}")
                if self.tty:
                    sys.stderr.write("\r" + line + "\033[K")
                    self.dirty = True
                else:
                    sys.stderr.write(line + "\n")
                sys.stderr.flush()

        thread = threading.Thread(target=tick, name="wavegym-settle-progress", daemon=True)
        thread.start()
        try:
            yield
        finally:
            stop.set()
            thread.join()
            self.finish()


def _clock(s: float) -> str:
    if not math.isfinite(s):
        return "--"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m{sec:02d}s" if h else f"{m}m{sec:02d}s"


def linear_theory(scene, duration: float):
    """The linear tier's record of the same scene, for the plot's overlay (None if unavailable)."""
    try:
        from .models.linear import LinearTank

        ref = LinearTank(scene.probes, scene.depth, output_dt=scene.output.dt, motion=scene.motion())
        ref.advance(duration)
        return ref.samples()
    except ImportError:
        return None


def run_planned(scene, plan, out, *, vtk_every: Optional[float] = None, animation: Optional[Path] = None,
                animate_every: float = 0.1, plot: bool = True, quiet: bool = False, force: bool = False,
                draw: Optional[Callable] = None, summarise: Optional[Callable] = None) -> RunResult:
    """Run ``plan``'s model of ``scene`` to ``plan.duration`` and write probes.csv, summary.json
    (and probes.png, particle snapshots every ``vtk_every`` s, an ``animation``) to ``out``.

    Before anything is built: a plan the planner refused (memory, time; see
    :meth:`~wavegym.plan.Plan.check_feasible`) unless ``force``, an output folder
    that cannot be written (or holds a link where a run writes), a missing snapshot
    writer or an animation format that cannot be written raise
    :class:`~wavegym.errors.SceneError`, as does a model that cannot be built.

    Nothing a user has is lost: where ``out`` holds an earlier run, this run writes into
    ``out/incomplete`` and, when it ends, replaces the earlier run's files with its own if it
    completed or got further (simulated time); otherwise the earlier run stays and this
    one's files stay in ``out/incomplete``.  Other files in ``out`` are never touched, and the
    animation file is written only when it is whole.  Ctrl-C (and SIGTERM where
    :func:`terminate_as_interrupt` is in force) and divergence end the run early with the status
    saying so, in whichever phase (settle, run, plot) they come; summary.json is written last and
    lists exactly the outputs that exist.

    The model advances to stops on its sampling grid, so the numbers do not depend on how the
    run is cut into chunks (wall-clock time, snapshots, progress).
    ``summarise(t, values) -> dict``: more summary fields; ``draw(path, t, values, summary)``:
    draws the plot instead of the default one.
    """
    plan.check_feasible(force)
    preflight(out, vtk_every=vtk_every, animation=animation)
    return _Run(scene, plan, Path(out), vtk_every, animation, animate_every, plot, quiet, draw,
                summarise).execute()


def on_grid(t: float, dt: float) -> float:
    """The first sample time k dt at or after ``t`` (the model's own times: k * dt)."""
    k = math.ceil(t / dt - 1e-6)
    return k * dt


class _Run:
    def __init__(self, scene, plan, out: Path, vtk_every, animation, animate_every, plot, quiet, draw, summarise):
        self.scene, self.plan, self.out = scene, plan, out
        self.vtk_every, self.animation, self.animate_every = vtk_every, animation, animate_every
        self.plot, self.quiet, self.draw, self.summarise = plot, quiet, draw, summarise
        self.notes: list[str] = []
        self.signal: Optional[str] = None
        self.interrupted_in: Optional[str] = None
        self.work = out

    def _prepare_folder(self) -> Optional[float]:
        """Make the folder; where it holds an earlier run, write into ``incomplete/`` (cleared of an
        earlier incomplete run's files).  Returns how far the earlier run got, or None."""
        self.out.mkdir(parents=True, exist_ok=True)
        if not holds_run(self.out):
            return None
        self.work = self.out / INCOMPLETE
        if self.work.is_dir():
            _clear_owned(self.work)
        self.work.mkdir(exist_ok=True)
        return simulated_extent(self.out)

    def _settle_outputs(self, status: str, simulated: float, earlier: Optional[float]) -> None:
        """Put this run's files in place of the earlier run's where it has something to show."""
        if self.work == self.out:
            return
        if status == COMPLETED or simulated > earlier + 1e-9:
            trash = Path(tempfile.mkdtemp(prefix=".wavegym-replaced.", dir=self.out))
            _move_owned(self.out, trash)
            _move_owned(self.work, self.out)
            shutil.rmtree(trash, ignore_errors=True)  # only the earlier run's own files were moved there
            try:
                self.work.rmdir()
            except OSError:
                pass
            self.work = self.out
        else:
            self.notes.append(f"{self.out} holds an earlier run that got as far (t = {earlier:.4g} s): it is "
                              f"kept, and this run's outputs are in {self.work}")

    def execute(self) -> RunResult:
        scene, plan = self.scene, self.plan
        try:
            model = planner.build_model(plan, scene)
        except ValueError as e:  # e.g. a backend this build of the solver does not have
            raise SceneError(f"cannot build the {plan.tier} model: {e}") from e
        earlier = self._prepare_folder()
        progress = Progress(plan.duration, model.n_particles, enabled=not self.quiet)
        if earlier is not None:
            progress.note(f"{self.out} holds an earlier run: this one writes to {self.work} and replaces it "
                          "when it completes or gets further")
        has_particles = hasattr(model, "particles")
        if (self.vtk_every or self.animation) and not has_particles:
            self.notes.append(f"the {plan.tier} tier has no particles; --vtk-every/--animate are ignored")
        frames = AnimationFrames() if self.animation and has_particles else None
        series = SnapshotSeries(self.work / SNAPSHOT_FOLDER)
        dt_out = float(getattr(model, "output_dt", scene.output.dt))

        wall0 = time.perf_counter()
        self._cpu0 = time.process_time()
        status, diverged, diverged_at = "running", None, None
        cfg = getattr(model, "config", None)
        csv = ProbeCSV(self.work / "probes.csv", scene.probes, depth=scene.depth,
                       rho=cfg.rho0 if cfg is not None else getattr(model, "rho", RHO_WATER),
                       g=cfg.gravity if cfg is not None else getattr(model, "g", G),
                       motion=getattr(model, "motion", None))
        written = 0
        self._write_summary(model, [], [], 0.0, status, None, None)

        def flush_samples() -> None:
            nonlocal written
            t, v = model.samples()
            good = finite_rows(t, v)
            if good > written:
                csv.write(t[written:good], v[written:good])
                written = good

        def events_due(t: float) -> None:
            if self.vtk_every and has_particles and t >= on_grid(len(series) * self.vtk_every, dt_out) - 1e-9:
                series.add(t, model.particles())
            if frames is not None and t >= on_grid(len(frames) * self.animate_every, dt_out) - 1e-9:
                frames.add(t, model.particles())

        def next_stop(t: float, chunk: float) -> float:
            # every stop on the sampling grid: where the run is cut changes no number
            stops = [on_grid(t + chunk, dt_out)]
            if self.vtk_every and has_particles:
                stops.append(on_grid(len(series) * self.vtk_every, dt_out))
            if frames is not None:
                stops.append(on_grid(len(frames) * self.animate_every, dt_out))
            return min(plan.duration, min(s for s in stops if s > t + 1e-9))

        try:
            try:
                if getattr(model, "settled", True) is False and hasattr(model, "settle"):
                    if getattr(model, "settled_state_cached", lambda: False)():
                        progress.note("settled still water from the cache")
                    else:
                        progress.note(f"settling still water for {plan.settle_time:g} s "
                                      "(a settled state is cached for the next run) ...")
                    with progress.settling(model, plan.settle_time):
                        model.settle()
                events_due(model.time)
                chunk = max(dt_out, min(0.1, plan.duration))
                first = True
                while model.time < plan.duration - 1e-9:
                    t_chunk, wall_chunk = model.time, time.perf_counter()
                    model.advance(next_stop(model.time, chunk))
                    flush_samples()
                    events_due(model.time)
                    if first:  # the first chunk pays for compiling the kernels: keep it out of the rates
                        progress.restart(model.time, model.steps)
                        rate_from = (time.perf_counter(), model.steps)
                        first = False
                    progress.update(model.time, model.steps)
                    # about a second of wall time per chunk (a live progress line, little overhead); the
                    # stops stay on the sampling grid, so this sizing changes no number
                    spent = time.perf_counter() - wall_chunk
                    advanced = model.time - t_chunk
                    if advanced > 0:
                        chunk = min(max(dt_out, advanced * 1.0 / max(spent, 1e-3)), 4 * chunk, plan.duration)
                status = COMPLETED
                if not first:
                    self._measured_throughput(model, *rate_from)
            except KeyboardInterrupt as e:
                status, self.signal = INTERRUPTED, signal_name(e)
                self.interrupted_in = "settle" if model.time < 0 or not getattr(model, "settled", True) else "run"
            except SimulationDiverged as e:
                status, diverged, diverged_at = DIVERGED, e.reason, {"step": e.step, "time": e.time}
            # the records are written whole: a second Ctrl-C or SIGTERM waits until they are
            with signals_held():
                try:
                    flush_samples()
                finally:
                    csv.close()
                progress.update(max(model.time, 0.0), model.steps, force=True)
                progress.finish()
                wall = time.perf_counter() - wall0
                t, v = model.samples()
                good = finite_rows(t, v)
                t, v = t[:good], v[:good]
                self._write_summary(model, t, v, wall, status, diverged, diverged_at, n_vtk=len(series))
        finally:
            csv.close()
        extra = {}
        plot_path = animation = None
        try:  # what is drawn after the last sample: a signal here ends the drawing, not the record
            if self.summarise is not None:
                extra = dict(self.summarise(t, v))
            if self.plot and len(t) > 1:
                try:
                    plot_path = self._plot(t, v, extra)
                except ImportError as e:
                    self.notes.append(f"no plot ({e}); pip install 'wavegym[plots]'")
            if frames is not None and len(frames) > 1:
                try:
                    animation = animate(self.animation, frames, scene.depth, title=scene.name)
                except ValueError as e:
                    self.notes.append(f"no animation: {e}")
        except KeyboardInterrupt as e:
            if status != INTERRUPTED:
                status, self.signal, self.interrupted_in = INTERRUPTED, signal_name(e), "plot"
        with signals_held():
            self._write_summary(model, t, v, wall, status, diverged, diverged_at, n_vtk=len(series),
                                plot=plot_path, animation=animation, extra=extra)
            self._settle_outputs(status, float(t[-1]) if len(t) else 0.0, earlier)
        where = self.work
        return RunResult(status=status, t=t, values=v, steps=model.steps, particles=model.n_particles,
                         wall_seconds=wall, csv_path=where / "probes.csv", summary_path=where / "summary.json",
                         plot_path=where / plot_path.name if plot_path is not None else None,
                         vtk_dir=where / SNAPSHOT_FOLDER if len(series) else None, n_vtk=len(series),
                         animation=animation, diverged=diverged, diverged_at=diverged_at, notes=self.notes,
                         signal=self.signal)

    def _write_summary(self, model, t, v, wall, status, diverged, diverged_at, n_vtk: int = 0,
                       plot: Optional[Path] = None, animation: Optional[Path] = None,
                       extra: Optional[dict] = None) -> None:
        """summary.json: "running" while the run goes, then how it ended, with the outputs that exist."""
        fields = {"status": status, "diverged_at": diverged_at, "outputs": {
            "probes_csv": "probes.csv", "probes_columns": "probes.json",
            "plot": plot.name if plot is not None else None,
            "vtk_series": f"{SNAPSHOT_FOLDER}/particles.pvd" if n_vtk else None, "vtk_snapshots": n_vtk,
            "animation": str(animation) if animation is not None else None}}
        if status == INTERRUPTED:
            fields["interrupted"] = {"signal": self.signal, "phase": self.interrupted_in,
                                     "simulated_time": float(t[-1]) if len(t) else 0.0}
        if hasattr(model, "config"):
            fields["particles_actual"] = model.n_particles
        if hasattr(model, "max_density_variation"):  # what the weak compressibility reached, and what it said
            fields["max_density_variation"] = float(model.max_density_variation)
            fields["solver_warnings"] = list(getattr(model, "warnings", []))
        fields["probe_models"] = self.plan.probe_models
        if self.plan.window is not None:
            fields["window"] = {**self.plan.window.to_dict(), "sph_start": getattr(model, "sph_start", None)}
        fields.update(extra or {})
        summary = make_summary(self.scene, self.plan, t=t, values=v, wall_seconds=wall, steps=model.steps,
                               particles=model.n_particles, stopped_early=status != COMPLETED,
                               diverged=diverged, model=self.plan.tier, extra=fields,
                               cpu_seconds=time.process_time() - self._cpu0)
        write_summary(self.work / "summary.json", summary)

    def _measured_throughput(self, model, wall0: float, steps0: int) -> None:
        """Keep what this SPH run on the CPU measured of the machine, in the benchmark's units, for the
        next plan's cost (never over a benchmark's figure; runs too short to time are not kept)."""
        plan = self.plan
        steps = model.steps - steps0
        wall = time.perf_counter() - wall0
        if plan.tier != "sph" or plan.backend != "cpu" or not plan.est_steps or not plan.throughput:
            return
        if steps * model.n_particles < MIN_TIMED_PARTICLE_STEPS or wall <= 0:
            return
        # the plan's seconds per step at its throughput, against the seconds per step this run took
        planned = plan.est_seconds / plan.est_steps
        import numba

        record_from_run("cpu", plan.throughput * planned / (wall / steps), numba.get_num_threads(),
                        self.scene.name)

    def _plot(self, t, v, extra) -> Path:
        path = self.work / "probes.png"
        if self.draw is not None:
            self.draw(path, t, v, extra)
            return path
        theory = None
        if self.plan.tier != "linear" and not isinstance(self.scene.waves, NoWaves):
            theory = linear_theory(self.scene, float(t[-1]))
        plot_probes(path, t, v, self.scene.probes, theory=theory,
                    title=f"{self.scene.name}: {self.plan.tier} tier"
                          + (f", dp = {self.plan.dp * 1e3:.3g} mm" if self.plan.dp else ""),
                    windows=self.plan.steady_windows, label=self.plan.tier)
        return path


def _clear_owned(folder: Path) -> None:
    """Remove a run's own files (and snapshots) from ``folder``; nothing else."""
    for f in _owned_in(folder, OWNED_FILES):
        f.unlink(missing_ok=True)
    vtk = folder / SNAPSHOT_FOLDER
    if vtk.is_dir() and not vtk.is_symlink():
        for f in _owned_in(vtk, OWNED_SNAPSHOTS):
            f.unlink(missing_ok=True)
        try:
            vtk.rmdir()
        except OSError:
            pass
