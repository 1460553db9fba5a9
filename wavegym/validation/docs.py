"""The docs' measured figures, written from the committed records by one command.

    wavegym validate docs            # rewrite every generated block from its records
    wavegym validate docs --check    # exit 1 naming each block that its records no longer give

A Markdown block between ``<!-- generated: NAME -->`` and ``<!-- end generated -->`` (in README.md and
under docs/) is the text :data:`GENERATORS` [NAME] makes from the records it names, so a figure there
cannot drift from its record: rerun the measurement, then this command (the test suite runs the check).
"""
from __future__ import annotations

import csv
import json
import re
import statistics
from pathlib import Path
from typing import Callable, Optional

from ..files import write_text_atomic
from .table5 import PAPER_SPH_GPU_HOURS, PAPER_SPH_MAX_ERROR, PAPER_SPH_MEAN_ERROR

BLOCK = re.compile(r"(<!-- generated: (?P<name>[^ ]*) -->\n)(?P<body>.*?)(<!-- end generated -->)", re.S)
OPEN = re.compile(r"<!-- generated: (?P<name>[^ ]*) -->")

BENCH = "docs/validation/bench"
LINEAR_TABLE5 = "docs/validation/linear/table5.csv"
AUTO_TABLE5 = "docs/validation/auto/table5.csv"
#: the whole tank on the SPH tier with the wave preset, and the dp of its rows the accuracy table quotes (the
#: planner's for the case: depth/dp 20)
SPH_TABLE5, SPH_TABLE5_DP_MM = "docs/validation/sph_filter_harmonic/table5.csv", "20"
DEFAULT_SCENE_RECORD = "docs/validation/decay/scene_default_coefh1.5-settle_coefh1.2-velocity_filter30.json"


class DocsError(ValueError):
    """A generated block that cannot be made: an unknown name, a missing or unreadable record."""


