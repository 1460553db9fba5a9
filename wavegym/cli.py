"""The ``wavegym`` command line.

Every subcommand is a pair of small functions (one adds its arguments, one runs
it and returns the exit code) registered in :data:`SUBCOMMANDS`.  To add one,
append a :class:`Subcommand`.  Heavy modules (numba, matplotlib, the solver) are
imported inside those functions, never at the top of this file, and only the
chosen subcommand's arguments are built, so ``wavegym --help`` and
``wavegym plan`` stay fast.

Exit codes: 0 done, 2 a bad scene or argument (or a run the planner refused),
3 the simulation diverged, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
"""
from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Optional

from .errors import EXIT_INTERRUPTED, EXIT_OK, EXIT_TERMINATED, EXIT_USAGE, SceneError

EXIT_CODES = """exit status:
  0    done
  2    a bad scene, argument or output folder, or a run the planner refused
       (memory or time; --force runs it anyway)
  3    the simulation diverged
  130  interrupted (Ctrl-C)
  143  terminated (SIGTERM)
Ctrl-C and SIGTERM keep probes.csv and a summary.json that says "interrupted" and up to when.
A run into a folder holding an earlier run writes into its incomplete/ and replaces the earlier
run only when it completes or gets further."""


@dataclass(frozen=True)
class Subcommand:
    help: str
    #: adds the subcommand's arguments to its parser
    configure: Callable[[argparse.ArgumentParser], None]
    #: runs it and returns the exit code
    run: Callable[[argparse.Namespace], int]
    description: str = ""
    #: examples, shown after the arguments in --help
    examples: str = ""


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def _window(text: str) -> tuple[float, float]:
    try:
        x_in, x_out = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X_IN,X_OUT in m, got {text!r}") from None
    return x_in, x_out


def _out_dir(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder, got an empty string")
    return Path(text)


def _add_model_arguments(p: argparse.ArgumentParser, duration_help: str, default_model: Optional[str] = None,
                         model_reason: str = "") -> None:
    """--model, --dp, --duration, --backend, --window and --force: what the planner takes besides the scene."""
    from .plan import BACKENDS, DEFAULT_MODEL, MODELS

    default_model = default_model or DEFAULT_MODEL

    p.add_argument("--model", choices=MODELS, default=default_model,
                   help="model tier: SPH, linear wave-maker theory, coupled (linear theory carries the wave, SPH "
                        "runs a window around the obstacle or the farthest probe), or auto (linear where the scene "
                        "is linear enough, coupled where a window pays, SPH otherwise); "
                        f"default {default_model}{model_reason}")
    p.add_argument("--window", type=_window, default=None, metavar="X_IN,X_OUT",
                   help="the coupled tier's SPH window in m from the piston (default: the planner's)")
    p.add_argument("--dp", type=_positive_float, default=None, metavar="M",
                   help="particle spacing in m (default: the planner's, from the wave height and depth)")
    p.add_argument("--duration", type=_positive_float, default=None, metavar="S", help=duration_help)
    p.add_argument("--backend", choices=BACKENDS, default="cpu", help="where the SPH tier runs; default cpu")
    p.add_argument("--numerics", default=None, metavar="KEY=V[,KEY=V...]",
                   help="replace keys of the scene's [numerics] (docs/scenes.md), e.g. coefsound=20,settle_time=2")
    p.add_argument("--force", action="store_true",
                   help="run even when the planner expects it not to fit in memory or to take over a day")


def _scene_with_numerics(scene, text: Optional[str]):
    """The scene with --numerics applied, checked as the scene file's [numerics] would be."""
    if not text:
        return scene
    from .numerics import parse_numerics
    from .scene import with_numerics

    try:
        return with_numerics(scene, dict(parse_numerics(text)))
    except ValueError as e:
        raise SceneError(f"--numerics: {e}") from None


def _add_scene_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", nargs="?", default=None,
                   help="a scene file (.toml) or the name of a shipped scene (see `wavegym scenes`); "
                        "omitted: the embedded default scene")
    _add_model_arguments(p, "simulated seconds after the piston starts (default: ramp + front arrival + steady "
                            "cycles)")


