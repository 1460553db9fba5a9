"""The submerged box against the undisturbed tank: wave shape at each gauge.

Two finished ``wavegym run`` folders of the same scene, one with the box and
one without.  Over each gauge's steady window (the box run's, from its
summary.json) the complete waves give crest, trough, height, skewness and
asymmetry (:func:`wavegym.analysis.wave_shape`): over the box the crest sharpens
(skewness up, crest/trough up) and the wave pitches forward (asymmetry down).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Optional, Sequence

from ..analysis import NotEnoughWaves, wave_shape
from ..outputs import read_probes_csv

KEYS = ("height", "crest", "trough", "crest_to_trough", "skewness", "asymmetry")


class RunFolderError(ValueError):
    """A run folder without what the comparison needs (names the folder and the file)."""


def _read_run(folder: Path) -> tuple[dict, list[str], object, object]:
    folder = Path(folder)
    summary_path, csv_path = folder / "summary.json", folder / "probes.csv"
    for p in (summary_path, csv_path):
        if not p.is_file():
            raise RunFolderError(f"{p}: missing (is {folder} a finished `wavegym run` output folder?)")
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise RunFolderError(f"{summary_path}: not valid JSON ({e})") from None
    if summary.get("diverged"):
        raise RunFolderError(f"{summary_path}: the run diverged ({summary['diverged']})")
    names, t, v = read_probes_csv(csv_path)
    return summary, names, t, v


def _common_gauges(kinds: dict, names: Sequence[str], other: Sequence[str], probes, dir_a, dir_b) -> list[str]:
    """The elevation gauges (in ``names``' order) recorded in both runs, or the ``probes`` asked for,
    each of which must be one of them."""
    wanted = [n for n in names if kinds.get(n, {}).get("kind") == "elevation" and n in other]
    if probes:
        missing = [p for p in probes if p not in wanted]
        if missing:
            raise RunFolderError(f"gauge(s) {', '.join(missing)} not recorded as elevation in both {dir_a} "
                                 f"and {dir_b} (both have: {', '.join(wanted) or 'none'})")
        wanted = list(probes)
    return wanted


def compare(box_dir, flat_dir, probes: Optional[Sequence[str]] = None) -> list[dict]:
    """One row per elevation gauge in both runs: shape with the box, without, and the change."""
    box, bnames, bt, bv = _read_run(box_dir)
    flat, fnames, ft, fv = _read_run(flat_dir)
    kinds = {p["name"]: p for p in box.get("probes", [])}
    wanted = _common_gauges(kinds, bnames, fnames, probes, box_dir, flat_dir)
    rows = []
    for name in wanted:
        w = box.get("steady_amplitudes", {}).get(name)
        if not w or w.get("t_start") is None:
            raise RunFolderError(f"{Path(box_dir) / 'summary.json'}: no steady window for gauge {name!r}")
        row = {"probe": name, "x": kinds[name]["x"], "t_start": w["t_start"], "t_end": w["t_end"]}
        shapes = {}
        for tag, t, v, names in (("box", bt, bv, bnames), ("flat", ft, fv, fnames)):
            try:
                shapes[tag] = wave_shape(t, v[:, names.index(name)], w["t_start"], w["t_end"])
            except NotEnoughWaves as e:
                raise RunFolderError(f"gauge {name!r} of the {tag} run: {e}") from None
            for k in KEYS:
                row[f"{k}_{tag}"] = float(getattr(shapes[tag], k))
            row[f"n_waves_{tag}"] = shapes[tag].n_waves
        row["profiles"] = {tag: (s.phase.tolist(), s.profile.tolist()) for tag, s in shapes.items()}
        rows.append(row)
    return rows


def markdown(rows: Sequence[dict], command: str = "") -> str:
    lines = [f"Made by `{command}`." if command else "", "",
             "| gauge | x (m) | window (s) | H box / flat (mm) | crest box / flat (mm) | trough box / flat (mm) "
             "| crest/trough box / flat | skewness box / flat | asymmetry box / flat |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        mm = lambda k: f"{1e3 * r[k + '_box']:.1f} / {1e3 * r[k + '_flat']:.1f}"
        nd = lambda k: f"{r[k + '_box']:.2f} / {r[k + '_flat']:.2f}"
        lines.append(f"| {r['probe']} | {r['x']:g} | {r['t_start']:.1f}-{r['t_end']:.1f} | {mm('height')} | "
                     f"{mm('crest')} | {mm('trough')} | {nd('crest_to_trough')} | {nd('skewness')} | "
                     f"{nd('asymmetry')} |")
    lines += ["", "Skewness <eta^3>/sigma^3 (> 0: crests sharper than troughs); asymmetry <H(eta)^3>/sigma^3 "
              "with H the Hilbert transform (< 0: steep front, wave pitched forward); both over the complete "
              "waves of the box run's steady window, eta about the mean level."]
    return "\n".join(lines).lstrip("\n") + "\n"


def plot(path, rows: Sequence[dict], title: str = "") -> Path:
    """The mean wave (eta against phase) with and without the box, one panel per gauge."""
    from ..outputs import _pyplot, save_figure

    plt = _pyplot()
    fig, axes = plt.subplots(1, len(rows), figsize=(3.6 * len(rows), 3.4), sharey=True, squeeze=False)
    for ax, r in zip(axes[0], rows):
        for tag, style in (("flat", dict(color="0.5", ls="--", label="no box")),
                           ("box", dict(color="C0", label="box"))):
            ph, prof = r["profiles"][tag]
            ax.plot(ph, [1e3 * v for v in prof], **style)
        ax.axhline(0.0, color="0.8", lw=0.8)
        ax.set_title(f"{r['probe']} (x = {r['x']:g} m)\nskew {r['skewness_box']:.2f} vs {r['skewness_flat']:.2f}, "
                     f"asym {r['asymmetry_box']:.2f} vs {r['asymmetry_flat']:.2f}", fontsize=8)
        ax.set_xlabel("phase from the up-crossing")
    axes[0][0].set_ylabel("mean wave eta (mm)")
    axes[0][0].legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=9)
    return save_figure(fig, path, dpi=120)


# --- the same box scene by two tiers (the coupled window against the full SPH tank) ---------------------
TIER_KEYS = ("height", "crest", "trough", "skewness", "asymmetry")


def _window_of(summary: dict, name: str, folder) -> tuple[float, float]:
    w = summary.get("steady_amplitudes", {}).get(name)
    if not w or w.get("t_start") is None:
        raise RunFolderError(f"{Path(folder) / 'summary.json'}: no steady window for gauge {name!r}")
    return float(w["t_start"]), float(w["t_end"])


def _cost(summary: dict) -> dict:
    c = summary.get("cost", {})
    return {"tier": summary.get("tier"), "particles": int(c.get("particles", 0) or 0),
            "steps": int(c.get("steps", 0) or 0), "particle_steps": float(c.get("particle_steps", 0.0) or 0.0),
            "wall_seconds": c.get("wall_seconds"), "window": summary.get("window")}


def compare_tiers(run_dir, ref_dir, probes: Optional[Sequence[str]] = None,
                  incident: Optional[str] = None) -> dict:
    """The same scene run by two tiers: wave shape at each gauge in both, and the differences.

    Each gauge is read over the overlap of the two runs' steady windows.  Crest and height
    depend on the height the wave arrives with (the full SPH tank loses some on its way from the
    piston, the coupled window gets the linear tier's); ``crest_over_incident`` divides the crest by
    the height at the ``incident`` gauge (default: the elevation gauge nearest the piston) of the
    same run, ``crest_over_height`` by the height at the gauge itself, and skewness and asymmetry are
    normalised by the wave's own variance.
    """
    run, rnames, rt, rv = _read_run(run_dir)
    ref, fnames, ft, fv = _read_run(ref_dir)
    kinds = {p["name"]: p for p in ref.get("probes", [])}
    wanted = _common_gauges(kinds, fnames, rnames, probes, ref_dir, run_dir)
    if not wanted:
        raise RunFolderError(f"{run_dir} and {ref_dir} have no elevation gauge in common")
    incident = incident or min(wanted, key=lambda n: kinds[n]["x"])
    if incident not in wanted:
        raise RunFolderError(f"incident gauge {incident!r} is not among the compared gauges ({', '.join(wanted)})")
    rows = []
    for name in wanted:
        a0, a1 = _window_of(run, name, run_dir)
        b0, b1 = _window_of(ref, name, ref_dir)
        t0, t1 = max(a0, b0), min(a1, b1)
        row = {"probe": name, "x": kinds[name]["x"], "t_start": t0, "t_end": t1}
        for tag, t, v, names in (("run", rt, rv, rnames), ("ref", ft, fv, fnames)):
            try:
                s = wave_shape(t, v[:, names.index(name)], t0, t1)
            except NotEnoughWaves as e:
                raise RunFolderError(f"gauge {name!r} of {run_dir if tag == 'run' else ref_dir}: {e}") from None
            for k in TIER_KEYS:
                row[f"{k}_{tag}"] = float(getattr(s, k))
            row[f"n_waves_{tag}"] = s.n_waves
        rows.append(row)
    by = {r["probe"]: r for r in rows}
    for r in rows:
        for tag in ("run", "ref"):
            r[f"crest_over_incident_{tag}"] = r[f"crest_{tag}"] / by[incident][f"height_{tag}"]
            r[f"crest_over_height_{tag}"] = r[f"crest_{tag}"] / r[f"height_{tag}"]
        for k in ("height", "crest", "crest_over_incident", "crest_over_height"):
            r[f"{k}_diff_pct"] = 100.0 * (r[f"{k}_run"] / r[f"{k}_ref"] - 1.0)
        for k in ("skewness", "asymmetry"):
            r[f"{k}_diff"] = r[f"{k}_run"] - r[f"{k}_ref"]
    run_cost, ref_cost = _cost(run), _cost(ref)
    ratio = (run_cost["particle_steps"] / ref_cost["particle_steps"]) if ref_cost["particle_steps"] else None
    return {"rows": rows, "incident": incident, "run": run_cost, "ref": ref_cost,
            "particle_steps_ratio": ratio}


def tiers_markdown(result: dict, command: str = "", run_label: str = "", ref_label: str = "") -> str:
    """The two-tier comparison as a markdown table, with each run's cost."""
    rl = run_label or result["run"]["tier"] or "run"
    fl = ref_label or result["ref"]["tier"] or "reference"
    lines = [f"Made by `{command}`." if command else "", "",
             f"| gauge | x (m) | window (s) | H {rl} / {fl} (mm) | H diff | crest {rl} / {fl} (mm) | crest diff "
             f"| crest / H at {result['incident']} {rl} / {fl} | diff | crest / H {rl} / {fl} | diff "
             f"| skewness {rl} / {fl} | diff | asymmetry {rl} / {fl} | diff |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        mm = lambda k: f"{1e3 * r[k + '_run']:.1f} / {1e3 * r[k + '_ref']:.1f}"
        nd = lambda k: f"{r[k + '_run']:.3f} / {r[k + '_ref']:.3f}"
        lines.append(f"| {r['probe']} | {r['x']:g} | {r['t_start']:.1f}-{r['t_end']:.1f} | {mm('height')} | "
                     f"{r['height_diff_pct']:+.1f} % | {mm('crest')} | {r['crest_diff_pct']:+.1f} % | "
                     f"{nd('crest_over_incident')} | {r['crest_over_incident_diff_pct']:+.1f} % | {nd('crest_over_height')} | "
                     f"{r['crest_over_height_diff_pct']:+.1f} % | {nd('skewness')} | "
                     f"{r['skewness_diff']:+.3f} | {nd('asymmetry')} | {r['asymmetry_diff']:+.3f} |")
    lines += ["", "| run | tier | particles | steps | particle-steps | wall (s) |", "|---|---|---|---|---|---|"]
    for tag, label in (("run", rl), ("ref", fl)):
        c = result[tag]
        wall = f"{c['wall_seconds']:,.0f}" if c["wall_seconds"] is not None else "-"
        lines.append(f"| {label} | {c['tier']} | {c['particles']:,} | {c['steps']:,} | {c['particle_steps']:.3g} | "
                     f"{wall} |")
    if result["particle_steps_ratio"] is not None:
        lines += ["", f"Particle-steps {rl} / {fl}: {result['particle_steps_ratio']:.2f}."]
    lines += ["", "Each gauge over the overlap of the two runs' steady windows; diff: "
              f"{rl} against {fl} (relative for heights and crests, absolute for skewness and asymmetry). "
              f"crest / H at {result['incident']}: the crest over the height of the same run at the gauge "
              "nearest the piston, which takes out the height the wave arrives with; crest / H: over the "
              "height at the gauge itself."]
    return "\n".join(lines).lstrip("\n") + "\n"