def checkout_root() -> Optional[Path]:
    """The source checkout holding README.md and docs/ (None for an installed package)."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "docs").is_dir() and (root / "README.md").is_file() else None


def _json(root: Path, rel: str):
    try:
        return json.loads((root / rel).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DocsError(f"{rel}: no such record") from None
    except ValueError as e:
        raise DocsError(f"{rel}: not JSON ({e})") from None


def _csv(root: Path, rel: str) -> list[dict]:
    try:
        with (root / rel).open(newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))
    except FileNotFoundError:
        raise DocsError(f"{rel}: no such record") from None


def _case(records: list, name: str, rel: str) -> dict:
    for r in records:
        if r.get("case") == name:
            return r
    raise DocsError(f"{rel}: no case {name!r}")


def _m(v: float) -> str:
    """Particle-steps per second in millions."""
    return f"{v / 1e6:.1f} M"


def _s(v: float) -> str:
    """CPU seconds: whole ones with thousands marked, small ones to two figures."""
    return f"{v:,.0f}" if v >= 10 else f"{v:.2g}"


def speed(root: Path) -> str:
    """The solver's throughput and the SPH env's step and reset, from `wavegym bench` records."""
    one = f"{BENCH}/bench_1thread.json"
    two = f"{BENCH}/bench_2threads.json"
    env = f"{BENCH}/bench_env_2threads.json"
    r1, r2, re_ = _json(root, one), _json(root, two), _json(root, env)
    lines = ["| case | particles | threads | particle-steps/s (median; range over repeats) | per CPU-second | record |",
             "|---|---|---|---|---|---|"]
    for name, label in (("piston_tank_6m_dp1cm", "piston tank 6 m x 0.4 m, dp 1 cm"),
                        ("still_water_6m_dp20mm", "still water 6 m, dp 2 cm")):
        for rec, rel in ((r1, one), (r2, two)):
            c = _case(rec, name, rel)
            lines.append(f"| {label} | {c['particles']:,} | {c['threads']} | **{_m(c['particle_steps_per_s'])}** "
                         f"({c['particle_steps_per_s_min'] / 1e6:.1f}-{_m(c['particle_steps_per_s_max'])}; median of "
                         f"{c['repeat']} x {c['steps']} steps) | {_m(c['particle_steps_per_cpu_s'])} | `{rel}` |")
    lines += ["", "| SPH env (`WaveTank-v0`) | particles | threads | a 0.1 s step (median; range) | solver steps "
              "per step | first reset (settle) | a later reset | record |", "|---|---|---|---|---|---|---|---|"]
    for name, label in (("env_sph_tiny", "tiny scene"), ("env_sph_default", "default scene")):
        c = _case(re_, name, env)
        lines.append(f"| {label} | {c['particles']:,} | {c['threads']} | **{c['seconds_per_interval']:.2f} s** "
                     f"({c['seconds_per_interval_min']:.2f}-{c['seconds_per_interval_max']:.2f}) | "
                     f"{c['solver_steps_per_interval']:.0f} | {c['first_reset_settle_s']:.1f} s "
                     f"({c['settle_time']:g} s of still water) | {1e3 * c['first_reset_cached_s']:.0f} ms | `{env}` |")
    vec_rel = f"{BENCH}/bench_env_vector.json"
    vec = _json(root, vec_rel)
    v = _case(vec, "env_sph_default_vector2", vec_rel)
    one = _case(vec, "env_sph_default", vec_rel)
    lines += ["", f"Training on SPH: {v['envs']} default-scene envs in Gymnasium's async vector env, one solver thread "
              f"each, make **{v['ratio_to_one_env']:.2f} x** the env steps per second of one env with "
              f"{v['one_env_threads']} threads ({v['env_steps_per_s']:.2f} against "
              f"{1 / one['seconds_per_interval']:.2f} per second, measured in one sitting, `{vec_rel}`): "
              + ("the vector env is the faster way to train." if v["ratio_to_one_env"] > 1 else
                 f"one env with all {v['one_env_threads']} threads is the faster way to train.")]
    return "\n".join(lines) + "\n"


BENCH_CASES = (("piston_tank_6m_dp1cm", "piston tank, Symplectic"), ("still_water_6m_dp20mm", "still water, dp 20 mm"),
               ("still_water_6m_dp10mm", "still water, dp 10 mm"), ("still_water_6m_dp7mm", "still water, dp 7 mm"))


def bench_cases(root: Path) -> str:
    """Every solver case of the benchmark, one thread against two."""
    one, two = f"{BENCH}/bench_1thread.json", f"{BENCH}/bench_2threads.json"
    r1, r2 = _json(root, one), _json(root, two)
    lines = ["| case | particles | 1 thread | 2 threads (min, max) | 2 threads, per CPU-second |",
             "|---|---|---|---|---|"]
    for name, label in BENCH_CASES:
        a, b = _case(r1, name, one), _case(r2, name, two)
        lines.append(f"| {label} | {b['particles']:,} | {a['particle_steps_per_s'] / 1e6:.2f} M | "
                     f"{b['particle_steps_per_s'] / 1e6:.2f} M ({b['particle_steps_per_s_min'] / 1e6:.2f}, "
                     f"{b['particle_steps_per_s_max'] / 1e6:.2f}) | {b['particle_steps_per_cpu_s'] / 1e6:.2f} M |")
    return "\n".join(lines) + f"\n\nRecords: `{one}`, `{two}`.\n"


def _table5_stats(rows: list[dict]) -> tuple[int, float, float, float, float, dict]:
    errors = [abs(float(r["error_pct"])) for r in rows if r.get("error_pct") not in (None, "")]
    cpu = [float(r["cpu_s"]) for r in rows if r.get("cpu_s") not in (None, "")]
    tiers: dict = {}
    for r in rows:
        tiers[r["tier"]] = tiers.get(r["tier"], 0) + 1
    return (len(errors), statistics.fmean(errors), max(errors), statistics.median(cpu), max(cpu), tiers)


def accuracy(root: Path) -> str:
    """Table 5 of the reference paper by model: the linear tier, the planner's tier per case, the paper's SPH."""
    lines = ["| model | Kobe cases | mean / max error against the experiment | CPU-s per case (median / max) | "
             "table |", "|---|---|---|---|---|"]
    for rel, label, keep in ((LINEAR_TABLE5, "the linear tier (first-order Biesel)", None),
                             (AUTO_TABLE5, "the planner's tier per case (`--model auto`)", None),
                             (SPH_TABLE5, f"SPH over the whole tank, dp {SPH_TABLE5_DP_MM} mm (the wave preset)",
                              SPH_TABLE5_DP_MM)):
        rows = [r for r in _csv(root, rel) if keep is None or r.get("dp_mm") == keep]
        if not rows:
            raise DocsError(f"{rel}: no case at dp {keep} mm")
        n, mean, worst, cpu_med, cpu_max, tiers = _table5_stats(rows)
        kinds = ", ".join(f"{k} {v}" for k, v in sorted(tiers.items()))
        lines.append(f"| {label} | {n} of 18 ({kinds}) | **{mean:.1f} / {worst:.1f} %** | {_s(cpu_med)} / "
                     f"{_s(cpu_max)} | `{rel.replace('.csv', '.md')}` |")
    lines.append(f"| the paper's DualSPHysics at dp 3 mm | 18 | "
                 f"**{PAPER_SPH_MEAN_ERROR:.1f} / {PAPER_SPH_MAX_ERROR:.1f} "
                 f"%** | {PAPER_SPH_GPU_HOURS:g} GPU-hours | the paper's Table 5 |")
    return "\n".join(lines) + "\n"


def default_scene(root: Path) -> str:
    """What the quick start's run of the default scene measures at its gauge, from the decay benchmark's record
    of the same tank."""
    rel = DEFAULT_SCENE_RECORD
    r = _json(root, rel).get("result")
    if not isinstance(r, dict) or not r.get("gauges") or not isinstance(r.get("pressure"), dict):
        raise DocsError(f"{rel}: no gauge or pressure result")
    g = r["gauges"][0]
    bed = next((q for q in r["pressure"]["levels"] if q.get("name") == "p00"), None)
    if bed is None:
        raise DocsError(f"{rel}: no bed sensor level 'p00'")
    return "\n".join([
        f"| at the gauge, {g['x']:g} m from the piston ({g['x_over_L']:.1f} wavelengths) | SPH | linear | ratio |",
        "|---|---|---|---|",
        f"| steady amplitude, {g['n_waves']} complete waves (mm) | {1e3 * g['amplitude']:.2f} | "
        f"{1e3 * g['reference_amplitude']:.2f} | **{g['ratio']:.3f}** |",
        f"| bed pressure, first harmonic (Pa) against rho g a1 / cosh kh of the gauge's own a1 | "
        f"{bed['first_harmonic_pa']:.0f} | {bed['reference_pa']:.0f} | **{bed['ratio']:.3f}** |",
        "",
        f"{r['particles']:,} particles at dp {1e3 * r['dp']:g} mm (H/dp {r['H_over_dp']:.1f}), {r['steps']:,} steps "
        f"to t = {r['duration']:g} s, {r['cpu_seconds']:.0f} CPU-s for the waves (`{rel}`).",
    ]) + "\n"


AGENTS_SPH_REPORT = "docs/agents/sph_evaluation/report.json"
CONTROLLER_LABELS = {"policy": "residual policy (`ppo_residual_smooth`)",
                     "inverse_biesel": "open loop (inverse Biesel)", "integral_feedback": "integral feedback"}


def agents_sph(root: Path) -> str:
    """The agents' SPH evaluation by scene and controller, from the report `python -m agents.sph_evaluation
    report` writes from its episode records."""
    rows = _json(root, AGENTS_SPH_REPORT)
    lines = ["| SPH scene | controller | episodes (seeds) | mean / worst error | held within 5 % at the end | "
             "mean t5 (s) |", "|---|---|---|---|---|---|"]
    for r in rows:
        t5 = "never" if r["mean_t5_s"] is None else f"{r['mean_t5_s']:.1f}"
        lines.append(f"| {Path(r['scene']).stem} | {CONTROLLER_LABELS.get(r['controller'], r['controller'])} | "
                     f"{r['episodes']} ({r['seeds']}) | {100 * r['mean_abs_error']:.1f} / "
                     f"{100 * r['max_abs_error']:.1f} % | {r['held']} of {r['episodes']} | {t5} |")
    return "\n".join(lines) + f"\n\nTargets {min(t for r in rows for t in r['targets_mm']):g}-" \
        f"{max(t for r in rows for t in r['targets_mm']):g} mm, {rows[0]['episode_seconds']:g} s episodes " \
        f"(`{AGENTS_SPH_REPORT.replace('.json', '.md')}`).\n"


#: every block a doc may hold, by name
GENERATORS: dict[str, Callable[[Path], str]] = {"speed": speed, "accuracy": accuracy, "default_scene": default_scene,
                                                "bench_cases": bench_cases, "agents_sph": agents_sph}


def doc_files(root: Path) -> list[Path]:
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def render(path: Path, root: Path) -> str:
    """The file's text with every generated block made again from its records."""
    text = path.read_text(encoding="utf-8")
    rel = path.relative_to(root)
    opened = [(m.start(), m.group("name")) for m in OPEN.finditer(text)]
    closed = {m.start() for m in BLOCK.finditer(text)}
    for start, name in opened:
        line = text.count("\n", 0, start) + 1
        if name not in GENERATORS:
            raise DocsError(f"{rel}:{line}: no generated block named {name!r} (known: {', '.join(GENERATORS)})")
        if start not in closed:
            raise DocsError(f"{rel}:{line}: block {name!r} has no '<!-- end generated -->'")

    def one(m: re.Match) -> str:
        return m.group(1) + GENERATORS[m.group("name")](root) + m.group(4)

    return BLOCK.sub(one, text)


def update(root: Path, check: bool = False) -> list[str]:
    """The files whose generated blocks their records no longer give; rewritten unless ``check``."""
    stale = []
    for path in doc_files(root):
        text = path.read_text(encoding="utf-8")
        if "<!-- generated:" not in text:
            continue
        new = render(path, root)
        if new != text:
            stale.append(str(path.relative_to(root)))
            if not check:
                write_text_atomic(path, new)
    return stale
