"""The time-step loop: the CPU's compiled loop against the Python loop, the piston
table against the motion it tabulates, and the pair-once loop against the gather.

* Many steps in one compiled call (:func:`wavegym.sph.cpu.run_steps`) leave the
  particles bitwise where the Python loop around the same passes
  (:meth:`wavegym.sph.solver.Solver.advance`) and a call per step leave them.
* The env's piston (:class:`~wavegym.motion.ControlledMotion`) read from its knots
  is its own position and velocity to the last bit; any other motion's Hermite
  table is within the stated interpolation bound.
* The pair-once loop (each pair's terms added to both particles) gives the
  gather's rates to round-off on a jittered, moving state.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from wavegym.motion import ControlledMotion
from wavegym.sph import stepping
from wavegym.sph.config import SPHConfig
from wavegym.sph.solver import Solver
from wavegym.sph.tank import SPHTank


def _config(**kw):
    d = dict(length=0.4, depth=0.1, dp=0.01, boundary_layers=2, wall_height=0.13, piston_travel=0.03,
             settle_time=0.0, coefsound=10.0, output_dt=1e9)
    d.update(kw)
    return SPHConfig(**d)


def _env_motion():
    m = ControlledMotion(0.3, 3.0, dt_fine=0.002, stroke_limit=0.03)
    m.command(0.02, 0.0, 0.05)
    m.command(-0.01, 0.05, 0.1)
    return m


def _state(tank):
    p = tank.particles()
    return {k: p[k] for k in ("x", "z", "u", "w", "rho")}


def _python_loop(tank):
    """Make the tank's CPU solver run Solver.advance (the loop in Python) instead of its compiled loop."""
    tank.solver.advance = Solver.advance.__get__(tank.solver)


@pytest.mark.parametrize("scheme", ["symplectic", "verlet"])
def test_compiled_loop_is_the_python_loop_and_the_step_by_step_loop(scheme):
    runs = {}
    for how in ("compiled", "python", "one_per_call"):
        tank = SPHTank(_config(scheme=scheme), motion=_env_motion(), cache_dir=False)
        tank.settle()
        if how == "python":
            _python_loop(tank)
        if how == "one_per_call":
            while tank.time < 0.1 - 1e-12:
                tank._step(0.1, moving=True)
        else:
            tank._run(0.1, moving=True)
        runs[how] = (tank.steps, tank.force_evaluations, tank.piston_position, tank.dt_last, _state(tank))
    ref = runs["compiled"]
    assert ref[0] > 20 and ref[1] == 2 * ref[0]
    assert ref[2] == pytest.approx(_env_motion().position(0.1), abs=0.0)  # the piston is where the motion is
    assert abs(ref[4]["u"]).max() > 1e-3  # the piston moved the water
    for how in ("python", "one_per_call"):
        got = runs[how]
        assert got[:4] == ref[:4], how
        for k in ref[4]:
            assert np.array_equal(got[4][k], ref[4][k]), f"{how}: {k} differs"


def test_the_settle_is_the_same_in_the_compiled_and_the_python_loop():
    cfg = _config(settle_time=0.05, settle_free_fraction=0.4)
    a, b = SPHTank(cfg, cache_dir=False), SPHTank(cfg, cache_dir=False)
    _python_loop(b)
    a.settle()
    b.settle()
    assert a.settle_steps == b.settle_steps > 10
    for k, v in _state(a).items():
        assert np.array_equal(v, _state(b)[k]), k


def test_the_settle_in_many_calls_is_the_settle_in_one(monkeypatch):
    """The settle runs in calls of SETTLE_CALL_PARTICLE_STEPS (so its progress line moves):
    cut into calls of a few steps it takes the same steps to the same state."""
    from wavegym.sph import tank as tank_module

    cfg = _config(settle_time=0.05, settle_free_fraction=0.4)
    runs = []
    for particle_steps in (10 ** 12, 7 * 700):  # one call per phase; ~7 steps per call
        monkeypatch.setattr(tank_module, "SETTLE_CALL_PARTICLE_STEPS", particle_steps)
        t = SPHTank(cfg, cache_dir=False)
        calls = []
        run = t._run
        t._run = lambda *a, **kw: (calls.append(1), run(*a, **kw))[1]
        t.settle()
        runs.append((t.settle_steps, len(calls), _state(t)))
    (steps1, calls1, s1), (steps2, calls2, s2) = runs
    assert steps1 == steps2 > 10
    assert calls1 == len(cfg.settle_phases()) and calls2 > 3 * calls1
    for k in s1:
        assert np.array_equal(s1[k], s2[k]), k


