"""Where the linear tier stops being trustworthy: its error against the Kobe
experiment per case, against the wave's steepness, Ursell number and second-order
(Stokes) crest correction, beside the paper's SPH, with the planner's tier limits.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from .. import theory


def rows(results: Sequence[dict]) -> list[dict]:
    """One row per linear-tier Table 5 result."""
    from ..plan import LINEAR_STEEPNESS_MAX, LINEAR_URSELL_MAX

    out = []
    for r in results:
        if r.get("tier") != "linear" or r.get("error_pct") is None:
            continue
        T, A, h = r["T"], r["A"], r["h"]
        H = 2.0 * float(theory.biesel_piston(T, h)) * A
        L = float(theory.wavelength(T, h))
        steep, urs = H / L, H * L * L / h ** 3
        out.append({
            "scene": r["scene"], "T": T, "A": A, "h": h, "H": H, "steepness": steep, "ursell": urs,
            "kh": 2 * math.pi / L * h, "stokes_a2_a1": float(theory.stokes_second_order_ratio(H, T, h)),
            "linear_error_pct": r["error_pct"], "paper_sph_error_pct": r.get("paper_sph_error_pct"),
            "planner_linear": steep < LINEAR_STEEPNESS_MAX and urs < LINEAR_URSELL_MAX,
        })
    out.sort(key=lambda d: d["stokes_a2_a1"])
    return out


def _corr(x, y) -> float:
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size < 3 or np.std(x) == 0 or np.std(y) == 0:
        return float("nan")
    return float(np.corrcoef(x, y)[0, 1])


def summary(rs: Sequence[dict]) -> dict:
    """Correlations of |error| with each measure of nonlinearity, and the error inside and
    outside the planner's linear region."""
    err = [abs(r["linear_error_pct"]) for r in rs]
    inside = [abs(r["linear_error_pct"]) for r in rs if r["planner_linear"]]
    outside = [abs(r["linear_error_pct"]) for r in rs if not r["planner_linear"]]
    sph = [abs(r["paper_sph_error_pct"]) for r in rs if r["paper_sph_error_pct"] is not None]
    return {
        "cases": len(rs),
        "corr_steepness": _corr([r["steepness"] for r in rs], err),
        "corr_ursell": _corr([r["ursell"] for r in rs], err),
        "corr_stokes": _corr([r["stokes_a2_a1"] for r in rs], err),
        "mean_signed_error_pct": float(np.mean([r["linear_error_pct"] for r in rs])) if rs else None,
        "mean_abs_error_inside_pct": float(np.mean(inside)) if inside else None, "inside": len(inside),
        "mean_abs_error_outside_pct": float(np.mean(outside)) if outside else None, "outside": len(outside),
        "paper_sph_mean_abs_error_pct": float(np.mean(sph)) if sph else None,
    }


def markdown(rs: Sequence[dict], s: dict, command: str = "") -> str:
    from ..plan import LINEAR_STEEPNESS_MAX, LINEAR_URSELL_MAX

    f = lambda v, nd=1: "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{nd}f}"
    lines = [f"Made by `{command}`." if command else "", "",
             "| case | H (mm) | kh | H/L | Ursell | Stokes a2/a1 | planner | linear error % | paper SPH error % |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rs:
        lines.append(f"| {r['scene']} | {1e3 * r['H']:.1f} | {r['kh']:.2f} | {r['steepness']:.4f} | "
                     f"{r['ursell']:.1f} | {r['stokes_a2_a1']:.3f} | {'linear' if r['planner_linear'] else 'sph'} | "
                     f"{r['linear_error_pct']:+.1f} | {f(r['paper_sph_error_pct'])} |")
    lines += ["",
              f"Over {s['cases']} cases the correlation of the linear tier's |error| with H/L is "
              f"{f(s['corr_steepness'], 2)}, with the Ursell number {f(s['corr_ursell'], 2)} and with the Stokes "
              f"second-order ratio a2/a1 {f(s['corr_stokes'], 2)}; its mean signed error is "
              f"{f(s['mean_signed_error_pct'])} %. Inside the planner's linear region (H/L < "
              f"{LINEAR_STEEPNESS_MAX:g}, Ursell < {LINEAR_URSELL_MAX:g}): {s['inside']} cases, mean |error| "
              f"{f(s['mean_abs_error_inside_pct'])} %; outside: {s['outside']} cases, "
              f"{f(s['mean_abs_error_outside_pct'])} %. The paper's SPH on the same cases: "
              f"{f(s['paper_sph_mean_abs_error_pct'])} %.", ""]
    return "\n".join(lines).lstrip("\n")


def plot(path, rs: Sequence[dict]) -> Path:
    from ..outputs import _pyplot, save_figure
    from ..plan import LINEAR_STEEPNESS_MAX, LINEAR_URSELL_MAX

    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.6), sharey=True)
    for ax, key, label, limit in ((axes[0], "steepness", "steepness H/L", LINEAR_STEEPNESS_MAX),
                                  (axes[1], "ursell", "Ursell number H L$^2$/h$^3$", LINEAR_URSELL_MAX),
                                  (axes[2], "stokes_a2_a1", "Stokes second-order a$_2$/a$_1$", None)):
        for T, mark in ((1.15, "o"), (1.95, "s")):
            sel = [r for r in rs if abs(r["T"] - T) < 1e-9]
            ax.scatter([r[key] for r in sel], [r["linear_error_pct"] for r in sel], marker=mark, color="C0",
                       label=f"linear tier, T = {T:g} s")
            ax.scatter([r[key] for r in sel], [r["paper_sph_error_pct"] for r in sel], marker=mark,
                       facecolors="none", edgecolors="C3", label=f"paper SPH, T = {T:g} s")
        if limit is not None:
            ax.axvline(limit, color="0.5", ls="--", lw=1)
        ax.axhline(0.0, color="0.8", lw=0.8)
        ax.set_xlabel(label)
    axes[0].set_ylabel("amplitude error vs experiment (%)")
    axes[0].legend(fontsize=7)
    fig.suptitle("Kobe Table 5 cases: the linear tier and the paper's SPH against the experiment "
                 "(dashed: the planner's tier limits)", fontsize=9)
    return save_figure(fig, path, dpi=120)
