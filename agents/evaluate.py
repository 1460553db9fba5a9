"""Evaluate a trained policy and the two baselines over a set of target wave heights.

    python -m agents.evaluate --run runs/agents/ppo_linear [--tier linear|sph] [--targets 0.03 0.05 ...]
                              [--episode-seconds 40] [--controllers policy inverse_biesel integral_feedback]
                              [--out DIR] [--tag NAME]
    python -m agents.evaluate --config configs/agents/ppo_linear.toml --controllers inverse_biesel ...
    python -m agents.evaluate --run runs/agents/ppo_residual --tank-gain 0.6 ...   (a held-out linear tank)
    python -m agents.evaluate --run runs/agents/ppo_residual --tier sph --numerics coefsound=40,alpha=0.005 ...
    python -m agents.evaluate --gap runs/.../eval_linear.json runs/.../eval_sph.json [more_sph.json ...]
    python -m agents.evaluate --summary docs/agents/a.json docs/agents/b.json ...   (mean and worst case)

Every controller runs one episode per target in the same environment (the
run's ``[env]`` settings, with the tier, scene and episode length given here;
the target range, hence the observation's scaling, is the training one).  The
achieved height is the mean zero-up-crossing height at the far gauge over the
last four target periods, the time to reach the target the end of the first
wave from which on every two-wave mean stays within 5 % of it
(:mod:`agents.rollout`).  On the linear tier the tank is the lossless one
unless ``--tank-gain`` / ``--loss-per-wavelength`` set another (the far gauge's
height over Biesel's, :class:`agents.envs.RandomTank`); on the SPH tier
``--numerics KEY=V,...`` replaces keys of the scene's [numerics] (checked as the
scene file's would be).  The policy and the baselines run on the same tank,
targets and episode length.  Writes ``TAG.csv`` (one row
per controller and target), ``TAG.json`` (the same plus means) and ``TAG.png``
(achieved vs target, and the gauge record of one target per controller) to
``--out`` (default: the run folder, or runs/agents/baselines), and prints a
Markdown table.  ``--gap`` compares two such JSON files (a policy trained on
one tier evaluated on two) target by target.

Multi-fidelity: the policy trained on the linear tier is evaluated with
``--tier sph`` on the SPH tank of the same scene; SPH episodes cost minutes on
two CPU cores, so keep that evaluation to a few targets.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from agents import rollout
from agents.baselines import IntegralHeightController, InverseBieselController, make_baseline
from agents.train import algorithm_class, load_config, make_env
from wavegym.plan import TIERS

NOMINAL_TANK = {"gain": 1.0, "loss_per_wavelength": 0.0}

CONTROLLERS = ("policy", InverseBieselController.name, IntegralHeightController.name)
LABELS = {"policy": "policy", InverseBieselController.name: "inverse Biesel (open loop)",
          IntegralHeightController.name: "integral feedback"}
COLORS = {"policy": "tab:red", InverseBieselController.name: "tab:blue", IntegralHeightController.name: "tab:green"}
MARKS = {"policy": "o", InverseBieselController.name: "s", IntegralHeightController.name: "^"}


def load_policy(run_dir: Path | None, model_file: Path | None, algorithm: str):
    path = model_file or (run_dir / "final_model.zip")
    if not path.exists():
        raise FileNotFoundError(f"no trained model at {path}")
    return algorithm_class(algorithm).load(path, device="cpu"), path


def make_actor(name: str, env, model=None):
    if name == "policy":
        return rollout.SB3Actor(model)
    base = env.unwrapped
    return rollout.ControllerActor(make_baseline(name, base.scene, base.target_period))


def scene_with_numerics(cfg, scene: str | None, numerics: dict):
    """The evaluation's scene (``scene`` or the config's [env].scene) with keys of its [numerics]
    replaced by ``numerics``, checked as the scene file's would be."""
    from wavegym.scene import load_scene
    from wavegym.scene import with_numerics

    return with_numerics(load_scene(scene or cfg["env"].get("scene")), dict(numerics))


