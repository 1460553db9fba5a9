"""Learned absorbers for ``task="absorb"``, trained with PPO on randomised tanks (linear tier).

    python -m agents.absorb train --agent tuning --out runs/agents/absorb_tuning [--steps N] [--seed S] [--fresh]
    python -m agents.absorb evaluate --model runs/agents/absorb_tuning/final_model.zip --out DIR

Two ways for a policy to act, each a Gymnasium env around the task:

* :class:`AbsorberTuning` (``--agent tuning``): every :data:`DECISION_SECONDS` the policy sets the
  AWAS controller's gain (2^a, 1/2 to 2) and its lead (0 to 2 control steps of extrapolation of the
  arriving wave), from what the tank and the target are and the separation's errors so far: a
  frequency-dependent absorber learnt from rewards, where AWAS's sqrt(g/h) is the shallow-water gain.
* :class:`AWASResidual` (``--agent residual``): a per-step residual added to AWAS's next paddle target;
  tried and not kept (``docs/notes/basin-tasks-env.md``).

Each training episode draws a tank (:data:`TRAIN_TANKS`: wall distance, depth, target period and
height); the evaluation runs the open loop, AWAS and the policy on the training ranges' corners and on
held-out tanks outside them (:data:`HELD_OUT_TANKS`) and writes ``absorb_agents.json`` and
``absorb_agents.md``.  Training is resumable: the newest checkpoint in ``--out`` is loaded and the run
goes on to ``--steps``.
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
from wavegym.files import write_text_atomic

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


#: the tuning policy decides this often (s); its decision holds for the steps in between
DECISION_SECONDS = 1.0


class AbsorberTuning(gym.Env):
    """The absorbing task with the AWAS controller's gain and lead set by the action every DECISION_SECONDS.

    Action (2,) in [-1, 1]: gain = 2^a0, lead = 1 + a1 control steps.  Observation: T* / 1 s, h / 0.3 m,
    H* / 0.05 m, the incident error, the re-reflection and the paddle's mean over A so far (the task's
    info), the last action and the episode's elapsed fraction.  Reward: the task's mean reward over the
    decision's control steps.  ``tank``: fixed, or None to draw one per reset from TRAIN_TANKS.
    """

    metadata = {"render_modes": []}

    def __init__(self, tank: dict | None = None, episode_seconds: float = EPISODE_SECONDS):
        self.fixed = tank
        self.episode_seconds = float(episode_seconds)
        self.observation_space = gym.spaces.Box(-10.0, 10.0, (9,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.env = absorb_env(tank or {k: v[0] for k, v in TRAIN_TANKS.items()}, self.episode_seconds)

    def _features(self, info: dict, action) -> np.ndarray:
        e = self.env
        return np.clip(np.array([e.target_period / 1.0, e.depth / 0.3, e.target_height / 0.05,
                                 info.get("incident_error", 1.0), info.get("re_reflection", 0.0),
                                 info.get("paddle_mean", 0.0) / e.target_amplitude, action[0], action[1],
                                 e.steps_taken / e.max_steps], dtype=np.float32), -10, 10)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if self.fixed is None:
            self.env = absorb_env({k: float(self.np_random.uniform(*v)) for k, v in TRAIN_TANKS.items()},
                                  self.episode_seconds)
        self.controller = AWASController(self.env)
        self._obs, info = self.env.reset(seed=seed)
        self.per_decision = max(1, int(round(DECISION_SECONDS / self.env.control_interval)))
        return self._features(info, (0.0, 0.0)), info

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=float).reshape(-1), -1.0, 1.0)
        self.controller.gain, self.controller.lead = 2.0 ** a[0], 1.0 + a[1]
        rewards, info, truncated = [], {}, False
        for _ in range(self.per_decision):
            self._obs, r, _, truncated, info = self.env.step(self.controller.action(self._obs))
            rewards.append(r)
            if truncated:
                break
        return self._features(info, a), float(np.mean(rewards)), False, truncated, info


#: the agents by name: (env class, PPO arguments)
AGENTS = {
    "tuning": (AbsorberTuning, dict(learning_rate=3e-4, n_steps=240, batch_size=60, n_epochs=10, gamma=0.9,
                                    gae_lambda=0.95, clip_range=0.2, ent_coef=0.0,
                                    policy_kwargs={"net_arch": [32, 32], "log_std_init": -1.0})),
    "residual": (AWASResidual, dict(learning_rate=3e-4, n_steps=600, batch_size=200, n_epochs=10, gamma=0.95,
                                    gae_lambda=0.95, clip_range=0.2, ent_coef=0.0,
                                    policy_kwargs={"net_arch": [64, 64], "log_std_init": -2.5})),
}


def _ppo(agent: str, env, seed: int):
    from stable_baselines3 import PPO

    return PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **AGENTS[agent][1])


def train(out: Path, steps: int, seed: int = 0, fresh: bool = False, agent: str = "tuning") -> Path:
    """PPO on the agent's env over drawn tanks; checkpoints as it goes; resumable."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.monitor import Monitor

    out = Path(out)
    ckpts = out / "checkpoints"
    ckpts.mkdir(parents=True, exist_ok=True)
    env = Monitor(AGENTS[agent][0](), str(out / "monitor"), override_existing=fresh)
    done, latest = 0, None
    if not fresh:
        for p in ckpts.glob("absorb_*_steps.zip"):
            n = int(p.stem.split("_")[1])
            if n > done:
                done, latest = n, p
    model = PPO.load(latest, env=env, device="cpu") if latest else _ppo(agent, env, seed)
    if done < steps:
        model.learn(total_timesteps=steps - done, reset_num_timesteps=latest is None,
                    callback=CheckpointCallback(240, str(ckpts), name_prefix="absorb"))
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
                tuned = AbsorberTuning(tank, EVAL_SECONDS)
                obs, _ = tuned.reset(seed=0)
                rewards, info, truncated, gains = [], {}, False, []
                while not truncated:
                    a, _ = policy.predict(obs, deterministic=True)
                    obs, r, _, truncated, info = tuned.step(a)
                    rewards.append(r)
                    gains.append((tuned.controller.gain, tuned.controller.lead))
                row["agent"] = {"incident_error": info["incident_error"], "re_reflection": info["re_reflection"],
                                "paddle_mean_over_A": info["paddle_mean"] / tuned.env.target_amplitude,
                                "reward": float(np.mean(rewards)), "gain": float(np.mean([g for g, _ in gains])),
                                "lead": float(np.mean([d for _, d in gains]))}
            rows.append(row)
            print(json.dumps(row), flush=True)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record = {"control_interval": CONTROL_INTERVAL, "episode_seconds": EVAL_SECONDS, "train_tanks": TRAIN_TANKS,
              "model": None if model_path is None else str(model_path), "rows": rows}
    write_text_atomic(out / "absorb_agents.json", json.dumps(record, indent=1) + "\n")
    write_text_atomic(out / "absorb_agents.md", markdown(record))
    return record


