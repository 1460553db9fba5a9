"""Where the SPH tank fails (issue 6), each case measured and asserted:

* no density diffusion (delta = 0): pressure noise at the probes against delta = 0.1;
* the pressure probe deep below the surface is noisier than one near it;
* CFL too large: the run blows up and is stopped with SimulationDiverged, no NaN recorded;
* coefsound too small: density varies beyond 1 %, the tank warns and says why;
* dp too coarse for the wave height: the planner warns, and (slow) the wave is damped.

The numbers are tabulated in docs/sph-physics.md (wavegym validate checks).
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from wavegym.errors import SimulationDiverged
from wavegym.plan import plan
from wavegym.probes import Probe
from wavegym.scene import parse_scene
from wavegym.validation import sph_checks as checks
from wavegym.sph.config import SPHConfig
from wavegym.sph.tank import COMPRESSIBILITY_WARNING, SPHTank

RHO_G_H = 1000.0 * 9.81 * 0.2  # bottom pressure of the 0.2 m still tank of checks.pressure_noise


@pytest.fixture(scope="module")
def noise():
    return {d: checks.pressure_noise(d) for d in (0.0, 0.1)}


def test_high_frequency_std_measures_only_the_fast_part():
    t = np.arange(0.0, 1.0, 0.002)
    slow = 100.0 * np.sin(2 * np.pi * 2.0 * t) + 50.0 * t  # 2 Hz swell and a drift
    fast = 3.0 * np.sin(2 * np.pi * 40.0 * t)  # std 3/sqrt(2)
    assert checks.high_frequency_std(t, slow + fast, 10.0) == pytest.approx(3.0 / np.sqrt(2), rel=0.03)
    assert checks.high_frequency_std(t, slow, 10.0) < 0.02 * 3.0
    # a record that is not periodic over its length leaks under 0.5 % of its swell
    drifting = 100.0 * np.sin(2 * np.pi * 2.3 * t + 0.4) + 50.0 * t ** 2
    assert checks.high_frequency_std(t, drifting, 10.0) < 0.5


def test_without_density_diffusion_the_pressure_is_noisier(noise):
    off, on = noise[0.0], noise[0.1]
    # above 10 Hz: measured 4.24 against 2.52 Pa on the bottom sensor (read 2 h = 3.4 dp up), 2.91 against
    # 1.79 Pa at mid-depth, 2.37 against 0.58 Pa near the surface
    # README: delta = 0 raises the noise 1.5-4x (measured 1.68x at the bottom, 1.63x mid-depth, 4.1x near the surface)
    assert off["std_hf_bottom"] > 1.5 * on["std_hf_bottom"]
    assert off["std_hf_mid"] > 1.5 * on["std_hf_mid"]
    assert off["std_hf_near_surface"] > 3.5 * on["std_hf_near_surface"]
    # with delta = 0.1 the noise is a small fraction of rho g h
    assert on["std_hf_bottom"] < 0.005 * RHO_G_H
    # the bed sensor, read in the fluid 2 h up, is not biased by the undiffused wall-side densities
    # (extrapolated onto the wall it read -7 % at delta = 0): both within the 2 % hydrostatic target
    assert abs(off["mean_error_pct_bottom"]) < 2.0 and abs(on["mean_error_pct_bottom"]) < 2.0


def test_pressure_noise_grows_with_depth(noise):
    """The paper's Fig. 15 finding: the deep sensor is the noisy one."""
    for d in (0.0, 0.1):
        r = noise[d]
        assert r["std_hf_bottom"] > r["std_hf_mid"] > r["std_hf_near_surface"], r
    r = noise[0.1]
    assert r["std_hf_bottom"] > 2.0 * r["std_hf_near_surface"]


def _dam(**kw):
    a, n = 0.1, 20
    dp = a / n
    cfg = SPHConfig(length=5 * a, depth=2 * a, dp=dp, fluid_length=a, settle_time=0.0, output_dt=0.005,
                    probes=(Probe("p_wall", "pressure", 0.5 * a, 0.0), Probe("eta", "elevation", 0.5 * a)), **kw)
    return SPHTank(cfg, cache_dir=False)


def test_cfl_too_large_blows_up_and_is_stopped_without_nan():
    """CFL 1 on the dam-break column: the density goes beyond 1 % within 0.1 s (the
    default 0.25 stays within it until the front hits the far wall), and the run
    is stopped with SimulationDiverged before 0.4 s."""
    tank = _dam(cfl=1.0)
    with pytest.warns(RuntimeWarning, match="more than the 1 % of weak compressibility beyond the still water's"):
        tank.advance(0.1)
    assert tank.max_density_variation > 0.01
    with pytest.raises(SimulationDiverged) as e:
        tank.advance(0.4)
    err = e.value
    assert "density deviates" in err.reason
    assert 0 < err.step and 0.1 < err.time < 0.4
    # everything recorded before the blow-up is finite, and nothing after it was recorded
    t, v = tank.samples()
    assert np.all(np.isfinite(v)) and t[-1] <= err.time + 1e-12
    # the default CFL over the same first 0.2 s (the front is still 2a short of the far wall)
    ok = _dam()
    ok.advance(0.2)
    assert ok.max_density_variation < 0.01 and ok.warnings == []


