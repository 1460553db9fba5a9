"""Train a stable-baselines3 policy (PPO or SAC) on WaveTank-v0 to make a target wave height.

    python -m agents.train --config configs/agents/ppo_linear.toml [--steps N] [--out DIR] [--fresh]
    wavegym-train --config ppo_linear        (the installed command; a shipped config by name)

The config (TOML, see configs/agents/) has these tables:

* ``[run]``   algorithm ("ppo" | "sac"), seed, n_envs, total_steps, out_dir, checkpoint_every,
  eval_every, eval_targets (m), eval_tanks (list of [gain, loss_per_wavelength] the periodic
  evaluation runs on; default the lossless tank), eval_episode_length (s; default the
  training episode's);
* ``[env]``   keyword arguments of ``gymnasium.make("WaveTank-v0", ...)`` (scene,
  model tier, control interval, episode length, reward, ...), passed as they are;
* ``[agent]`` action: "piston" (the environment's own action, the default) or "residual"
  (a correction to the amplitude of the inverse-Biesel stroke, agents.envs.AmplitudeResidual,
  with decision_interval, max_scale, history_seconds, ramp_periods, n_waves,
  env_observation, change_penalty); for "piston": reference_clock (true: append the reference wave at the
  target period to the observation, agents.envs.ReferenceClock; default true),
  clock_features (["phase", "reference"] by default, or either), clock_period (s; absent:
  each episode's target period);
* ``[tank]``  domain randomisation of the linear tier (agents.envs.RandomTank): gain (the
  far gauge's height over Biesel's) and loss_per_wavelength, each a number, [low, high] or
  a list of [low, high] (held-out bands between them); absent: the lossless tank;
* ``[algo]``  stable-baselines3 hyperparameters (learning_rate, n_steps, batch_size,
  gamma, ..., and net_arch and log_std_init for the policy network; learning_rate_final
  and learning_rate_decay_from: the learning rate falls linearly from learning_rate, at
  that fraction of total_steps, to learning_rate_final at the end).

Outputs in ``out_dir``: ``config.toml`` (the config used), ``checkpoints/``
(model, and for SAC the replay buffer, every ``checkpoint_every`` steps),
``final_model.zip``, ``best_model.zip`` (the lowest mean height error of the
periodic evaluations in this training segment), ``episodes.csv`` (every training episode: steps, reward,
target, wall time), ``evaluations.csv`` (every ``eval_every`` steps the
deterministic policy on the fixed ``eval_targets``: mean reward and height
error), SB3's own ``progress.csv`` per training segment under ``logs/``
(TensorBoard there too when tensorboard is installed) and
``learning_curve.png``.  A progress bar shows the steps.  Running the same command
again resumes from the newest checkpoint (``--fresh`` starts over).
"""
from __future__ import annotations

import argparse
import csv
import math
import re
import shutil
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from agents import rollout
from agents.envs import AmplitudeResidual, RandomTank, ReferenceClock, _intervals, split_env_kwargs

ALGORITHMS = ("ppo", "sac")
RUN_KEYS = {"algorithm", "seed", "n_envs", "total_steps", "out_dir", "checkpoint_every", "eval_every", "eval_targets",
            "eval_episode_length", "eval_tanks"}
RESIDUAL_KEYS = {"decision_interval", "max_scale", "history_seconds", "ramp_periods", "n_waves", "env_observation",
                 "change_penalty"}
AGENT_KEYS = {"action", "reference_clock", "clock_period", "clock_features"} | RESIDUAL_KEYS
ACTIONS = ("piston", "residual")
TANK_KEYS = {"gain", "loss_per_wavelength"}
TABLES = {"run", "env", "agent", "tank", "algo", "evaluate"}


class ConfigError(ValueError):
    pass


