"""What a run writes and deletes: nothing a user has is lost, whatever phase a signal hits, and the
same inputs give the same bytes (docs/scenes.md, "wavegym run")."""
from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import numba as nb
import numpy as np
import pytest

from fault_injection import kill_self, linear_model_that
from wavegym import cli
from wavegym.errors import SceneError
from wavegym.outputs import ProbeCSV, read_probes_csv, vtk_available
from wavegym.plan import plan
from wavegym.scene import load_scene, parse_scene

TINY = (Path(__file__).resolve().parent.parent / "configs" / "tiny.toml").read_text()


def run_cli(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


_kill_self, _linear_tank_that = kill_self, linear_model_that


def _files(folder: Path) -> dict:
    """name -> bytes of every file under ``folder``."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def earlier_run(tmp_path, capsys):
    """A folder holding a complete linear run of the tiny scene, and a file of the user's."""
    out = tmp_path / "o"
    assert run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out, "-q")[0] == 0
    (out / "notes.txt").write_text("the user's own")
    return out, _files(out)


# --- 1. a scene's name never leads outside runs/ -------------------------------------------------------
@pytest.mark.parametrize("name", ["../../escape", "/tmp/abs", "a/b", ".hidden", "", "tab\there"])
def test_a_scene_name_that_is_not_a_plain_folder_name_is_refused(name):
    text = TINY.replace('name = "tiny"', f"name = {json.dumps(name)}")
    assert text != TINY
    with pytest.raises(SceneError, match=r"^my\.toml: \[scene\]\.name"):
        parse_scene(text, "my.toml")


def test_a_file_stem_becomes_a_plain_name():
    text = "\n".join(line for line in TINY.splitlines() if not line.startswith("name = \"tiny\""))
    assert parse_scene(text, "x.toml", default_name="my wave/../x").name == "my_wave_.._x"
    assert parse_scene(text, "x.toml", default_name="..odd").name == "odd"


def test_run_refuses_a_python_scene_whose_name_is_a_path(tmp_path, capsys, monkeypatch):
    import dataclasses

    scene = dataclasses.replace(load_scene("tiny"), name="../escape")
    monkeypatch.setattr("wavegym.scene.load_scene", lambda *_: scene)
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, "run", "--model", "linear", "-q")
    assert code == 2 and "[scene].name" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


# --- 2. a rerun never leaves less than there was ----------------------------------------------------------
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_rerun_interrupted_in_the_settle_keeps_the_earlier_run(earlier_run, capsys, monkeypatch, sig, code):
    out, before = earlier_run
    _linear_tank_that(monkeypatch, settle=lambda: _kill_self(sig))
    code_, _, err = run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out, "-q")
    assert code_ == code
    after = _files(out)
    assert {k: v for k, v in after.items() if not k.startswith("incomplete/")} == before
    s = json.loads((out / "incomplete" / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["interrupted"]["phase"] == "settle" and s["simulated_time"] == 0.0
    assert "is kept" in err


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_rerun_interrupted_in_the_run_keeps_the_earlier_run_that_got_further(earlier_run, capsys, monkeypatch,
                                                                              sig, code):
    out, before = earlier_run
    _linear_tank_that(monkeypatch, advance_hook=lambda m: m.time >= 1.0 and _kill_self(sig))
    assert run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out, "-q")[0] == code
    assert {k: v for k, v in _files(out).items() if not k.startswith("incomplete/")} == before
    s = json.loads((out / "incomplete" / "summary.json").read_text())
    _, t, _ = read_probes_csv(out / "incomplete" / "probes.csv")
    assert s["interrupted"] == {"signal": signal.Signals(sig).name, "phase": "run", "simulated_time": t[-1]}
    assert 1.0 <= t[-1] < 6.72


def test_a_rerun_that_gets_further_replaces_the_earlier_interrupted_run(tmp_path, capsys, monkeypatch):
    out = tmp_path / "o"
    _linear_tank_that(monkeypatch, advance_hook=lambda m: m.time >= 1.0 and _kill_self(signal.SIGINT))
    assert run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out, "-q")[0] == 130
    first = json.loads((out / "summary.json").read_text())["simulated_time"]
    monkeypatch.undo()
    _linear_tank_that(monkeypatch, advance_hook=lambda m: m.time >= 3.0 and _kill_self(signal.SIGINT))
    assert run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out, "-q")[0] == 130
    s = json.loads((out / "summary.json").read_text())
    assert first < 3.0 <= s["simulated_time"] and not (out / "incomplete").exists()
    _, t, _ = read_probes_csv(out / "probes.csv")
    assert t[-1] == s["simulated_time"]


