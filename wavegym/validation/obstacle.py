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


def compare(box_dir, flat_dir, probes: Optional[Sequence[str]] = None) -> list[dict]:
    """One row per elevation gauge in both runs: shape with the box, without, and the change."""
    box, bnames, bt, bv = _read_run(box_dir)
    flat, fnames, ft, fv = _read_run(flat_dir)
    kinds = {p["name"]: p for p in box.get("probes", [])}
    wanted = [n for n in bnames if kinds.get(n, {}).get("kind") == "elevation" and n in fnames]
    if probes:
        missing = [p for p in probes if p not in wanted]
        if missing:
            raise RunFolderError(f"gauge(s) {', '.join(missing)} not recorded as elevation in both {box_dir} "
                                 f"and {flat_dir} (both have: {', '.join(wanted) or 'none'})")
        wanted = list(probes)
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
