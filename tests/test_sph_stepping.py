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
* The neighbour list kept over steps never misses a pair within 2h (against a
  search of all pairs after every step of a moving run), leaves the particles
  bitwise where a call per step leaves them, and where the cells searched after
  every sort leave them to round-off.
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


@pytest.mark.parametrize("numerics", [
    {},
    # the velocity filter every few steps, after a sort
    dict(velocity_filter=60.0)])
def test_compiled_loop_is_the_python_loop_and_the_step_by_step_loop(numerics):
    runs = {}
    for how in ("compiled", "python", "one_per_call"):
        # the Python loop searches the cells after every sort: so does the compiled one without a list
        tank = SPHTank(_config(neighbour_skin=0.0, **numerics), motion=_env_motion(), cache_dir=False)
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
    cfg = _config(settle_time=0.05, settle_free_fraction=0.4, neighbour_skin=0.0)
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


def _pairs_within(x, z, kind, r_max2):
    """Every pair (i < j) closer than sqrt(r_max2), wall-wall pairs left out: all pairs tested."""
    from wavegym.sph.state import FLUID

    dx = x[:, None] - x[None, :]
    dz = z[:, None] - z[None, :]
    near = dx * dx + dz * dz < r_max2
    fluid = kind == FLUID
    near &= fluid[:, None] | fluid[None, :]
    i, j = np.nonzero(np.triu(near, 1))
    return set(zip(i.tolist(), j.tolist()))


def _listed_pairs(solver, r_max2):
    """The list's pairs (as index pairs, smaller first) that are closer than sqrt(r_max2) now."""
    N = solver._neighbours
    x, z = np.asarray(solver.x), np.asarray(solver.z)
    out = set()
    for a in range(solver.n):
        for b in N.pairs[N.start[a]:N.start[a + 1]].tolist():
            if (x[a] - x[b]) ** 2 + (z[a] - z[b]) ** 2 < r_max2:
                out.add((min(a, b), max(a, b)))
    return out


def test_the_neighbour_list_never_misses_a_pair_over_a_moving_run():
    """Step by step through a piston stroke: whenever the list is kept into a step, it holds
    every pair within 2h both where the particles are and where the step's midpoint puts them
    (half a step on at their velocity, the step's longest dt), against all pairs tested; and
    it is kept over several steps."""
    from wavegym.sph import cpu

    tank = SPHTank(_config(neighbour_skin=0.1), motion=_env_motion(), cache_dir=False)
    tank.settle()
    S = tank.solver
    r_max2 = 4.0 * tank.h ** 2
    dt_max = tank.config.cfl * tank.h / tank.config.c0
    kept = rebuilt = 0
    closest = 0.0
    while tank.time < 0.08 - 1e-12:
        tank._step(0.08, moving=True)
        N = S._neighbours
        assert N.on == 1 and N.listed[0] == 1
        x, z, u, w = (np.asarray(a).copy() for a in (S.x, S.z, S.u, S.w))
        reach = cpu.moved_most(S.state(), N, dt_max)
        if reach > N.half_skin:
            rebuilt += 1  # the next step sorts and lists again
            continue
        kept += 1
        closest = max(closest, reach / N.half_skin)
        for xs, zs in ((x, z), (x + 0.5 * dt_max * u, z + 0.5 * dt_max * w)):
            S.x[:], S.z[:] = xs, zs
            want = _pairs_within(xs, zs, np.asarray(S.kind), r_max2)
            assert len(want) > 1000
            assert _listed_pairs(S, r_max2) == want, f"step {tank.steps}"
        S.x[:], S.z[:] = x, z
    assert tank.steps > 100 and rebuilt >= 3 and kept > 3 * rebuilt  # kept over several steps, and rebuilt
    assert closest > 0.7  # steps were checked near the rebuild threshold