def test_coefsound_too_small_is_reported():
    cfg = SPHConfig(length=0.4, depth=0.2, dp=0.01, coefsound=3.0, settle_time=0.2, output_dt=0.02,
                    probes=(Probe("p", "pressure", 0.2, 0.0),))
    tank = SPHTank(cfg, cache_dir=False)
    with pytest.warns(RuntimeWarning, match="coefsound"):
        tank.advance(0.1)
    # hydrostatics alone compresses the water by 1/coefsound^2 = 11 % at the bottom
    assert tank.max_density_variation > 0.1
    assert len(tank.warnings) == 1 and "still water's own compression at the bed (8.6 %)" in tank.warnings[0]
    # no NaN and no divergence: it runs, it just is not weakly compressible
    assert np.all(np.isfinite(tank.samples()[1]))
    # the next episode reports it again in tank.warnings, without a second RuntimeWarning
    tank.reset()
    assert tank.warnings == []
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        tank.advance(0.1)
    assert len(tank.warnings) == 1
    # the default coefsound stays well within 1 % and says nothing
    good = SPHTank(SPHConfig(length=0.4, depth=0.2, dp=0.01, settle_time=0.2, output_dt=0.02), cache_dir=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        good.advance(0.1)
    assert good.max_density_variation < COMPRESSIBILITY_WARNING and good.warnings == []


def test_random_strokes_within_the_limits_do_not_warn_and_the_bed_pressure_is_hydrostatic():
    """Gymnasium-style random actions inside the actuator's limits on the tiny tank took the density
    1.0-1.4 % off rho0, which the old 1 % rule called untrustworthy; 0.5 % of it is the still water's own
    compression at the bed (1/coefsound^2 at coefsound 14), which the equation of state carries exactly.
    The bed sensor's mean over the episode is rho g h within 2 % and no warning is given."""
    import gymnasium as gym

    import wavegym  # noqa: F401 (registers WaveTank-v0)

    env = gym.make("WaveTank-v0", scene="tiny", model="sph")
    env.reset(seed=0)
    env.action_space.seed(0)
    bed = []
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        for _ in range(30):
            obs, *_ = env.step(env.action_space.sample())
            bed.append(env.unwrapped.model.read_probes()[1])
    tank = env.unwrapped.model
    assert 0.009 < tank.max_density_variation < COMPRESSIBILITY_WARNING + 1.0 / 14.0 ** 2
    assert tank.warnings == []
    assert np.mean(bed) == pytest.approx(1000.0 * 9.81 * 0.1, rel=0.02)


def test_coefsound_too_small_degrades_the_dam_break():
    """At coefsound 3 (c0 = 4.2 m/s, the front moves at up to ~2.5 m/s) the dam-break
    front is off by far more than at the default 20, and the tank says so."""
    with pytest.warns(RuntimeWarning, match="coefsound"):
        coarse_sound = checks.dam_break(n=20, coefsound=3.0)
    assert coarse_sound["max_density_variation"] > 0.05
    assert coarse_sound["warnings"] and "coefsound" in coarse_sound["warnings"][0]
    assert abs(coarse_sound["front_speed_error_pct"]) > 5.0  # measured -7 %, default -0.7 %


_SCENE = """
[scene]
name = "coarse_check"
[tank]
length = 3.7
depth = 0.2
[piston]
stroke_limit = 0.05
velocity_limit = 0.5
acceleration_limit = 5.0
[[probes]]
name = "eta_2L"
kind = "elevation"
x = 2.1
[waves]
type = "regular"
period = 0.9
amplitude = {amplitude}
ramp_periods = 2.0
[output]
dt = 0.018
steady_cycles = 4
"""


def test_dp_too_coarse_for_the_wave_height_is_warned_about():
    """The regular-wave check's wave (T = 0.9 s, h = 0.2 m, H = 21 mm) at dp = 2 cm: about one particle per
    wave height, fewer than the wave preset's decay model has measured (1.3): the plan warns that dp is
    coarser than its target and that the model extrapolates; its own dp (depth/dp 20) has H/dp 2.1, inside
    the measured range.  Under the plain numerics, whose decay has no measured range, it asks for ten."""
    scene = parse_scene(_SCENE.format(amplitude=0.00912))
    H = scene.wave_character().height
    assert H == pytest.approx(0.021, abs=0.0005)
    coarse = plan(scene, model="sph", dp=0.02)
    (w,) = [w for w in coarse.warnings if "coarser than the accuracy target" in w]
    assert f"H/dp = {H / 0.02:.1f}" in w and "damped" in w
    assert any("H/dp 1.05 < 1.3 measured" in w and "extrapolation" in w for w in coarse.warnings)
    target = plan(scene, model="sph")
    assert target.dp == pytest.approx(0.01) and not any("coarser" in w for w in target.warnings)
    plain = plan(parse_scene(_SCENE.format(amplitude=0.00912) + '[numerics]\npreset = "plain"\n'), model="sph")
    assert plain.dp <= H / 10 + 1e-12


@pytest.mark.slow
def test_dp_too_coarse_damps_the_wave():
    """At H/dp = 1 (dp = 2 cm) the wave two wavelengths out has lost over 15 % of its
    height (measured -26.4 %); its celerity is within 3.5 % of linear theory.  Measured +3.1 %
    in the default settle's water, +2.7 % without its jitter, +2.3 % on the lattice: at one
    particle per wave height the zero-crossing lag between the gauges moves that much with the
    packing (at dp 1 cm +1.0-1.9 %, held to 3 % in test_sph_physics.py)."""
    r = checks.regular_wave(dp=0.02)
    assert r["H_per_dp"] < 1.1
    assert r["height_error_pct"] < -15.0
    assert abs(r["celerity_error_pct"]) < 3.5, r
