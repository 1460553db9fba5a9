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
import signal
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from . import plan as planner
from .errors import EXIT_DIVERGED, EXIT_INTERRUPTED, EXIT_OK, SceneError, SimulationDiverged
from .outputs import (AnimationFrames, ProbeCSV, SnapshotSeries, animate, animation_problem, finite_rows,
                      make_summary, plot_probes, vtk_available, write_summary)
from .scene import NoWaves

COMPLETED, INTERRUPTED, DIVERGED = "completed", "interrupted", "diverged"
#: files of a run's folder that a new run replaces or, when it does not write them, removes
#: (so that a rerun never leaves the previous run's plot or snapshots beside its data)
OWNED_FILES = ("probes.csv", "probes.json", "summary.json", "probes.png")
OWNED_SNAPSHOTS = ("particles_*.vtu", "particles_*.vtk", "particles.pvd")


class Terminated(KeyboardInterrupt):
    """SIGTERM (``timeout``, Slurm, ``docker stop``) raised as an interrupt, so a run ends as on Ctrl-C."""

    signal_name = "SIGTERM"


@contextmanager
def terminate_as_interrupt():
    """While inside, SIGTERM raises :class:`Terminated`; the previous handler is restored after.
    Only in the main thread (signal handlers live there); elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextmanager
def signals_deferred():
    """SIGINT and SIGTERM held back while the outputs are written (so they are whole), then
    delivered to the handlers that were in place.  Main thread only."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    wanted = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, lambda signum, frame: pending.append(signum)) for s in wanted}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        for s in dict.fromkeys(pending):
            signal.raise_signal(s)