@pytest.mark.parametrize("velocity_filter", [0.0, 60.0])
def test_the_neighbour_list_leaves_the_run_where_the_cells_leave_it(monkeypatch, velocity_filter, two_threads):
    """One call, a call per step, storage grown at every build that needs more (no room to
    spare), and with a team of threads or without one give the same particles to the last bit;
    the cells searched after every sort give them to round-off.  With the velocity filter the same
    (over the list: its pair sums as rounds of blocks of columns, no sort forced; from the cells after
    a sort forced when it is due)."""
    import numba

    from wavegym.sph import cpu, team

    runs = {}
    teamed = []
    hows = ("one_call", "per_step", "grown", "no_team", "driver_alone", "cells") + (
        ("unfiltered",) if velocity_filter else ())
    for how in hows:
        full = []
        if how == "grown":
            monkeypatch.setattr(cpu, "LIST_ROOM", 1.0)
            run_steps = cpu.CpuSolver._run_steps
            monkeypatch.setattr(cpu.CpuSolver, "_run_steps",
                                lambda self, *a: (lambda r: (full.append(r.status), r)[1])(run_steps(self, *a)))
        if how == "no_team":
            monkeypatch.setattr(cpu, "TEAM_BELOW", 0)
        if how == "driver_alone":  # a team's loop whose members never come: the driver does every task
            monkeypatch.setattr(cpu.CpuSolver, "_run_steps",
                                lambda self, *a: cpu.run_steps(self.arrays(), *a, team.control()))
        if how == "one_call":
            run_team = cpu.run_steps_team
            monkeypatch.setattr(cpu, "run_steps_team", lambda *a: (teamed.append(a[-1]), run_team(*a))[1])
        tank = SPHTank(_config(neighbour_skin=0.0 if how == "cells" else 0.1,
                               velocity_filter=0.0 if how == "unfiltered" else velocity_filter),
                       motion=_env_motion(), cache_dir=False)
        tank.settle()
        if how == "per_step":
            while tank.time < 0.1 - 1e-12:
                tank._step(0.1, moving=True)
        else:
            tank._run(0.1, moving=True)
        monkeypatch.undo()
        s = tank._snapshot()
        order = np.argsort(s["pid"])
        runs[how] = (tank.steps, tank.force_evaluations, {k: s[k][order] for k in ("x", "z", "u", "w", "rho")})
        if how == "grown":
            assert full.count(stepping.NEIGHBOURS_FULL) >= 3  # the first build and later ones
    ref = runs["one_call"]
    assert abs(ref[2]["u"]).max() > 1e-3
    if numba.get_num_threads() >= 2:  # the runs above had a team of every thread (after the settle's first run)
        assert teamed and set(teamed) == {numba.get_num_threads()}
    for how in ("per_step", "grown", "no_team", "driver_alone"):
        assert runs[how][:2] == ref[:2], how
        for k in ref[2]:
            assert np.array_equal(runs[how][2][k], ref[2][k]), f"{how}: {k} differs"
    if velocity_filter:  # it filtered: the particle-scale motion is not the unfiltered run's
        assert np.abs(runs["unfiltered"][2]["u"] - ref[2]["u"]).max() > 1e-4
    cells = runs["cells"]
    assert cells[0] == ref[0]
    for k, scale in (("x", 1.0), ("z", 1.0), ("u", 0.1), ("w", 0.1), ("rho", 1000.0)):
        assert np.abs(cells[2][k] - ref[2][k]).max() <= 1e-10 * scale, k


def test_the_generation_zone_relaxes_in_the_loop_as_between_calls():
    """A coupled window's zone relaxes after every step inside the compiled loop, which returns
    at each refresh of the targets: the same particles to the last bit as a call per step, as one
    step per call relaxed from Python after it, and (searching the cells) as the loop in Python."""

    def source(x, z, t):  # a progressive wave's kinematics, the targets the zone relaxes toward
        k, om = 2 * math.pi / 0.6, 2 * math.pi / 0.7
        amp = 0.02 * om * min(t / 0.05, 1.0)
        return amp * np.cos(k * x - om * t) * np.exp(k * (z - 0.1)), amp * np.sin(k * x - om * t) * np.exp(k * (z - 0.1))

    runs = {}
    for how, skin in (("loop", 0.1), ("per_step", 0.1), ("between_calls", 0.1), ("loop_cells", 0.0),
                      ("python", 0.0)):
        cfg = _config(relaxation_length=0.1, relaxation_rate=40.0, relaxation_refresh=0.004, neighbour_skin=skin)
        tank = SPHTank(cfg, motion=_env_motion(), cache_dir=False)
        tank.relaxation_source = source
        refreshes = []
        relax = tank._relax
        tank._relax = lambda dt: (refreshes.append(tank.time), relax(dt))[1]
        tank.settle()
        if how == "python":
            _python_loop(tank)
        if how == "between_calls":  # one step per call, relaxed from Python after it
            advance = tank._advance

            def one_step(L, table, t_target, max_steps):
                advance(L._replace(relax_x1=0.0), table, t_target, 1)
                relax(tank.dt_last)

            tank._advance = one_step
        if how == "per_step":
            while tank.time < 0.06 - 1e-12:
                tank._step(0.06, moving=True)
        else:
            tank._run(0.06, moving=True)
        runs[how] = (tank.steps, len(refreshes), _state(tank))
    ref = runs["loop"]
    assert ref[0] > 60 and 0.06 / 0.004 <= ref[1] <= 0.06 / 0.004 + 2  # one return per refresh
    assert np.abs(ref[2]["u"][ref[2]["x"] < 0.1]).max() > 5e-3  # the zone moved the water
    assert runs["per_step"][:2] == ref[:2] and runs["python"][:2] == runs["loop_cells"][:2]
    assert runs["between_calls"][0] == ref[0]
    for a, b in (("per_step", "loop"), ("between_calls", "loop"), ("python", "loop_cells")):
        for k in ref[2]:
            assert np.array_equal(runs[a][2][k], runs[b][2][k]), f"{a}: {k} differs"
