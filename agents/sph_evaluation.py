"""The agents on the SPH tank: every controller, target and policy seed, one episode each, resumable.

    python -m agents.sph_evaluation run --policy runs/agents/ppo_residual_smooth_s0 [more runs ...]
                                        [--scene training] [--targets 0.03 0.045 ...] [--episode-seconds 30]
                                        [--out docs/agents/sph_evaluation] [--max-episodes N]
    python -m agents.sph_evaluation report [--out docs/agents/sph_evaluation]

``run`` plays one episode per (scene, controller, policy run, target) on the SPH tier of the scene, with the
scene's own numerics: the open loop (inverse Biesel), integral feedback and each trained policy (one per
training seed).  Each finished episode is written at once as its own JSON record; a record with the same
settings is read back, not run again, so the evaluation fills over several sittings (``--max-episodes``
stops after that many new ones).  ``report`` writes ``report.md`` and ``report.json`` from every record in
the folder: per scene and controller the mean and worst error of the steady height, the mean and worst time
from which it stays within 5 % (t5, :mod:`agents.rollout`), how many episodes held it at the end, and the CPU
seconds per episode (every thread of the process, the policy's inference included).
"""
from __future__ import annotations

import argparse
import json
import math
import re
import statistics
import sys
from pathlib import Path

from agents import rollout
from agents.baselines import IntegralHeightController, InverseBieselController
from agents.evaluate import LABELS, load_policy
from agents.sph_episodes import (FORMAT, code_version, episode_settings, model_id, play, read_record, record_name,
                                 recorded, scene_numerics)
from agents.train import load_config
from wavegym.files import write_text_atomic

BASELINES = (InverseBieselController.name, IntegralHeightController.name)
DEFAULT_TARGETS = (0.03, 0.045, 0.06, 0.075, 0.09)
DEFAULT_OUT = Path("docs/agents/sph_evaluation")


def run(policies: list[Path], scene: str, targets, episode_seconds: float, out: Path, max_episodes: int | None,
        config: str | None = None, baselines=BASELINES, log=print) -> int:
    """Play every episode not yet recorded (``baselines``: which of them; the policies after them); returns how
    many are left."""
    cfg_path = config or (policies[0] / "config.toml" if policies else "configs/agents/ppo_residual_smooth.toml")
    cfg = load_config(cfg_path)
    jobs = [(name, "", None) for name in baselines] + [("policy", p.name, p) for p in policies]
    ids = {p: model_id(p) for p in policies}
    code, numerics = code_version(), scene_numerics(scene)
    todo = [(c, r, p, t) for c, r, p in jobs for t in targets]
    played, left = 0, 0
    models: dict = {}
    configs = {p: load_config(p / "config.toml") for p in policies}
    for c, r, p, t in todo:
        settings = episode_settings(scene, c, r, t, episode_seconds, ids.get(p, ""), "sph", code, numerics)
        if recorded(out / record_name(scene, c, r, t), settings) is not None:
            continue
        if max_episodes is not None and played >= max_episodes:
            left += 1
            continue
        model = None
        if p is not None:
            if p not in models:
                models[p] = load_policy(p, None, configs[p]["run"]["algorithm"])[0]
            model = models[p]
        rec, _ = play(cfg if p is None else configs[p], c, r, model, scene, t, episode_seconds, out, ids.get(p, ""),
                      log=log, settings=settings)
        ep = rec["episode"]
        log(f"{scene} {c} {r or ''} target {t * 1e3:.0f} mm: {ep['height_m'] * 1e3:.1f} mm "
            f"({100 * ep['rel_error']:+.1f} %), t5 {ep['settle_time_s']}, {ep['cpu_seconds']:.0f} CPU-s")
        played += 1
    return left


def summarise(records: list[dict]) -> list[dict]:
    """One row per (scene, controller): every policy seed's episodes pooled."""
    groups: dict = {}
    for r in records:
        s = r["settings"]
        groups.setdefault((s["scene"], s["controller"], s["episode_seconds"]), []).append(r)
    rows = []
    for (scene, controller, seconds), rs in sorted(groups.items()):
        errs = [abs(r["episode"]["rel_error"]) for r in rs]
        t5 = [r["episode"]["settle_time_s"] for r in rs]
        held = [v for v in t5 if v is not None]
        runs = sorted({r["settings"]["run"] for r in rs})
        # a policy's row names its training run without the seed (the seeds are pooled)
        trained = ", ".join(sorted({re.sub(r"_s[0-9]+$", "", n) for n in runs}))
        label = f"policy (`{trained}`)" if controller == "policy" else LABELS[controller]
        rows.append({"scene": scene, "controller": controller, "label": label, "episode_seconds": seconds,
                     "episodes": len(rs),
                     "seeds": len(runs),
                     "targets_mm": sorted({round(r["settings"]["target_m"] * 1e3, 1) for r in rs}),
                     "mean_abs_error": statistics.fmean(errs), "max_abs_error": max(errs),
                     "held": len(held), "mean_t5_s": statistics.fmean(held) if held else None,
                     "max_t5_s": max(held) if len(held) == len(t5) else None,
                     "cpu_seconds_per_episode": statistics.fmean(r["episode"]["cpu_seconds"] for r in rs),
                     "particles": rs[0]["env"].get("particles")})
    return rows


