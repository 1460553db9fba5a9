"""``wavegym validate ...``: Table 5, convergence and decay, the hydrostatic check, the SPH physics checks, charts.

Hooked into :mod:`wavegym.cli` as one subcommand whose arguments are added by
:func:`configure` and which runs :func:`run`.
"""
from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
from pathlib import Path
from typing import Optional

from ..reference import PAPER_NUMERICS

DEFAULT_OUT = Path("runs") / "validation"


def _floats(text: str) -> list[float]:
    try:
        vals = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not vals or any(not (v > 0) for v in vals):
        raise argparse.ArgumentTypeError(f"expected positive numbers, got {text!r}")
    return vals


def _command_line() -> str:
    return "wavegym " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv and sys.argv[0].endswith("wavegym") \
        else "wavegym validate ..."


def _numerics_arg(text) -> tuple:
    """--numerics KEY=V,... as ((key, value), ...); () when not given."""
    from ..errors import SceneError
    from ..numerics import parse_numerics

    if not text:
        return ()
    try:
        return parse_numerics(text)
    except ValueError as e:
        raise SceneError(f"--numerics: {e}") from None


def _sweep_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--engine", choices=("process", "serial", "dask"), default="process",
                   help="how cases run: a local process pool (default), one after another in this process, "
                        "or Dask distributed (pip install 'wavegym[sweep]')")
    p.add_argument("--workers", type=int, default=None, help="parallel cases (default: the CPU count)")
    p.add_argument("--address", default=None,
                   help="Dask scheduler address (with --engine dask; default: a local cluster)")