# --- config -----------------------------------------------------------------------
def config_path(name_or_path: str | Path) -> Path:
    """A config file, or the name of a shipped one (``ppo_linear``, ``sac_linear``: configs/agents/)."""
    path = Path(name_or_path)
    if path.is_file() or path.suffix or len(path.parts) > 1:
        return path
    from wavegym.scene import shipped_scene_dir

    d = shipped_scene_dir()
    shipped = None if d is None else d / "agents" / f"{path.name}.toml"
    return shipped if shipped is not None and shipped.is_file() else path


def load_config(path: str | Path) -> dict[str, Any]:
    """Read and check an agent config: a TOML file or a shipped config's name (:func:`config_path`)."""
    path = config_path(path)
    try:
        cfg = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: {e}") from None
    return check_config(cfg, str(path))


def _table(cfg: dict[str, Any], name: str, known: set, source: str) -> dict[str, Any]:
    """A copy of the config's [name] table, refused if it has a key outside ``known``."""
    table = dict(cfg.get(name, {}))
    bad = set(table) - known
    if bad:
        raise ConfigError(f"{source}: unknown [{name}] key(s) {sorted(bad)}; expected {sorted(known)}")
    return table


def check_config(cfg: dict[str, Any], source: str = "<config>") -> dict[str, Any]:
    extra = set(cfg) - TABLES
    if extra:
        raise ConfigError(f"{source}: unknown table(s) {sorted(extra)}; expected {sorted(TABLES)}")
    run = _table(cfg, "run", RUN_KEYS, source)
    agent = _table(cfg, "agent", AGENT_KEYS, source)
    algo = str(run.get("algorithm", "")).lower()
    if algo not in ALGORITHMS:
        raise ConfigError(f"{source}: [run].algorithm must be one of {ALGORITHMS}, got {run.get('algorithm')!r}")
    run["algorithm"] = algo
    run.setdefault("seed", 0)
    run.setdefault("n_envs", 1)
    run.setdefault("total_steps", 50_000)
    run.setdefault("out_dir", f"runs/agents/{Path(source).stem}")
    run.setdefault("checkpoint_every", 10_000)
    run.setdefault("eval_every", 10_000)
    run.setdefault("eval_targets", [])
    for k in ("n_envs", "total_steps", "checkpoint_every", "eval_every"):
        if not (isinstance(run[k], int) and run[k] > 0):
            raise ConfigError(f"{source}: [run].{k} must be a positive integer, got {run[k]!r}")
    agent.setdefault("action", "piston")
    if agent["action"] not in ACTIONS:
        raise ConfigError(f"{source}: [agent].action must be one of {ACTIONS}, got {agent['action']!r}")
    if agent["action"] == "piston":
        agent.setdefault("reference_clock", True)
        bad = set(agent) & RESIDUAL_KEYS
        if bad:
            raise ConfigError(f"{source}: [agent] key(s) {sorted(bad)} belong to action = \"residual\"")
    tank = _table(cfg, "tank", TANK_KEYS, source)
    for k, v in tank.items():
        try:
            _intervals(k, v)
        except ValueError as e:
            raise ConfigError(f"{source}: [tank].{e}") from None
    tanks = run.setdefault("eval_tanks", [[1.0, 0.0]])
    if not (isinstance(tanks, list) and tanks and all(isinstance(t, list) and len(t) == 2 for t in tanks)):
        raise ConfigError(f"{source}: [run].eval_tanks must be a list of [gain, loss_per_wavelength], got {tanks!r}")
    learning_rate(dict(cfg.get("algo", {})), source)  # the schedule's keys checked before anything is built
    out = {"run": run, "env": dict(cfg.get("env", {})), "agent": agent, "tank": tank,
           "algo": dict(cfg.get("algo", {})), "evaluate": dict(cfg.get("evaluate", {})), "source": source}
    return out