def test_a_completed_rerun_replaces_only_the_runs_own_files(earlier_run, capsys):
    out, before = earlier_run
    (out / "vtk").mkdir()
    (out / "vtk" / "mine.txt").write_text("kept")
    code, _, _ = run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out, "--duration", "2", "-q",
                         "--no-plot")
    assert code == 0
    after = _files(out)
    assert after["notes.txt"] == before["notes.txt"] and after["vtk/mine.txt"] == b"kept"
    assert "probes.png" not in after and not (out / "incomplete").exists()  # no old plot beside new data
    assert json.loads(after["summary.json"])["simulated_time"] == pytest.approx(2.0)
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary folder left


# --- 3. 4. what the user pointed at, and links ---------------------------------------------------------
def test_animate_on_a_tier_without_particles_leaves_the_file_alone(tmp_path, capsys):
    pytest.importorskip("PIL")
    gif = tmp_path / "keep.gif"
    gif.write_bytes(b"GIF89a user's")
    code, _, err = run_cli(capsys, "run", "tiny", "--model", "linear", "--out", tmp_path / "o", "--animate", gif,
                           "-q", "--no-plot")
    assert code == 0 and "ignored" in err
    assert gif.read_bytes() == b"GIF89a user's"


@pytest.mark.parametrize("link", ["vtk", "summary.json", "incomplete"])
def test_a_link_where_the_run_writes_is_refused_before_it_runs(earlier_run, tmp_path, capsys, link):
    out, _ = earlier_run
    target = tmp_path / "elsewhere"
    target.mkdir()
    (target / "particles_00000.vtu").write_text("the user's")
    (target / "summary.json").write_text("{}")
    if (out / link).exists():
        (out / link).unlink()
    (out / link).symlink_to(target / ("summary.json" if link == "summary.json" else ""))
    code, stdout, err = run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out, "-q")
    assert code == 2 and "symbolic link" in err and len(err.strip().splitlines()) == 1
    assert "plan for scene" not in stdout
    assert (target / "particles_00000.vtu").read_text() == "the user's" and (target / "summary.json").read_text() == "{}"


# --- 5. an obstacle clear of the piston --------------------------------------------------------------------
def _with_box(x0: float) -> str:
    return TINY + f"\n[obstacle]\nx0 = {x0}\nlength = 0.2\nheight = 0.03\n"


@pytest.mark.parametrize("x0", [0.003, 0.01])
def test_an_obstacle_inside_the_pistons_travel_is_refused(x0):
    stroke = load_scene("tiny").piston.stroke_limit
    assert x0 <= stroke
    with pytest.raises(SceneError, match=rf"^b\.toml: \[obstacle\]\.x0 .*within the piston's travel .*{stroke:g} m"):
        parse_scene(_with_box(x0), "b.toml")


def test_an_obstacle_less_than_a_particle_beyond_the_stroke_is_refused_by_the_sph_plan():
    stroke = load_scene("tiny").piston.stroke_limit
    scene = parse_scene(_with_box(stroke + 0.004), "b.toml")  # 4 mm of water at the piston's farthest
    with pytest.raises(SceneError, match=r"\[obstacle\]\.x0 = .* leaves 4 mm .* dp = 10 mm"):
        plan(scene, model="sph", dp=0.01)
    assert plan(scene, model="sph", dp=0.003).dp == 0.003  # finer than the gap: planned