def configure(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="validate_command", metavar="WHAT")
    t5 = sub.add_parser("table5", help="the reference paper's 18 regular-wave cases vs the experiment",
                        description="Run Table 5's cases through the planner for each tier and dp, cache each "
                                    "case's result (JSON, keyed by the case and the code version), and write "
                                    "table5.csv and table5.md to --out.")
    t5.add_argument("--model", default="linear",
                    help="comma-separated tiers: linear, sph, coupled or auto (default linear)")
    t5.add_argument("--dp", type=_floats, default=None, metavar="M[,M...]",
                    help="particle spacings for the SPH tier (default: the planner's)")
    t5.add_argument("--cases", nargs="*", default=None,
                    help="scene names or 1-based Table 5 row numbers (default all 18)")
    t5.add_argument("--gauges", type=_floats, default=None, metavar="X[,X...]",
                    help="extra elevation gauges at these x (m) for the decay along the tank")
    t5.add_argument("--only-gauges", action="store_true",
                    help="keep only the --gauges (drop the scene's probes at 24.6 m): a shorter tank for the decay study")
    t5.add_argument("--steady-cycles", type=int, default=None,
                    help="steady wave cycles to record after the front (default: the scene's)")
    t5.add_argument("--numerics", default=None, metavar="KEY=V[,KEY=V...]",
                    help=f"replace keys of each scene's [numerics], e.g. {PAPER_NUMERICS} (the paper's)")
    t5.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    t5.add_argument("--max-cpu-hours", type=float, default=None, metavar="H",
                    help="start no case whose planned CPU time would take the run past H CPU-hours (recorded "
                         "cases cost nothing); the next call resumes where this one stopped")
    _sweep_args(t5)

    cv = sub.add_parser("convergence", help="amplitude, mean level and decay per wavelength against dp",
                        description="From cached table5 runs with --gauges: steady amplitude and mean level at "
                                    "every gauge per dp, decay per wavelength fitted along the tank; writes "
                                    "convergence.csv, convergence.md and a figure.")
    cv.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the table5 output folder to read")
    cv.add_argument("--figure", type=Path, default=None, help="PNG of amplitude along the tank per dp")

    hs = sub.add_parser("hydrostatic", help="bottom pressure of a still tank against rho g h",
                        description="A still tank of --depth, settled then run for --duration; the bottom "
                                    "sensor's mean over the last half against rho g h.")
    hs.add_argument("--depth", type=float, default=1.1)
    hs.add_argument("--dp", type=_floats, default=[0.055], metavar="M[,M...]")
    hs.add_argument("--length", type=float, default=2.0)
    hs.add_argument("--duration", type=float, default=2.0)
    hs.add_argument("--out", type=Path, default=DEFAULT_OUT)
    hs.add_argument("--numerics", default=None, metavar="KEY=V[,KEY=V...]",
                    help="replace keys of the Kobe numerics the tank uses, e.g. diffusion=fourtakas")

    ck = sub.add_parser("checks", help="the SPH tank against hydrostatics, a dam break and linear waves",
                        description="Still water, the dam break against Martin & Moyce and Koshizuka & Oka, "
                                    "pressure noise and numerics pushed too far: prints the Markdown tables "
                                    "of docs/sph-physics.md (--slow adds the long runs).")
    ck.add_argument("--slow", action="store_true", help="add the long runs (dam break n = 40, regular waves; ~45 min)")

    rp = sub.add_parser("report", help="table5.csv/table5.md from every cached case under --out",
                        description="Rebuilds the Table 5 tables from all cached case results (each row names its "
                                    "code version), without running anything.")
    rp.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder whose cache/ to read")

    ch = sub.add_parser("chart", help="the error-vs-cost chart from table5 results",
                        description="Mean |error| against the experiment per tier x resolution vs CPU-seconds per "
                                    "case (log x), with the paper's DualSPHysics point.")
    ch.add_argument("--out", type=Path, default=DEFAULT_OUT, help="table5 output folder(s) to read",
                    nargs="+")
    ch.add_argument("--figure", type=Path, required=True, help="PNG to write")

    ob = sub.add_parser("obstacle", help="wave shape over a submerged box against the same tank without it",
                        description="Two finished `wavegym run` folders (with the box, without): crest, trough, "
                                    "height, skewness and asymmetry at each gauge over the box run's steady "
                                    "window; writes obstacle.md (and a figure of the mean waves).")
    ob.add_argument("box_run", type=Path, help="run folder of the scene with the box")
    ob.add_argument("flat_run", type=Path, help="run folder of the same scene without it")
    ob.add_argument("--probes", default=None, help="comma-separated gauge names (default: every elevation gauge)")
    ob.add_argument("--out", type=Path, default=None, help="folder for obstacle.md (default: box_run's parent)")
    ob.add_argument("--figure", type=Path, default=None, help="PNG of the mean waves")

    ot = sub.add_parser("obstacle-tiers", help="the same box scene by two tiers (coupled window against full SPH)",
                        description="Two finished `wavegym run` folders of the same scene by two tiers: height, "
                                    "crest, crest over the incident height, skewness and asymmetry at each gauge "
                                    "in both and their differences, with each run's particle-steps; writes "
                                    "obstacle_tiers.md.")
    ot.add_argument("run", type=Path, help="run folder of the tier under test (e.g. coupled)")
    ot.add_argument("reference", type=Path, help="run folder of the reference tier (e.g. the full SPH tank)")
    ot.add_argument("--probes", default=None, help="comma-separated gauge names (default: every elevation gauge)")
    ot.add_argument("--incident", default=None, help="gauge whose height normalises the crests (default: the "
                                                        "elevation gauge nearest the piston)")
    ot.add_argument("--out", type=Path, default=None, help="folder for obstacle_tiers.md (default: run's parent)")

    dc = sub.add_parser("decay", help="how much of a regular wave's height SPH keeps per wavelength",
                        description="A piston wave in a flat tank with elevation gauges every wavelength: the "
                                    "near-piston loss and the decay per wavelength (fitted against the linear "
                                    "tier), the phase speed against linear dispersion, the mean level, the "
                                    "dynamic pressure profile against the tank's own amplitude, CPU seconds and "
                                    "particle-steps; prints the row and writes <out>/<case>_...json and "
                                    "<out>/decay.md (a JSON of the same parameters and code is not run again).")
    dc.add_argument("--case", default="kobe",
                    help="kobe (T 1.15 s, h 0.4 m, A 33 mm), kobe_a50 (A 50.5 mm), training (the default scene's "
                         "wave), or scene[:NAME] (the scene as `wavegym run` plans it, read at its pressure sensor)")
    dc.add_argument("--dp", type=float, default=0.02, help="particle spacing (m; default 0.02)")
    dc.add_argument("--wavelengths", type=int, default=8, help="gauges at 1..N wavelengths (default 8)")
    dc.add_argument("--steady-cycles", type=float, default=6.0, help="periods in each gauge's window (default 6)")
    dc.add_argument("--numerics", default="", metavar="KEY=V[,KEY=V...]",
                    help="SPH numerics keys, e.g. alpha=0.0001,laminar_nu=1e-6")
    dc.add_argument("--out", type=Path, default=DEFAULT_OUT / "decay", help=f"output folder (default "
                                                                            f"{DEFAULT_OUT / 'decay'})")
    dc.add_argument("--record", action="store_true", help="also keep the probe record (npz)")
    dc.add_argument("--report", action="store_true", help="only rebuild <out>/decay.md from the JSON there")
    dc.add_argument("--figure", type=Path, default=None,
                    help="PNG of the decay per wavelength against H/dp of every record in --out (and --include)")
    dc.add_argument("--include", action="append", default=[], metavar="DIR[=LABEL]",
                    help="more records for --figure: a decay folder, or a convergence study's --out (repeatable)")

    wn = sub.add_parser("window", help="the coupled window's incident wave against the linear tier, its reflection",
                        description="A Kobe scene with the coupled tier and gauges 0.5-1.4 L past the window's "
                                    "generation zone: height, phase and mean level against the linear tier at the "
                                    "same x, incident and reflected waves (Goda & Suzuki pairs, Mansard & Funke), "
                                    "CPU seconds and particles; writes <out>/<case>_dp<dp>mm.json (and .npz) and "
                                    "<out>/window.md (a JSON of the same parameters and code is not run again).")
    wn.add_argument("--case", default="kobe_T1.15_A50.5_h0.40", help="a regular-wave scene (default "
                                                                     "kobe_T1.15_A50.5_h0.40)")
    wn.add_argument("--dp", type=float, default=0.027, help="particle spacing in the window (m; default 0.027)")
    wn.add_argument("--numerics", default="", metavar="KEY=V[,KEY=V...]",
                    help="replace keys of the scene's [numerics], e.g. coefh=1.2")
    wn.add_argument("--out", type=Path, default=DEFAULT_OUT / "window",
                    help=f"output folder (default {DEFAULT_OUT / 'window'})")
    wn.add_argument("--report", action="store_true", help="only rebuild <out>/window.md from the JSON there")

    tm = sub.add_parser("tier-map", help="the linear tier's error against steepness, Ursell number and Stokes a2/a1",
                        description="From cached linear-tier Table 5 results: error against the experiment per "
                                    "case against measures of nonlinearity, beside the paper's SPH, with the "
                                    "planner's tier limits; writes tier_map.md (and a figure).")
    tm.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the table5 output folder to read and write")
    tm.add_argument("--figure", type=Path, default=None)

    ho = sub.add_parser("heldout", help="scenes no model was fitted on, run as planned: predicted vs measured height",
                        description="Plans each scene on the SPH tier, runs it as planned into <out>/<scene>/ (a "
                                    "completed run of the same dp and solver code is kept: the study resumes), then "
                                    "tables each gauge's height against the linear tier's and the planner's "
                                    "prediction, the bed sensor against its own wave, CPU seconds against the plan "
                                    "(heldout.md, heldout.json).")
    ho.add_argument("scenes", nargs="*", type=Path,
                    help="scene files (default: configs/heldout/*.toml of a source checkout)")
    ho.add_argument("--out", type=Path, default=DEFAULT_OUT / "heldout",
                    help=f"output folder (default {DEFAULT_OUT / 'heldout'})")
    ho.add_argument("--report", action="store_true", help="only analyse the completed runs under --out")

    ab = sub.add_parser("absorb", help="the AWAS absorber on a reflecting linear tank: re-reflection and drift",
                        description="A regular wave against a fully reflecting wall, without absorption and with "
                                    "AWAS, per period: what the paddle sends back of what reaches it (incident and "
                                    "reflected waves separated at two gauges), against what the absorber's "
                                    "shallow-water gain and one-step delay predict, the incident wave's error and the "
                                    "paddle's mean position; writes <out>/absorb.md and absorb.json.")
    ab.add_argument("--depth", type=float, default=0.3, help="water depth (m; default 0.3)")
    ab.add_argument("--length", type=float, default=6.0, help="tank length to the wall (m; default 6)")
    ab.add_argument("--periods", type=_floats, default=[1.0, 1.2, 1.6, 2.5], metavar="T[,T...]",
                    help="wave periods (s; default 1,1.2,1.6,2.5)")
    ab.add_argument("--duration", type=float, default=120.0, help="simulated seconds (default 120)")
    ab.add_argument("--out", type=Path, default=DEFAULT_OUT / "absorb",
                    help=f"output folder (default {DEFAULT_OUT / 'absorb'})")

    dx = sub.add_parser("docs", help="the measured figures in README.md and docs/ written from their records",
                        description="Rewrites every generated block of README.md and docs/*.md from the committed "
                                    "records it names (wavegym/validation/docs.py); --check only names the stale "
                                    "ones and exits 1 if there are any.")
    dx.add_argument("--check", action="store_true", help="change nothing; exit 1 if a block is stale")

    bc = sub.add_parser("bench-chart", help="particle-steps/s against particle count from `wavegym bench --json`",
                        description="Reads one or more JSON files written by the benchmark's --json/--out.")
    bc.add_argument("bench_json", nargs="+", type=Path)
    bc.add_argument("--figure", type=Path, required=True)


