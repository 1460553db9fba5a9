"""SPH tank physics: hydrostatics, dam break against Martin & Moyce (1952),
wave generation against linear theory, divergence detection and config
validation.  The measurements live in :mod:`wavegym.validation.sph_checks` (the numbers
of docs/sph-physics.md come from the same functions).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from wavegym.errors import SimulationDiverged
from wavegym.probes import Probe
from wavegym.validation import sph_checks as checks
from wavegym.sph.config import Obstacle, SPHConfig
from wavegym.sph.tank import SPHTank


# --- hydrostatics -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def still_fourtakas():
    return checks.still_water("fourtakas")


@pytest.fixture(scope="module")
def still_molteni():
    return checks.still_water("molteni", run_time=1.0)


def test_hydrostatic_pressure_fourtakas_within_2_percent(still_fourtakas):
    r = still_fourtakas
    # the bottom sensor and three depths: rho g (h - z) within 2 %
    for z, err in r["error_pct_by_z"].items():
        assert abs(err) < 2.0, f"z = {z}: {err:+.2f} %"
    assert abs(r["bottom_error_pct"]) < 2.0
    # weakly compressible: density within 1 % of rho0 throughout (hydrostatic head / c0^2 ~ 0.25 %)
    assert r["max_density_variation"] < 0.01
    assert r["leaked"] == 0


def test_hydrostatic_molteni_loses_bottom_pressure(still_molteni, still_fourtakas):
    """Molteni-Colagrossi diffuses the hydrostatic density gradient itself: next to
    the bottom, where the kernel sees only the lighter fluid above, the density
    drains away and the bottom pressure falls short of rho g h -- the defect the
    Fourtakas variant removes (its numbers are in docs/sph-physics.md)."""
    mc, fo = still_molteni, still_fourtakas
    assert mc["bottom_error_pct"] < -5.0
    assert abs(mc["bottom_error_pct"]) > 3 * abs(fo["bottom_error_pct"])
    # the drain is at the bed: the field 1 dp above it is much further from hydrostatics than at mid-depth,
    # and the error grows toward the bed (the bed sensor reads the field 2 h = 3.4 dp up)
    mid, quarter = mc["error_pct_by_z"][0.5 * mc["depth"]], mc["error_pct_by_z"][0.25 * mc["depth"]]
    assert abs(mid) < 0.5 * abs(mc["near_bed_error_pct"]), mc
    assert mc["near_bed_error_pct"] < mc["bottom_error_pct"] < quarter < mid < 0.0, mc
    assert abs(fo["near_bed_error_pct"]) < 2.0, fo


def test_still_water_particles_nearly_at_rest(still_fourtakas):
    """Over the last second of a 2 s still run the particles move less than 0.1 dp on average.

    (Measured 0.041 dp after the default settle: 1 s relaxed, 3 s free, 1 s relaxed,
    from a start jittered off the lattice.  A 2 s settle relaxed throughout left
    0.096 dp here, and only because the bottom layers had not yet left the
    metastable lattice; on the 2 m x 0.4 m tank it left 0.41 dp, the three-phase
    settle 0.08-0.09 dp: docs/sph-physics.md, and the slow test below.)"""
    r = still_fourtakas
    assert r["mean_displacement_dp"] < 0.1, r
    # spurious velocities stay a small fraction of the long-wave speed sqrt(g h) = 1.4 m/s
    assert r["max_speed"] < 0.01 * math.sqrt(9.81 * r["depth"]), r


def test_settle_relaxes_then_runs_free_then_relaxes():
    """The settle's phases add up to settle_time; only the middle one runs without
    velocity relaxation, and the settled state starts at rest at t = 0."""
    cfg = SPHConfig(length=0.3, depth=0.1, dp=0.01, settle_time=0.5, settle_free_fraction=0.6)
    tank = SPHTank(cfg, cache_dir=False)
    phases = cfg.settle_phases()
    assert [b for _, b in phases] == [cfg.settle_beta, 0.0, cfg.settle_beta]
    assert [d for d, _ in phases] == pytest.approx([0.1, 0.3, 0.1])
    tank.settle()
    assert tank.time == 0.0 and tank.settle_steps > 0
    p = tank.particles()
    assert np.all(p["u"] == 0.0) and np.all(p["w"] == 0.0)
    with pytest.raises(ValueError, match="settle_free_fraction"):
        SPHConfig(length=0.3, depth=0.1, dp=0.01, settle_free_fraction=1.0)


def test_settle_at_half_the_sound_speed_takes_fewer_steps_and_keeps_pressure():
    """settle_coefsound = 10 (the default) runs the first two phases at c = 10 sqrt(g h), c0 / 2 at
    coefsound 20; a run at coefsound 10 or below settles at its own c0 throughout.  With the
    default phases (1/8 relaxed, 3/4 free, 1/8 relaxed) the settle takes (7/8 / 2 + 1/8) = 0.56
    of the steps.  At the switch back to c0 every density is mapped to the one that gives the
    same pressure, so the water does not jump: the pressures before and after agree to 1e-9."""
    base = dict(length=0.3, depth=0.1, dp=0.01, settle_time=0.4)
    steps = {}
    for cs in (20.0, 10.0):
        tank = SPHTank(SPHConfig(settle_coefsound=cs, **base), cache_dir=False)
        tank.settle()
        steps[cs] = tank.settle_steps
    assert steps[10.0] / steps[20.0] == pytest.approx(0.5625, abs=0.03), steps
    assert SPHConfig(coefsound=8.0, **base).settle_c0 == SPHConfig(coefsound=8.0, **base).c0

    tank = SPHTank(SPHConfig(**base), cache_dir=False)
    C = tank.solver.constants

    def pressures():
        rho = tank.particles()["rho"]
        return tank.solver.constants.B * ((rho / C.rho0) ** C.gamma - 1.0)

    tank._set_sound_speed(0.5 * C.c0)
    assert tank.solver.constants.c0 == 0.5 * C.c0 and tank.solver.constants.B == pytest.approx(C.B / 4)
    p_half = pressures()
    tank._set_sound_speed(C.c0)
    assert np.allclose(pressures(), p_half, rtol=0, atol=1e-9 * C.B)
    with pytest.raises(ValueError, match="settle_coefsound"):
        SPHConfig(settle_coefsound=0.5, **base)


@pytest.mark.slow
def test_still_water_at_rest_on_the_issue_tank():
    """The issue's 2 m x 0.4 m tank at dp 1 cm (40 particles over the depth): bottom
    pressure within 2 % of rho g h and less than 0.1 dp of motion over the last second
    (measured 0.087 dp; 0.41 dp with the former 2 s settle relaxed throughout)."""
    r = checks.still_water("fourtakas", length=2.0, depth=0.4, dp=0.01)
    assert r["mean_displacement_dp"] < 0.1, r
    for z, err in r["error_pct_by_z"].items():
        assert abs(err) < 2.0, f"z = {z}: {err:+.2f} %"
    assert r["leaked"] == 0


# --- dam break --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dam():
    return checks.dam_break(n=20)


def test_dam_break_front_speed_matches_martin_moyce(dam):
    """The run-out speed dZ/dT of the surge front (T >= 1.9) within 2 % of the experiment's, as the README
    says (measured -1.6 % at n = 20; +1.9 % at n = 40, docs/sph-physics.md)."""
    assert abs(dam["front_speed_error_pct"]) < 2.0, dam["front_speed_error_pct"]


def test_dam_break_front_position_against_martin_moyce(dam):
    """Front position within 3.5 % of the experiment over 0.8 <= T <= 2.5 (measured 2.9 %) once the
    experiment's gate-opening delay is taken out, and that delay is small.

    Taken at face value the SPH front runs ahead of the experiment by up to
    ~14 % around T = 1 (docs/sph-physics.md): the experiment's clock starts when
    its gate starts to open; the SPH column is released at once and, refined,
    runs further ahead (the gap is the experiment's start, not resolution)."""
    assert dam["max_abs_error_pct_delayed_T25"] < 3.5, dam["error_pct_delayed"]  # measured 2.9 %
    # the delay: a fraction of the nondimensional time, ~10 ms in their 57 mm column
    assert 0.0 < dam["delay_T"] < 0.3
    # first point (T = 0.41, the column barely moved): within 5 % without any delay
    assert abs(dam["error_pct"][0]) < 2.0  # measured -1.4 %
    # the raw deviation is one-sided (SPH ahead) and shrinks along the run-out
    raw = dam["error_pct"]
    assert np.all(raw[1:] > 0)
    assert raw[-1] < raw[1:5].max()
    # against the other classic experiment, Koshizuka & Oka (1996), raw: -2.6, +3.3, +6.7,
    # +4.9 % up to T = 1.6, then ahead by up to 12.3 % by T = 2.3 (measured); the two experiments themselves
    # differ by up to 6 % (K&O ahead of M&M at T = 1.2-1.5, behind at T = 2.3)
    ko = dam["error_pct_ko"]
    assert np.all(np.abs(ko[checks.KOSHIZUKA_OKA_T <= 1.6]) < 7.0), ko
    assert dam["max_abs_error_pct_ko_T25"] < 15.0
    mm_at_ko = np.interp(checks.KOSHIZUKA_OKA_T, checks.MARTIN_MOYCE_T, checks.MARTIN_MOYCE_Z)
    spread = 100 * (checks.KOSHIZUKA_OKA_Z / mm_at_ko - 1)[(checks.KOSHIZUKA_OKA_T > 0.84) & (checks.KOSHIZUKA_OKA_T < 2.5)]
    assert spread.max() > 5.0 and spread.min() < -5.0
    # the front starts at the column's width and only moves forward
    Z = dam["Z_record"]
    assert Z[0] == pytest.approx(1.0, abs=0.5 * dam["dp"] / dam["a"] + 1e-9)
    assert np.all(np.diff(Z) > -0.05)


# --- bad input and divergence -------------------------------------------------------------
@pytest.mark.parametrize("kwargs, field", [
    (dict(depth=-0.2), "depth"),
    (dict(dp=0.05), "dp"),
    (dict(cfl=1.5), "cfl"),
    (dict(cfl=0.0), "cfl"),
    (dict(damping_length=1.0), "damping_length"),
    (dict(diffusion="laplace"), "diffusion"),
    (dict(coefsound=0.5), "coefsound"),
    (dict(probes=(Probe("far", "elevation", 2.0),)), "probes"),
    (dict(probes=(Probe("deep", "pressure", 0.5, -0.1),)), "probes"),
    (dict(obstacle=Obstacle(0.3, 0.2, 0.3)), "obstacle"),
    (dict(fluid_length=0.05), "fluid_length"),
])
def test_config_validation_names_the_field(kwargs, field):
    base = dict(length=1.0, depth=0.2, dp=0.01)
    base.update(kwargs)
    with pytest.raises(ValueError, match=rf"SPHConfig\.{field}\b"):
        SPHConfig(**base)


def _tiny_tank(**kw):
    cfg = SPHConfig(length=0.3, depth=0.1, dp=0.01, settle_time=0.0, output_dt=0.01,
                    probes=(Probe("eta", "elevation", 0.15), Probe("p", "pressure", 0.15, 0.0)), **kw)
    tank = SPHTank(cfg, cache_dir=False)
    tank.settle()
    return tank


def _fluid_index(tank, x, z):
    fl = np.flatnonzero(tank.kind == 0)
    return fl[np.argmin((tank.x[fl] - x) ** 2 + (tank.z[fl] - z) ** 2)]


def test_nan_raises_simulation_diverged_with_step_time_reason():
    tank = _tiny_tank()
    tank.advance(0.02)
    steps, t = tank.steps, tank.time
    tank.u[_fluid_index(tank, 0.15, 0.05)] = np.nan
    with pytest.raises(SimulationDiverged) as e:
        tank.advance(0.05)
    err = e.value
    assert isinstance(err, RuntimeError)
    assert "NaN" in err.reason
    assert err.step >= steps and err.step <= steps + 2  # caught within the step it appeared in
    assert err.time == pytest.approx(t, abs=0.005)
    assert f"step {err.step}" in str(err)
    # nothing non-finite reached the probe record
    _, v = tank.samples()
    assert np.all(np.isfinite(v))


def test_particle_leaving_the_domain_is_divergence():
    tank = _tiny_tank()
    tank.z[_fluid_index(tank, 0.15, 0.05)] = 10.0  # far above the domain's ceiling
    with pytest.raises(SimulationDiverged, match="left the domain") as e:
        tank.advance(0.02)
    assert e.value.step == 0


def test_density_beyond_bound_is_divergence():
    tank = _tiny_tank(max_density_ratio=0.05)
    tank.rho[_fluid_index(tank, 0.15, 0.05)] *= 1.08  # 8 % > 5 %
    with pytest.raises(SimulationDiverged, match=r"density deviates 8\.\d % from rho0 \(limit 5 %\)"):
        tank.advance(0.02)


def test_time_step_collapse_is_divergence():
    tank = _tiny_tank()
    i = _fluid_index(tank, 0.15, 0.05)
    tank.u[i] = 1e5  # an absurd speed into the neighbours: the viscous time-step bound collapses
    with pytest.raises(SimulationDiverged, match="time step collapsed"):
        tank.advance(0.02)


def test_leaked_particles_are_counted():
    tank = _tiny_tank()
    tank.advance(0.02)
    assert tank.leaked == 0
    # two fluid particles put inside the bottom wall, below z = 0
    for x in (0.1, 0.2):
        i = _fluid_index(tank, x, 0.005)
        tank.z[i] = -0.5 * tank.config.dp
    tank.advance(0.03)
    assert tank.leaked == 2


# --- wave generation (slow: ~600 M particle-steps, ~20 min on 2 shared cores) --------------
@pytest.fixture(scope="module")
def wave_1cm():
    """T = 0.9 s in h = 0.2 m (kh = 1.19), H/L = 0.025: H = 26 mm, H/dp = 2.6 at dp 1 cm."""
    return checks.regular_wave(dp=0.01, steepness=0.025)


@pytest.mark.slow
def test_regular_wave_period_and_celerity_against_linear_theory(wave_1cm):
    """Phase celerity between the gauges at 1.5 L and 2 L within 3 % of L/T (measured +1.0 %)."""
    r = wave_1cm
    assert r["waves"] >= 3
    assert r["period_measured"] == pytest.approx(0.9, rel=0.01)
    assert abs(r["celerity_error_pct"]) < 3.0, r
    assert r["max_density_variation"] < 0.01 and r["leaked"] == 0
    # the mean level stays put: under 1 % of H
    assert abs(r["mean_level_2L"]) < 0.01 * r["H_target"]


@pytest.fixture(scope="module")
def wave_1cm_lattice():
    """The same wave in water settled 2 s from the unjittered lattice, which it still holds when the wave comes."""
    return checks.regular_wave(dp=0.01, steepness=0.025, lattice_jitter=0.0, settle_time=2.0)


@pytest.mark.slow
def test_regular_wave_loses_the_height_the_artificial_viscosity_predicts(wave_1cm, wave_1cm_lattice):
    """The default alpha = 0.01: the viscosity nu = alpha h c0 / 8 damps the wave by
    2 nu k^2 / cg per metre; between the gauges (0.5 L apart) that is -2.6 %.  On the
    lattice that is what the wave loses (measured -2.5 %; the height at 2 L -13 % of Biesel).
    In the default settle's water (8 s, jittered) the particles have left the lattice, and
    the wave loses twice as much between the gauges (measured -5.5 %; -5.4 % without the
    jitter): on a disordered packing Monaghan's term damps about twice its continuum value.
    The height criterion is met with alpha = 0.002 (next test; docs/notes/settle.md)."""
    lattice, settled = wave_1cm_lattice, wave_1cm  # measured: 2.5 and 5.5 % between the gauges, -13.4 and -17.9 %
    assert -20.0 < lattice["height_error_pct"] < -10.0, lattice
    assert 1.5 < lattice["loss_between_gauges_pct"] < 4.0, lattice
    assert -20.0 < settled["height_error_pct"] < -10.0, settled
    assert settled["loss_between_gauges_pct"] > lattice["loss_between_gauges_pct"] + 1.5, (settled, lattice)


@pytest.mark.slow
def test_regular_wave_height_with_low_viscosity():
    """alpha = 0.002 (a fifth of the default): the artificial viscosity's damping
    (nu = alpha h c0 / 8) no longer dominates; measured -7.9 % at 2 L, the far gauge 1 % above
    the near one, celerity +0.4 % (settled water)."""
    r = checks.regular_wave(dp=0.01, steepness=0.025, alpha=0.002)
    assert abs(r["height_error_pct"]) < 10.0, r
    # the wave no longer decays between the gauges by more than 1 %
    assert r["H_at_2L"] > 0.99 * r["H_at_1.5L"], r
    assert abs(r["celerity_error_pct"]) < 3.0, r
    assert r["max_density_variation"] < 0.01 and r["leaked"] == 0


def test_lattice_jitter_is_seeded_bounded_and_keeps_hydrostatic_density():
    """lattice_jitter moves fluid particles at most jitter * dp off the lattice, the
    same way every build; boundary particles stay put; density is hydrostatic at the
    jittered z."""
    from wavegym.sph.geometry import build_particles, hydrostatic_density
    from wavegym.sph.state import FLUID

    base = SPHConfig(length=0.3, depth=0.1, dp=0.01, lattice_jitter=0.0)
    jit = SPHConfig(length=0.3, depth=0.1, dp=0.01)
    assert jit.lattice_jitter == 0.1  # the default
    x0, z0, k0 = build_particles(base, base.piston_travel)
    x1, z1, k1 = build_particles(jit, jit.piston_travel)
    x2, z2, _ = build_particles(jit, jit.piston_travel)
    f = k0 == FLUID
    assert np.array_equal(k0, k1) and np.array_equal(x1, x2) and np.array_equal(z1, z2)
    off = np.maximum(np.abs(x1 - x0), np.abs(z1 - z0))[f]
    assert off.max() <= 0.1 * 0.01 + 1e-15 and off.mean() > 0.02 * 0.01
    assert np.array_equal(x1[~f], x0[~f]) and np.array_equal(z1[~f], z0[~f])
    tank = SPHTank(jit, cache_dir=False)
    p = tank.particles()
    assert np.allclose(p["rho"][p["fluid"]], hydrostatic_density(p["z"][p["fluid"]], jit))
    with pytest.raises(ValueError, match="lattice_jitter"):
        SPHConfig(length=0.3, depth=0.1, dp=0.01, lattice_jitter=0.5)


def test_square_lattice_fills_the_box_at_one_particle_per_dp2():
    """The starting lattice: particle centres (i + 1/2) dp in both directions, inside the
    box, and the particle mass rho0 dp^2, so that the water weighs rho0 L D."""
    from wavegym.sph.geometry import fluid_lattice, particle_mass

    dp, L, D = 0.01, 0.6, 0.2
    x, z = fluid_lattice(L, D, dp)
    assert x.size == round(L / dp) * round(D / dp)
    assert np.allclose(np.unique(np.round(x / dp - 0.5, 9)), np.arange(round(L / dp)))
    assert np.allclose(np.unique(np.round(z / dp - 0.5, 9)), np.arange(round(D / dp)))
    assert (0 < x).all() and (x < L).all() and (0 < z).all() and (z < D).all()
    cfg = SPHConfig(length=L, depth=D, dp=dp)
    assert particle_mass(cfg) * x.size == pytest.approx(cfg.rho0 * L * D, rel=1e-12)


# --- the bed pressure sensor's read-out ----------------------------------------------------
def test_bed_sensor_carries_the_reading_two_smoothing_lengths_up_onto_the_bed():
    """A bed sensor reads the fluid 2 h up (h the smoothing length, 3.4 dp here) and carries it
    down with the bed's conditions (dp/dz = -rho g, harmonic dynamic pressure).  On a linear wave's exact field
    p = rho g (h - z) + A cosh(k z') / cosh(k h) cos(k x), z' above the bed, the bottom and a box top read
    their exact values to 0.1 % of A; the hydrostatic carry alone would be off by
    cosh(k s) - 1 (2 % here).  A sensor above the standoff is read
    where it is, one on the piston's side of the tank (no room for the curvature) still gets
    the hydrostatic carry."""
    from wavegym.sph.tank import BED_SENSOR_STANDOFF_H

    depth, dp, k, A = 0.3, 0.02, 3.0, 150.0
    box = Obstacle(x0=1.2, length=0.4, height=0.1)
    cfg = SPHConfig(length=2.0, depth=depth, dp=dp, settle_time=0.0, obstacle=box)
    tank = SPHTank(cfg, cache_dir=False)
    rho_g = cfg.rho0 * cfg.gravity
    calls = []

    def field(x, z):  # over the box, the dynamic part is the box top's (no normal gradient there)
        calls.append((x, z))
        zb = z - (box.height if box.x0 <= x <= box.x1 else 0.0)
        return rho_g * (depth - z) + A * math.cosh(k * zb) / math.cosh(k * depth) * math.cos(k * x)

    tank.solver.pressure = field
    s = BED_SENSOR_STANDOFF_H * cfg.h
    assert s == pytest.approx(2 * 1.2 * math.sqrt(2.0) * dp)  # coefh 1.2: 3.4 dp
    for x, bed in ((0.5, 0.0), (0.9, 0.0), (1.4, box.height)):
        calls.clear()
        exact = rho_g * (depth - bed) + A / math.cosh(k * depth) * math.cos(k * x)
        got = tank.sensor_pressure(x, bed)
        assert abs(got - exact) < 1e-3 * A, (x, got, exact)
        assert all(abs(zc - (bed + s)) < 1e-12 for _, zc in calls)  # read 2 h up, nowhere else
        hydrostatic_only = field(x, bed + s) + rho_g * s
        if abs(math.cos(k * x)) > 0.3:
            assert abs(hydrostatic_only - exact) > 20 * abs(got - exact)
    assert tank.sensor_pressure(0.9, 0.1) == field(0.9, 0.1)
    near_piston = tank.sensor_pressure(0.02, 0.0)
    assert near_piston == pytest.approx(field(0.02, s) + rho_g * s, rel=1e-12)
    # where 2 h is more than half the water over the bed, the sensor reads at half of it
    tall = Obstacle(x0=1.2, length=0.4, height=0.2)
    over_tall = SPHTank(SPHConfig(length=2.0, depth=depth, dp=dp, settle_time=0.0, obstacle=tall), cache_dir=False)
    assert over_tall.bed_sensor_standoff(1.4) == pytest.approx(0.05) and over_tall.bed_sensor_standoff(0.5) == s
