"""Replay of piston records: in the env (kwarg and reset option) and `wavegym replay`."""
from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import wavegym  # noqa: F401
from wavegym.cli import main
from wavegym.errors import SceneError
from wavegym.records import kobe_record, write_record
from wavegym.outputs import read_probes_csv
from wavegym.replay import DEFAULT_REPLAY_SCENE, default_scene_for, declared_units
from wavegym.theory import biesel_piston


def free_run(env, steps, seed=0):
    """A seeded random-walk policy; returns (observations, applied piston knots (t, x))."""
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed, options={"target_height": 0.015, "replay": None})
    out, a = [obs], 0.0
    for _ in range(steps):
        a = float(np.clip(a + rng.normal(0, 0.3), -1, 1))
        obs, *_ = env.step(np.float32([a]))
        out.append(obs)
    t, x, _ = env.unwrapped.motion.history()
    return np.array(out), (t, x)


def replayed(env, record, steps, actions):
    obs, info = env.reset(seed=0, options={"target_height": 0.015, "replay": record})
    out = [obs]
    for k in range(steps):
        obs, *_ = env.step(np.float32([actions[k % len(actions)]]))
        out.append(obs)
    return np.array(out), info


def test_replay_gives_the_observations_of_the_free_run_it_recorded(tmp_path):
    env = gym.make("WaveTank-v0", scene="tiny", model="linear", control_interval=0.04, episode_seconds=6.0,
                   target_height_range=(0.005, 0.02))
    steps = 150
    free, (t, x) = free_run(env, steps)
    path = write_record(tmp_path / "stroke.txt", (t, x), units="mm")  # the applied piston, as a lab logs it
    rep, info = replayed(env, str(path), steps, [0.9, -0.9])
    assert info["replay"] and any("mm, as the header says" in n for n in info["replay_notes"])
    assert np.abs(free).max() > 0.5  # waves reached the gauge: the comparison is not of still water
    vel = 2 * env.unwrapped.history + 1  # piston velocity / velocity limit
    others = np.arange(free.shape[1]) != vel
    np.testing.assert_allclose(rep[:, others], free[:, others], atol=2e-3)
    # a position record carries no velocity: the interpolant's slope differs from the actuator's where its
    # acceleration jumps (by up to amax x 2 ms = 6 mm/s = 2 % of the velocity limit)
    np.testing.assert_allclose(rep[:, vel], free[:, vel], atol=0.03)
    # the action is ignored while replaying
    rep2, _ = replayed(env, str(path), steps, [0.0])
    np.testing.assert_array_equal(rep, rep2)


def test_replay_kwarg_sets_the_episode_to_the_record(tmp_path):
    rec = kobe_record(0.8, 0.01, duration=3.0, dt=0.005)
    path = write_record(tmp_path / "r.txt", rec, units="m")
    env = gym.make("WaveTank-v0", scene="tiny", model="linear", replay=str(path))
    base = env.unwrapped
    assert base.replaying and base.episode_seconds == pytest.approx(3.0) and base.max_steps == 30
    obs, info = env.reset(seed=0)
    for _ in range(30):
        obs, r, term, trunc, info = env.step(np.float32([0.0]))
    assert trunc and info["piston_position"] == pytest.approx(rec.position(3.0), abs=1e-9)
    # back to free control with the reset option
    env.reset(seed=0, options={"replay": None})
    assert not base.replaying
    env.step(np.float32([1.0]))
    assert env.unwrapped.motion.applied_position > 0


def test_odd_records_are_handled_and_said(tmp_path):
    # 37 Hz, starting at t = 0.3 s at x = 5 mm, ending at 2 s in a 3 s episode
    t = 0.3 + np.arange(0, 1.7 + 1e-9, 1 / 37)
    x = 0.005 + 0.008 * np.sin(2 * np.pi * (t - 0.3) / 0.8)
    path = write_record(tmp_path / "odd.txt", (t, x), units="m", header=False)
    env = gym.make("WaveTank-v0", scene="tiny", model="linear", episode_seconds=3.0, replay=str(path))
    _, info = env.reset(seed=0)
    notes = " | ".join(info["replay_notes"])
    assert "37 Hz" in notes
    assert "starts at x = 5 mm" in notes and "relative to its first sample" in notes
    assert "rests until" in notes and "holds its last position" in notes and "read in m" in notes
    positions = []
    for _ in range(30):
        positions.append(env.step(np.float32([0.0]))[4]["piston_position"])
    positions = np.array(positions)
    assert np.all(positions[:2] == 0.0)  # at rest until the record starts at 0.3 s
    assert positions[9] == pytest.approx(x[np.argmin(np.abs(t - 1.0))] - 0.005, abs=3e-4)  # t = 1.0 s
    assert np.all(positions[20:] == positions[-1])  # held after 2 s
    # longer than the episode: said too
    env2 = gym.make("WaveTank-v0", scene="tiny", model="linear", episode_seconds=1.0, replay=str(path))
    assert any("are not played" in n for n in env2.reset(seed=0)[1]["replay_notes"])


