"""`wavegym validate obstacle-tiers`: the same box scene by two tiers, gauge by gauge."""
import json

import numpy as np
import pytest

from wavegym.validation import obstacle as O

T = 1.0
W = 2 * np.pi / T


def _skewness(e):  # of cos(theta) + e cos(2 theta) (Stokes-like, symmetric front and back)
    return 0.75 * e / ((1 + e * e) / 2) ** 1.5


def _write_run(folder, tier, amp, harmonics, particle_steps, window=(3.0, 19.0)):
    folder.mkdir()
    t = np.arange(0.0, 20.0, 0.01)
    cols = {name: amp * (np.cos(W * t) + e * np.cos(2 * W * t + 1e-9)) for name, e in harmonics.items()}
    names = list(cols)
    data = np.column_stack([t] + [cols[n] for n in names])
    np.savetxt(folder / "probes.csv", data, delimiter=",", header="t," + ",".join(names), comments="", fmt="%.9g")
    xs = {"eta_up": 1.0, "eta_box": 2.0}
    summary = {"tier": tier,
               "probes": [{"name": n, "kind": "elevation", "x": xs[n], "z": 0.0} for n in names],
               "steady_amplitudes": {n: {"t_start": window[0], "t_end": window[1]} for n in names},
               "cost": {"particles": 1000, "steps": int(particle_steps / 1000), "particle_steps": particle_steps,
                        "wall_seconds": 10.0}}
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


def test_two_tiers_differ_by_the_arriving_height_and_the_shape(tmp_path):
    # the run arrives 4 % higher than the reference; over the box its second harmonic is 0.2 of the first
    # against the reference's 0.1, in front of the box both 0.1
    ref = _write_run(tmp_path / "ref", "sph", 0.05, {"eta_up": 0.1, "eta_box": 0.1}, 3.0e9)
    run = _write_run(tmp_path / "run", "coupled", 0.052, {"eta_up": 0.1, "eta_box": 0.2}, 1.0e9, window=(5.0, 19.5))
    res = O.compare_tiers(run, ref)
    assert res["incident"] == "eta_up"
    assert res["particle_steps_ratio"] == pytest.approx(1.0 / 3.0)
    up, box = res["rows"]
    assert (up["t_start"], up["t_end"]) == (5.0, 19.0)  # the overlap of the two windows
    # in front: only the height differs, by 4 %; the crest over the incident height and the shape do not
    assert up["height_diff_pct"] == pytest.approx(4.0, abs=0.05)
    assert up["crest_diff_pct"] == pytest.approx(4.0, abs=0.05)
    assert up["crest_over_incident_diff_pct"] == pytest.approx(0.0, abs=0.05)
    assert up["skewness_ref"] == pytest.approx(_skewness(0.1), abs=0.005)
    assert up["skewness_diff"] == pytest.approx(0.0, abs=0.005)
    # over the box: crest (1 + 0.2) against (1 + 0.1), times 1.04; skewness 0.400 against 0.209
    assert box["crest_run"] == pytest.approx(0.052 * 1.2, rel=2e-3)
    assert box["crest_diff_pct"] == pytest.approx(100 * (1.04 * 1.2 / 1.1 - 1), abs=0.1)
    assert box["crest_over_incident_diff_pct"] == pytest.approx(100 * (1.2 / 1.1 - 1), abs=0.1)
    assert up["crest_over_height_ref"] == pytest.approx(1.1 / 2.0, rel=2e-3)  # trough 1 - 0.1
    assert box["crest_over_height_diff_pct"] == pytest.approx(100 * (1.2 / 2.0 / (1.1 / 2.0) - 1), abs=0.1)
    assert box["skewness_diff"] == pytest.approx(_skewness(0.2) - _skewness(0.1), abs=0.01)
    assert abs(box["asymmetry_diff"]) < 0.01  # both symmetric front and back
    md = O.tiers_markdown(res, command="wavegym validate obstacle-tiers run ref")
    assert "| eta_box | 2 |" in md and "+13.5 %" in md and "Particle-steps coupled / sph: 0.33" in md


def test_an_incident_gauge_not_compared_is_refused(tmp_path):
    ref = _write_run(tmp_path / "ref", "sph", 0.05, {"eta_up": 0.1, "eta_box": 0.1}, 3.0e9)
    run = _write_run(tmp_path / "run", "coupled", 0.05, {"eta_up": 0.1, "eta_box": 0.1}, 1.0e9)
    with pytest.raises(O.RunFolderError, match="incident gauge 'eta_lee'"):
        O.compare_tiers(run, ref, incident="eta_lee")
    with pytest.raises(O.RunFolderError, match="eta_lee"):
        O.compare_tiers(run, ref, probes=["eta_lee"])