def run(args: argparse.Namespace) -> int:
    what = getattr(args, "validate_command", None)
    if what is None:
        print("wavegym validate: choose one of table5, report, convergence, hydrostatic, checks, chart, bench-chart, "
              "obstacle, obstacle-tiers, tier-map, decay, window, heldout, absorb, docs "
              "(wavegym validate -h)", file=sys.stderr)
        return 2
    return {"table5": _table5, "report": _report, "convergence": _convergence, "hydrostatic": _hydrostatic,
            "checks": _checks, "chart": _chart,
            "bench-chart": _bench_chart, "obstacle": _obstacle, "obstacle-tiers": _obstacle_tiers,
            "tier-map": _tier_map, "decay": _decay, "window": _window, "heldout": _heldout,
            "absorb": _absorb, "docs": _docs}[what](args)


def _docs(args) -> int:
    from . import docs

    root = docs.checkout_root()
    if root is None:
        print("wavegym validate docs: the docs and their records are in a source checkout, not an installed package",
              file=sys.stderr)
        return 2
    try:
        stale = docs.update(root, check=args.check)
    except docs.DocsError as e:
        print(f"wavegym validate docs: {e}", file=sys.stderr)
        return 2
    if args.check:
        for f in stale:
            print(f"stale: {f} (run `wavegym validate docs`)")
        return 1 if stale else 0
    print("\n".join(f"rewrote {f}" for f in stale) or "every generated block is current")
    return 0


