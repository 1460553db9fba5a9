"""The ``wavegym`` command line.

Every subcommand is a pair of small functions (one adds its arguments, one runs
it and returns the exit code) registered in :data:`SUBCOMMANDS`.  To add one,
append a :class:`Subcommand`; either function may be given as a
``"module:function"`` string so that its module is imported only when that
subcommand is used.  Heavy modules (numba, matplotlib, the solver) are imported
inside the subcommands, never at the top of this file, so ``wavegym --help``
and ``wavegym plan`` stay fast.

Exit codes: 0 done, 2 a bad scene or argument, 3 the simulation diverged,
130 interrupted (Ctrl-C).
"""
from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Union

EXIT_OK, EXIT_USAGE, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 2, 3, 130


@dataclass(frozen=True)
class Subcommand:
    help: str
    #: adds the subcommand's arguments to its parser
    configure: Union[Callable[[argparse.ArgumentParser], None], str]
    #: runs it and returns the exit code
    run: Union[Callable[[argparse.Namespace], int], str]
    description: str = ""


def _resolve(fn):
    if callable(fn):
        return fn
    module, _, attr = fn.partition(":")
    return getattr(importlib.import_module(module), attr)


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def _add_model_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", nargs="?", default=None,
                   help="a scene file (.toml) or the name of a shipped scene (see `wavegym scenes`); "
                        "omitted: the embedded default scene")
    p.add_argument("--model", choices=("sph", "linear", "auto"), default="sph",
                   help="model tier: SPH, linear wave-maker theory, or auto (linear where the scene is linear "
                        "enough, SPH otherwise); default sph")
    p.add_argument("--dp", type=_positive_float, default=None, metavar="M",
                   help="particle spacing in m (default: the planner's, from the wave height and depth)")
    p.add_argument("--duration", type=_positive_float, default=None, metavar="S",
                   help="simulated seconds after the piston starts (default: ramp + front arrival + steady cycles)")
    p.add_argument("--backend", choices=("cpu", "cuda", "auto"), default="cpu",
                   help="where the SPH tier runs; default cpu")


# --- wavegym plan ----------------------------------------------------------------------
def _configure_plan(p: argparse.ArgumentParser) -> None:
    _add_model_arguments(p)
    p.add_argument("--json", action="store_true",
                   help="print the plan as JSON (tier, dp, domain_length, damping_length, duration, particles, "
                        "est_seconds, ...) instead of text")


def _cmd_plan(args: argparse.Namespace) -> int:
    from .outputs import _jsonable
    from .plan import plan
    from .scene import load_scene

    scene = load_scene(args.scene)
    p = plan(scene, model=args.model, dp=args.dp, duration=args.duration, backend=args.backend)
    if args.json:
        print(json.dumps(_jsonable(p.to_dict()), indent=2))
    else:
        print(p.describe())
    return EXIT_OK


# --- wavegym scenes --------------------------------------------------------------------
def _configure_scenes(p: argparse.ArgumentParser) -> None:
    p.add_argument("--verbose", "-v", action="store_true", help="also print each scene's description")


def _cmd_scenes(args: argparse.Namespace) -> int:
    from .scene import list_scenes, load_scene

    for name in list_scenes():
        if args.verbose:
            print(f"{name:36s} {load_scene(name).description}")
        else:
            print(name)
    return EXIT_OK


# --- wavegym run -----------------------------------------------------------------------
def _configure_run(p: argparse.ArgumentParser) -> None:
    _add_model_arguments(p)
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default runs/<scene name>): probes.csv, summary.json, probes.png")
    p.add_argument("--vtk-every", type=_positive_float, default=None, metavar="S",
                   help="write particle snapshots (legacy VTK, for ParaView) every S simulated seconds")
    p.add_argument("--animate", type=Path, default=None, metavar="FILE",
                   help="write an animation of the particles (.gif, or .mp4 with ffmpeg)")
    p.add_argument("--animate-every", type=_positive_float, default=0.1, metavar="S",
                   help="simulated seconds between animation frames (default 0.1)")
    p.add_argument("--no-plot", action="store_true", help="skip probes.png")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress line")


class _Progress:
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


def _clock(s: float) -> str:
    if not math.isfinite(s):
        return "--"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m{sec:02d}s" if h else f"{m}m{sec:02d}s"


def _linear_theory(scene, duration: float):
    """The linear tier's record of the same scene, for the plot's overlay (None if unavailable)."""
    try:
        from .models.linear import LinearTank

        ref = LinearTank(scene.probes, scene.depth, output_dt=scene.output.dt, motion=scene.motion())
        ref.advance(duration)
        return ref.samples()
    except ImportError:
        return None