# --- wavegym plan ----------------------------------------------------------------------
def _configure_plan(p: argparse.ArgumentParser) -> None:
    _add_scene_arguments(p)
    p.add_argument("--json", action="store_true",
                   help="print the plan as JSON (tier, dp, domain_length, damping_length, duration, particles, "
                        "est_seconds, ...) instead of text")


def _cmd_plan(args: argparse.Namespace) -> int:
    from .outputs import _jsonable
    from .plan import plan
    from .scene import load_scene

    scene = _scene_with_numerics(load_scene(args.scene), args.numerics)
    p = plan(scene, model=args.model, dp=args.dp, duration=args.duration, backend=args.backend, window=args.window)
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
    _add_scene_arguments(p)
    p.add_argument("--out", type=_out_dir, default=None, metavar="DIR",
                   help="output folder (default runs/<scene name>): probes.csv, probes.json, summary.json, probes.png")
    p.add_argument("--vtk-every", type=_positive_float, default=None, metavar="S",
                   help="write particle snapshots every S simulated seconds: vtk/particles_*.vtu and "
                        "vtk/particles.pvd for ParaView (needs meshio: pip install 'wavegym[vtk]')")
    p.add_argument("--animate", type=Path, default=None, metavar="FILE",
                   help="write an animation of the particles (.gif, or .mp4 with ffmpeg)")
    p.add_argument("--animate-every", type=_positive_float, default=0.1, metavar="S",
                   help="simulated seconds between animation frames (default 0.1)")
    p.add_argument("--no-plot", action="store_true", help="skip probes.png")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress line")


def _cmd_run(args: argparse.Namespace) -> int:
    from .plan import plan
    from .run import run_planned
    from .scene import load_scene, scene_name_problem

    from .interrupts import terminate_as_interrupt
    from .run import preflight

    scene = _scene_with_numerics(load_scene(args.scene), args.numerics)
    if args.out is None:
        problem = scene_name_problem(scene.name)
        if problem:
            raise SceneError(f"{scene.source}: [scene].name {problem}; or name the folder with --out")
    out = args.out if args.out is not None else Path("runs") / scene.name
    preflight(out, vtk_every=args.vtk_every, animation=args.animate)
    p = plan(scene, model=args.model, dp=args.dp, duration=args.duration, backend=args.backend, window=args.window)
    print(p.describe(), flush=True)
    p.check_feasible(args.force)
    with terminate_as_interrupt():
        result = run_planned(scene, p, out, vtk_every=args.vtk_every, animation=args.animate,
                             animate_every=args.animate_every, plot=not args.no_plot, quiet=args.quiet,
                             force=args.force)
    return report_run(result)


def report_run(result) -> int:
    """Print what a run wrote and how it ended; its exit status."""
    from .run import DIVERGED, INTERRUPTED

    for line in result.report():
        print(line)
    for note in result.notes:
        print(f"wavegym: note: {note}", file=sys.stderr)
    if result.status == INTERRUPTED:
        print(f"wavegym: interrupted at t = {result.simulated_time:.4g} s: kept the probes and a summary up to "
              "the last sample", file=sys.stderr)
    elif result.status == DIVERGED:
        print(f"wavegym: the simulation diverged at t = {result.diverged_at['time']:.4g} s: {result.diverged}",
              file=sys.stderr)
    if result.status == INTERRUPTED and result.signal == "SIGTERM":
        return EXIT_TERMINATED
    return result.exit_code


# --- wavegym bench, wavegym validate: the commands of their own modules ----------------------
def _configure_bench(p: argparse.ArgumentParser) -> None:
    from . import bench

    bench.configure(p)


def _cmd_bench(args: argparse.Namespace) -> int:
    from . import bench

    return bench.run(args)


def _configure_validate(p: argparse.ArgumentParser) -> None:
    from .validation import cli as validation_cli

    validation_cli.configure(p)


def _cmd_validate(args: argparse.Namespace) -> int:
    from .validation import cli as validation_cli

    return validation_cli.run(args)