def _heldout(args) -> int:
    from ..errors import SceneError
    from . import heldout as H

    scenes = list(args.scenes)
    if not scenes:
        folder = H.shipped_heldout_dir()
        if folder is None:
            raise SceneError("validate heldout: name the scene files (this install has no configs/heldout)")
        scenes = sorted(folder.glob("*.toml"))
    for path in scenes:
        if not Path(path).is_file():
            raise SceneError(f"validate heldout: {path}: no such scene file")
    results = []
    for path in scenes:
        from ..scene import load_scene

        folder = Path(args.out) / load_scene(str(path)).name
        if not args.report:
            H.run_scene(path, args.out, log=_log)
        try:
            results.append(H.analyse(path, folder))
        except ValueError as e:
            _log(f"{path}: {e}")
    md = H.report(results, args.out)
    _log(md.read_text(encoding="utf-8"))
    return 0


def _absorb(args) -> int:
    import numpy as np

    from .. import theory
    from ..errors import SceneError
    from ..files import write_text_atomic
    from ..models.reflecting import AWAS, ReflectingTank, paddle_reflection, run_reflecting
    from ..motion import RegularMotion
    from ..probes import Probe

    h, length, amplitude, dt = args.depth, args.length, 0.01, 0.02
    for name, v in (("--depth", h), ("--length", length), ("--duration", args.duration)):
        if not (math.isfinite(v) and v > 0):
            raise SceneError(f"{name}: expected a positive number, got {v!r}")
    rows = []
    for T in args.periods:
        L = float(theory.wavelength(T, h))
        gauges = (0.4 * length, 0.4 * length + 0.2 * L)  # 0.2 L apart: Goda & Suzuki's best spacing
        probes = [Probe("a", "elevation", gauges[0]), Probe("b", "elevation", gauges[1])]
        target = RegularMotion(T, amplitude, ramp_time=3 * T)
        omega = 2 * math.pi / T
        G = theory.biesel_piston(T, h) / (omega * math.sqrt(h / theory.G))
        row = {"T": T, "kh": float(theory.wavenumber(T, h)) * h, "predicted": abs(1 - G * np.exp(-1j * omega * dt))}
        for label, absorber in (("none", None), ("awas", AWAS(h))):
            tank = ReflectingTank(probes, h, length, max_time=args.duration, reflection=1.0)
            run_ = run_reflecting(tank, target, args.duration, absorber, control_dt=dt)
            late = 8 * T
            r = paddle_reflection(run_, tank, target, [0, 1], T, args.duration - late)
            tail = run_.t > args.duration - late
            row[label] = {"re_reflection": r.re_reflection, "incident_error": r.incident_error,
                          "incident": r.incident, "target": r.target,
                          "mean_position": float(np.mean(run_.piston[tail])),
                          "max_position": float(np.max(np.abs(run_.piston)))}
        rows.append(row)
        _log(f"T {T:g} s (kh {row['kh']:.2f}): sent back {row['none']['re_reflection']:.3f} without absorption, "
             f"{row['awas']['re_reflection']:.3f} with AWAS (predicted {row['predicted']:.3f})")
    cmd = _command_line()
    md = [f"Made by `{cmd}`.", "",
          f"A {length:g} m tank, {h:g} m deep, a fully reflecting wall at its end; a regular wave of piston amplitude "
          f"{amplitude * 1e3:g} mm, {args.duration:g} s, the last 8 periods analysed; control step {dt:g} s.", "",
          "| T (s) | kh | sent back: none | AWAS | AWAS predicted | incident error: none | AWAS | paddle mean, AWAS (mm) "
          "| paddle max, AWAS (mm) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['T']:g} | {r['kh']:.2f} | {r['none']['re_reflection']:.3f} | {r['awas']['re_reflection']:.3f} "
                  f"| {r['predicted']:.3f} | {r['none']['incident_error']:.3f} | {r['awas']['incident_error']:.3f} "
                  f"| {1e3 * r['awas']['mean_position']:+.3f} | {1e3 * r['awas']['max_position']:.1f} |")
    md += ["", "* **sent back**: |incident - target| / |reflected| from the two gauges' separation: 1 for a fixed "
           "face, 0 for a perfect absorber. **predicted**: |1 - G e^(-i omega dt)|, G = (H/S) / (omega sqrt(h/g)). "
           "Without absorption the tank never settles (every wave comes back and is sent out again), so its "
           "figure is of a transient, and the incident error shows the build-up.",
           "* **incident error**: |incident - target| / |target|, complex amplitudes; the target is the open tank's "
           "wave for the same path.", ""]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "absorb.md", "\n".join(md))
    write_text_atomic(out / "absorb.json", json.dumps({"command": cmd, "depth": h, "length": length,
                                                       "duration": args.duration, "rows": rows}, indent=1) + "\n")
    _log(f"table: {out / 'absorb.md'}")
    return 0


