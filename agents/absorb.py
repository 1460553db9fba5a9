"""A learned absorber for ``task="absorb"``: PPO on a correction to AWAS, trained on randomised tanks.

    python -m agents.absorb train --out runs/agents/absorb_ppo [--steps N] [--seed S] [--fresh]
    python -m agents.absorb evaluate --model runs/agents/absorb_ppo/final_model.zip --out DIR

The policy acts through :class:`AWASResidual`: the paddle's next target is AWAS's
(:class:`agents.baselines.AWASController`) plus ``max_residual`` x the target amplitude x the action,
so a zero action is AWAS.  Each training episode draws a tank (:data:`TRAIN_TANKS`: wall distance,
depth, target period and height) on the linear tier; the evaluation runs the open loop, AWAS and the
policy on the training ranges' corners and on held-out tanks outside them (:data:`HELD_OUT_TANKS`) and
writes ``absorb_agents.json`` and ``absorb_agents.md``.  Training is resumable: the newest checkpoint in
``--out`` is loaded and the run goes on to ``--steps``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

from agents.baselines import AWASController

#: (low, high) per tank parameter of a training episode: wall at L m, depth h m, target T s and H m
TRAIN_TANKS = {"length": (4.0, 7.0), "depth": (0.25, 0.35), "period": (0.9, 1.2), "height": (0.02, 0.05)}
#: tanks outside the training ranges (one parameter out at a time, and all together)
HELD_OUT_TANKS = (
    {"length": 9.0, "depth": 0.3, "period": 1.0, "height": 0.04},
    {"length": 5.0, "depth": 0.4, "period": 1.0, "height": 0.04},
    {"length": 5.0, "depth": 0.3, "period": 1.4, "height": 0.04},
    {"length": 8.5, "depth": 0.4, "period": 1.4, "height": 0.06},
)
CONTROL_INTERVAL = 0.04
EPISODE_SECONDS = 24.0
EVAL_SECONDS = 40.0
#: the action's full scale: this fraction of the target amplitude added to AWAS's next target
MAX_RESIDUAL = 0.3
#: the history of the face gauge in the observation (samples, one per control interval)
HISTORY = 8


def absorb_env(tank: dict, episode_seconds: float = EPISODE_SECONDS):
    """The absorbing task on the training scene cut to the tank's wall and depth (linear tier)."""
    from wavegym.env.tasks import AbsorbEnv
    from wavegym.scene import load_scene

    sc = load_scene("training")
    sc = dataclasses.replace(sc, tank=dataclasses.replace(sc.tank, length=float(tank["length"]),
                                                          depth=float(tank["depth"])))
    return AbsorbEnv(scene=sc, target_height=float(tank["height"]), target_period=float(tank["period"]),
                     control_interval=CONTROL_INTERVAL, episode_seconds=episode_seconds, history=HISTORY)


class AWASResidual(gym.Env):
    """The absorbing task with AWAS inside: the action in [-1, 1] adds ``max_residual`` x A to AWAS's next
    paddle target.  ``tanks``: a fixed tank (dict) or None to draw one per reset from TRAIN_TANKS."""

    metadata = {"render_modes": []}

    def __init__(self, tank: dict | None = None, episode_seconds: float = EPISODE_SECONDS,
                 max_residual: float = MAX_RESIDUAL):
        self.fixed = tank
        self.episode_seconds = float(episode_seconds)
        self.max_residual = float(max_residual)
        self.env = absorb_env(tank or {k: v[0] for k, v in TRAIN_TANKS.items()}, self.episode_seconds)
        self.observation_space = self.env.observation_space
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._obs = None

    def _draw(self) -> dict:
        return {k: float(self.np_random.uniform(*v)) for k, v in TRAIN_TANKS.items()}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if self.fixed is None:
            self.env = absorb_env(self._draw(), self.episode_seconds)
        self.awas = AWASController(self.env)
        self._obs, info = self.env.reset(seed=seed)
        return self._obs, info

    def step(self, action):
        a = float(np.clip(np.asarray(action, dtype=float).reshape(-1)[0], -1.0, 1.0))
        base = float(self.awas.action(self._obs)[0])
        shift = self.max_residual * self.env.target_amplitude / self.env.stroke
        self._obs, r, term, trunc, info = self.env.step([min(1.0, max(-1.0, base + shift * a))])
        return self._obs, r, term, trunc, info


def _ppo(env, seed: int):
    from stable_baselines3 import PPO

    return PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0, learning_rate=3e-4, n_steps=600,
               batch_size=200, n_epochs=10, gamma=0.95, gae_lambda=0.95, clip_range=0.2, ent_coef=0.0,
               policy_kwargs={"net_arch": [64, 64], "log_std_init": -2.5})