def markdown(rows: list[dict]) -> str:
    lines = ["| scene | controller | episodes (seeds) | targets (mm) | mean abs error | worst | held within 5 % at "
             "the end | mean t5 (s) | worst t5 (s) | CPU-s per episode |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        worst_t5 = "never" if r["max_t5_s"] is None else f"{r['max_t5_s']:.1f}"  # some episode never held it
        mean_t5 = "never" if r["mean_t5_s"] is None else f"{r['mean_t5_s']:.1f}"
        lines.append(f"| {Path(r['scene']).stem} ({r['particles']:,} particles) | {r['label']} | "
                     f"{r['episodes']} ({r['seeds']}) | {', '.join(f'{t:g}' for t in r['targets_mm'])} | "
                     f"{100 * r['mean_abs_error']:.1f} % | {100 * r['max_abs_error']:.1f} % | {r['held']} of "
                     f"{r['episodes']} | {mean_t5} | {worst_t5} | {r['cpu_seconds_per_episode']:.0f} |")
    return "\n".join(lines)


def numerics_label(numerics: dict) -> str:
    pinned = ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                       for k, v in sorted((numerics.get("pinned") or {}).items()))
    return f"the `{numerics.get('preset')}` preset" + (f" with {pinned}" if pinned else "")


def report(out: Path) -> Path:
    """report.md and report.json from the records of the current code (those of other code are counted, not
    pooled: they await a run)."""
    every = [r for r in (read_record(p) for p in sorted(out.glob("*__*__*.json"))) if r is not None
             and r["settings"].get("format") == FORMAT]
    code = code_version()
    records = [r for r in every if r["settings"].get("code") == code]
    if not records:
        raise SystemExit(f"{out}: no episode records of this code (run `python -m agents.sph_evaluation run`)")
    rows = summarise(records)
    secs = sorted({r["episode_seconds"] for r in rows})
    scenes = {}
    for r in records:
        scenes.setdefault(r["settings"]["scene"], numerics_label(r["settings"]["numerics"]))
    stale = len(every) - len(records)
    text = ("# The agents on the SPH tank\n\nGenerated by `python -m agents.sph_evaluation report` from the episode "
            f"records in this folder. Episodes of {', '.join(f'{s:g}' for s in secs)} s on the SPH tier of each "
            "scene with its own numerics; the steady height is the mean zero-up-crossing height at the far gauge "
            f"over the last {rollout.STEADY_PERIODS:g} periods, t5 the time from which every two-wave mean stays "
            "within 5 % of the target (over the episodes that held it at the end). The policy's rows pool its "
            "training seeds. Numerics: " + "; ".join(f"{Path(k).stem}: {v}" for k, v in sorted(scenes.items()))
            + f". Code {code}" + (f"; {stale} record{'s' if stale != 1 else ''} of other code left out"
                                  if stale else "")
            + ".\n\n"
            + markdown(rows) + "\n")
    write_text_atomic(out / "report.json", json.dumps(rows, indent=1))
    return write_text_atomic(out / "report.md", text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.sph_evaluation", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="play the episodes not yet recorded")
    r.add_argument("--policy", type=Path, nargs="*", default=[], help="training run folders (one per seed)")
    r.add_argument("--config", help="agent config for the baselines' env (default: the first policy's)")
    r.add_argument("--scene", default="training")
    r.add_argument("--targets", type=float, nargs="+", default=list(DEFAULT_TARGETS))
    r.add_argument("--episode-seconds", type=float, default=30.0)
    r.add_argument("--out", type=Path, default=DEFAULT_OUT)
    r.add_argument("--max-episodes", type=int, default=None)
    r.add_argument("--baselines", nargs="*", choices=BASELINES, default=list(BASELINES),
                   help="which baselines to play (default both; none: the policies only)")
    r.add_argument("--threads", type=int, default=1, help="torch threads")
    rep = sub.add_parser("report", help="write report.md and report.json from the records")
    rep.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    if args.command == "report":
        print(report(args.out).read_text())
        return 0
    for p in args.policy:
        if not (p / "config.toml").is_file() or not (p / "final_model.zip").is_file():
            ap.error(f"--policy {p}: not a finished training run (config.toml and final_model.zip)")
    if not all(t > 0 and math.isfinite(t) for t in args.targets):
        ap.error(f"--targets: heights in metres above 0, got {args.targets}")
    import torch

    torch.set_num_threads(args.threads)
    left = run(args.policy, args.scene, args.targets, args.episode_seconds, args.out, args.max_episodes,
               config=args.config, baselines=args.baselines)
    print(f"{left} episodes left" if left else "every episode recorded")
    return 0


if __name__ == "__main__":
    sys.exit(main())