def _log(msg: str) -> None:
    print(msg, flush=True)


def _table5(args) -> int:
    from ..errors import SceneError
    from ..plan import MODELS
    from . import table5 as T
    from .sweep import run_sweep

    models = [m.strip() for m in args.model.split(",") if m.strip()]
    for m in models:
        if m not in MODELS:
            raise SceneError(f"--model: expected one of {', '.join(MODELS)}, got {m!r}")
    try:
        scenes = T.resolve_cases(args.cases)
    except ValueError as e:
        raise SceneError(f"--cases: {e}") from None
    numerics = _numerics_arg(args.numerics)
    specs = []
    for m in models:
        dps = [None] if m == "linear" or not args.dp else args.dp
        for dp in dps:
            for s in scenes:
                specs.append(T.CaseSpec(scene=s, model=m, dp=dp, gauges=tuple(args.gauges or ()),
                                        steady_cycles=args.steady_cycles,
                                        only_gauges=bool(args.only_gauges and args.gauges),
                                        numerics=numerics if m != "linear" else ()))
    for spec in specs:
        T.build_scene(spec)  # a bad --numerics key or value fails here, naming it, before any run
    budget = args.max_cpu_hours
    if budget is not None and not (math.isfinite(budget) and budget > 0):
        raise SceneError(f"--max-cpu-hours: expected a positive number of hours, got {budget!r}")
    if budget is not None and args.engine == "dask":
        raise SceneError("--max-cpu-hours: needs --engine process or serial (Dask schedules the cases itself)")
    results = run_sweep(specs, args.out, engine=args.engine, workers=args.workers, address=args.address, log=_log,
                        max_cpu_seconds=None if budget is None else budget * 3600.0)
    left = sum(r is None for r in results)
    results = [r for r in results if r is not None]
    if left:
        print(f"{left} of {len(specs)} cases left for the next run (--max-cpu-hours {budget:g}); the table below "
              "is of the cases done")
    cmd = _command_line()
    csv_path = T.write_csv(args.out / "table5.csv", results)
    md_path = _write_table(args.out, results, cmd)
    for g in T.summarise(results):
        print(f"{g['group']:>18s}: {g['with_amplitude']}/{g['cases']} cases, mean |error| "
              f"{_f(g['mean_abs_error_pct'])} %, max {_f(g['max_abs_error_pct'])} % "
              f"(correct Biesel on the same cases {_f(g['biesel_mean_abs_error_pct'])} % / "
              f"{_f(g['biesel_max_abs_error_pct'])} %), {g['mean_cpu_seconds']:.3g} CPU-s per case")
    print(f"table: {csv_path}\ntable: {md_path}")
    return 0


