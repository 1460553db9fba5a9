"""probes.csv, summary.json, the plot and the VTK writer."""
from __future__ import annotations

import json

import numpy as np
import pytest

from wavegym.outputs import (AnimationFrames, ProbeCSV, animate, finite_rows, plot_probes, read_probes_csv,
                             write_probes_csv, write_summary, write_vtk)
from wavegym.probes import Probe

PROBES = (Probe("eta", "elevation", 2.0), Probe("p_bottom", "pressure", 2.0, 0.0))


def test_csv_header_units_and_incremental_append(tmp_path):
    path = tmp_path / "probes.csv"
    t = np.arange(0, 1.0, 0.02)
    v = np.column_stack([0.01 * np.sin(t), 2943.0 + 10 * np.cos(t)])
    with ProbeCSV(path, PROBES) as w:
        w.write(t[:20], v[:20])
        # what has been written is on disk before the run ends
        names, t1, v1 = read_probes_csv(path)
        assert len(t1) == 20
        w.write(t[20:], v[20:])
    assert path.read_text().splitlines()[0] == "t,eta,p_bottom"
    names, t2, v2 = read_probes_csv(path)
    assert names == ["eta", "p_bottom"]
    assert np.allclose(t2, t) and np.allclose(v2, v, rtol=1e-8)
    write_probes_csv(path, [1.0], [[0.0, 2943.0]], PROBES, append=True)
    assert read_probes_csv(path)[1][-1] == 1.0 and len(read_probes_csv(path)[1]) == len(t) + 1
    with pytest.raises(ValueError, match="does not match"):
        write_probes_csv(path, [1.0], [[0.0]], PROBES[:1], append=True)


def test_finite_rows_stops_at_the_first_nan():
    v = np.ones((5, 2))
    v[3, 1] = np.nan
    assert finite_rows(np.arange(5.0), v) == 3
    assert finite_rows(np.arange(5.0), np.ones((5, 2))) == 5


def test_summary_needs_depth_and_probes_and_never_writes_nan(tmp_path):
    path = tmp_path / "summary.json"
    write_summary(path, {"depth": 0.4, "probes": list(PROBES), "a": float("nan"), "b": np.float32(1.5),
                         "c": np.arange(3)})
    d = json.loads(path.read_text())
    assert d["probes"][1] == {"name": "p_bottom", "kind": "pressure", "x": 2.0, "z": 0.0}
    assert d["a"] is None and d["b"] == 1.5 and d["c"] == [0, 1, 2]
    with pytest.raises(ValueError, match="depth"):
        write_summary(path, {"probes": []})
    with pytest.raises(ValueError, match="lacks"):
        write_summary(path, {"depth": 1.0, "probes": [{"name": "eta"}]})


def _particles(n=7):
    rng = np.random.default_rng(1)
    return {"x": rng.uniform(0, 2, n), "z": rng.uniform(0, 0.4, n), "u": rng.normal(size=n), "w": rng.normal(size=n),
            "rho": 1000 + rng.normal(size=n), "p": rng.uniform(0, 4000, n), "fluid": np.arange(n) % 2 == 0}


def test_vtk_ascii_holds_points_velocity_and_scalars(tmp_path):
    parts = _particles()
    path = write_vtk(tmp_path / "s.vtk", parts, time=1.5, binary=False)
    lines = path.read_text().splitlines()
    assert lines[0] == "# vtk DataFile Version 3.0" and lines[2] == "ASCII" and lines[3] == "DATASET POLYDATA"
    assert "t = 1.5 s" in lines[1]
    i = lines.index("POINTS 7 float")
    pts = np.array([[float(a) for a in lines[i + 1 + k].split()] for k in range(7)])
    assert np.allclose(pts[:, 0], parts["x"], rtol=1e-6) and np.allclose(pts[:, 2], parts["z"], rtol=1e-6)
    assert np.all(pts[:, 1] == 0)
    assert "VERTICES 7 14" in lines and "VECTORS velocity float" in lines
    j = lines.index("SCALARS fluid int 1")
    assert [int(a) for a in lines[j + 2:j + 9]] == [1, 0, 1, 0, 1, 0, 1]
    assert "SCALARS rho float 1" in lines and "SCALARS p float 1" in lines


def test_vtk_binary_is_big_endian_float32(tmp_path):
    parts = _particles(5)
    data = write_vtk(tmp_path / "b.vtk", parts).read_bytes()
    head = b"POINTS 5 float\n"
    k = data.index(head) + len(head)
    pts = np.frombuffer(data[k:k + 5 * 3 * 4], dtype=">f4").reshape(5, 3)
    assert np.allclose(pts[:, 0], parts["x"], rtol=1e-6)
    assert data[k + 60:k + 61] == b"\n"


def test_plot_has_one_panel_per_probe(tmp_path):
    from PIL import Image

    t = np.arange(0, 5, 0.02)
    v = np.column_stack([0.02 * np.sin(2 * np.pi * t), 3000 + 200 * np.sin(2 * np.pi * t)])
    one = plot_probes(tmp_path / "one.png", t, v[:, :1], PROBES[:1])
    two = plot_probes(tmp_path / "two.png", t, v, PROBES, theory=(t, 0.9 * v))
    h1, h2 = Image.open(one).size[1], Image.open(two).size[1]
    assert h2 > 1.6 * h1  # 2.6 in per panel + margins


def test_animation_gif_has_a_frame_per_snapshot(tmp_path):
    from PIL import Image

    frames = AnimationFrames()
    for k in range(3):
        frames.add(0.1 * k, _particles(20))
    path = animate(tmp_path / "a.gif", frames, depth=0.4)
    img = Image.open(path)
    assert img.n_frames == 3
    with pytest.raises(ValueError, match="gif or .mp4"):
        animate(tmp_path / "a.avi", frames, depth=0.4)