# --- 6. summary.json written last, and true ------------------------------------------------------------------
def test_a_signal_while_the_plot_is_drawn_keeps_the_record_and_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("wavegym.run.plot_probes", lambda *a, **k: _kill_self(signal.SIGINT))
    out = tmp_path / "o"
    code, stdout, err = run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out, "-q")
    assert code == 130
    s = json.loads((out / "summary.json").read_text())
    _, t, _ = read_probes_csv(out / "probes.csv")
    assert s["status"] == "interrupted" and s["interrupted"]["phase"] == "plot"
    assert s["simulated_time"] == t[-1] == pytest.approx(s["planned_duration"])
    assert s["outputs"]["plot"] is None and not (out / "probes.png").exists()
    assert f"probes:  {out / 'probes.csv'}" in stdout and f"summary: {out / 'summary.json'}" in stdout


def test_outputs_follow_the_umask(tmp_path, capsys):
    out = tmp_path / "o"
    assert run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out, "-q")[0] == 0
    mask = os.umask(0)
    os.umask(mask)
    modes = {p.name: p.stat().st_mode & 0o777 for p in out.iterdir()}
    assert set(modes) == {"probes.csv", "probes.json", "summary.json", "probes.png"}
    assert set(modes.values()) == {0o666 & ~mask}


# --- 0. signals into a real SPH run, one thread and two --------------------------------------------------------
@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_into_a_real_sph_run(tmp_path, capsys, monkeypatch, threads, sig, code):
    """The signal comes from another thread while the main one is in the compiled step loop
    (a handler raising there used to kill a one-thread run with a segmentation fault)."""
    if threads > nb.config.NUMBA_NUM_THREADS:
        pytest.skip("fewer threads than asked for")
    write = ProbeCSV.write
    sent = threading.Event()

    def write_then_signal(self, t, values):
        n = write(self, t, values)
        if self.rows >= 5 and not sent.is_set():
            sent.set()
            threading.Timer(0.05, os.kill, (os.getpid(), sig)).start()
        return n

    monkeypatch.setattr(ProbeCSV, "write", write_then_signal)
    before = nb.get_num_threads()
    nb.set_num_threads(threads)
    try:
        out = tmp_path / "o"
        code_, _, err = run_cli(capsys, "run", "tiny", "--model", "sph", "--out", out, "-q", "--no-plot")
    finally:
        nb.set_num_threads(before)
        time.sleep(0.1)
    assert code_ == code, err
    s = json.loads((out / "summary.json").read_text())
    _, t, v = read_probes_csv(out / "probes.csv")
    assert s["status"] == "interrupted" and s["interrupted"]["signal"] == signal.Signals(sig).name
    assert s["interrupted"]["phase"] == "run" and s["simulated_time"] == t[-1] and len(t) >= 5
    assert np.all(np.isfinite(v)) and v[0, 1] == pytest.approx(1000 * 9.81 * 0.1, rel=0.02)


# --- 7. the same inputs give the same bytes ----------------------------------------------------------------------
def test_an_sph_run_repeats_bitwise_however_it_is_cut_and_wherever_the_settle_came_from(tmp_path, capsys,
                                                                                        monkeypatch):
    monkeypatch.setenv("WAVEGYM_CACHE", str(tmp_path / "cache"))  # the first run settles, the others load
    common = ("run", "tiny", "--model", "sph", "--duration", "0.3", "-q", "--no-plot")
    assert run_cli(capsys, *common, "--out", tmp_path / "a")[0] == 0
    assert list((tmp_path / "cache" / "settled").glob("*.npz"))
    # stops off the sampling grid (snapshots every 0.07 s) and a cached settle
    extra = ("--vtk-every", "0.07") if vtk_available() is None else ()
    assert run_cli(capsys, *common, *extra, "--out", tmp_path / "b")[0] == 0
    a = (tmp_path / "a" / "probes.csv").read_bytes()
    assert a == (tmp_path / "b" / "probes.csv").read_bytes()
    assert len(a.splitlines()) == 1 + 16  # t = 0 ... 0.3 s every 0.02 s


def test_a_rerun_interrupted_while_its_plot_is_drawn_keeps_the_complete_earlier_run(earlier_run, capsys,
                                                                                   monkeypatch):
    out, before = earlier_run
    monkeypatch.setattr("wavegym.run.plot_probes", lambda *a, **k: _kill_self(signal.SIGTERM))
    assert run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out, "-q")[0] == 143
    assert {k: v for k, v in _files(out).items() if not k.startswith("incomplete/")} == before
    s = json.loads((out / "incomplete" / "summary.json").read_text())
    assert s["interrupted"]["phase"] == "plot" and s["simulated_time"] == pytest.approx(s["planned_duration"])
    assert not (out / "incomplete" / "probes.png").exists()