def _report(args) -> int:
    from . import table5 as T
    from .charts import load_results, table5_results

    results = table5_results(load_results(args.out))
    if not results:
        print(f"no cached results under {args.out}/cache", file=sys.stderr)
        return 2
    order = {s: i for i, s in enumerate(T.table5_scenes())}
    results.sort(key=lambda r: (r["tier"] != "linear", -(r["dp"] or 0), order.get(r["scene"], 99),
                                bool(r["spec"].get("only_gauges"))))
    cmd = _command_line()
    print(f"table: {T.write_csv(args.out / 'table5.csv', results)}")
    print(f"table: {_write_table(args.out, results, cmd)}")
    return 0


def _write_table(out: Path, results, cmd: str) -> Path:
    """table5.md: for the planner's tiers (--model auto) each case beside its own reference, from every
    record in ``out`` (the table fills over sittings), else the per tier x resolution table of ``results``."""
    from . import reproduction
    from . import table5 as T
    from .charts import load_results

    if any(r.get("spec", {}).get("model") == "auto" for r in results):
        return reproduction.write(out, load_results(out), cmd, model="auto")
    return T.write_markdown(out / "table5.md", results, command=cmd)


def _f(v):
    return "-" if v is None else f"{v:.1f}"


def _convergence(args) -> int:
    from . import convergence as C

    rows = C.decay_table(args.out)
    if not rows:
        print(f"no cached SPH runs with extra gauges under {args.out}/cache", file=sys.stderr)
        return 2
    C.write_decay(args.out, rows, command=_command_line())
    for r in rows:
        print(f"{r['scene']} dp = {r['dp'] * 1e3:g} mm (H/dp {r['H_over_dp']:.1f}): decay "
              f"{_f(r['decay_per_wavelength_pct'])} % per wavelength, amplitude at 24.6 m {_f(r['amp_last_mm'])} mm")
    if args.figure:
        C.plot_decay(args.figure, args.out)
        print(f"figure: {args.figure}")
    print(f"table: {args.out / 'convergence.md'}")
    return 0