def train(out: Path, steps: int, seed: int = 0, fresh: bool = False) -> Path:
    """PPO on AWASResidual over drawn tanks; checkpoints every episode's worth of updates; resumable."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.monitor import Monitor

    out = Path(out)
    ckpts = out / "checkpoints"
    ckpts.mkdir(parents=True, exist_ok=True)
    env = Monitor(AWASResidual(), str(out / "monitor"), override_existing=fresh)
    done, latest = 0, None
    if not fresh:
        for p in ckpts.glob("absorb_*_steps.zip"):
            n = int(p.stem.split("_")[1])
            if n > done:
                done, latest = n, p
    model = PPO.load(latest, env=env, device="cpu") if latest else _ppo(env, seed)
    if done < steps:
        model.learn(total_timesteps=steps - done, reset_num_timesteps=latest is None,
                    callback=CheckpointCallback(3000, str(ckpts), name_prefix="absorb"))
    final = out / "final_model.zip"
    model.save(final)
    return final


def episode(env, act) -> dict:
    obs, _ = env.reset(seed=0)
    rewards, info = [], {}
    for _ in range(env.max_steps):
        obs, r, _, _, info = env.step(act(obs))
        rewards.append(r)
    return {"incident_error": info["incident_error"], "re_reflection": info["re_reflection"],
            "paddle_mean_over_A": info["paddle_mean"] / env.target_amplitude, "reward": float(np.mean(rewards))}


def evaluate(model_path: Path | None, out: Path) -> dict:
    """Open loop, AWAS and the policy on every corner tank of the training ranges and the held-out tanks."""
    corners = [dict(zip(TRAIN_TANKS, c)) for c in
               [(4.0, 0.25, 0.9, 0.02), (7.0, 0.35, 1.2, 0.05), (4.0, 0.35, 1.2, 0.02), (7.0, 0.25, 0.9, 0.05)]]
    policy = None
    if model_path is not None:
        from stable_baselines3 import PPO

        policy = PPO.load(model_path, device="cpu")
    rows = []
    for kind, tanks in (("training corner", corners), ("held out", HELD_OUT_TANKS)):
        for tank in tanks:
            row = {"set": kind, **tank}
            env = absorb_env(tank, EVAL_SECONDS)
            row["open"] = episode(env, AWASController(env, absorb=False).action)
            awas = AWASController(env)
            row["awas"] = episode(env, awas.action)
            if policy is not None:
                wrapped = AWASResidual(tank, EVAL_SECONDS)
                obs, _ = wrapped.reset(seed=0)
                rewards, info = [], {}
                for _ in range(wrapped.env.max_steps):
                    a, _ = policy.predict(obs, deterministic=True)
                    obs, r, _, _, info = wrapped.step(a)
                    rewards.append(r)
                row["agent"] = {"incident_error": info["incident_error"], "re_reflection": info["re_reflection"],
                                "paddle_mean_over_A": info["paddle_mean"] / wrapped.env.target_amplitude,
                                "reward": float(np.mean(rewards))}
            rows.append(row)
            print(json.dumps(row), flush=True)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record = {"control_interval": CONTROL_INTERVAL, "episode_seconds": EVAL_SECONDS, "train_tanks": TRAIN_TANKS,
              "model": None if model_path is None else str(model_path), "rows": rows}
    (out / "absorb_agents.json").write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    (out / "absorb_agents.md").write_text(markdown(record), encoding="utf-8")
    return record


def markdown(record: dict) -> str:
    cols = [c for c in ("open", "awas", "agent") if c in record["rows"][0]]
    head = ("| set | wall (m) | h (m) | T (s) | H (m) | " +
            " | ".join(f"{c}: incident error / re-reflection / mean paddle (A)" for c in cols) + " |")
    lines = ["# The absorbing task: open loop, AWAS and the learned correction", "",
             f"Generated by `python -m agents.absorb evaluate` from `absorb_agents.json`: linear tier, "
             f"{record['control_interval']:g} s control interval, {record['episode_seconds']:g} s episodes, "
             "each figure over the last two target periods.", "", head,
             "|" + "---|" * (5 + len(cols))]
    for r in record["rows"]:
        cells = [f"{r[c]['incident_error']:.3f} / {r[c]['re_reflection']:.3f} / {r[c]['paddle_mean_over_A']:+.3f}"
                 for c in cols]
        lines.append(f"| {r['set']} | {r['length']:g} | {r['depth']:g} | {r['period']:g} | {r['height']:g} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.absorb", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--out", required=True)
    t.add_argument("--steps", type=int, default=60_000)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--fresh", action="store_true")
    e = sub.add_parser("evaluate")
    e.add_argument("--model", default=None)
    e.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    if args.cmd == "train":
        if args.steps < 1:
            ap.error(f"--steps: expected a positive number, got {args.steps}")
        print(train(Path(args.out), args.steps, args.seed, args.fresh))
    else:
        evaluate(None if args.model is None else Path(args.model), Path(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