def markdown(record: dict) -> str:
    cols = [c for c in ("open", "awas", "agent") if c in record["rows"][0]]
    head = ("| set | wall (m) | h (m) | T (s) | H (m) | " +
            " | ".join(f"{c}: incident error / re-reflection / mean paddle (A)" for c in cols) + " |")
    lines = ["# The absorbing task: open loop, AWAS and the tuning agent", "",
             f"Generated by `python -m agents.absorb report` from `absorb_agents.json` (made by `python -m "
             f"agents.absorb evaluate`): linear tier, {record['control_interval']:g} s control interval, "
             f"{record['episode_seconds']:g} s episodes, each figure over the last two target periods. "
             f"Model: `{record['model']}`.", "", head,
             "|" + "---|" * (5 + len(cols))]
    for r in record["rows"]:
        cells = [f"{r[c]['incident_error']:.3f} / {r[c]['re_reflection']:.3f} / {r[c]['paddle_mean_over_A']:+.3f}"
                 for c in cols]
        lines.append(f"| {r['set']} | {r['length']:g} | {r['depth']:g} | {r['period']:g} | {r['height']:g} | "
                     + " | ".join(cells) + " |")
    lines += ["", "| set | controller | mean incident error | worst | mean re-reflection | largest paddle mean (A) |",
              "|---|---|---|---|---|---|"]
    for kind in dict.fromkeys(r["set"] for r in record["rows"]):
        rows = [r for r in record["rows"] if r["set"] == kind]
        for c in cols:
            e = [r[c]["incident_error"] for r in rows]
            rr = [r[c]["re_reflection"] for r in rows]
            lines.append(f"| {kind} | {c} | {np.mean(e):.3f} | {max(e):.3f} | {np.mean(rr):.3f} | "
                         f"{max(abs(r[c]['paddle_mean_over_A']) for r in rows):.3f} |")
    if "agent" in cols:
        g = [r["agent"]["gain"] for r in record["rows"]]
        d = [r["agent"]["lead"] for r in record["rows"]]
        lines += ["", f"The agent's mean gain over an episode: {min(g):.2f} to {max(g):.2f}; its lead {min(d):.2f} to "
                      f"{max(d):.2f} control steps."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.absorb", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--out", required=True)
    t.add_argument("--steps", type=int, default=60_000)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--fresh", action="store_true")
    t.add_argument("--agent", choices=tuple(AGENTS), default="tuning")
    e = sub.add_parser("evaluate")
    e.add_argument("--model", default=None)
    e.add_argument("--out", required=True)
    rp = sub.add_parser("report", help="rewrite absorb_agents.md from the absorb_agents.json in --out")
    rp.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    if args.cmd == "train":
        if args.steps < 1:
            ap.error(f"--steps: expected a positive number, got {args.steps}")
        print(train(Path(args.out), args.steps, args.seed, args.fresh, args.agent))
    elif args.cmd == "report":
        record = json.loads((Path(args.out) / "absorb_agents.json").read_text(encoding="utf-8"))
        write_text_atomic(Path(args.out) / "absorb_agents.md", markdown(record))
    else:
        evaluate(None if args.model is None else Path(args.model), Path(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