def dump_toml(cfg: dict[str, Any]) -> str:
    """The config back as TOML (flat tables of scalars and lists only, which is all configs hold)."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)

    lines = [f"# used by agents/train.py (from {cfg.get('source', '?')})"]
    for table in ("run", "env", "agent", "tank", "algo", "evaluate"):
        if cfg.get(table):
            lines.append(f"\n[{table}]")
            lines += [f"{k} = {val(v)}" for k, v in cfg[table].items()]
    return "\n".join(lines) + "\n"


# --- environment ------------------------------------------------------------------
def make_env(cfg: dict[str, Any], seed: int | None = None, env_overrides: dict[str, Any] | None = None,
             monitor_file: str | None = None, tank: dict[str, Any] | None = None, agent_wrappers: bool = True):
    """WaveTank-v0 with the config's [env] kwargs (plus overrides), the tank randomisation
    (the config's [tank], or ``tank`` instead: e.g. a fixed held-out tank; on the linear tier
    only, the SPH tank has its own losses), the agent's wrappers (``agent_wrappers``: off for
    the baselines, which drive the piston themselves) and, if ``monitor_file``, SB3's
    Monitor (episode reward/length/time, the target and the tank's gain)."""
    import gymnasium as gym

    kwargs = {**cfg["env"], **(env_overrides or {})}
    ok, unknown = split_env_kwargs(kwargs)
    if unknown:
        raise ConfigError(f"{cfg['source']}: [env] key(s) {sorted(unknown)} are not WaveTank-v0 arguments")
    env = gym.make("WaveTank-v0", **ok)
    tank_spec = cfg.get("tank", {}) if tank is None else tank
    if tank_spec and env.unwrapped.tier == "linear":
        env = RandomTank(env, **tank_spec)
    elif tank and env.unwrapped.tier != "linear":
        raise ConfigError(f"a tank's gain and losses can only be set on the linear tier, not {env.unwrapped.tier!r}")
    agent = cfg["agent"]
    if not agent_wrappers:
        pass
    elif agent.get("action", "piston") == "residual":
        env = AmplitudeResidual(env, **{k: agent[k] for k in RESIDUAL_KEYS if k in agent})
    elif agent.get("reference_clock", True):
        env = ReferenceClock(env, agent.get("clock_period"), features=agent.get("clock_features", ReferenceClock.FEATURES))
    if monitor_file is not None:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env, monitor_file, override_existing=False, info_keywords=rollout.monitor_keys(env))
    return env