def test_env_piston_from_its_knots_is_the_motion_to_the_last_bit():
    m = _env_motion()
    T = stepping.PistonTable(*m.quadratic_segments(), stepping.QUADRATIC)
    ts = np.concatenate([np.linspace(-0.01, 0.12, 501), m.quadratic_segments()[0]])
    for t in ts:
        x, v = stepping.piston_at(T, float(t))
        assert x == m.position(float(t)) and v == m.velocity(float(t)), t
    # and the compiled twin of the rule agrees with the Python one
    from wavegym.sph import cpu

    for t in ts[::7]:
        assert cpu.piston_at.py_func(T, float(t)) == stepping.piston_at(T, float(t))


def test_hermite_table_of_a_sinusoid_is_within_its_bound():
    a, om = 0.03, 2 * math.pi  # 30 mm, 1 s
    ts = np.linspace(0.0, 1.0, int(round(1.0 / stepping.HERMITE_DT)) + 1)
    T = stepping.PistonTable(ts, a * np.sin(om * ts), a * om * np.cos(om * ts), np.zeros_like(ts), stepping.HERMITE)
    x4 = a * om ** 4  # max |x''''|
    dt = stepping.HERMITE_DT
    tq = np.random.default_rng(1).uniform(0.0, 1.0, 2000)
    ex = max(abs(stepping.piston_at(T, t)[0] - a * math.sin(om * t)) for t in tq)
    ev = max(abs(stepping.piston_at(T, t)[1] - a * om * math.cos(om * t)) for t in tq)
    assert ex <= dt ** 4 * x4 / 384 * 1.01 + 1e-16
    assert ev <= math.sqrt(3) * dt ** 3 * x4 / 216 * 1.01 + 1e-15
    assert ev > 0  # it is an interpolation, not the exact curve


def test_a_tank_following_a_sinusoid_keeps_its_piston_on_the_curve():
    class Sine:
        def position(self, t):
            return 0.01 * math.sin(4.0 * t) * min(t, 1.0) if t > 0 else 0.0

        def velocity(self, t):
            if t <= 0:
                return 0.0
            return 0.01 * (4.0 * math.cos(4.0 * t) * min(t, 1.0) + (math.sin(4.0 * t) if t < 1.0 else 0.0))

    tank = SPHTank(_config(), motion=Sine(), cache_dir=False)
    tank.settle()
    tank._run(0.05, moving=True)
    assert tank.piston_position == pytest.approx(Sine().position(tank.time), abs=1e-12)


@pytest.mark.parametrize("size", ["small", "large"])
def test_pair_once_loop_is_the_gather_to_round_off(size):
    """Both ways the CPU shares out the pair-once loop: one parallel region with a second set
    of sums (below cpu.SERIAL_BELOW particles) and the even-then-odd blocks (above it)."""
    from wavegym.sph import cpu
    from wavegym.sph.state import FLUID

    cfg = _config(diffusion="fourtakas") if size == "small" else _config(diffusion="fourtakas", length=4.4,
                                                                          depth=0.12, dp=0.004)
    tank = SPHTank(cfg, cache_dir=False)
    assert (tank.n_particles < cpu.SERIAL_BELOW) == (size == "small"), tank.n_particles
    s = tank._snapshot()
    rng = np.random.default_rng(5)
    fluid = s["kind"] == FLUID
    s["x"][fluid] += 0.3 * tank.config.dp * rng.uniform(-1, 1, fluid.sum())
    s["u"][fluid] = 0.2 * rng.standard_normal(fluid.sum())
    s["w"][fluid] = 0.2 * rng.standard_normal(fluid.sum())
    tank._restore(s)
    S = tank.solver
    S.interact()
    once = [np.array(a) for a in (S.drho, S.ax, S.az, S.visc)]
    cpu.interact_gather(S.state(), S.grid(), S.constants, S.rates())
    both = [np.array(a) for a in (S.drho, S.ax, S.az, S.visc)]
    for name, g, r in zip(("drho", "ax", "az", "visc"), once, both):
        scale = np.abs(r).max()
        assert scale > 0
        assert np.abs(g - r).max() <= 1e-12 * scale, name
