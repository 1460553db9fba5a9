"""settle_coefh: the still-water settle at a shorter smoothing length than the run's."""
import math

import numpy as np
import pytest

from wavegym.sph.config import SPHConfig
from wavegym.sph.tank import SPHTank

BASE = dict(length=0.3, depth=0.1, dp=0.01, settle_time=0.1, alpha=0.0, laminar_nu=1e-6)


def _settled(**kw):
    tank = SPHTank(SPHConfig(**BASE, **kw), cache_dir=False)
    tank.settle()
    return tank, tank.particles()


def test_a_settle_at_settle_coefh_is_the_settle_at_that_coefh_and_the_run_keeps_its_own():
    """coefh 1.5 settled at settle_coefh 1.2 moves its particles as the coefh 1.2 tank's settle does
    (the same kernel and time steps; only the neighbour grid's cells, sized for the run's h, differ,
    so the sums' order does), takes 1.5 / 1.2 the steps of its own settle (dt = cfl h / c0), and
    steps at h = 1.5 sqrt(2) dp afterwards."""
    t12, p12 = _settled(coefh=1.2)
    t15, p15 = _settled(coefh=1.5)
    tmix, pmix = _settled(coefh=1.5, settle_coefh=1.2)
    dp = BASE["dp"]
    moved = np.hypot(p12["x"] - p15["x"], p12["z"] - p15["z"]).max() / dp
    same = np.hypot(p12["x"] - pmix["x"], p12["z"] - pmix["z"]).max() / dp
    assert moved > 1e-3 and same < 1e-7, (moved, same)
    assert np.allclose(pmix["rho"], p12["rho"], rtol=1e-9)
    assert tmix.settle_steps == t12.settle_steps
    assert tmix.settle_steps / t15.settle_steps == pytest.approx(1.5 / 1.2, rel=0.02)
    assert tmix.solver.constants.h == pytest.approx(1.5 * math.sqrt(2) * dp, rel=1e-15)
    assert tmix.solver.constants.alpha_d == t15.solver.constants.alpha_d
    assert tmix.h == t15.h
    # the planner's settle cost: seconds of steps at the run's c0 and h
    assert tmix.config.settle_run_time == pytest.approx(t15.config.settle_run_time * 1.5 / 1.2, rel=1e-12)
    # 0 is the run's own coefh
    assert SPHConfig(**BASE, coefh=1.5).settle_h == t15.h


def test_settle_coefh_beyond_coefh_is_refused_by_name():
    with pytest.raises(ValueError, match=r"SPHConfig.settle_coefh: must be 0 .* coefh = 1.2"):
        SPHConfig(**BASE, settle_coefh=1.5)
    with pytest.raises(ValueError, match="SPHConfig.settle_coefh"):
        SPHConfig(**BASE, settle_coefh=0.3)
