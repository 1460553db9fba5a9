"""The SPH tank's read-outs on an exact linear wave: the lattice's particles moved by the linear wave's
displacement (xi = -a cosh(kz0)/sinh(kh) sin(kx0), zeta = a sinh(kz0)/sinh(kh) cos(kx0): divergence-free
to first order, so the packing keeps its density as water's does) and carrying the linear pressure
p = rho g (h - z) + rho g a cos(kx) cosh(kz) / cosh(kh).  The elevation gauge
must read eta and the bed sensor the dynamic pressure, so that the sensor's ratio to what the gauge's
own wave implies (rho g a / cosh kh, the figure the validation quotes) is 1 wherever the tank's waves
are right: a ratio off 1 in a run is then the run's, not the read-outs'.  (A lattice stretched
vertically under the surface instead, as linear theory's coordinate is, is thinned under the crest:
the gauge then reads 0.85-0.96 of a, the surface being found by the kernel sum.)"""
from __future__ import annotations

import math

import numpy as np
import pytest

from wavegym import theory
from wavegym.probes import ELEVATION, PRESSURE, Probe

pytest.importorskip("numba")


@pytest.mark.parametrize("coefh, dp, a", [(1.5, 0.02, 0.03), (1.5, 0.02, 0.01), (1.2, 0.01, 0.03)],
                         ids=["wave-preset-H3dp", "wave-preset-H1dp", "plain-H6dp"])
def test_the_gauge_and_the_bed_sensor_read_an_exact_linear_wave(coefh, dp, a):
    from wavegym.sph.config import SPHConfig
    from wavegym.sph.tank import FLUID, SPHTank

    h, T = 0.3, 1.0
    k = float(theory.wavenumber(T, h))
    L = 2 * math.pi / k
    xs = (1.0, 1.0 + L / 4, 1.0 + L / 2)  # a crest, a node, a trough of cos(k (x - 1))
    probes = tuple(Probe(f"eta{i}", ELEVATION, x, 0.0) for i, x in enumerate(xs)) + \
        tuple(Probe(f"p{i}", PRESSURE, x, 0.0) for i, x in enumerate(xs))
    cfg = SPHConfig(length=3.0, depth=h, dp=dp, coefh=coefh, probes=probes, lattice_jitter=0.0)
    tank = SPHTank(cfg)
    s = tank.solver.snapshot()
    fluid = s["kind"] == FLUID
    x0, z0 = s["x"][fluid], s["z"][fluid]
    x = x0 - a * np.cosh(k * z0) / math.sinh(k * h) * np.sin(k * (x0 - 1.0))
    z = z0 + a * np.sinh(k * z0) / math.sinh(k * h) * np.cos(k * (x0 - 1.0))
    eta = a * np.cos(k * (x - 1.0))
    rho0, g = cfg.rho0, cfg.gravity
    p = rho0 * g * (h - z) + rho0 * g * eta * np.cosh(k * z) / math.cosh(k * h)
    s["x"][fluid], s["z"][fluid] = x, z
    s["rho"][fluid] = rho0 * (1.0 + p / cfg.B) ** (1.0 / cfg.gamma)  # the equation of state inverted
    tank.solver.write(s)
    read = tank.read_probes()
    gauges, sensors = read[:3], read[3:]
    expected_eta = a * np.cos(k * (np.array(xs) - 1.0))
    # the gauge: within a twentieth of a particle spacing of the surface at the crest and the trough (the
    # displacements are first order: the surface they make is eta to O(ka a), the crest-to-trough height
    # to O((ka)^2)); the height within 1.5 %
    assert gauges[0] == pytest.approx(expected_eta[0], abs=0.05 * dp)
    assert gauges[2] == pytest.approx(expected_eta[2], abs=0.05 * dp)
    a_read = 0.5 * (gauges[0] - gauges[2])
    assert a_read == pytest.approx(a, rel=0.015)
    # the sensor's dynamic pressure at the crest and the trough: within 1 % of rho g a / cosh kh
    dynamic = sensors - rho0 * g * h
    amplitude = rho0 * g * a / math.cosh(k * h)
    assert dynamic[0] == pytest.approx(amplitude, rel=0.01)
    assert dynamic[2] == pytest.approx(-amplitude, rel=0.01)
    assert abs(dynamic[1]) < 0.01 * amplitude
    # the figure the validation quotes, from these two read-outs, is 1 within 1.5 % (measured 1.005 at
    # dp 20 mm, 1.002 at 10 mm): a run's ratio off 1 is its pressure field's or its wave's, not the read-outs'
    ratio = 0.5 * (dynamic[0] - dynamic[2]) / (rho0 * g * a_read / math.cosh(k * h))
    assert ratio == pytest.approx(1.0, abs=0.015)
