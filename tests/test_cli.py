"""The command line: plan --json, run's outputs, Ctrl-C and divergence handling."""
from __future__ import annotations

import json
import math
import os
import time

import numpy as np
import pytest

from wavegym import cli, theory
from wavegym.errors import SimulationDiverged
from wavegym.outputs import read_probes_csv
from wavegym.plan import plan
from wavegym.scene import load_scene


@pytest.fixture(autouse=True)
def isolated_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("WAVEGYM_CACHE", str(tmp_path / "cache"))


def run_cli(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_plan_json_prints_the_plan(capsys):
    code, out, _ = run_cli(capsys, "plan", "kobe_T1.95_A33.0_h0.40", "--model", "sph", "--json")
    assert code == 0
    d = json.loads(out)
    expected = plan(load_scene("kobe_T1.95_A33.0_h0.40"), model="sph")
    for key in ("tier", "dp", "domain_length", "damping_length", "duration", "particles", "est_seconds"):
        assert d[key] == pytest.approx(getattr(expected, key)), key
    # inside the wave preset's decay model's range no H/dp >= 10: depth/dp >= 20 sets dp (the model keeps
    # 95 % over the 6.9 wavelengths from coarser), and the plan gives the height the model expects there
    assert d["tier"] == "sph" and d["dp"] == pytest.approx(0.4 / 20)
    assert not any("H/dp >= 10" in r for r in d["reasons"])
    assert any(r.startswith("dp = 20 mm: the coarsest that meets depth/dp >= 20") for r in d["reasons"])
    assert any(f"expected SPH height at 24.6 m: {expected.expected_ratio:.1%}" in r for r in d["reasons"])
    assert expected.expected_ratio >= 0.95


def test_one_default_model_for_the_commands_and_the_env(capsys):
    import inspect

    from wavegym.env.wave_tank import WaveTankEnv
    from wavegym.plan import DEFAULT_MODEL

    assert DEFAULT_MODEL == "auto"
    assert inspect.signature(WaveTankEnv).parameters["model"].default == DEFAULT_MODEL
    # the Kobe scene's 33 mm waves in 0.4 m are linear enough: with no --model, the linear tier
    code, out, _ = run_cli(capsys, "plan", "kobe_T1.95_A33.0_h0.40", "--json")
    assert code == 0 and json.loads(out)["tier"] == "linear"
    assert json.loads(out)["tier"] == plan(load_scene("kobe_T1.95_A33.0_h0.40"), model=DEFAULT_MODEL).tier


def test_plan_json_auto_and_dp_options(capsys):
    code, out, _ = run_cli(capsys, "plan", "kobe_T1.95_A16.5_h1.10", "--model", "auto", "--json")
    assert code == 0 and json.loads(out)["tier"] == "linear"
    code, out, _ = run_cli(capsys, "plan", "tiny", "--dp", "0.005", "--json")
    assert json.loads(out)["dp"] == 0.005


def test_plan_text_says_why(capsys):
    code, out, _ = run_cli(capsys, "plan", "kobe_obstacle_T1.15_A50.5_h0.60", "--model", "auto")
    assert code == 0
    assert "tier coupled (auto): an obstacle" in out and "damping zone" in out
    assert "window: [" in out and "full SPH tank at the same dp" in out


@pytest.mark.parametrize("command", sorted(cli.SUBCOMMANDS))
def test_every_subcommand_has_help(capsys, command):
    with pytest.raises(SystemExit) as info:
        cli.main([command, "--help"])
    assert info.value.code == 0
    assert f"usage: wavegym {command}" in capsys.readouterr().out


def test_every_validation_has_help(capsys):
    import argparse

    from wavegym.validation import cli as vcli

    parser = argparse.ArgumentParser(prog="wavegym validate")
    vcli.configure(parser)
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert {"table5", "report", "heldout", "absorb", "window", "decay"} <= set(sub.choices)
    for what in sub.choices:
        with pytest.raises(SystemExit) as info:
            cli.main(["validate", what, "--help"])
        assert info.value.code == 0, what
        assert f"usage: wavegym validate {what}" in capsys.readouterr().out


def test_bad_scene_is_exit_2_with_the_file_and_key(tmp_path, capsys):
    from wavegym.scene import shipped_scene_dir

    bad = tmp_path / "bad.toml"
    bad.write_text((shipped_scene_dir() / "tiny.toml").read_text().replace("depth = 0.1", "depth = -1"))
    code, _, err = run_cli(capsys, "plan", str(bad))
    assert code == 2
    assert "bad.toml: [tank].depth must be > 0, got -1" in err


def test_scenes_lists_the_shipped_scenes(capsys):
    code, out, _ = run_cli(capsys, "scenes")
    names = out.split()
    assert code == 0 and "default" in names and "tiny" in names and len(names) >= 23


# --- run ------------------------------------------------------------------------------
def hand_biesel_amplitude(T, A, h):
    w2 = (2 * math.pi / T) ** 2
    lo, hi = 1e-9, 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if 9.81 * mid * math.tanh(mid * h) < w2 else (lo, mid)
    kh = lo * h
    return A * 2 * math.sinh(kh) ** 2 / (kh + math.sinh(kh) * math.cosh(kh))


def test_run_linear_writes_csv_summary_and_plot(tmp_path, capsys):
    pytest.importorskip("wavegym.models.linear")
    out_dir = tmp_path / "out"
    code, out, err = run_cli(capsys, "run", "--model", "linear", "--out", str(out_dir))
    assert code == 0, err
    assert out.index("plan for scene 'default'") < out.index("probes:")  # the plan comes first
    assert f"plot:    {out_dir / 'probes.png'}" in out

    scene = load_scene()
    p = plan(scene, model="linear")
    header = (out_dir / "probes.csv").read_text().splitlines()[0]
    assert header == "t [s],eta [m],p_bottom [Pa],p_bottom dynamic [Pa],piston position [m]"
    names, t, v = read_probes_csv(out_dir / "probes.csv")
    assert len(t) == round(p.duration / scene.output.dt) + 1
    assert np.allclose(np.diff(t), scene.output.dt)
    assert np.all(np.isfinite(v))
    assert v[0, 1] == pytest.approx(1000 * 9.81 * 0.3)  # Pa: hydrostatic gauge pressure at the bottom

    s = json.loads((out_dir / "summary.json").read_text())
    assert s["depth"] == 0.3
    assert s["probes"] == [{"name": "eta", "kind": "elevation", "x": 2.75, "z": 0.0},
                           {"name": "p_bottom", "kind": "pressure", "x": 2.75, "z": 0.0}]
    assert s["stopped_early"] is False and s["status"] == "completed" and s["diverged"] is None
    a = s["steady_amplitudes"]["eta"]["amplitude"]
    biesel = hand_biesel_amplitude(1.0, 0.03, 0.3)  # 39.0 mm
    assert a == pytest.approx(biesel, rel=0.02)
    assert s["plan"]["tier"] == "linear"
    assert set(s["versions"]) >= {"wavegym", "numpy", "numba", "python"}
    assert s["cost"]["steps"] > 0 and s["cost"]["wall_seconds"] > 0
    png = (out_dir / "probes.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_tiny_linear_with_a_shorter_duration(tmp_path, capsys):
    pytest.importorskip("wavegym.models.linear")
    code, _, _ = run_cli(capsys, "run", "tiny", "--model", "linear", "--duration", "1.5", "--out", str(tmp_path),
                         "--no-plot", "-q")
    assert code == 0
    _, t, _ = read_probes_csv(tmp_path / "probes.csv")
    assert t[-1] == pytest.approx(1.5)
    s = json.loads((tmp_path / "summary.json").read_text())
    # 1.5 s is before the steady window: no amplitude, and the summary says so
    assert s["steady_amplitudes"] == {} or s["steady_amplitudes"]["eta"]["amplitude"] is None
    assert not (tmp_path / "probes.png").exists()


def _patched_tank(monkeypatch, stop_at: float, failure: str):
    """build_model returns a linear tank that fails (Ctrl-C or divergence) once past ``stop_at``."""
    linear = pytest.importorskip("wavegym.models.linear")

    class FailingTank(linear.LinearTank):
        def advance(self, t_end):
            super().advance(min(t_end, stop_at))
            if t_end > stop_at:
                if failure == "interrupt":
                    raise KeyboardInterrupt
                self.recorder.append(self.next_sample_time(), np.full(len(self.probes), np.nan))
                raise SimulationDiverged("density ratio 1.4 beyond 1.2", step=1234, time=stop_at)

    def build(plan_, scene, backend=None):
        return FailingTank(scene.probes, scene.depth, output_dt=scene.output.dt, motion=scene.motion())

    monkeypatch.setattr("wavegym.plan.build_model", build)


def test_ctrl_c_keeps_the_csv_so_far_and_a_summary_that_says_so(tmp_path, capsys, monkeypatch):
    _patched_tank(monkeypatch, stop_at=3.0, failure="interrupt")
    code, _, err = run_cli(capsys, "run", "--out", str(tmp_path), "--model", "linear", "-q")
    assert code == 130
    assert "interrupted" in err
    _, t, v = read_probes_csv(tmp_path / "probes.csv")
    assert t[-1] == pytest.approx(3.0) and len(t) == 151 and np.all(np.isfinite(v))
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["stopped_early"] is True and s["status"] == "interrupted"
    assert s["simulated_time"] == pytest.approx(3.0)
    assert s["depth"] == 0.3 and len(s["probes"]) == 2


def test_divergence_is_reported_without_writing_nan(tmp_path, capsys, monkeypatch):
    _patched_tank(monkeypatch, stop_at=2.0, failure="diverge")
    code, _, err = run_cli(capsys, "run", "--out", str(tmp_path), "--model", "linear", "-q")
    assert code == 3
    assert "diverged" in err and "density ratio" in err
    text = (tmp_path / "probes.csv").read_text()
    assert "nan" not in text.lower()
    _, t, _ = read_probes_csv(tmp_path / "probes.csv")
    assert t[-1] == pytest.approx(2.0)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "diverged" and s["stopped_early"] is True
    assert s["diverged"] == "density ratio 1.4 beyond 1.2"
    assert s["diverged_at"] == {"step": 1234, "time": 2.0}


@pytest.mark.skipif(os.environ.get("WAVEGYM_FAST_TESTS") == "1", reason="SPH run skipped on request")
def test_run_sph_on_the_tiny_tank(tmp_path, capsys):
    pytest.importorskip("wavegym.sph.tank")
    start = time.perf_counter()
    from wavegym.outputs import read_series, vtk_available

    cpu0 = time.process_time()
    code, out, err = run_cli(capsys, "run", "tiny", "--model", "sph", "--duration", "0.4", "--out", str(tmp_path),
                             "--no-plot", *(["--vtk-every", "0.2"] if vtk_available() is None else []), "-q")
    cpu_of_the_call = time.process_time() - cpu0
    assert code == 0, err
    s = json.loads((tmp_path / "summary.json").read_text())
    p = plan(load_scene("tiny"), duration=0.4)
    assert s["tier"] == "sph" and s["status"] == "completed"
    assert s["particles_actual"] == pytest.approx(p.particles, rel=0.02)
    # steps within 10 % of the planner's estimate for the moving part
    moving_steps = p.est_steps * p.duration / (p.duration + p.sph_config.settle_run_time)
    assert s["cost"]["steps"] == pytest.approx(moving_steps, rel=0.1)
    # the process's CPU seconds (every thread) over the run: a part of the whole call's, on the same clock
    assert 0 < s["cost"]["cpu_seconds"] <= cpu_of_the_call
    _, t, v = read_probes_csv(tmp_path / "probes.csv")
    assert len(t) == 21 and np.all(np.isfinite(v))
    # the bottom sensor reads the hydrostatic 981 Pa within 2 % before the wave arrives
    assert v[0, 1] == pytest.approx(1000 * 9.81 * 0.1, rel=0.02)
    if vtk_available() is None:  # ParaView snapshots: .vtu files and the .pvd collection of their times
        assert [t for t, _ in read_series(tmp_path / "vtk" / "particles.pvd")] == pytest.approx([0.0, 0.2, 0.4])
        assert len(list((tmp_path / "vtk").glob("particles_*.vtu"))) == 3
    # the run timed this machine: the next plan prices its cost at that, and says so
    from wavegym.throughput import read_entry

    measured, source = read_entry("cpu")
    assert source == "the run of scene 'tiny'" and 1e4 < measured < 1e9
    again = plan(load_scene("tiny"))
    assert again.throughput == measured and "measured on this machine by the run of scene 'tiny'" in \
        again.throughput_source
    print(f"sph tiny run: {time.perf_counter() - start:.1f} s")


def test_bench_json_reports_the_issue_case_and_memory(capsys):
    """`wavegym bench --json`: one object per case with the contract's keys; the
    6 m x 0.4 m dp 1 cm piston tank is there at ~26k particles, every step does
    two force evaluations, and the solver's bytes per particle leave the planner's figure
    room for the copies it counts besides."""
    from wavegym import bench, plan

    assert bench.main(["--quick", "--json", "--no-record", "--steps", "2", "--repeat", "1", "--cases", "solver"]) == 0
    rows = json.loads(capsys.readouterr().out)
    need = {"case", "backend", "threads", "particles", "steps", "seconds", "particle_steps_per_s"}
    assert all(need <= set(r) for r in rows)
    piston = [r for r in rows if r["case"] == "piston_tank_6m_dp1cm"]
    assert len(piston) == 1 and 26000 < piston[0]["particles"] < 26500
    for r in rows:
        assert r["force_evaluations_per_step"] == 2.0
        assert r["bytes_per_particle"] + plan.SPH_COPY_BYTES_PER_PARTICLE <= plan.SPH_BYTES_PER_PARTICLE
        assert r["bytes_per_particle"] > 0.7 * plan.SPH_BYTES_PER_PARTICLE  # the figure is not far above either
        assert r["particle_steps_per_s"] > 0 and r["steps"] == 2
        # per CPU-second of all the process's threads (how busy they were depends on the machine's load)
        assert r["cores_busy"] > 0
        assert r["particle_steps_per_cpu_s"] == pytest.approx(r["particle_steps_per_s"] / r["cores_busy"], rel=1e-9)
        # how the threads waited is part of the record (import wavegym sets a policy where none is set)
        assert r["thread_wait"] == {k: os.environ.get(k) for k in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
        assert r["thread_wait"]["OMP_WAIT_POLICY"] in ("PASSIVE", "ACTIVE", "passive", "active")
        # below TEAM_BELOW particles a run of steps keeps every thread as a team (sph/team.py)
        from wavegym.sph import cpu

        threads = r["threads"]
        assert r["team"] == (threads if threads >= 2 and r["particles"] < cpu.TEAM_BELOW else 1), r["case"]


def test_bench_json_reports_the_sph_env_step_and_first_resets(capsys):
    """The env case (tiny scene): a first reset that settles, one from the settled state
    on disk that does not, and the env step as solver steps per control interval."""
    from wavegym import bench
    from wavegym.sph.tank import SPHTank

    assert bench.main(["--quick", "--json", "--no-record", "--repeat", "1", "--intervals", "1",
                       "--cases", "env"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["case"] for r in rows] == ["env_sph_tiny"]
    r = rows[0]
    assert 2000 < r["particles"] < 3000 and r["control_interval"] == pytest.approx(0.1)
    # the settle's 0.2 s (its first phase at the settle's lower sound speed: settle_run_time) and the
    # interval's 0.1 s in steps of at most cfl h / c0 (the tank's dt_ref)
    from wavegym.scene import load_scene
    from wavegym.plan import build_model, plan

    tank = build_model(plan(load_scene("tiny"), model="sph"), load_scene("tiny"))
    assert isinstance(tank, SPHTank)
    assert tank.config.settle_run_time < tank.config.settle_time == 0.2
    assert r["settle_steps"] >= tank.config.settle_run_time / tank.dt_ref - 1 and r["solver_steps_per_interval"] >= 0.1 / tank.dt_ref - 1
    assert r["solver_steps_per_interval"] < 3 * 0.1 / tank.dt_ref
    # the reset from the settled state on disk takes no settle step (its time is the bench's to report)
    assert r["settle_steps"] > 0 and r["first_reset_cached_steps"] == 0
    assert r["first_reset_cached_s"] > 0 and r["first_reset_settle_s"] > 0
    assert 0 <= r["outside_solver_fraction"] < 1 and r["particle_steps_per_s"] > 0