# --- wavegym replay --------------------------------------------------------------------------
def _configure_replay(p: argparse.ArgumentParser) -> None:
    from .replay import DEFAULT_REPLAY_SCENE

    p.add_argument("record", type=Path, help="the piston record: two columns, time (s) and position (m or mm)")
    p.add_argument("--scene", default=None,
                   help=f"scene (name or .toml) whose tank and probes to use; default: the Kobe basin, at the "
                        f"depth the record's name gives (kobe_T.._A.._hD.DD), else {DEFAULT_REPLAY_SCENE}")
    p.add_argument("--units", choices=("m", "mm"), default=None,
                   help="the record's position unit (default: what its header says, else m)")
    p.add_argument("--out", type=_out_dir, required=True, metavar="DIR",
                   help="output folder: probes.csv, probes.json, summary.json, probes.png")
    p.add_argument("--measured", type=Path, default=None, metavar="FILE",
                   help="measured probe series (CSV: t then columns named like the probes, SI units) to "
                        "overlay and score")
    _add_model_arguments(p, "simulated seconds (default: to the record's end)", default_model=REPLAY_MODEL,
                         model_reason=" (a measured record is mostly replayed in the Kobe basin, where SPH at the "
                                      "planner's resolution needs millions of particles and a GPU: ask for "
                                      "--model sph or auto explicitly)")
    p.add_argument("--no-plot", action="store_true", help="skip probes.png")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress line")


#: replay's tier when --model is not given: see the --model help
REPLAY_MODEL = "linear"


def _cmd_replay(args: argparse.Namespace) -> int:
    """``wavegym replay``: every input is read and checked before the model is built."""
    from .plan import plan
    from .replay import (compare_measured, default_scene_for, length_note, plot_replay, prepare_record,
                         read_measured, replay_scene)
    from .interrupts import terminate_as_interrupt
    from .run import preflight, run_planned
    from .scene import load_scene
    from .theory import G, group_velocity

    scene = load_scene(args.scene if args.scene is not None else default_scene_for(args.record))
    scene = _scene_with_numerics(scene, args.numerics)
    record = prepare_record(args.record, scene.piston, units=args.units)
    measured = read_measured(args.measured, scene.probes) if args.measured is not None else None
    preflight(args.out)
    rs = replay_scene(scene, record)
    p = plan(rs, model=args.model, dp=args.dp, duration=args.duration, backend=args.backend, window=args.window)
    print(p.describe(), flush=True)
    p.check_feasible(args.force)
    notes = list(record.notes)
    more = length_note(record, p.duration)
    if more:
        notes.append(more)
    if measured is not None and measured.ignored:
        notes.append(f"measured columns not named like a probe are ignored: {measured.ignored}")
    print("record: " + "\n        ".join(notes), flush=True)

    def summarise(t, v) -> dict:
        """The replay's own summary fields: the record, arrival times, the measured comparison."""
        extra = {"replay": {**record.to_dict(), "notes": notes}}
        if p.period is not None:
            cg = float(group_velocity(p.period, scene.depth))
            extra["arrival_times"] = {q.name: {"front": q.x / cg, "first_possible": q.x / math.sqrt(G * scene.depth)}
                                      for q in scene.probes}
            extra["arrival_times_note"] = (f"front = x / cg at the record's period {p.period:.4g} s; "
                                           "first_possible = x / sqrt(g h), the fastest linear wave")
        if measured is not None:
            extra["measured"] = {"file": str(measured.path), "ignored_columns": measured.ignored,
                                 "comparison": compare_measured(t, v, scene.probes, measured, p.steady_windows)}
        return extra

    def draw(path, t, v, extra) -> None:
        plot_replay(path, record, t, v, scene.probes, measured,
                    title=f"{scene.name}: replay of {Path(record.source).name}, {p.tier} tier",
                    comparison=extra.get("measured", {}).get("comparison"))

    with terminate_as_interrupt():
        result = run_planned(rs, p, args.out, plot=not args.no_plot, quiet=args.quiet, force=args.force,
                             summarise=summarise, draw=draw)
    code = report_run(result)
    summary = json.loads(result.summary_path.read_text(encoding="utf-8"))
    if measured is not None and "measured" in summary:
        for name, c in summary["measured"]["comparison"].items():
            if "amplitude_error_pct" in c:
                print(f"measured {name}: amplitude error {c['amplitude_error_pct']:+.1f} %, phase "
                      f"{c['phase_error_s']:+.3f} s, rmse {c['rmse']:.4g}")
            else:
                print(f"measured {name}: no comparison ({c.get('note')})")
    return code