def _cmd_run(args: argparse.Namespace) -> int:
    from .plan import plan
    from .scene import load_scene

    scene = load_scene(args.scene)
    p = plan(scene, model=args.model, dp=args.dp, duration=args.duration, backend=args.backend)
    print(p.describe(), flush=True)
    out = args.out if args.out is not None else Path("runs") / scene.name
    return RunSession(scene, p, out, vtk_every=args.vtk_every, animation=args.animate,
                      animate_every=args.animate_every, plot=not args.no_plot, quiet=args.quiet).execute()


class RunSession:
    """Runs a planned model in chunks and keeps its outputs current, so that an
    interruption or a divergence leaves a consistent probes.csv and summary.json."""

    def __init__(self, scene, plan, out: Path, vtk_every: Optional[float] = None, animation: Optional[Path] = None,
                 animate_every: float = 0.1, plot: bool = True, quiet: bool = False):
        self.scene, self.plan, self.out = scene, plan, Path(out)
        self.vtk_every, self.animation, self.animate_every = vtk_every, animation, animate_every
        self.plot, self.quiet = plot, quiet
        self.csv_path = self.out / "probes.csv"
        self.summary_path = self.out / "summary.json"
        self.plot_path = self.out / "probes.png"

    def execute(self) -> int:
        from .errors import SimulationDiverged
        from .outputs import AnimationFrames, ProbeCSV, finite_rows
        from .plan import build_model

        scene, plan = self.scene, self.plan
        self.out.mkdir(parents=True, exist_ok=True)
        try:
            model = build_model(plan, scene)
        except ValueError as e:  # e.g. a backend this build of the solver does not have
            print(f"wavegym: error: cannot build the {plan.tier} model: {e}", file=sys.stderr)
            return EXIT_USAGE
        has_particles = hasattr(model, "particles")
        if (self.vtk_every or self.animation) and not has_particles:
            print(f"wavegym: note: the {plan.tier} tier has no particles; --vtk-every/--animate are ignored",
                  file=sys.stderr)
        frames = AnimationFrames() if self.animation and has_particles else None
        vtk_dir = self.out / "vtk"
        n_vtk = 0

        progress = _Progress(plan.duration, model.n_particles, enabled=not self.quiet)
        wall0 = time.perf_counter()
        status, diverged, diverged_at = "running", None, None
        csv = ProbeCSV(self.csv_path, scene.probes)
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
            nonlocal n_vtk
            if self.vtk_every and has_particles and t >= n_vtk * self.vtk_every - 1e-9:
                from .outputs import write_vtk

                write_vtk(vtk_dir / f"particles_{n_vtk:05d}.vtk", model.particles(), time=t)
                n_vtk += 1
            if frames is not None and t >= len(frames) * self.animate_every - 1e-9:
                frames.add(t, model.particles())

        def next_stop(t: float, chunk: float) -> float:
            stops = [plan.duration, t + chunk]
            if self.vtk_every and has_particles:
                stops.append(n_vtk * self.vtk_every)
            if frames is not None:
                stops.append(len(frames) * self.animate_every)
            return min(s for s in stops if s > t + 1e-9)

        try:
            if getattr(model, "settled", True) is False and hasattr(model, "settle"):
                progress.note(f"settling still water for {plan.settle_time:g} s "
                              "(a settled state is cached for the next run) ...")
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
                    chunk = min(max(scene.output.dt, advanced * 1.0 / max(spent, 1e-3)), 4 * chunk, plan.duration)
            status = "completed"
        except KeyboardInterrupt:
            status = "interrupted"
        except SimulationDiverged as e:
            status, diverged, diverged_at = "diverged", e.reason, {"step": e.step, "time": e.time}
        finally:
            try:
                flush_samples()
            finally:
                csv.close()
        progress.update(model.time, model.steps, force=True)
        progress.finish()
        wall = time.perf_counter() - wall0

        t, v = model.samples()
        good = finite_rows(t, v)
        t, v = t[:good], v[:good]
        self._write_summary(model, t, v, wall, status, diverged, diverged_at, n_vtk=n_vtk)
        print(f"probes:  {self.csv_path} ({written} samples to t = {t[-1] if len(t) else 0.0:.2f} s)")
        print(f"summary: {self.summary_path}")
        if self.plot and len(t) > 1:
            try:
                self._plot(t, v)
                print(f"plot:    {self.plot_path}")
            except ImportError as e:
                print(f"wavegym: note: no plot ({e}); pip install 'wavegym[plots]'", file=sys.stderr)
        if n_vtk:
            print(f"vtk:     {vtk_dir}/particles_*.vtk ({n_vtk} snapshots)")
        if frames is not None and len(frames) > 1:
            from .outputs import animate

            try:
                animate(self.animation, frames, scene.depth, title=scene.name)
                print(f"animation: {self.animation}")
            except ValueError as e:
                print(f"wavegym: note: no animation: {e}", file=sys.stderr)
        if status == "interrupted":
            print("wavegym: interrupted: kept the probes and a summary up to the last sample", file=sys.stderr)
            return EXIT_INTERRUPTED
        if status == "diverged":
            print(f"wavegym: the simulation diverged at t = {diverged_at['time']:.4g} s: {diverged}", file=sys.stderr)
            return EXIT_DIVERGED
        return EXIT_OK

    def _write_summary(self, model, t, v, wall, status, diverged, diverged_at, n_vtk: int = 0) -> None:
        from .outputs import make_summary, write_summary

        extra = {"status": status, "diverged_at": diverged_at, "outputs": {
            "probes_csv": self.csv_path.name, "plot": self.plot_path.name if self.plot else None,
            "vtk_snapshots": n_vtk, "animation": str(self.animation) if self.animation else None}}
        if hasattr(model, "config"):
            extra["particles_actual"] = model.n_particles
        summary = make_summary(self.scene, self.plan, t=t, values=v, wall_seconds=wall, steps=model.steps,
                               particles=model.n_particles, stopped_early=status != "completed",
                               diverged=diverged, model=self.plan.tier, extra=extra)
        write_summary(self.summary_path, summary)

    def _plot(self, t, v) -> None:
        from .outputs import plot_probes
        from .scene import NoWaves

        theory = None
        if self.plan.tier != "linear" and not isinstance(self.scene.waves, NoWaves):
            theory = _linear_theory(self.scene, float(t[-1]))
        plot_probes(self.plot_path, t, v, self.scene.probes, theory=theory,
                    title=f"{self.scene.name}: {self.plan.tier} tier"
                          + (f", dp = {self.plan.dp * 1e3:.3g} mm" if self.plan.dp else ""),
                    windows=self.plan.steady_windows, label=self.plan.tier)


