"""agents/: baselines on the linear tier, a short PPO run that must beat the untrained policy,
config handling, checkpoint/resume, and the evaluation outputs."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent

gym = pytest.importorskip("gymnasium")
pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

import wavegym  # noqa: E402,F401
from agents import rollout  # noqa: E402
from agents.baselines import (GaugeHeight, IntegralHeightController, InverseBieselController,  # noqa: E402
                              actuator_amplitude_limit, biesel_amplitude, make_baseline)
from agents.train import ConfigError, check_config, load_config, make_env, train  # noqa: E402
from wavegym import theory  # noqa: E402

PPO_CONFIG = ROOT / "configs" / "agents" / "ppo_linear.toml"
TARGETS = [0.03, 0.06, 0.09]


def linear_env(seconds: float):
    return gym.make("WaveTank-v0", scene="training", model="linear", episode_seconds=seconds,
                    target_height_range=(0.02, 0.10))


# --- baselines ---------------------------------------------------------------------------
def test_biesel_amplitude_inverts_the_transfer_function():
    T, h = 1.0, 0.3
    A = biesel_amplitude(0.05, T, h)
    assert 2 * A * theory.biesel_piston(T, h) == pytest.approx(0.05, rel=1e-12)
    # the compact scene's piston: vmax / omega = 0.5 / (2 pi) bounds the amplitude at T = 1 s
    assert actuator_amplitude_limit(1.0, 0.15, 0.5, 4.0, margin=1.0) == pytest.approx(0.5 / (2 * math.pi))


def test_gauge_height_of_a_sine_and_of_still_water():
    g = GaugeHeight(period=1.0, n_waves=2)
    t = np.arange(0, 10, 0.02)
    assert g.append(t, np.zeros_like(t)) == 0.0
    g.reset()
    assert g.append(t, 0.02 * np.sin(2 * np.pi * t)) == pytest.approx(0.04, rel=0.01)


def test_inverse_biesel_hits_the_target_on_the_linear_tier():
    env = linear_env(16.0)
    ctrl = make_baseline("inverse_biesel", env.unwrapped.scene, 1.0)
    res = rollout.evaluate(rollout.ControllerActor(ctrl), env, TARGETS)
    errs = [e.rel_error for e in res["episodes"]]
    # the piston follows the commanded sine through the actuator's limits: a few % low, never high
    assert all(-0.05 < e < 0.005 for e in errs), errs
    assert res["mean_rel_error"] < 0.04


def test_integral_feedback_converges_from_rest():
    env = linear_env(45.0)
    ctrl = make_baseline("integral_feedback", env.unwrapped.scene, 1.0)
    assert isinstance(ctrl, IntegralHeightController) and ctrl.a_start == 0.0
    for target in (0.03, 0.09):
        ep = rollout.run_episode(rollout.ControllerActor(ctrl), env, target, keep_series=True)
        errors = [abs(rollout.steady_height(ep.t, ep.eta, 1.0, t_end=te)[0] / target - 1) for te in (12, 25, 45)]
        assert errors[0] > 0.2           # far off while the integrator winds up over the transport delay
        assert errors[2] < 0.02          # then within 2 %
        assert errors[2] < errors[1] < errors[0]
        # it has found the amplitude linear theory gives, without being told the transfer function
        assert ctrl.amplitude == pytest.approx(biesel_amplitude(target, 1.0, 0.3), rel=0.06)


def test_baseline_refuses_negative_target_and_unknown_name():
    env = linear_env(2.0)
    with pytest.raises(ValueError, match="unknown baseline"):
        make_baseline("pid", env.unwrapped.scene, 1.0)
    with pytest.raises(ValueError, match="target height"):
        InverseBieselController(1.0, 0.3, 0.15).reset(-0.01)


# --- configs -------------------------------------------------------------------------------
def test_agent_configs_load_and_are_not_scenes():
    from wavegym.scene import list_scenes

    names = sorted(p.stem for p in (ROOT / "configs" / "agents").glob("*.toml"))
    assert names, "no agent configs shipped"
    for n in names:
        cfg = load_config(ROOT / "configs" / "agents" / f"{n}.toml")
        assert cfg["run"]["algorithm"] in ("ppo", "sac")
        assert n not in list_scenes()


def test_config_errors_name_the_key():
    with pytest.raises(ConfigError, match="algorithm"):
        check_config({"run": {"algorithm": "dqn"}})
    with pytest.raises(ConfigError, match=r"unknown \[run\] key"):
        check_config({"run": {"algorithm": "ppo", "totl_steps": 5}})
    cfg = check_config({"run": {"algorithm": "ppo"}, "env": {"scene": "training", "modle": "linear"}})
    with pytest.raises(ConfigError, match="modle"):
        make_env(cfg)


def test_reference_clock_appends_the_phase_and_the_reference_wave():
    cfg = load_config(PPO_CONFIG)
    cfg["agent"]["clock_features"] = ["phase", "reference"]
    env = make_env(cfg, seed=0)
    base = env.unwrapped
    base_dim = base.observation_space.shape[0]
    obs, _ = env.reset(seed=0, options={"target_height": 0.05})
    assert obs.shape == (base_dim + 4,) and env.observation_space.contains(obs)
    dt, T, r = base.control_interval, base.target_period, 0.05 / base.height_scale
    assert r == pytest.approx(0.5)  # the config's range tops out at 0.10 m
    for k in range(1, 4):
        obs, *_ = env.step(np.zeros(1, dtype=np.float32))
        ph = 2 * np.pi * (k + 1) * dt / T
        s, c = math.sin(ph), math.cos(ph)
        assert obs[-4:] == pytest.approx([s, c, r * s, r * c], abs=1e-6)
    cfg["agent"]["clock_features"] = ["reference"]  # the shipped configs' choice
    env = make_env(cfg)
    assert env.observation_space.shape == (base_dim + 2,)
    obs, _ = env.reset(seed=0, options={"target_height": 0.05})
    ph = 2 * np.pi * dt / T
    assert obs[-2:] == pytest.approx([r * math.sin(ph), r * math.cos(ph)], abs=1e-6)


# --- training -------------------------------------------------------------------------------
def _short_cfg(tmp_path, steps: int, algorithm: str = "ppo"):
    cfg = load_config(PPO_CONFIG)
    cfg["run"].update(total_steps=steps, checkpoint_every=steps // 2, eval_every=10 * steps, eval_targets=[],
                      out_dir=str(tmp_path / "run"), seed=0)
    return cfg


def test_short_ppo_run_beats_the_untrained_policy(tmp_path):
    """28,800 steps of the shipped PPO config (12 updates of 4 x 600 steps, 240 episodes, about a
    minute on 2 cores) with seed 0:
    the deterministic policy's mean episode reward on three fixed targets rises by at least 10 (of
    about 70 that the inverse-Biesel controller collects per 12 s episode: the reward is
    1 - |H - H*| / H* per 0.1 s step once waves can have arrived) and its mean height error
    falls by at least 15 points."""
    from stable_baselines3 import PPO

    cfg = _short_cfg(tmp_path, 28_800)
    env = make_env(cfg, seed=1)
    untrained = PPO.load(_untrained(cfg, tmp_path), device="cpu")
    before = rollout.evaluate(rollout.SB3Actor(untrained), env, TARGETS, seed=5)
    model, out = train(cfg, progress=False)
    after = rollout.evaluate(rollout.SB3Actor(model), env, TARGETS, seed=5)
    print(f"mean reward {before['mean_reward']:.1f} -> {after['mean_reward']:.1f}, mean |error| "
          f"{100 * before['mean_rel_error']:.0f} % -> {100 * after['mean_rel_error']:.0f} %")
    # measured with seed 0 on a 2-core machine: reward 0.9 -> 17.5 (+16.6), error 99 % -> 77 % (-22 points); the
    # bounds leave room for another machine's floating point (torch's kernels differ by CPU): a policy that did
    # not learn gains nothing (the untrained one is the reference)
    assert after["mean_reward"] > before["mean_reward"] + 10.0, (before["mean_reward"], after["mean_reward"])
    assert after["mean_rel_error"] < before["mean_rel_error"] - 0.15
    # outputs: final model, checkpoints, episode log, learning curve
    assert (out / "final_model.zip").exists() and (out / "learning_curve.png").exists()
    assert sorted(p.name for p in (out / "checkpoints").glob("*.zip")) == ["ppo_14400_steps.zip",
                                                                           "ppo_28800_steps.zip"]
    rows = (out / "episodes.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,reward") and len(rows) - 1 == 28_800 // 120


def _untrained(cfg, tmp_path) -> Path:
    from agents.train import build_model

    env = make_env(cfg, seed=0)
    m = build_model(cfg, env, None)
    path = tmp_path / "untrained.zip"
    m.save(path)
    return path


def test_training_resumes_from_the_last_checkpoint(tmp_path):
    cfg = _short_cfg(tmp_path, 1200)
    cfg["run"]["n_envs"] = 1
    cfg["algo"].update(n_steps=600, batch_size=200, n_epochs=1)
    model, out = train(cfg, progress=False)
    assert model.num_timesteps == 1200
    model2, _ = train(cfg, total_steps=2400, progress=False)
    assert model2.num_timesteps == 2400
    assert (out / "checkpoints" / "ppo_1800_steps.zip").exists()
    steps = [int(r.split(",")[0]) for r in (out / "episodes.csv").read_text().splitlines()[1:]]
    assert steps == sorted(steps) and steps[-1] == 2400  # one log across both segments


def test_evaluate_writes_table_and_plot(tmp_path):
    from agents import evaluate

    rc = evaluate.main(["--config", str(PPO_CONFIG), "--controllers", "inverse_biesel", "integral_feedback",
                        "--targets", "0.04", "0.08", "--episode-seconds", "12", "--out", str(tmp_path),
                        "--tag", "ev"])
    assert rc == 0
    summary = json.loads((tmp_path / "ev.json").read_text())
    assert summary["tier"] == "linear" and len(summary["episodes"]) == 4
    ib = [r for r in summary["episodes"] if r["controller"] == "inverse_biesel"]
    assert all(abs(r["rel_error"]) < 0.05 for r in ib)
    assert (tmp_path / "ev.png").stat().st_size > 10_000
    assert "| 40 |" in evaluate.markdown_table(summary)


# --- the randomised tank and the residual policy's action ----------------------------------------
RESIDUAL_CONFIG = ROOT / "configs" / "agents" / "ppo_residual.toml"


class _Constant:
    """A policy that always takes the same action."""

    name = "constant"

    def __init__(self, a: float):
        self.a = np.float32([a])

    def reset(self, env, target_height):
        pass

    def act(self, obs, info, env):
        return self.a


def test_random_tank_draws_the_configured_bands_and_applies_the_gain():
    from agents.envs import RandomTank

    cfg = load_config(RESIDUAL_CONFIG)
    env = make_env(cfg, agent_wrappers=False, env_overrides={"episode_seconds": 16.0})
    tank = env
    while not isinstance(tank, RandomTank):
        tank = tank.env
    model = env.unwrapped.model
    draws = []
    for seed in range(24):
        _, info = env.reset(seed=seed)
        g, d = info["tank_gain"], info["loss_per_wavelength"]
        draws.append(g)
        # the split between the paddle and the way to the gauge keeps the gauge's gain
        assert model.losses.loss_per_wavelength == d and 0.0 <= d <= 0.06
        assert model.losses.transfer_gain * (1 - d) ** tank.wavelengths_to_gauge == pytest.approx(g, rel=1e-12)
    draws = np.array(draws)
    bands = [(0.5, 0.55), (0.65, 0.85), (0.95, 1.1)]
    assert all(any(lo <= g <= hi for lo, hi in bands) for g in draws), draws  # 0.6 and 0.9 held out
    assert all(np.any((draws >= lo) & (draws <= hi)) for lo, hi in bands)
    # seeded: the same tanks again, and the environment's own target draws are untouched
    again = [env.reset(seed=s)[1]["tank_gain"] for s in (3, 7)]
    assert again == [draws[3], draws[7]]
    plain = linear_env(16.0)
    assert env.reset(seed=3)[1]["target_height"] == plain.reset(seed=3)[1]["target_height"]
    # the open-loop stroke makes gain x its lossless height at the gauge: not a no-op
    ctrl = rollout.ControllerActor(make_baseline("inverse_biesel", env.unwrapped.scene, 1.0))
    h = {}
    for g, d in ((1.0, 0.0), (0.6, 0.0), (0.6, 0.05), (0.9, 0.03)):
        h[g, d] = rollout.run_episode(ctrl, env, 0.05, seed=0,
                                      options={"tank_gain": g, "loss_per_wavelength": d}).height
    for (g, d), hh in h.items():
        assert hh / h[1.0, 0.0] == pytest.approx(g, rel=0.01), (g, d, hh)
    with pytest.raises(ValueError, match="linear tier"):
        RandomTank(_NoLosses(), gain=[0.5, 1.0])
    with pytest.raises(ConfigError, match=r"\[tank\]\.gain"):
        check_config({"run": {"algorithm": "ppo"}, "tank": {"gain": [1.0, 0.5]}})


class _NoLosses(gym.Env):
    """An environment whose model has no set_losses (like the SPH tier)."""

    observation_space = gym.spaces.Box(-1, 1, (1,))
    action_space = gym.spaces.Box(-1, 1, (1,))
    tier = "sph"
    model = object()


def test_residual_action_scales_the_inverse_biesel_stroke_and_sees_the_gain():
    cfg = load_config(RESIDUAL_CONFIG)
    env = make_env(cfg, env_overrides={"episode_seconds": 16.0})
    plain = make_env(cfg, agent_wrappers=False, env_overrides={"episode_seconds": 16.0})
    tank = {"tank_gain": 0.6, "loss_per_wavelength": 0.0}
    ib = rollout.run_episode(rollout.ControllerActor(make_baseline("inverse_biesel", plain.unwrapped.scene, 1.0)),
                             plain, 0.05, seed=0, options=tank)
    zero = rollout.run_episode(_Constant(0.0), env, 0.05, seed=0, options=tank, keep_series=True)
    # a = 0 is the open-loop controller: an untrained residual policy starts where it is
    assert zero.height == pytest.approx(ib.height, rel=0.005)
    assert zero.steps == round(16.0 / cfg["agent"]["decision_interval"])
    # a = 1 scales the stroke by max_scale (within the actuator's reach at 20 mm)
    up = rollout.run_episode(_Constant(1.0), env, 0.02, seed=0, options={"tank_gain": 1.0})
    low = rollout.run_episode(_Constant(0.0), env, 0.02, seed=0, options={"tank_gain": 1.0})
    assert up.height / low.height == pytest.approx(cfg["agent"]["max_scale"], rel=0.02)
    # the observation's newest measured height is ln(H / H*): ln(gain) once the waves have arrived
    obs, _ = env.reset(seed=0, options={**tank, "target_height": 0.05})
    w = env
    while not hasattr(w, "n_hist"):
        w = w.env
    for _ in range(round(14.0 / w.decision_interval)):
        obs, *_ = env.step(np.zeros(1, np.float32))
    assert env.observation_space.contains(obs)
    assert obs[1] == 1.0 and obs[2 + w.n_hist - 1] == pytest.approx(math.log(ib.height / 0.05), abs=0.02)


def test_short_residual_run_learns_a_held_out_tanks_gain(tmp_path):
    """1,600 decisions (20 PPO updates, 80 episodes of 20 s, about a minute on 2 cores) of the
    residual config on one tank of gain 0.6, seed 0: the untrained policy is the open-loop stroke
    (40 % low there); the trained one's mean steady-height error on three targets falls by at
    least 15 points."""
    from stable_baselines3 import PPO

    cfg = load_config(RESIDUAL_CONFIG)
    cfg["run"].update(total_steps=1600, checkpoint_every=1600, eval_every=16_000, eval_targets=[],
                      out_dir=str(tmp_path / "run"), seed=0)
    cfg["env"]["episode_seconds"] = 20.0
    cfg["tank"] = {"gain": 0.6, "loss_per_wavelength": 0.0}
    cfg["algo"].update(n_steps=20, batch_size=40)
    env = make_env(cfg, seed=1)
    untrained = PPO.load(_untrained(cfg, tmp_path), device="cpu")
    before = rollout.evaluate(rollout.SB3Actor(untrained), env, TARGETS, seed=5)
    assert before["mean_rel_error"] == pytest.approx(0.4, abs=0.03)  # the open loop's miss
    model, out = train(cfg, progress=False)
    after = rollout.evaluate(rollout.SB3Actor(model), env, TARGETS, seed=5)
    print(f"mean |error| {100 * before['mean_rel_error']:.0f} % -> {100 * after['mean_rel_error']:.0f} %")
    # measured with seed 0: 41 % -> 13 % (-28 points)
    assert after["mean_rel_error"] < before["mean_rel_error"] - 0.15
    rows = (out / "episodes.csv").read_text().splitlines()
    assert rows[0].split(",")[5] == "tank_gain" and all(float(r.split(",")[5]) == 0.6 for r in rows[1:])


def test_evaluate_on_a_held_out_tank_writes_it_and_the_settle_times(tmp_path):
    from agents import evaluate

    rc = evaluate.main(["--config", str(RESIDUAL_CONFIG), "--controllers", "inverse_biesel", "integral_feedback",
                        "--targets", "0.05", "--episode-seconds", "12", "--tank-gain", "0.6", "--out", str(tmp_path),
                        "--tag", "g06"])
    assert rc == 0
    summary = json.loads((tmp_path / "g06.json").read_text())
    assert summary["tank"] == {"gain": 0.6, "loss_per_wavelength": 0.0}
    ib, fb = (summary["controllers"][n] for n in ("inverse_biesel", "integral_feedback"))
    # the open loop misses by the gain error and never gets within 5 %; feedback has not yet either by 12 s
    assert ib["mean_rel_error"] == pytest.approx(0.41, abs=0.02) and ib["mean_settle_time_s"] is None
    assert ib["settled"] == 0 and fb["settled"] == 0
    table = evaluate.summary_table(tmp_path / "g06.json")
    assert "| linear, gain 0.6, 12 s | 50 | inverse Biesel (open loop) | 41." in table


SMOOTH_CONFIG = ROOT / "configs" / "agents" / "ppo_residual_smooth.toml"


def test_change_penalty_is_taken_off_the_reward_as_configured():
    """The smooth config's reward is the plain one minus change_penalty x |a - a_prev|, the change
    from the last decision (from 0, the open loop, at the first); a no-op penalty fails it."""
    cfg = load_config(SMOOTH_CONFIG)
    assert cfg["agent"]["change_penalty"] == 0.25
    plain_cfg = load_config(SMOOTH_CONFIG)
    plain_cfg["agent"]["change_penalty"] = 0.0
    env, plain = (make_env(c, env_overrides={"episode_seconds": 12.0}) for c in (cfg, plain_cfg))
    tank = {"tank_gain": 0.75, "loss_per_wavelength": 0.0, "target_height": 0.05}
    env.reset(seed=0, options=tank)
    plain.reset(seed=0, options=tank)
    for a in (0.0, 0.4, 0.4, -0.2, 0.6, 0.6, 0.6, 0.6, 0.6, 0.1):  # the reward opens after ~3 s
        _, r, *_, info = env.step(np.float32([a]))
        _, r0, *_, info0 = plain.step(np.float32([a]))
        assert info["measured_height"] == info0["measured_height"]  # the same tank and stroke
        assert r == pytest.approx(r0 - 0.25 * info["action_change"], abs=1e-12)
    assert info["action_change"] == pytest.approx(0.5) and r0 > 0
    with pytest.raises(ValueError, match="change_penalty"):
        make_env({**cfg, "agent": {**cfg["agent"], "change_penalty": -1.0}})


def test_learning_rate_falls_over_the_configured_part_of_the_run():
    from agents.train import LearningRateDecay, build_model

    cfg = load_config(SMOOTH_CONFIG)
    cfg["algo"]["batch_size"] = 40  # one env here: a 40-decision rollout
    model = build_model(cfg, make_env(cfg, env_overrides={"episode_seconds": 4.0}))
    # SB3 passes the progress remaining: 1 at the start, 0 at total_steps
    assert [model.lr_schedule(p) for p in (1.0, 0.5, 0.25, 0.0)] == pytest.approx([1e-3, 1e-3, 5.5e-4, 1e-4])
    assert LearningRateDecay(1.0, 0.0)(0.5) == 0.5
    with pytest.raises(ConfigError, match="learning_rate_decay_from"):
        check_config({"run": {"algorithm": "ppo"}, "algo": {"learning_rate_final": 1e-4,
                                                            "learning_rate_decay_from": 1.0}})


def test_evaluate_numerics_reach_the_sph_scene_and_bad_ones_fail_in_one_line(capsys):
    from agents import evaluate

    cfg = load_config(RESIDUAL_CONFIG)
    scene = evaluate.scene_with_numerics(cfg, None, {"coefsound": 40.0, "alpha": 0.005})
    assert (scene.numerics.coefsound, scene.numerics.alpha, scene.numerics.dp) == (40.0, 0.005, 0.02)
    for numerics, msg in (("coefsund=40", "coefsund is not a known key"), ("coefsound40", "expected key=value")):
        with pytest.raises(SystemExit) as e:
            evaluate.main(["--config", str(RESIDUAL_CONFIG), "--controllers", "inverse_biesel", "--tier", "sph",
                           "--numerics", numerics])
        assert e.value.code == 2 and msg in capsys.readouterr().err
    with pytest.raises(SystemExit):
        evaluate.main(["--config", str(RESIDUAL_CONFIG), "--controllers", "inverse_biesel", "--numerics", "alpha=0.1"])
    assert "SPH tier only" in capsys.readouterr().err


def test_sac_from_the_shipped_config_builds_learns_and_checkpoints(tmp_path):
    """SAC (configs/agents/sac_linear.toml) on the linear tier: 480 transitions, gradient steps from
    the 240th; the replay buffer holds every transition and is saved with the checkpoint."""
    from stable_baselines3 import SAC

    cfg = load_config("sac_linear")
    cfg["run"].update(total_steps=480, n_envs=1, checkpoint_every=240, eval_every=10_000, eval_targets=[],
                      out_dir=str(tmp_path / "run"), seed=0)
    cfg["algo"].update(learning_starts=240, batch_size=64, buffer_size=1000)
    env = make_env(cfg, seed=0)
    model, out = train(cfg, progress=False)
    assert isinstance(model, SAC) and model.num_timesteps == 480
    assert model.replay_buffer.size() == 480
    # the entropy coefficient starts at 0.1 ("auto_0.1"); 240 gradient steps at lr 1e-3 move it
    assert abs(float(model.log_ent_coef.exp()) - 0.1) > 0.005
    assert (out / "checkpoints" / "sac_480_steps.zip").exists()
    assert list((out / "checkpoints").glob("*replay_buffer*480*"))
    obs, _ = env.reset(seed=3)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)


def test_sph_evaluation_records_resume_and_pool_the_seeds(tmp_path):
    """An episode record is read back when its settings match and run again when they differ; the report
    pools every record of a controller (mean and worst error, episodes that held the target)."""
    from agents import sph_evaluation as sev

    cfg = load_config(PPO_CONFIG)
    rec, ran = sev.play(cfg, "inverse_biesel", "", None, "training", 0.05, 12.0, tmp_path, tier="linear",
                        log=lambda *_: None)
    assert ran and abs(rec["episode"]["rel_error"]) < 0.05 and rec["episode"]["cpu_seconds"] > 0
    again, ran = sev.play(cfg, "inverse_biesel", "", None, "training", 0.05, 12.0, tmp_path, tier="linear",
                          log=lambda *_: None)
    assert not ran and again == rec
    (tmp_path / sev.record_name("training", "inverse_biesel", "", 0.05)).write_text("{torn")
    _, ran = sev.play(cfg, "inverse_biesel", "", None, "training", 0.05, 12.0, tmp_path, tier="linear",
                      log=lambda *_: None)
    assert ran  # a torn record is run again, not read
    # a record of other code is run again: its settings name the sources its numbers came from
    path = tmp_path / sev.record_name("training", "inverse_biesel", "", 0.05)
    stale = json.loads(path.read_text())
    assert stale["settings"]["code"] == sev.code_version() and stale["settings"]["numerics"]["preset"] == "wave"
    stale["settings"]["code"] = "0" * 16
    path.write_text(json.dumps(stale))
    _, ran = sev.play(cfg, "inverse_biesel", "", None, "training", 0.05, 12.0, tmp_path, tier="linear",
                      log=lambda *_: None)
    assert ran
    # the report over hand-made records of two seeds: the pooled figures
    code = sev.code_version()
    for run, target, err, t5, c in (("ppo_x_s0", 0.03, 0.02, 10.0, code), ("ppo_x_s0", 0.06, -0.08, None, code),
                                    ("ppo_x_s1", 0.03, 0.04, 14.0, code), ("ppo_x_s1", 0.06, 0.5, 9.0, "other code")):
        r = {"settings": sev.episode_settings("training", "policy", run, target, 30.0, "m" + run, code=c,
                                              numerics=sev.scene_numerics("training")),
             "env": {"particles": 4524}, "episode": {"height_m": target * (1 + err), "rel_error": err,
                                                      "settle_time_s": t5, "cpu_seconds": 100.0}}
        (tmp_path / sev.record_name("training", "policy", run, target)).write_text(json.dumps(r))
    sev.report(tmp_path)
    rows = {r["controller"]: r for r in json.loads((tmp_path / "report.json").read_text())}
    pol = rows["policy"]
    assert pol["episodes"] == 3 and pol["seeds"] == 2 and pol["held"] == 2 and pol["label"] == "policy (`ppo_x`)"
    assert pol["mean_abs_error"] == pytest.approx((0.02 + 0.08 + 0.04) / 3) and pol["max_abs_error"] == 0.08
    assert pol["mean_t5_s"] == pytest.approx(12.0) and pol["max_t5_s"] is None  # one episode never held it
    md = (tmp_path / "report.md").read_text()
    assert "| policy (`ppo_x`) | 3 (2) |" in md and "1 record of other code left out" in md  # not pooled: it awaits a run
    assert "training: the `wave` preset with cfl 0.25, coefsound 14, dp 0.02" in md
