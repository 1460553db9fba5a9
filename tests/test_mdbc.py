"""mDBC (``boundary = "mdbc"``): the boundary particles' densities from ghost nodes mirrored into the fluid.

The ghost's first-order corrected interpolation is exact for a linear density field wherever its
support holds enough fluid, so every submerged boundary particle -- bed, piston, far wall and
their corners -- takes the linear field's value at its own position, to round-off; where the
ghost sees no fluid (behind the piston, above the water) the particle keeps the density it had.
"""
import numpy as np
import pytest

from wavegym.probes import PRESSURE, Probe
from wavegym.sph import cpu
from wavegym.sph.config import Obstacle, SPHConfig
from wavegym.sph.geometry import build_particles, ghost_offsets
from wavegym.sph.state import FLUID, PISTON
from wavegym.sph.tank import SPHTank


def _linear(rho0):
    return lambda x, z: rho0 * (1.01 + 0.01 * x - 0.02 * z)


def test_ghost_interpolation_reproduces_a_linear_density_field():
    cfg = SPHConfig(length=0.6, depth=0.3, dp=0.01, boundary="mdbc", settle_time=0.0)
    tank = SPHTank(cfg, cache_dir=False)
    tank._sort()
    s = tank.solver
    lin = _linear(cfg.rho0)
    kind = np.asarray(s.kind)
    s.rho[:] = np.where(kind == FLUID, lin(s.x, s.z), cfg.rho0)
    cpu.boundary_densities(s.state(), s.pid, s.grid(), s.constants, s.boundary())
    x, z, rho = (np.asarray(a) for a in (s.x, s.z, s.rho))
    wall = kind != FLUID
    # every boundary particle whose ghost lies at least 2h under the surface and in front of the piston
    # (the bed's ghosts under the piston's travel lie behind its face: Shepard's value where they see fluid)
    submerged = wall & (z < cfg.depth - 2 * cfg.h) & ((x > 0) | (kind == PISTON))
    assert submerged.sum() > 300
    err = np.abs(rho - lin(x, z))[submerged] / cfg.rho0
    assert err.max() < 1e-12
    # the field differs from rho0 by 0.4-1.6 %: the interpolation did something everywhere
    assert np.all(np.abs(lin(x, z)[submerged] / cfg.rho0 - 1) > 3e-3)
    # behind the piston (no fluid in the ghost's support) the densities are left as they were
    behind = wall & (z < 0) & (x < -2 * cfg.h - cfg.boundary_layers * cfg.dp)
    assert behind.sum() > 0 and np.all(rho[behind] == cfg.rho0)


def test_ghosts_mirror_across_the_nearest_wall():
    cfg = SPHConfig(length=0.6, depth=0.3, dp=0.01, obstacle=Obstacle(0.2, 0.3, 0.1), settle_time=0.0)
    x, z, kind = build_particles(cfg, cfg.piston_travel)
    gdx, gdz = ghost_offsets(x, z, kind, cfg)
    gx, gz = x + gdx, z + gdz
    fluid = kind == FLUID
    assert np.all(gdx[fluid] == 0) and np.all(gdz[fluid] == 0)
    # every ghost lies in the water's half-plane of its wall, as far from the wall as its particle
    bed = ~fluid & (z < 0) & (x <= cfg.length)
    assert np.allclose(gz[bed], -z[bed]) and np.allclose(gx[bed], x[bed])
    piston = kind == PISTON
    assert np.allclose(gx[piston], -x[piston]) and np.allclose(gz[piston], z[piston])
    corner = ~fluid & (z < 0) & (x > cfg.length)
    assert np.allclose(gx[corner], 2 * cfg.length - x[corner]) and np.allclose(gz[corner], -z[corner])
    box = ~fluid & (x > 0.2) & (x < 0.3) & (z > 0) & (z < 0.1)
    inside = (gx[box] > 0.2) & (gx[box] < 0.3) & (gz[box] < 0.1)
    assert box.sum() > 0 and not inside.any()


@pytest.mark.parametrize("kwargs, field", [
    (dict(boundary="ghost"), "boundary"),
    (dict(boundary_slip="free"), "boundary_slip"),
    (dict(boundary_slip="free-slip"), "boundary_slip"),  # free slip needs mDBC
])
def test_bad_boundary_options_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=rf"^SPHConfig\.{field}:"):
        SPHConfig(length=0.6, depth=0.3, dp=0.01, **kwargs)



def test_still_water_with_mdbc_is_hydrostatic_in_the_fluid_and_in_the_walls():
    """A 0.6 m x 0.2 m still tank at dp 1 cm (3 s settle, 1.5 s run): the bed sensor within 2 % of
    rho g h, every bed and far-wall particle's pressure within 2 % of rho g (h - z) at its own depth
    (the ghost's value carried to it; DBC's scatter by up to 24 % there and its third layer reads
    11 % low: docs/notes/boundary-and-shifting.md), the particles moving less than 0.1 dp over the
    last second."""
    length, depth, dp = 0.6, 0.2, 0.01
    cfg = SPHConfig(length=length, depth=depth, dp=dp, settle_time=3.0, boundary="mdbc",
                    probes=(Probe("bed", PRESSURE, length / 2, 0.0),))
    tank = SPHTank(cfg, cache_dir=False)
    tank.settle()
    tank.advance(0.5)
    p0 = tank.particles()
    tank.advance(1.5)
    p = tank.particles()
    t, v = tank.samples()
    C = tank.constants
    rho_g = C.rho0 * cfg.gravity
    assert abs(v[t >= 0.5 - 1e-9, 0].mean() / (rho_g * depth) - 1.0) < 0.02
    f = p0["fluid"]
    assert np.hypot(p["x"][f] - p0["x"][f], p["z"][f] - p0["z"][f]).mean() < 0.1 * dp
    assert tank.leaked == 0
    x, z = p["x"], p["z"]
    pressure = C.B * ((p["rho"] / C.rho0) ** C.gamma - 1.0)
    walls = ~p["fluid"] & (((z < 0) & (x > 0.1) & (x < 0.5)) | ((x > length) & (z > 0) & (z < 0.5 * depth)))
    assert walls.sum() == 3 * 40 + 3 * 10
    err = pressure[walls] / (rho_g * (depth - z[walls])) - 1.0
    assert np.abs(err).max() < 0.02, np.abs(err).max()


@pytest.mark.parametrize("line, key", [('gradient_correction = "surface"', "gradient_correction"),
                                       ('scheme = "verlet"', "scheme")])
def test_a_scene_asking_for_a_removed_option_is_refused_in_one_line(tmp_path, line, key):
    """The kernel gradient correction (docs/notes/kernel-gradient-correction.md) and the Verlet scheme were
    taken out: a scene that still names one is refused before any tank is built, naming the file and the key."""
    from pathlib import Path

    from wavegym.errors import SceneError
    from wavegym.scene import load_scene

    tiny = (Path(__file__).resolve().parent.parent / "configs" / "tiny.toml").read_text()
    assert tiny.rstrip().splitlines()[-1].startswith(("[numerics]", "settle", "coef", "dp", "lattice", "preset"))
    path = tmp_path / "old.toml"
    path.write_text(tiny.rstrip() + f"\n{line}\n")
    with pytest.raises(SceneError) as e:
        load_scene(str(path))
    msg = str(e.value)
    assert "\n" not in msg and "old.toml" in msg and key in msg, msg