def output_problem(out) -> Optional[str]:
    """Why ``out`` cannot be a run's output folder (empty, a file, unwritable), or None.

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
    try:  # root passes every permission check: try it
        fd, tmp = tempfile.mkstemp(prefix=".wavegym-write-test.", dir=base)
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        return f"{out}: cannot write in {base} ({e.strerror or e})"
    return None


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
                animate_every: float = 0.1, plot: bool = True, quiet: bool = False, force: bool = False) -> RunResult:
    """Run ``plan``'s model of ``scene`` to ``plan.duration`` and write probes.csv, summary.json
    (and probes.png, particle snapshots every ``vtk_every`` s, an ``animation``) to ``out``.

    Before anything is built: a plan the planner refused (memory, time; see
    :meth:`~wavegym.plan.Plan.check_feasible`) unless ``force``, an output folder
    that cannot be written, a missing snapshot writer or an animation format
    that cannot be written raise :class:`~wavegym.errors.SceneError`, as does a
    model that cannot be built.  The folder is made once the model is built;
    outputs of an earlier run there that this run does not write are removed.
    Ctrl-C (and SIGTERM where :func:`terminate_as_interrupt` is in force) and
    divergence end the run early with the status saying so.
    """
    plan.check_feasible(force)
    preflight(out, vtk_every=vtk_every, animation=animation)
    return _Run(scene, plan, Path(out), vtk_every, animation, animate_every, plot, quiet).execute()


class _Run:
    def __init__(self, scene, plan, out: Path, vtk_every, animation, animate_every, plot, quiet):
        self.scene, self.plan, self.out = scene, plan, out
        self.vtk_every, self.animation, self.animate_every = vtk_every, animation, animate_every
        self.plot, self.quiet = plot, quiet
        self.csv_path = out / "probes.csv"
        self.summary_path = out / "summary.json"
        self.notes: list[str] = []
        self.signal: Optional[str] = None

    def _clear_previous(self) -> None:
        """Remove what an earlier run left here that this run owns (it writes its own)."""
        for name in OWNED_FILES:
            (self.out / name).unlink(missing_ok=True)
        vtk = self.out / "vtk"
        if vtk.is_dir():
            for pattern in OWNED_SNAPSHOTS:
                for f in vtk.glob(pattern):
                    f.unlink(missing_ok=True)
            try:
                vtk.rmdir()  # only if nothing else is in it
            except OSError:
                pass
        if self.animation is not None:
            Path(self.animation).unlink(missing_ok=True)

    def execute(self) -> RunResult:
        scene, plan = self.scene, self.plan
        try:
            model = planner.build_model(plan, scene)
        except ValueError as e:  # e.g. a backend this build of the solver does not have
            raise SceneError(f"cannot build the {plan.tier} model: {e}") from e
        self.out.mkdir(parents=True, exist_ok=True)
        self._clear_previous()
        has_particles = hasattr(model, "particles")
        if (self.vtk_every or self.animation) and not has_particles:
            self.notes.append(f"the {plan.tier} tier has no particles; --vtk-every/--animate are ignored")
        frames = AnimationFrames() if self.animation and has_particles else None
        vtk_dir = self.out / "vtk"
        series = SnapshotSeries(vtk_dir)

        progress = Progress(plan.duration, model.n_particles, enabled=not self.quiet)
        wall0 = time.perf_counter()
        self._cpu0 = time.process_time()
        status, diverged, diverged_at = "running", None, None
        cfg = getattr(model, "config", None)
        csv = ProbeCSV(self.csv_path, scene.probes, depth=scene.depth,
                       rho=cfg.rho0 if cfg is not None else getattr(model, "rho", 1000.0),
                       g=cfg.gravity if cfg is not None else getattr(model, "g", 9.81),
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
            if self.vtk_every and has_particles and t >= len(series) * self.vtk_every - 1e-9:
                series.add(t, model.particles())
            if frames is not None and t >= len(frames) * self.animate_every - 1e-9:
                frames.add(t, model.particles())

        def next_stop(t: float, chunk: float) -> float:
            stops = [plan.duration, t + chunk]
            if self.vtk_every and has_particles:
                stops.append(len(series) * self.vtk_every)
            if frames is not None:
                stops.append(len(frames) * self.animate_every)
            return min(s for s in stops if s > t + 1e-9)

        try:
            try:
                if getattr(model, "settled", True) is False and hasattr(model, "settle"):
                    progress.note(f"settling still water for {plan.settle_time:g} s "
                                  "(a settled state is cached for the next run) ...")
                    with progress.settling(model, plan.settle_time):
                        model.settle()
                events_due(model.time)
                chunk = max(scene.output.dt, min(0.1, plan.duration))
                first = True
                while model.time < plan.duration - 1e-9:
                    t_chunk, wall_chunk = model.time, time.perf_counter()
                    model.advance(next_stop(model.time, chunk))
                    flush_samples()
                    events_due(model.time)
                    if first:  # the first chunk pays for compiling the kernels: keep it out of the rates
                        progress.restart(model.time, model.steps)
                        first = False
                    progress.update(model.time, model.steps)
                    # aim at about a second of wall time per chunk: a live progress line, little overhead
                    spent = time.perf_counter() - wall_chunk
                    advanced = model.time - t_chunk
                    if advanced > 0:
                        chunk = min(max(scene.output.dt, advanced * 1.0 / max(spent, 1e-3)), 4 * chunk,
                                    plan.duration)
                status = COMPLETED
            except KeyboardInterrupt as e:
                status = INTERRUPTED
                self.signal = getattr(e, "signal_name", "SIGINT")
            except SimulationDiverged as e:
                status, diverged, diverged_at = DIVERGED, e.reason, {"step": e.step, "time": e.time}
            # the records are written whole: a second Ctrl-C or SIGTERM waits until they are
            with signals_deferred():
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
        result = RunResult(status=status, t=t, values=v, steps=model.steps, particles=model.n_particles,
                           wall_seconds=wall, csv_path=self.csv_path, summary_path=self.summary_path,
                           vtk_dir=vtk_dir if len(series) else None, n_vtk=len(series), diverged=diverged,
                           diverged_at=diverged_at, notes=self.notes, signal=self.signal)
        if self.plot and len(t) > 1:
            try:
                result.plot_path = self._plot(t, v)
            except ImportError as e:
                self.notes.append(f"no plot ({e}); pip install 'wavegym[plots]'")
        if frames is not None and len(frames) > 1:
            try:
                result.animation = animate(self.animation, frames, scene.depth, title=scene.name)
            except ValueError as e:
                self.notes.append(f"no animation: {e}")
        if result.plot_path is not None or result.animation is not None:
            with signals_deferred():
                self._write_summary(model, t, v, wall, status, diverged, diverged_at, n_vtk=len(series),
                                    plot=result.plot_path, animation=result.animation)
        return result

    def _write_summary(self, model, t, v, wall, status, diverged, diverged_at, n_vtk: int = 0,
                       plot: Optional[Path] = None, animation: Optional[Path] = None) -> None:
        """summary.json: "running" while the run goes, then how it ended, with the outputs written so far."""
        extra = {"status": status, "diverged_at": diverged_at, "outputs": {
            "probes_csv": self.csv_path.name, "probes_columns": self.csv_path.with_suffix(".json").name,
            "plot": plot.name if plot is not None else None,
            "vtk_series": "vtk/particles.pvd" if n_vtk else None, "vtk_snapshots": n_vtk,
            "animation": str(animation) if animation is not None else None}}
        if status == INTERRUPTED:
            extra["interrupted"] = {"signal": self.signal, "simulated_time": float(t[-1]) if len(t) else 0.0}
        if hasattr(model, "config"):
            extra["particles_actual"] = model.n_particles
        extra["probe_models"] = self.plan.probe_models
        if self.plan.window is not None:
            extra["window"] = {**self.plan.window.to_dict(), "sph_start": getattr(model, "sph_start", None)}
        summary = make_summary(self.scene, self.plan, t=t, values=v, wall_seconds=wall, steps=model.steps,
                               particles=model.n_particles, stopped_early=status != COMPLETED,
                               diverged=diverged, model=self.plan.tier, extra=extra,
                               cpu_seconds=time.process_time() - self._cpu0)
        write_summary(self.summary_path, summary)

    def _plot(self, t, v) -> Path:
        theory = None
        if self.plan.tier != "linear" and not isinstance(self.scene.waves, NoWaves):
            theory = linear_theory(self.scene, float(t[-1]))
        path = self.out / "probes.png"
        plot_probes(path, t, v, self.scene.probes, theory=theory,
                    title=f"{self.scene.name}: {self.plan.tier} tier"
                          + (f", dp = {self.plan.dp * 1e3:.3g} mm" if self.plan.dp else ""),
                    windows=self.plan.steady_windows, label=self.plan.tier)
        return path