def _hydrostatic(args) -> int:
    from . import convergence as C

    numerics = _numerics_arg(args.numerics)
    rows = C.hydrostatic(args.out, depth=args.depth, dps=args.dp, length=args.length, duration=args.duration,
                         command=_command_line(), numerics=numerics)
    for r in rows:
        print(f"h = {r['depth']} m, dp = {r['dp'] * 1e3:g} mm: bottom pressure {r['pressure_pa']:.1f} Pa vs "
              f"rho g h {r['hydrostatic_pa']:.1f} Pa: error {r['error_pct']:+.2f} % ({r['wall_seconds']:.1f} s)")
    return 0


def _checks(args) -> int:
    from .sph_checks import report

    report(slow=args.slow)
    return 0


def _chart(args) -> int:
    from . import charts

    results = charts.load_results(args.out)
    charts.error_vs_cost(args.figure, results)
    print(f"figure: {args.figure}")
    return 0


def _bench_chart(args) -> int:
    from . import charts

    rows = []
    for p in args.bench_json:
        data = json.loads(Path(p).read_text(encoding="utf-8"))
        for row in (data if isinstance(data, list) else [data]):
            rows.append(dict(row, source=Path(p).stem))
    charts.throughput_chart(args.figure, rows)
    print(f"figure: {args.figure}")
    return 0


def _gauges_and_out(args, run) -> tuple[Optional[list[str]], Path]:
    """--probes as a list (None: every gauge), and --out (default: the folder holding ``run``), made."""
    probes = [p.strip() for p in args.probes.split(",") if p.strip()] if args.probes else None
    out = args.out if args.out is not None else Path(run).parent
    out.mkdir(parents=True, exist_ok=True)
    return probes, out


def _obstacle(args) -> int:
    from . import obstacle as O

    probes, out = _gauges_and_out(args, args.box_run)
    try:
        rows = O.compare(args.box_run, args.flat_run, probes)
    except O.RunFolderError as e:
        print(f"wavegym validate obstacle: {e}", file=sys.stderr)
        return 2
    md = out / "obstacle.md"
    md.write_text(O.markdown(rows, command=_command_line()), encoding="utf-8")
    for r in rows:
        print(f"{r['probe']} (x = {r['x']:g} m): H {1e3 * r['height_box']:.1f} vs {1e3 * r['height_flat']:.1f} mm, "
              f"crest/trough {r['crest_to_trough_box']:.2f} vs {r['crest_to_trough_flat']:.2f}, skewness "
              f"{r['skewness_box']:.2f} vs {r['skewness_flat']:.2f}, asymmetry {r['asymmetry_box']:.2f} vs "
              f"{r['asymmetry_flat']:.2f}")
    if args.figure:
        print(f"figure: {O.plot(args.figure, rows)}")
    print(f"table: {md}")
    return 0


def _obstacle_tiers(args) -> int:
    from . import obstacle as O

    probes, out = _gauges_and_out(args, args.run)
    try:
        result = O.compare_tiers(args.run, args.reference, probes, incident=args.incident)
    except O.RunFolderError as e:
        print(f"wavegym validate obstacle-tiers: {e}", file=sys.stderr)
        return 2
    md = out / "obstacle_tiers.md"
    md.write_text(O.tiers_markdown(result, command=_command_line()), encoding="utf-8")
    for r in result["rows"]:
        print(f"{r['probe']} (x = {r['x']:g} m): crest {1e3 * r['crest_run']:.1f} vs {1e3 * r['crest_ref']:.1f} mm "
              f"({r['crest_diff_pct']:+.1f} %), crest/H({result['incident']}) {r['crest_over_incident_diff_pct']:+.1f} %, "
              f"skewness {r['skewness_diff']:+.3f}, asymmetry {r['asymmetry_diff']:+.3f}")
    if result["particle_steps_ratio"] is not None:
        print(f"particle-steps: {result['run']['particle_steps']:.3g} vs {result['ref']['particle_steps']:.3g} "
              f"({result['particle_steps_ratio']:.2f})")
    print(f"table: {md}")
    return 0