# --- wavegym calibrate ------------------------------------------------------------------------
def _configure_calibrate(p: argparse.ArgumentParser) -> None:
    from .calibration import HS_TOLERANCE, TP_TOLERANCE
    from .plan import MODELS

    p.add_argument("scene", nargs="?", default=None,
                   help="a scene file or shipped scene (its tank, piston limits and probes); omitted: the default")
    p.add_argument("--hs", type=float, required=True, help="target significant wave height Hs = 4 sqrt(m0) (m)")
    p.add_argument("--tp", type=float, required=True, help="target peak period Tp (s)")
    p.add_argument("--gamma", type=float, default=3.3, help="JONSWAP peak enhancement (1: Pierson-Moskowitz); "
                                                              "default 3.3")
    p.add_argument("--iterations", type=int, default=4, help="most runs (default 4); it stops at the first within "
                   f"Hs +-{100 * HS_TOLERANCE:g} %% and Tp +-{100 * TP_TOLERANCE:g} %%")
    p.add_argument("--probe", default=None, help="the calibration probe (default: the scene's first elevation probe)")
    p.add_argument("--model", choices=tuple(m for m in MODELS if m != "auto"), default="linear",
                   help="the tier each run is made on (default linear)")
    p.add_argument("--dp", type=_positive_float, default=None, metavar="M", help="particle spacing (SPH tiers)")
    p.add_argument("--backend", default="cpu", help="where the SPH tier runs; default cpu")
    p.add_argument("--components", type=int, default=64, help="about how many frequencies the drive spans "
                                                                "(its repeat period follows); default 64")
    p.add_argument("--seed", type=int, default=0, help="the drive's random phases; default 0")
    p.add_argument("--relax", type=float, default=1.0,
                   help="exponent on the correction (a_target / a_measured)^relax; default 1")
    p.add_argument("--out", type=_out_dir, required=True,
                   help="folder for each run's drive record and probes, drive.txt and calibration.md/json")
    p.add_argument("--force", action="store_true", help="run even when the planner refuses the run's cost")