def _bad_record(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_text("time_s\tposition_m\n0.0\t0.0\n0.01\t0.001\n0.02\t0.002\n0.03\tabc\n0.04\t0.003\n")
    return path


def test_bad_record_fails_before_simulation_naming_file_and_line(tmp_path):
    path = _bad_record(tmp_path)
    from wavegym.sph.tank import SPHTank

    def built(*a, **k):
        raise AssertionError("particles were built before the bad record was refused")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(SPHTank, "__init__", built)
        with pytest.raises(SceneError, match=r"bad.txt, line 5, column 1 \('position_m'\): non-numeric value 'abc'"):
            gym.make("WaveTank-v0", scene="tiny", model="sph", replay=str(path))
    env = gym.make("WaveTank-v0", scene="tiny", model="linear")
    with pytest.raises(SceneError, match="bad.txt, line 5"):
        env.reset(options={"replay": str(path)})


def test_record_beyond_the_stroke_fails_with_a_units_hint(tmp_path):
    rec = kobe_record(0.8, 0.01, duration=2.0, ramp_periods=1.0)
    path = write_record(tmp_path / "in_mm.txt", rec, units="mm", header=False)  # mm, but nothing says so
    with pytest.raises(SceneError, match=r"in_mm.txt, line \d+, column 1: position .* beyond the stroke limit "
                                         r"\+/-0.05 m.*units='mm'"):
        gym.make("WaveTank-v0", scene="tiny", model="linear", replay=str(path))
    env = gym.make("WaveTank-v0", scene="tiny", model="linear", replay=str(path), replay_units="mm")
    assert env.unwrapped._replay.motion.max_abs_position() == pytest.approx(0.01, rel=1e-3)


def test_fast_record_fails_on_the_velocity_limit(tmp_path):
    t = np.arange(0, 2, 0.01)
    path = write_record(tmp_path / "fast.txt", (t, 0.04 * np.sin(2 * np.pi * t / 0.5)), units="m")  # 0.5 m/s
    with pytest.raises(SceneError, match=r"fast.txt, line \d+.*velocity .* beyond the actuator's limit 0.306"):
        gym.make("WaveTank-v0", scene="tiny", model="linear", replay=str(path))


def test_declared_units_and_default_scene(tmp_path):
    rec = kobe_record(1.15, 0.0165, duration=1.0)
    assert declared_units(write_record(tmp_path / "a.txt", rec, units="mm")) == "mm"
    assert declared_units(write_record(tmp_path / "b.txt", rec, units="m")) == "m"
    assert declared_units(write_record(tmp_path / "c.txt", rec, units="m", header=False)) is None
    assert default_scene_for("data/kobe_T1.15_A16.5_h0.75.txt") == "kobe_T1.15_A16.5_h0.75"
    assert default_scene_for("stroke.txt") == DEFAULT_REPLAY_SCENE == "kobe_T1.95_A33.0_h0.40"


def test_sph_replay_matches_the_free_run(tmp_path, monkeypatch):
    monkeypatch.setenv("WAVEGYM_CACHE", str(tmp_path / "cache"))
    env = gym.make("WaveTank-v0", scene="tiny", model="sph", control_interval=0.02, episode_seconds=0.2,
                   timing_info=False)
    free, (t, x) = free_run(env, 6)
    path = write_record(tmp_path / "stroke.txt", (t, x), units="m")
    rep, _ = replayed(env, str(path), 6, [0.0])
    n = 2 * env.unwrapped.history
    np.testing.assert_allclose(rep[:, n], free[:, n], atol=1e-4)  # piston position
    np.testing.assert_allclose(rep[:, n + 1], free[:, n + 1], atol=0.03)  # velocity: see the linear-tier test
    np.testing.assert_allclose(rep[:, :n], free[:, :n], atol=0.02)  # gauge and pressure (scaled)


# --- wavegym replay -------------------------------------------------------------------------
def test_cli_replay_default_kobe_scene_with_measured(tmp_path, capsys):
    rec = kobe_record(1.95, 0.033, duration=40.0)
    path = write_record(tmp_path / "stroke.txt", rec, units="mm")
    # a "measured" gauge 10 % higher than the linear answer, and a column the scene lacks
    first = tmp_path / "first"
    assert main(["replay", str(path), "--model", "linear", "--out", str(first), "--no-plot", "-q"]) == 0
    names, t, v = read_probes_csv(first / "probes.csv")
    meas = tmp_path / "measured.csv"
    meas.write_text("t,eta,other\n" + "\n".join(f"{a:.4f},{1.1 * b:.6e},0" for a, b in zip(t, v[:, 0])) + "\n")
    out = tmp_path / "out"
    code = main(["replay", str(path), "--model", "linear", "--out", str(out), "--measured", str(meas), "-q"])
    assert code == 0
    header = (out / "probes.csv").read_text().splitlines()[0]
    assert header == "t [s],eta [m],p_bottom [Pa],p_bottom dynamic [Pa],piston position [m]"
    s = json.loads((out / "summary.json").read_text())
    assert s["scene"] == "kobe_T1.95_A33.0_h0.40" and s["depth"] == 0.4
    assert s["probes"] == [{"name": "eta", "kind": "elevation", "x": 24.6, "z": 0.0},
                           {"name": "p_bottom", "kind": "pressure", "x": 24.6, "z": 0.0}]
    steady = s["steady_amplitudes"]["eta"]
    assert steady["amplitude"] == pytest.approx(0.033 * biesel_piston(1.95, 0.4), rel=0.02)
    assert steady["period"] == pytest.approx(1.95, rel=0.01)
    assert s["arrival_times"]["eta"]["front"] == pytest.approx(24.6 / 1.5905, rel=0.01)
    assert s["replay"]["units"] == "mm" and s["cost"]["wall_seconds"] > 0
    cmp = s["measured"]["comparison"]["eta"]
    assert cmp["amplitude_error_pct"] == pytest.approx(100 * (1 / 1.1 - 1), abs=0.3)
    assert abs(cmp["phase_error_s"]) < 0.01
    assert s["measured"]["ignored_columns"] == ["other"]
    assert (out / "probes.png").stat().st_size > 10_000
    assert "amplitude error -9.1 %" in capsys.readouterr().out


def test_cli_replay_bad_record_exits_2_before_running(tmp_path, capsys):
    path = _bad_record(tmp_path)
    out = tmp_path / "out"
    assert main(["replay", str(path), "--scene", "tiny", "--model", "linear", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "bad.txt, line 5, column 1" in err
    assert not (out / "probes.csv").exists()


def test_cli_replay_bad_measured_file_exits_2_before_running(tmp_path, capsys):
    path = write_record(tmp_path / "r.txt", kobe_record(0.8, 0.01, duration=2.0), units="m")
    meas = tmp_path / "m.csv"
    meas.write_text("t,eta\n0,0\n0.02,0.001\n0.04,x\n0.06,0\n")
    out = tmp_path / "out"
    assert main(["replay", str(path), "--scene", "tiny", "--model", "linear", "--out", str(out),
                 "--measured", str(meas)]) == 2
    assert "m.csv, line 4, column 1 ('eta'): non-numeric value 'x'" in capsys.readouterr().err
    assert not out.exists()


def test_cli_sph_replay_carries_the_wave_to_its_gauge_as_the_planner_expects(tmp_path, capsys):
    """The tiny scene's own stroke replayed on the SPH tier for 4.4 s (the wave reaches the 0.8 m gauge
    after ~1.9 s): the gauge's steady height against the linear tier's replay of the same record is
    the planner's decay model's (plan.travel_loss: 0.84 at dp 10 mm) within 7 points (measured 0.89),
    and the bed sensor's dynamic amplitude is the linear transfer rho g a / cosh(kh) of the SPH wave's
    own amplitude within 10 % (measured 0.94: the bed sensor reads 5-10 % low at H/dp 1.3-4)."""
    from wavegym.analysis import steady_amplitude
    from wavegym.plan import _farthest_probe, _travel_numerics, travel_loss
    from wavegym.scene import load_scene
    from wavegym.theory import wavenumber

    scene = load_scene("tiny")
    t = np.arange(0.0, 5.0001, 0.01)
    path = write_record(tmp_path / "tiny_stroke.txt", (t, scene.motion().position(t)), units="m")
    amp = {}
    for tier in ("linear", "sph"):
        out = tmp_path / tier
        assert main(["replay", str(path), "--scene", "tiny", "--model", tier, "--duration", "4.4", "--out",
                     str(out), "--no-plot", "-q"]) == 0
        s = json.loads((out / "summary.json").read_text())
        assert s["tier"] == tier and s["status"] == "completed"
        _, tt, v = read_probes_csv(out / "probes.csv")
        amp[tier] = [steady_amplitude(tt, v[:, j], 2.0, 4.4).amplitude for j in (0, 1)]
    dp = load_scene("tiny").numerics.dp
    expected = travel_loss(dp, _farthest_probe(scene), 0.8, scene.depth, **_travel_numerics(scene)).ratio
    ratio = amp["sph"][0] / amp["linear"][0]
    assert ratio == pytest.approx(expected, abs=0.07) and ratio < 1.0, (ratio, expected)
    transfer = 1000 * 9.81 * amp["sph"][0] / math.cosh(float(wavenumber(0.8, scene.depth)) * scene.depth)
    assert 0.90 < amp["sph"][1] / transfer < 1.0
    assert amp["linear"][1] == pytest.approx(1000 * 9.81 * amp["linear"][0] / math.cosh(
        float(wavenumber(0.8, scene.depth)) * scene.depth), rel=0.01)