def _tier_map(args) -> int:
    from . import tier_map as M
    from .charts import load_results, table5_results

    rs = M.rows(table5_results(load_results(args.out)))
    if not rs:
        print(f"no cached linear-tier Table 5 results under {args.out}/cache", file=sys.stderr)
        return 2
    s = M.summary(rs)
    (args.out / "tier_map.md").write_text(M.markdown(rs, s, command=_command_line()), encoding="utf-8")
    print(f"{s['cases']} cases: |error| against H/L r = {s['corr_steepness']:.2f}, Ursell r = {s['corr_ursell']:.2f}, "
          f"Stokes a2/a1 r = {s['corr_stokes']:.2f}; mean signed error {s['mean_signed_error_pct']:+.1f} %")
    if args.figure:
        print(f"figure: {M.plot(args.figure, rs)}")
    print(f"table: {args.out / 'tier_map.md'}")
    return 0


def _decay(args) -> int:
    from ..errors import SceneError
    from . import decay as D

    for spec in args.include:  # before any run
        if not Path(spec.partition("=")[0]).is_dir():
            raise SceneError(f"--include: {spec.partition('=')[0]!r} is not a folder")
    if args.report:
        print(D.write_report(args.out).read_text(encoding="utf-8"))
        _decay_figure(args)
        return 0
    if args.wavelengths < 2:
        raise SceneError(f"--wavelengths: need at least 2 gauges for a fit, got {args.wavelengths}")
    numerics = dict(_numerics_arg(args.numerics))
    if args.case.startswith("scene"):
        r = D.run_scene_cached(args.case.partition(":")[2] or None, args.out, numerics, log=_log)
    else:
        try:
            case = D.get_case(args.case)
            # a bad key or value fails here, naming it, before the settle
            D.sph_config(case, args.dp, D.layout(case, args.wavelengths, args.steady_cycles), numerics)
        except ValueError as e:
            raise SceneError(str(e)) from None
        r = D.run_cached(case, args.dp, args.out, args.wavelengths, args.steady_cycles, numerics, log=_log,
                         keep_record=args.record)
    print(D.markdown([r]))
    ps = r.get("phase_speed") or {}
    if "error_nonlinear_pct" in ps:
        print(f"phase speed {ps['c']:.4f} m/s: {ps['error_pct']:+.2f} % against linear dispersion "
              f"({ps['c_linear']:.4f} m/s), {ps['error_nonlinear_pct']:+.2f} % against the closed flume's steady "
              f"wave of H {1e3 * ps['nonlinear_height']:.1f} mm ({ps['c_nonlinear']:.4f} m/s, Stokes fifth order)")
    print(f"table: {D.write_report(args.out)}")
    _decay_figure(args)
    return 0


def _decay_figure(args) -> None:
    if args.figure is None:
        return
    from . import charts as C

    points = C.decay_resolution_points(args.out)
    for spec in args.include:
        folder, _, label = spec.partition("=")
        points += C.decay_resolution_points(folder, label)
    print(f"figure: {C.decay_against_resolution(args.figure, points)}")


def _window(args) -> int:
    from ..errors import SceneError
    from . import window as W

    if args.report:
        print(W.write_report(args.out).read_text(encoding="utf-8"))
        return 0
    if not (args.dp > 0):
        raise SceneError(f"--dp: expected a positive spacing in m, got {args.dp!r}")
    numerics = dict(_numerics_arg(args.numerics))
    try:
        W.setup(args.case, args.dp, numerics)  # a bad case, key or window fails here, before the settle
    except ValueError as e:
        raise SceneError(f"wavegym validate window: {e}") from None
    r = W.run_cached(args.case, args.dp, args.out, numerics, log=_log, command=_command_line())
    print(W.markdown([r]))
    print(f"table: {W.write_report(args.out)}")
    return 0