# --- the table -----------------------------------------------------------------------------
#: name -> Subcommand; `bench`, `replay` and `validate` join here
SUBCOMMANDS: dict[str, Subcommand] = {
    "run": Subcommand("run a scene and write probes.csv, summary.json and probes.png", _configure_run, _cmd_run,
                      "Plan the scene (printed first), run the model with a progress line on stderr, and write "
                      "probes.csv, summary.json and probes.png to --out.  Ctrl-C keeps what was written."),
    "plan": Subcommand("show the model the planner would choose, and its cost", _configure_plan, _cmd_plan,
                       "Tier, particle spacing, domain, damping zone, duration and estimated run time, with reasons."),
    "scenes": Subcommand("list the shipped scenes", _configure_scenes, _cmd_scenes),
    "bench": Subcommand("measure the SPH solver's throughput (particle-steps per second)",
                        "wavegym.bench:configure", "wavegym.bench:run",
                        "Times the reference piston tank (6 m x 0.4 m, dp 1 cm) and still-water tanks at several "
                        "particle counts; prints particle-steps/s (median of --repeat runs), thread count and "
                        "bytes per particle, and stores the piston-tank figure for the planner's cost estimates."),
    "replay": Subcommand("replay a measured piston record and write probes.csv, summary.json and probes.png",
                         "wavegym.replay:configure", "wavegym.replay:run",
                         "Drive the piston from a time-position record (checked against the scene's piston "
                         "before anything runs) to its end, with a progress line; --measured overlays and "
                         "scores measured probe series.  Default scene: the Kobe basin."),
    "validate": Subcommand("validation against the Kobe experiment: table5, convergence, hydrostatic, charts",
                           "wavegym.validation.cli:configure", "wavegym.validation.cli:run",
                           "Runs the reference paper's Table 5 cases per tier and dp (cached, resumable, in "
                           "parallel), the convergence and decay study, the hydrostatic check, and draws the "
                           "error-vs-cost and throughput charts."),
}


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(prog="wavegym", description="A 2-D SPH numerical wave tank with a piston "
                                     "wave maker, a linear wave-maker tier and a Gymnasium environment.")
    parser.add_argument("--version", action="version", version=f"wavegym {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, cmd in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=cmd.help, description=cmd.description or cmd.help)
        _resolve(cmd.configure)(p)
        p.set_defaults(_run=cmd.run)
    return parser


def main(argv: Optional[list[str]] = None) -> int:
    from .errors import SceneError

    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(_resolve(args._run)(args) or 0)
    except BrokenPipeError:  # `wavegym plan x --json | head`
        sys.stderr.close()
        return EXIT_OK
    except SceneError as e:
        print(f"wavegym: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("wavegym: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