def _cmd_calibrate(args: argparse.Namespace) -> int:
    """``wavegym calibrate``: the target and the drive are checked against the tank before any run."""
    from . import calibration as C
    from .files import write_text_atomic
    from .interrupts import terminate_as_interrupt
    from .models.linear import DEFAULT_MIN_PERIOD
    from .run import preflight
    from .scene import load_scene

    scene = load_scene(args.scene) if args.scene is not None else load_scene()
    elevation = [q for q in scene.probes if q.kind == "elevation"]
    names = [q.name for q in elevation]
    if args.probe is not None and args.probe not in names:
        raise SceneError(f"--probe {args.probe!r}: the scene's elevation probes are {', '.join(names) or 'none'}")
    if not elevation:
        raise SceneError(f"{scene.source}: no elevation probe to calibrate at")
    probe = next(q for q in elevation if args.probe in (None, q.name))
    if not (math.isfinite(args.relax) and 0 < args.relax <= 1.5):
        raise SceneError(f"--relax: expected a number in (0, 1.5], got {args.relax!r}")
    if args.components < 16:
        raise SceneError(f"--components: expected at least 16, got {args.components}")
    if args.iterations < 1:
        raise SceneError(f"--iterations: expected a positive whole number, got {args.iterations}")
    target = C.SeaState(hs=args.hs, tp=args.tp, gamma=args.gamma)
    C.check_target(target, scene.depth, probe.x, scene.piston, DEFAULT_MIN_PERIOD)
    repeat = C.repeat_period_for(target.tp, scene.output.dt, args.components)
    drive = C.CalibrationDrive(target, scene.depth, repeat, ramp_time=3.0 * target.tp, seed=args.seed,
                               f_max=C.band_top(target, DEFAULT_MIN_PERIOD))
    C.check_drive(drive, scene.piston)
    preflight(args.out)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    print(f"calibrating {target.spectrum} Hs {target.hs:g} m, Tp {target.tp:g} s, gamma {target.gamma:g} at "
          f"'{probe.name}' ({probe.x:g} m) of scene '{scene.name}' on the {args.model} tier: "
          f"{drive.frequencies.size} frequencies, repeat period {repeat:g} s, measured from "
          f"{C.arrival_time(drive, probe.x):.4g} s", flush=True)
    run = C.scene_runner(scene, probe.name, args.model, Path(args.out), dp=args.dp, backend=args.backend,
                         force=args.force, log=lambda m: print(m, flush=True))

    def each(it, d):
        m = it.measured
        print(f"run {it.run}: Hs {m.hs:.4g} m ({100 * m.hs_error:+.2f} %), Tp {m.tp:.4g} s "
              f"({100 * m.tp_error:+.2f} %), band energy error {100 * m.band_error:.2f} % of the peak's"
              + (" - within tolerance" if m.within_tolerance else ""), flush=True)
        return Path(args.out) / f"drive_run{it.run}.txt"

    with terminate_as_interrupt():
        result = C.calibrate(target, drive, probe.x, run, iterations=args.iterations, relax=args.relax,
                             on_iteration=each)
    best = result.runs_to_tolerance
    final = Path(args.out) / "drive.txt"
    chosen = best if best is not None else min(result.iterations, key=lambda i: abs(i.measured.hs_error)).run
    write_text_atomic(final, (Path(args.out) / f"drive_run{chosen}.txt").read_text(encoding="utf-8"))
    command = "wavegym " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[0].endswith("wavegym") \
        else "wavegym calibrate ..."
    md = [f"# Calibration of {target.spectrum} Hs {target.hs:g} m, Tp {target.tp:g} s, gamma {target.gamma:g}",
          "", f"Made by `{command}`.", "", f"At '{probe.name}' ({probe.x:g} m) of scene '{scene.name}', the {args.model} tier; Tp by Read's "
          "method against the target spectrum's own.", "", *result.table(), "",
          (f"Within Hs +-{C.HS_TOLERANCE:.0%} and Tp +-{C.TP_TOLERANCE:.1%} after {best} run(s); drive.txt is that "
           "run's drive." if best is not None else
           f"Not within tolerance in {len(result.iterations)} runs; drive.txt is run {chosen}'s (the closest Hs)."), ""]
    write_text_atomic(Path(args.out) / "calibration.md", "\n".join(md))
    write_text_atomic(Path(args.out) / "calibration.json", json.dumps({
        "command": command,
        "target": {"hs": target.hs, "tp": target.tp, "gamma": target.gamma, "spectrum": target.spectrum},
        "scene": scene.name, "probe": probe.name, "x": probe.x, "model": args.model,
        "repeat_period": repeat, "frequencies": drive.frequencies.size, "runs_to_tolerance": best,
        "drive": final.name,
        "runs": [{"run": it.run, "hs": it.measured.hs, "tp": it.measured.tp, "hs_error": it.measured.hs_error,
                  "tp_error": it.measured.tp_error, "band_error": it.measured.band_error,
                  "record": it.record.name if it.record else None} for it in result.iterations]}, indent=1) + "\n")
    print(f"drive: {final} (play it with `wavegym replay {final} --scene ...`)\ntable: {Path(args.out) / 'calibration.md'}")
    return EXIT_OK if best is not None else 1