def test_a_signal_while_a_snapshot_is_written_leaves_only_whole_listed_snapshots(tmp_path, capsys, monkeypatch):
    meshio = pytest.importorskip("meshio")
    from wavegym.outputs import read_series

    write = meshio.write
    calls = []

    def write_then_die(path, *a, **k):
        calls.append(path)
        if len(calls) == 3:
            Path(path).write_bytes(b"<VTKFile half")  # half a file, then the signal
            _kill_self(signal.SIGTERM)
        return write(path, *a, **k)

    monkeypatch.setattr(meshio, "write", write_then_die)
    out = tmp_path / "o"
    code, _, _ = run_cli(capsys, "run", "tiny", "--model", "sph", "--duration", "0.4", "--vtk-every", "0.1",
                         "--out", out, "-q", "--no-plot")
    assert code == 143
    s = json.loads((out / "summary.json").read_text())
    listed = [f.name for _, f in read_series(out / "vtk" / "particles.pvd")]
    assert listed == ["particles_00000.vtu", "particles_00001.vtu"] and s["outputs"]["vtk_snapshots"] == 2
    assert sorted(p.name for p in (out / "vtk").iterdir()) == ["particles.pvd", *listed]


# --- 8. the smaller ones ----------------------------------------------------------------------------------
@pytest.mark.parametrize("numerics, match", [
    ("coefsound = 12.0\nsettle_coefsound = 15.0", r"\[numerics\]\.settle_coefsound must be at most coefsound = 12"),
    ("coefh = 1.2\nsettle_coefh = 1.5", r"\[numerics\]\.settle_coefh must be 0 .* \[0\.5, coefh = 1\.2\], got 1\.5"),
])
def test_settle_numerics_beyond_the_runs_are_refused_when_the_scene_is_read(numerics, match):
    text = TINY.replace("[numerics]", "[numerics]\n" + numerics, 1) if "[numerics]" in TINY \
        else TINY + "\n[numerics]\n" + numerics + "\n"
    for key in ("coefsound", "coefh", "settle_coefsound", "settle_coefh"):  # the shipped tiny's own, dropped
        text = "\n".join(line for line in text.splitlines()
                         if not line.startswith(f"{key} =") or line in numerics.splitlines())
    with pytest.raises(SceneError, match=match):
        parse_scene(text, "n.toml")  # the linear tier would never look at them: refused all the same


def test_a_run_says_where_its_settled_state_came_from(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("WAVEGYM_CACHE", str(tmp_path / "cache"))
    args = ("run", "tiny", "--model", "sph", "--duration", "0.1", "--no-plot")
    _, _, first = run_cli(capsys, *args, "--out", tmp_path / "a")
    _, _, second = run_cli(capsys, *args, "--out", tmp_path / "b")
    assert "settling still water for 0.2 s" in first and "from the cache" not in first
    assert "settled still water from the cache" in second and "settling still water" not in second


def test_an_earlier_run_killed_outright_counts_by_its_data(tmp_path, capsys, monkeypatch):
    """A run killed with SIGKILL leaves summary.json saying "running" at t = 0 and probes.csv up to
    where it got: a rerun that stops earlier than that keeps it."""
    out = tmp_path / "o"
    assert run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out, "-q", "--no-plot")[0] == 0
    s = json.loads((out / "summary.json").read_text())
    s.update(status="running", simulated_time=0.0)
    (out / "summary.json").write_text(json.dumps(s))
    before = _files(out)
    _linear_tank_that(monkeypatch, advance_hook=lambda m: m.time >= 2.0 and _kill_self(signal.SIGINT))
    assert run_cli(capsys, "run", "tiny", "--model", "linear", "--out", out, "-q", "--no-plot")[0] == 130
    assert {k: v for k, v in _files(out).items() if not k.startswith("incomplete/")} == before