def run_evaluation(cfg, controllers, targets, tier: str | None = None, scene: str | None = None,
                   episode_seconds: float | None = None, model=None, seed: int = 0, log=print,
                   tank: dict | None = None, numerics: dict | None = None):
    """{controller: rollout.evaluate(...) result} plus the env settings used.  Every controller gets
    its own environment of the same settings and tank (``tank``: gain and loss_per_wavelength of the
    linear tier, default the lossless tank; ignored on the SPH tier); the policy's has the config's
    agent wrappers, the baselines drive the piston directly.  ``numerics`` replaces keys of the
    scene's [numerics] (the SPH tier's; refused on the linear tier, which has none)."""
    overrides = {}
    if tier:
        overrides["model"] = tier
    if scene:
        overrides["scene"] = scene
    if numerics:
        if (tier or cfg["env"].get("model")) == "linear":
            raise ValueError(f"--numerics {numerics} apply to the SPH tier only, not the linear tier")
        overrides["scene"] = scene_with_numerics(cfg, scene, numerics)
    if episode_seconds:
        overrides["episode_seconds"] = float(episode_seconds)
    out, settings = {}, None
    for name in controllers:
        if name == "policy" and model is None:
            raise ValueError("the policy needs a trained model (--run or --model-file)")
        env = make_env(cfg, seed=seed, env_overrides=overrides, tank=False, agent_wrappers=name == "policy")
        if env.unwrapped.tier == "linear":
            env.close()
            env = make_env(cfg, seed=seed, env_overrides=overrides, tank={**NOMINAL_TANK, **(tank or {})},
                           agent_wrappers=name == "policy")
        elif tank and tank != NOMINAL_TANK:
            raise ValueError(f"a tank gain or loss applies to the linear tier only, not {env.unwrapped.tier!r}")
        base = env.unwrapped
        if settings is None:
            settings = {"scene": base.scene.name, "tier": base.tier, "episode_seconds": base.episode_seconds,
                        "control_interval": base.control_interval, "target_period": base.target_period,
                        "particles": int(base.model.n_particles)}
            if base.tier == "linear":
                settings["tank"] = {**NOMINAL_TANK, **(tank or {})}
            if numerics:
                settings["numerics"] = dict(numerics)
        actor = make_actor(name, env, model)
        t0 = time.perf_counter()
        res = rollout.evaluate(actor, env, targets, seed=seed, keep_series=True)
        log(f"  {name:>18s} on {settings['tier']}: mean |error| {100 * res['mean_rel_error']:.1f} %, "
            f"mean time to 5 % {res['mean_settle_time']:.1f} s ({time.perf_counter() - t0:.0f} s)")
        out[name] = res
        env.close()
    return out, settings


def _finite(v):
    return None if v is None or not math.isfinite(v) else v


def write_results(results, settings, out_dir: Path, tag: str, meta: dict) -> dict:
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, res in results.items():
        for e in res["episodes"]:
            rows.append({"controller": name, "target_m": e.target, "height_m": e.height, "error_m": e.error,
                         "rel_error": e.rel_error, "height_std_m": e.height_std, "height_rms_m": e.height_rms,
                         "env_height_m": e.env_height, "settle_time_s": _finite(e.settle_time),
                         "reward": e.reward, "steps": e.steps, "wall_s": e.wall_s, "diverged": e.diverged or ""})
    with (out_dir / f"{tag}.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else ("inf" if v is None else v))
                        for k, v in r.items()})
    summary = {
        **meta, **settings,
        "controllers": {name: {"mean_reward": res["mean_reward"], "mean_abs_error_m": res["mean_abs_error"],
                               "mean_rel_error": res["mean_rel_error"], "max_rel_error": res["max_rel_error"],
                               "mean_settle_time_s": _finite(res["mean_settle_time"]),
                               "max_settle_time_s": _finite(res["max_settle_time"]),
                               "settled": sum(math.isfinite(e.settle_time) for e in res["episodes"])}
                        for name, res in results.items()},
        "episodes": rows,
    }
    (out_dir / f"{tag}.json").write_text(json.dumps(summary, indent=1))
    plot_results(results, settings, out_dir / f"{tag}.png")
    return summary