def make_vec_env(cfg: dict[str, Any], out: Path, seed: int):
    """[run].n_envs copies in one process (SB3's DummyVecEnv: the policy runs batched over them),
    each with its own Monitor file ``env{i}.monitor.csv``; seeds seed, seed + 1, ..."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    n = int(cfg["run"]["n_envs"])

    def factory(i):
        return lambda: make_env(cfg, seed=seed + i, monitor_file=str(out / f"env{i}.monitor.csv"))

    return DummyVecEnv([factory(i) for i in range(n)])


# --- model ------------------------------------------------------------------------
def algorithm_class(name: str):
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[name]


class LearningRateDecay:
    """SB3 schedule: ``start`` until ``decay_from`` of the run, then linearly to ``end`` at its end.
    SB3 passes the progress remaining (1 at the start of the run, 0 at total_steps), counted over
    the whole run also when it is resumed."""

    def __init__(self, start: float, end: float, decay_from: float = 0.0):
        self.start, self.end, self.decay_from = float(start), float(end), float(decay_from)

    def __call__(self, progress_remaining: float) -> float:
        done = 1.0 - float(progress_remaining)
        if done <= self.decay_from:
            return self.start
        return self.start + (self.end - self.start) * (done - self.decay_from) / (1.0 - self.decay_from)


def learning_rate(algo: dict[str, Any], source: str = "<config>"):
    """[algo]'s learning rate: a number, or a :class:`LearningRateDecay` when learning_rate_final is
    given; pops the decay keys from ``algo``."""
    final = algo.pop("learning_rate_final", None)
    decay_from = algo.pop("learning_rate_decay_from", 0.0)
    start = float(algo.get("learning_rate", 3e-4))
    if final is None:
        return start
    if not (isinstance(decay_from, (int, float)) and 0.0 <= decay_from < 1.0):
        raise ConfigError(f"{source}: [algo].learning_rate_decay_from must lie in [0, 1), got {decay_from!r}")
    if not (isinstance(final, (int, float)) and final > 0):
        raise ConfigError(f"{source}: [algo].learning_rate_final must be positive, got {final!r}")
    return LearningRateDecay(start, float(final), float(decay_from))


def build_model(cfg: dict[str, Any], env, log_dir: Path | None = None):
    algo = dict(cfg["algo"])
    algo["learning_rate"] = learning_rate(algo, cfg.get("source", "<config>"))
    policy_kwargs = dict(algo.pop("policy_kwargs", {}) or {})
    if "net_arch" in algo:
        policy_kwargs["net_arch"] = list(algo.pop("net_arch"))
    if "log_std_init" in algo:
        policy_kwargs["log_std_init"] = float(algo.pop("log_std_init"))
    cls = algorithm_class(cfg["run"]["algorithm"])
    return cls("MlpPolicy", env, seed=int(cfg["run"]["seed"]), policy_kwargs=policy_kwargs or None,
               verbose=0, device="cpu", **algo)


_CKPT = re.compile(r"_(\d+)_steps\.zip$")


def latest_checkpoint(out_dir: Path) -> tuple[Path | None, int]:
    best, steps = None, -1
    for p in (out_dir / "checkpoints").glob("*_steps.zip"):
        m = _CKPT.search(p.name)
        if m and int(m.group(1)) > steps:
            best, steps = p, int(m.group(1))
    return best, max(steps, 0)


def _logger_formats() -> list[str]:
    formats = ["csv"]
    try:
        import tensorboard  # noqa: F401

        formats.append("tensorboard")
    except ImportError:
        pass
    return formats


def _has_wrapper(env, cls) -> bool:
    while env is not None:
        if isinstance(env, cls):
            return True
        env = getattr(env, "env", None)
    return False


# --- callbacks --------------------------------------------------------------------
def _callbacks(cfg, out_dir: Path, eval_env):
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback

    run = cfg["run"]

    class EpisodeCSV(BaseCallback):
        """Appends every finished training episode to episodes.csv."""

        def __init__(self, path: Path):
            super().__init__()
            self.path = path
            self.t0 = time.time()

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                ep = info.get("episode")
                if ep is None:
                    continue
                new = not self.path.exists()
                with self.path.open("a", newline="") as f:
                    w = csv.writer(f)
                    if new:
                        w.writerow(["timesteps", "reward", "length", "target_height", "final_height", "tank_gain",
                                    "wall_s"])
                    w.writerow([self.num_timesteps, f"{ep['r']:.6g}", ep["l"],
                                f"{ep.get('target_height', info.get('target_height', float('nan'))):.6g}",
                                f"{ep.get('wave_height', info.get('wave_height', float('nan'))):.6g}",
                                f"{ep.get('tank_gain', info.get('tank_gain', 1.0)):.6g}",
                                f"{time.time() - self.t0:.2f}"])
            return True

    class PeriodicEval(BaseCallback):
        """The deterministic policy on the fixed eval targets, every eval_every steps -> evaluations.csv."""

        def __init__(self, path: Path, every: int, targets):
            super().__init__()
            self.path, self.every, self.targets = path, int(every), list(targets)
            self.next_at = None
            self.best = math.inf
            # fixed tanks (reset options of agents.envs.RandomTank) when the config randomises the tank
            self.options = ([{"tank_gain": float(g), "loss_per_wavelength": float(d)} for g, d in run["eval_tanks"]]
                            if isinstance(eval_env, RandomTank) or _has_wrapper(eval_env, RandomTank) else None)

        def _on_training_start(self) -> None:
            done = self.num_timesteps
            self.next_at = (done // self.every + 1) * self.every if done else 0
            if done == 0:
                self._evaluate()

        def _on_step(self) -> bool:
            if self.targets and self.num_timesteps >= self.next_at:
                self._evaluate()
            return True

        def _evaluate(self) -> None:
            if not self.targets:
                return
            res = rollout.evaluate(rollout.SB3Actor(self.model), eval_env, self.targets,
                                   seed=int(run["seed"]) + 10_000, options=self.options)
            new = not self.path.exists()
            with self.path.open("a", newline="") as f:
                w = csv.writer(f)
                if new:
                    w.writerow(["timesteps", "mean_reward", "mean_abs_error", "mean_rel_error", "max_rel_error",
                                "mean_settle_time"])
                w.writerow([self.num_timesteps, f"{res['mean_reward']:.6g}", f"{res['mean_abs_error']:.6g}",
                            f"{res['mean_rel_error']:.6g}", f"{res['max_rel_error']:.6g}",
                            f"{res['mean_settle_time']:.6g}"])
            if res["mean_rel_error"] < self.best:
                self.best = res["mean_rel_error"]
                self.model.save(self.path.parent / "best_model.zip")
            self.logger.record("eval/mean_reward", res["mean_reward"])
            self.logger.record("eval/mean_rel_error", res["mean_rel_error"])
            self.logger.record("eval/mean_settle_time", res["mean_settle_time"])
            try:  # the learning curve is written as it goes
                plot_learning_curve(self.path.parent)
            except Exception as e:  # a plot must never stop a training run
                print(f"learning curve not drawn: {e}", file=sys.stderr)
            self.next_at = (self.num_timesteps // self.every + 1) * self.every

    cbs = [
        CheckpointCallback(save_freq=max(1, int(run["checkpoint_every"]) // int(run["n_envs"])), save_path=str(out_dir / "checkpoints"),
                           name_prefix=run["algorithm"], save_replay_buffer=run["algorithm"] == "sac"),
        EpisodeCSV(out_dir / "episodes.csv"),
        PeriodicEval(out_dir / "evaluations.csv", int(run["eval_every"]), run["eval_targets"]),
    ]
    return CallbackList(cbs)


# --- training -----------------------------------------------------------------------
def train(cfg: dict[str, Any], out_dir: str | Path | None = None, total_steps: int | None = None,
          fresh: bool = False, progress: bool = True, threads: int = 1):
    """Train (or resume) per the config; returns (model, out_dir)."""
    import torch
    from stable_baselines3.common.logger import configure

    torch.set_num_threads(int(threads))
    run = cfg["run"]
    if total_steps is not None:
        run["total_steps"] = int(total_steps)
    out = Path(out_dir or run["out_dir"])
    if fresh and out.exists():
        for name in ("checkpoints", "logs"):
            shutil.rmtree(out / name, ignore_errors=True)
        for name in ("episodes.csv", "evaluations.csv", "final_model.zip", "learning_curve.png"):
            (out / name).unlink(missing_ok=True)
        for p in out.glob("*.monitor.csv"):
            p.unlink()
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.toml").write_text(dump_toml(cfg))

    seed = int(run["seed"])
    env = make_vec_env(cfg, out, seed)
    eval_len = run.get("eval_episode_length")
    eval_env = make_env(cfg, seed=seed + 1,
                        env_overrides={"episode_seconds": float(eval_len)} if eval_len else None)
    cls = algorithm_class(run["algorithm"])
    ckpt, done = latest_checkpoint(out)
    if ckpt is not None:
        model = cls.load(ckpt, env=env, device="cpu")
        if run["algorithm"] == "sac":
            buf = ckpt.with_name(ckpt.name.replace(f"{run['algorithm']}_", f"{run['algorithm']}_replay_buffer_")
                                 .replace(".zip", ".pkl"))
            if buf.exists():
                model.load_replay_buffer(buf)
        print(f"resuming from {ckpt} ({model.num_timesteps} steps done)", flush=True)
    else:
        model = build_model(cfg, env, out / "logs")
    segment = len(list((out / "logs").glob("segment_*"))) if (out / "logs").exists() else 0
    model.set_logger(configure(str(out / "logs" / f"segment_{segment}"), _logger_formats()))
    if progress:
        try:
            import rich  # noqa: F401  (SB3's progress bar needs both)
            import tqdm  # noqa: F401
        except ImportError:
            print("no progress bar: install tqdm and rich (the [rl] extra)", file=sys.stderr)
            progress = False
    remaining = int(run["total_steps"]) - int(model.num_timesteps)
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=_callbacks(cfg, out, eval_env),
                    reset_num_timesteps=False, progress_bar=progress)
    model.save(out / "final_model.zip")
    env.close()
    eval_env.close()
    try:
        plot_learning_curve(out)
    except Exception as e:  # a plot must never lose a finished training run
        print(f"learning curve not drawn: {e}", file=sys.stderr)
    return model, out


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def plot_learning_curve(out_dir: str | Path, png: str | Path | None = None) -> Path:
    """learning_curve.png: training episode rewards (and their running mean) and the periodic
    deterministic evaluation (mean reward, mean relative height error) against steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    png = Path(png) if png else out / "learning_curve.png"
    ep = _read_csv(out / "episodes.csv") if (out / "episodes.csv").exists() else {}
    ev = _read_csv(out / "evaluations.csv") if (out / "evaluations.csv").exists() else {}
    settle = bool(ev) and "mean_settle_time" in ev
    fig, axes = plt.subplots(1, 3 if settle else 2, figsize=(16 if settle else 11, 4))
    ax = axes[0]
    if ep:
        ax.plot(ep["timesteps"], ep["reward"], ".", ms=2, alpha=0.35, color="tab:blue", label="training episode")
        n = max(1, min(50, ep["reward"].size // 10))
        run_mean = np.convolve(ep["reward"], np.ones(n) / n, mode="valid")
        ax.plot(ep["timesteps"][n - 1:], run_mean, color="tab:blue", label=f"running mean ({n} episodes)")
    if ev:
        ax.plot(ev["timesteps"], ev["mean_reward"], "o-", color="tab:red", ms=3, label="evaluation (fixed targets)")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode reward")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax = axes[1]
    if ev:
        ax.plot(ev["timesteps"], 100 * ev["mean_rel_error"], "o-", color="tab:red", ms=3)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("mean |H - H*| / H* at the far gauge (%)")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    if settle:
        ax = axes[2]
        t5 = ev["mean_settle_time"]
        ax.plot(ev["timesteps"], np.where(np.isfinite(t5), t5, np.nan), "o-", color="tab:red", ms=3)
        ax.set_xlabel("environment steps")
        ax.set_ylabel("mean time to within 5 % for good (s; gaps: not reached)")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{out.name}")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.train", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", required=True,
                    help="agent config (TOML), e.g. configs/agents/ppo_linear.toml, or a shipped one's name "
                         "(ppo_linear, sac_linear)")
    ap.add_argument("--steps", type=int, help="total environment steps (overrides [run].total_steps)")
    ap.add_argument("--out", help="output folder (overrides [run].out_dir)")
    ap.add_argument("--seed", type=int, help="overrides [run].seed")
    ap.add_argument("--fresh", action="store_true", help="ignore existing checkpoints and start over")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    args = ap.parse_args(argv)
    try:
        cfg = load_config(args.config)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.seed is not None:
        cfg["run"]["seed"] = args.seed
    t0 = time.time()
    try:
        model, out = train(cfg, args.out, args.steps, fresh=args.fresh, progress=not args.no_progress,
                           threads=args.threads)
    except KeyboardInterrupt:
        print("interrupted: run the same command again to resume from the last checkpoint", file=sys.stderr)
        return 130
    print(f"{model.num_timesteps} steps, {time.time() - t0:.0f} s; final model {out / 'final_model.zip'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