# --- the table -----------------------------------------------------------------------------
#: name -> Subcommand
SUBCOMMANDS: dict[str, Subcommand] = {
    "run": Subcommand("run a scene and write probes.csv, summary.json and probes.png", _configure_run, _cmd_run,
                      "Plan the scene (printed first), run the model with a progress line on stderr, and write "
                      "probes.csv, summary.json and probes.png to --out.  Ctrl-C keeps what was written.",
                      "  wavegym run tiny --out runs/tiny\n"
                      "  wavegym run training --model sph --dp 0.03 --duration 5 --vtk-every 0.5\n"
                      "  wavegym run tiny --numerics coefsound=30,settle_time=1 --animate tiny.gif\n"
                      "  wavegym run kobe_T1.15_A50.5_h0.40 --backend cuda   # days on a CPU: the planner refuses it"),
    "plan": Subcommand("show the model the planner would choose, and its cost", _configure_plan, _cmd_plan,
                       "Tier, particle spacing, domain, damping zone, duration and estimated run time, with reasons.",
                       "  wavegym plan tiny\n  wavegym plan kobe_T1.95_A33.0_h0.40 --model sph --dp 0.02 --json"),
    "scenes": Subcommand("list the shipped scenes", _configure_scenes, _cmd_scenes),
    "bench": Subcommand("measure the SPH solver's throughput (particle-steps per second)",
                        _configure_bench, _cmd_bench,
                        "Times the reference piston tank (6 m x 0.4 m, dp 1 cm) and still-water tanks at several "
                        "particle counts; prints particle-steps/s (median of --repeat runs), thread count and "
                        "bytes per particle, and stores the piston-tank figure for the planner's cost estimates."),
    "replay": Subcommand("replay a measured piston record and write probes.csv, summary.json and probes.png",
                         _configure_replay, _cmd_replay,
                         "Drive the piston from a time-position record (checked against the scene's piston "
                         "before anything runs) to its end, with a progress line; --measured overlays and "
                         "scores measured probe series.  Default scene: the Kobe basin; default tier: linear.",
                         "  wavegym replay kobe_T1.95_A33.0_h0.40.txt --out runs/replay\n"
                         "  wavegym replay rec.csv --scene tiny --units mm --model sph --out runs/r --measured m.csv"),
    "calibrate": Subcommand("calibrate a target sea state at a probe: run, measure, correct the drive, run again",
                            _configure_calibrate, _cmd_calibrate,
                            "The wave basin's loop for a JONSWAP sea: drive the piston through inverse Biesel, "
                            "measure each frequency's amplitude at the probe over one repeat period, correct the "
                            "drive by target over measured, and run again until Hs is within 5 % and Tp within "
                            "2.5 %.  Each run's drive is a piston record; drive.txt is the one to replay.",
                            "  wavegym calibrate training --hs 0.05 --tp 1.5 --out runs/cal\n"
                            "  wavegym replay runs/cal/drive.txt --scene training --out runs/cal/replay"),
    "validate": Subcommand("validation against the Kobe experiment: table5, convergence, hydrostatic, checks, charts",
                           _configure_validate, _cmd_validate,
                           "Runs the reference paper's Table 5 cases per tier and dp (cached, resumable, in "
                           "parallel), the convergence and decay study, the hydrostatic check, and draws the "
                           "error-vs-cost and throughput charts."),
}


def build_parser(commands: Optional[Iterable[str]] = None) -> argparse.ArgumentParser:
    """The parser; only the subcommands in ``commands`` (default: all) get their arguments,
    the others are listed by name and help, so that their modules need not be imported."""
    from . import __version__

    parser = argparse.ArgumentParser(prog="wavegym", description="A 2-D SPH numerical wave tank with a piston "
                                     "wave maker, a linear wave-maker tier and a Gymnasium environment.",
                                     epilog="examples:\n  wavegym scenes\n  wavegym plan tiny\n  wavegym run tiny "
                                            "--out runs/tiny\n  wavegym run COMMAND --help\n\n" + EXIT_CODES,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"wavegym {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = set(SUBCOMMANDS) if commands is None else set(commands)
    for name, cmd in SUBCOMMANDS.items():
        epilog = (f"examples:\n{cmd.examples}\n\n" if cmd.examples else "") + EXIT_CODES
        p = sub.add_parser(name, help=cmd.help, description=cmd.description or cmd.help, epilog=epilog,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        if name in wanted:
            cmd.configure(p)
        p.set_defaults(_run=cmd.run)
    return parser


def main(argv: Optional[list[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    # the subcommand is the first word that is not an option (the top level has no option with a value)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser([command])
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args._run(args) or 0)
    except BrokenPipeError:  # `wavegym plan x --json | head`
        sys.stderr.close()
        return EXIT_OK
    except SceneError as e:
        print(f"wavegym: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt as e:
        terminated = getattr(e, "signal_name", None) == "SIGTERM"
        print("wavegym: terminated" if terminated else "wavegym: interrupted", file=sys.stderr)
        return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