def plot_results(results, settings, png: Path) -> None:
    """Achieved vs target; the two-wave height at the gauge over time (over the target) for every
    target; the gauge record of the middle target, per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax1, ax2) = plt.subplots(1, 3, figsize=(17, 4.6), gridspec_kw={"width_ratios": [1, 1.4, 1.4]})
    top = 0.0
    for name, res in results.items():
        tg = np.array([e.target for e in res["episodes"]])
        h = np.array([e.height for e in res["episodes"]])
        top = max(top, tg.max(), h.max())
        ax.plot(tg * 1e3, h * 1e3, MARKS.get(name, "o"), color=COLORS.get(name), ms=7, mfc="none", mew=1.5,
                label=f"{LABELS.get(name, name)}: mean |err| {100 * res['mean_rel_error']:.1f} %")
    ax.plot([0, top * 1.1e3], [0, top * 1.1e3], "k--", lw=0.8, label="achieved = target")
    ax.set_xlabel("target height H* (mm)")
    ax.set_ylabel("achieved steady height H (mm)")
    title = f"{settings['scene']} scene, {settings['tier']} tier"
    if settings.get("tank") and settings["tank"] != NOMINAL_TANK:
        title += f" (gain {settings['tank']['gain']:g}, loss/L {settings['tank']['loss_per_wavelength']:g})"
    ax.set_title(title + f", {settings['episode_seconds']:g} s", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    period = float(settings["target_period"])
    for name, res in results.items():
        for i, e in enumerate(res["episodes"]):
            tt, hh = rollout.height_history(e.t, e.eta, period)
            ax1.plot(tt, hh / e.target, color=COLORS.get(name), lw=0.9, alpha=0.75,
                     label=LABELS.get(name, name) if i == 0 else None)
    ax1.axhspan(1 - rollout.SETTLE_TOLERANCE, 1 + rollout.SETTLE_TOLERANCE, color="0.85", zorder=0)
    ax1.set_ylim(0, 2)
    ax1.set_xlabel("t (s)")
    ax1.set_ylabel("two-wave mean height at the gauge / H*")
    ax1.set_title("every target (grey band: within 5 %)", fontsize=9)
    ax1.legend(fontsize=7, loc="lower right")
    ax1.grid(alpha=0.3)
    for name, res in results.items():
        eps = sorted(res["episodes"], key=lambda e: e.target)
        e = eps[len(eps) // 2]
        ax2.plot(e.t, e.eta * 1e3, color=COLORS.get(name), lw=0.8, label=LABELS.get(name, name))
    if results:
        eps = sorted(next(iter(results.values()))["episodes"], key=lambda e: e.target)
        e = eps[len(eps) // 2]
        for s_ in (-0.5, 0.5):
            ax2.axhline(s_ * e.target * 1e3, color="0.3", lw=0.8, ls=":")
        ax2.set_title(f"far-gauge elevation, target H* = {e.target * 1e3:.0f} mm (dotted: +/- H*/2)", fontsize=9)
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("eta (mm)")
    ax2.legend(fontsize=7, loc="lower left")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def markdown_table(summary: dict) -> str:
    rows = summary["episodes"]
    names = list(summary["controllers"])
    targets = sorted({r["target_m"] for r in rows})
    head = ("| target H* (mm) | " + " | ".join(f"{LABELS.get(n, n)}: H (mm), error, t5 (s)" for n in names)
            + " |")
    lines = [head, "|" + "---|" * (len(names) + 1)]
    for tg in targets:
        cells = []
        for n in names:
            r = next((r for r in rows if r["controller"] == n and r["target_m"] == tg), None)
            cells.append("" if r is None else f"{r['height_m'] * 1e3:.1f}, {100 * r['rel_error']:+.1f} %, "
                                              f"{_t5(r.get('settle_time_s'))}")
        lines.append(f"| {tg * 1e3:.0f} | " + " | ".join(cells) + " |")
    means = [f"mean abs {100 * summary['controllers'][n]['mean_rel_error']:.1f} %, reward "
             f"{summary['controllers'][n]['mean_reward']:.1f}" for n in names]
    if all("max_rel_error" in summary["controllers"][n] for n in names):
        means = [f"mean abs {100 * c['mean_rel_error']:.1f} % (worst {100 * c['max_rel_error']:.1f} %), "
                 f"t5 {_t5(c['mean_settle_time_s'])} (worst {_t5(c['max_settle_time_s'])})"
                 for c in (summary["controllers"][n] for n in names)]
    lines.append("| **mean** | " + " | ".join(means) + " |")
    return "\n".join(lines)


def _t5(v) -> str:
    return "never" if v is None else f"{v:.1f}"


def condition_label(summary: dict) -> str:
    label = f"{summary['tier']}"
    tank = summary.get("tank")
    if tank and tank != NOMINAL_TANK:
        label += f", gain {tank['gain']:g}" + (f", loss/L {tank['loss_per_wavelength']:g}"
                                               if tank["loss_per_wavelength"] else "")
    if summary.get("numerics"):
        label += " (" + ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                                  for k, v in sorted(summary["numerics"].items())) + ")"
    return label + f", {summary['episode_seconds']:g} s"


def summary_table(*paths: Path) -> str:
    """One row per evaluation file and controller: mean and worst |error| of the steady height and
    mean and worst time to within 5 % (never: not within it at the end of some episode)."""
    lines = ["| tank, episode | targets (mm) | controller | mean abs error | worst abs error | mean t5 (s) | "
             "worst t5 (s) |", "|---|---|---|---|---|---|---|"]
    for p in paths:
        sm = json.loads(Path(p).read_text())
        targets = sorted({r["target_m"] for r in sm["episodes"]})
        tg = ", ".join(f"{t * 1e3:.0f}" for t in targets)
        for n, c in sm["controllers"].items():
            lines.append(f"| {condition_label(sm)} | {tg} | {LABELS.get(n, n)} | {100 * c['mean_rel_error']:.1f} % | "
                         f"{100 * c['max_rel_error']:.1f} % | {_t5(c['mean_settle_time_s'])} | "
                         f"{_t5(c['max_settle_time_s'])} |")
    return "\n".join(lines)


def gap_table(a_path: Path, *b_paths: Path) -> str:
    """Target by target, each controller's achieved height on two evaluations (e.g. linear vs SPH);
    the second may be split over several files (e.g. the baselines and the policy run separately)."""
    a = json.loads(Path(a_path).read_text())
    bs = [json.loads(Path(p).read_text()) for p in b_paths]
    b = {"tier": bs[0]["tier"], "episodes": [r for x in bs for r in x["episodes"]]}
    lines = [f"| controller | target H* (mm) | H on {a['tier']} (mm) | H on {b['tier']} (mm) | "
             f"error {a['tier']} | error {b['tier']} | gap H_{b['tier']} / H_{a['tier']} - 1 |",
             "|---|---|---|---|---|---|---|"]
    for rb in b["episodes"]:
        ra = next((r for r in a["episodes"] if r["controller"] == rb["controller"]
                   and abs(r["target_m"] - rb["target_m"]) < 1e-12), None)
        if ra is None:
            continue
        gap = rb["height_m"] / ra["height_m"] - 1 if ra["height_m"] > 0 else math.nan
        lines.append(f"| {LABELS.get(rb['controller'], rb['controller'])} | {rb['target_m'] * 1e3:.0f} | "
                     f"{ra['height_m'] * 1e3:.1f} | {rb['height_m'] * 1e3:.1f} | {100 * ra['rel_error']:+.1f} % | "
                     f"{100 * rb['rel_error']:+.1f} % | {100 * gap:+.1f} % |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.evaluate", description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", type=Path, help="a training run folder (config.toml, final_model.zip)")
    ap.add_argument("--model-file", type=Path, help="a model .zip (default: RUN/final_model.zip)")
    ap.add_argument("--config", help="agent config, a file or a shipped one's name (default: RUN/config.toml)")
    ap.add_argument("--tier", choices=TIERS, help="model tier (default: the run's)")
    ap.add_argument("--scene", help="scene (default: the run's)")
    ap.add_argument("--targets", type=float, nargs="+", default=None, help="target heights (m)")
    ap.add_argument("--episode-seconds", type=float, default=None, help="episode length (default: the run's)")
    ap.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, help="output folder")
    ap.add_argument("--tag", help="output file stem (default: eval_TIER)")
    ap.add_argument("--gap", nargs="+", type=Path, metavar="JSON",
                    help="compare evaluations: the first JSON against the others (same controllers and targets)")
    ap.add_argument("--summary", nargs="+", type=Path, metavar="JSON",
                    help="print the mean/worst-case table of these evaluations and exit")
    ap.add_argument("--tank-gain", type=float, default=None,
                    help="linear tier: the far gauge's height over Biesel's (default 1: the lossless tank)")
    ap.add_argument("--loss-per-wavelength", type=float, default=None,
                    help="linear tier: the share of the gain lost per wavelength travelled (default 0)")
    ap.add_argument("--numerics", metavar="KEY=V,...",
                    help="SPH tier: replace keys of the scene's [numerics], e.g. coefsound=40,alpha=0.005")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    if args.gap:
        if len(args.gap) < 2:
            ap.error("--gap needs at least two JSON files")
        print(gap_table(*args.gap))
        return 0
    if args.summary:
        print(summary_table(*args.summary))
        return 0
    numerics = None
    if args.numerics:
        from wavegym.numerics import parse_numerics

        try:
            numerics = dict(parse_numerics(args.numerics))
        except ValueError as e:
            ap.error(f"--numerics: {e}")
    import torch

    torch.set_num_threads(args.threads)
    cfg_path = args.config or (args.run / "config.toml" if args.run else None)
    if cfg_path is None:
        ap.error("give --run or --config")
    cfg = load_config(cfg_path)
    model = None
    meta = {"config": str(cfg_path), "command": "python -m agents.evaluate " + " ".join(sys.argv[1:] if argv is None
                                                                                      else argv)}
    if "policy" in args.controllers:
        if args.run is None and args.model_file is None:
            ap.error("the policy needs --run or --model-file (or leave 'policy' out of --controllers)")
        model, path = load_policy(args.run, args.model_file, cfg["run"]["algorithm"])
        meta["model_file"] = str(path)
        meta["algorithm"] = cfg["run"]["algorithm"]
    if numerics:  # a bad key or value is one line, before a model or a tank is built
        if (args.tier or cfg["env"].get("model")) == "linear":
            ap.error("--numerics applies to the SPH tier only (give --tier sph)")
        try:
            scene_with_numerics(cfg, args.scene, numerics)
        except ValueError as e:
            ap.error(f"--numerics: {e}")
    targets = args.targets or cfg["run"].get("eval_targets") or [0.03, 0.05, 0.07, 0.09]
    tank = {k: v for k, v in (("gain", args.tank_gain), ("loss_per_wavelength", args.loss_per_wavelength))
            if v is not None}
    results, settings = run_evaluation(cfg, args.controllers, targets, tier=args.tier, scene=args.scene,
                                       episode_seconds=args.episode_seconds, model=model, seed=args.seed,
                                       tank=tank or None, numerics=numerics)
    out = args.out or args.run or Path("runs/agents/baselines")
    tag = args.tag or f"eval_{settings['tier']}"
    summary = write_results(results, settings, out, tag, meta)
    print(f"\n{settings['scene']} scene, {settings['tier']} tier, {settings['episode_seconds']:g} s episodes, "
          f"steady height over the last {rollout.STEADY_PERIODS:g} periods:\n")
    print(markdown_table(summary))
    print(f"\nwrote {out / (tag + '.csv')}, {out / (tag + '.json')}, {out / (tag + '.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
