"""Everything the SPH tank needs to know, validated before any particle exists."""
from __future__ import annotations

import math
from dataclasses import dataclass, asdict
from typing import Optional

from ..probes import Probe

DIFFUSION_VARIANTS = ("molteni", "fourtakas", "none")
SCHEMES = ("symplectic", "verlet")
PACKINGS = ("square", "hexagonal")


@dataclass(frozen=True)
class Obstacle:
    """A rectangular box on the tank bottom: x0 is its upstream face."""

    x0: float
    length: float
    height: float

    @property
    def x1(self) -> float:
        return self.x0 + self.length


@dataclass(frozen=True)
class SPHConfig:
    """Geometry and numerics of one 2-D SPH wave tank.

    Lengths in m, x from the piston's rest face, z up from the bottom.  The
    fluid fills 0 < x < length, 0 < z < depth.  A damping zone covers
    [length - damping_length, length] and scales velocities by
    1 - dt*damping_beta*((x - x0)/(x1 - x0))**2 every step.
    """

    length: float
    depth: float
    dp: float
    probes: tuple[Probe, ...] = ()
    obstacle: Optional[Obstacle] = None
    coefh: float = 1.2
    coefsound: float = 20.0
    cfl: float = 0.25
    #: Monaghan's artificial viscosity damps a wave like nu = alpha h c0 / 8: at 0.01 a
    #: T = 0.9 s wave at dp 1 cm lost 15 % of its Biesel height by 2 L, at 0.002 7.5 %.
    #: 0.002 as the default was tried and kept off: still water moved 0.15 dp in the
    #: last second (0.096 at 0.01), the delta = 0 pressure noise lost its growth with
    #: depth, and the crest over a box sharpened less (skewness 0.37 vs 0.32 without
    #: the box, 0.42 vs 0.25 at 0.01).  Wave scenes that travel far set it lower.
    alpha: float = 0.01
    delta: float = 0.1
    diffusion: str = "fourtakas"
    scheme: str = "symplectic"
    damping_length: float = 0.0
    damping_beta: float = 10.0
    wall_height: Optional[float] = None
    #: fluid fills 0 < x < fluid_length (default: the whole tank); a shorter
    #: column makes a dam break with the resting piston as the gate-side wall
    fluid_length: Optional[float] = None
    boundary_layers: int = 3
    output_dt: float = 0.02
    #: still water relaxes for settle_time before t = 0 with the piston at rest, in
    #: three phases: velocities relaxed at settle_beta, then free (no relaxation) for
    #: settle_free_fraction of the time, then relaxed again.  The free middle is what
    #: settles the packing: the relaxation slows the particles' rearrangement as much
    #: as their noise (creep speed ~ force / beta), so a settle relaxed throughout ends
    #: mid-rearrangement and the motion goes on after it; the last phase takes out the
    #: kinetic energy the rearrangement left.  Measured mean displacement over the
    #: second after the settle (docs/sph-physics.md): 0.6 x 0.2 m tank 0.096 dp with
    #: 2 s relaxed throughout, 0.041 dp with 1 + 3 + 1 s; 2 x 0.4 m tank 0.41 dp, 0.087
    #: dp and 0.061 dp with 1 + 6 + 1 s (deeper water rearranges for longer)
    settle_time: float = 8.0
    settle_free_fraction: float = 0.75
    #: velocity relaxation rate (1/s) of the relaxed phases: sound and sloshing die out
    #: (e^-5 over 1 s)
    settle_beta: float = 5.0
    #: fluid particles start this fraction of dp off the lattice (seeded, the same
    #: every build).  A square lattice under load is an unstable equilibrium that
    #: round-off tips over 0.5-1 s into a run, from the bottom up, later in deeper
    #: water; the jitter tips it at once, at the start of the settle
    lattice_jitter: float = 0.1
    #: the starting lattice: "square" (spacing dp) or "hexagonal".  Hexagonal was
    #: tried and kept off: its rows do not fit the square wall layers, and still water
    #: moved 0.72 dp in a second on the 0.6 x 0.2 m tank, most of it at the end walls
    packing: str = "square"
    gravity: float = 9.81
    rho0: float = 1000.0
    gamma: float = 7.0
    #: |rho/rho0 - 1| beyond this is divergence
    max_density_ratio: float = 0.2
    #: dt below this fraction of the initial dt is divergence
    min_dt_fraction: float = 1e-3
    #: the piston may move this far (m) either way from rest; sizes the grid
    piston_travel: float = 0.25
    #: rebuild the neighbour cells / reorder particles every this many steps
    sort_every: int = 1

    def __post_init__(self):
        def need(cond, name, msg):
            if not cond:
                raise ValueError(f"SPHConfig.{name}: {msg} (got {getattr(self, name)!r})")

        for name in ("length", "depth", "dp"):
            v = getattr(self, name)
            need(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, name, "must be a positive finite number")
        need(self.dp <= self.depth / 10, "dp", f"must be at most depth/10 = {self.depth / 10:g} m")
        need(self.length >= 10 * self.dp, "length", "must be at least 10 dp")
        need(0 < self.cfl <= 1, "cfl", "must be in (0, 1]")
        need(0.5 <= self.coefh <= 3.0, "coefh", "must be in [0.5, 3]")
        need(self.coefsound >= 1, "coefsound", "must be >= 1")
        need(self.alpha >= 0, "alpha", "must be >= 0")
        need(self.delta >= 0, "delta", "must be >= 0 (0 switches density diffusion off)")
        need(self.diffusion in DIFFUSION_VARIANTS, "diffusion", f"must be one of {DIFFUSION_VARIANTS}")
        need(self.packing in PACKINGS, "packing", f"must be one of {PACKINGS}")
        need(self.scheme in SCHEMES, "scheme", f"must be one of {SCHEMES}")
        need(0 <= self.damping_length < self.length, "damping_length", f"must be in [0, length = {self.length:g})")
        need(self.damping_beta >= 0, "damping_beta", "must be >= 0")
        need(self.boundary_layers >= 1, "boundary_layers", "must be >= 1")
        need(self.output_dt > 0, "output_dt", "must be > 0")
        need(self.settle_time >= 0, "settle_time", "must be >= 0")
        need(self.settle_beta >= 0, "settle_beta", "must be >= 0")
        need(0 <= self.settle_free_fraction < 1, "settle_free_fraction", "must be in [0, 1)")
        need(0 <= self.lattice_jitter <= 0.25, "lattice_jitter", "must be in [0, 0.25] (a fraction of dp)")
        need(self.piston_travel > 0, "piston_travel", "must be > 0")
        need(self.sort_every >= 1, "sort_every", "must be >= 1")
        if self.fluid_length is not None:
            need(10 * self.dp <= self.fluid_length <= self.length, "fluid_length", "must be in [10 dp, length]")
        if self.wall_height is not None:
            need(self.wall_height >= self.depth, "wall_height", "must be >= depth")
        if self.obstacle is not None:
            o = self.obstacle
            if not (o.length > 0 and 0 < o.height < self.depth):
                raise ValueError(f"SPHConfig.obstacle: length must be > 0 and 0 < height < depth, got {o}")
            if not (0 < o.x0 and o.x1 < self.length - self.damping_length):
                raise ValueError(
                    f"SPHConfig.obstacle: must lie inside the tank before the damping zone "
                    f"(0, {self.length - self.damping_length:g}) m, got x0={o.x0}, x1={o.x1}")
        for p in self.probes:
            if not (0 < p.x < self.length - self.damping_length):
                raise ValueError(
                    f"SPHConfig.probes: probe {p.name!r} at x = {p.x} m is outside the undamped tank "
                    f"(0, {self.length - self.damping_length:g}) m")
            if p.kind == "pressure" and not (0 <= p.z <= self.top):
                raise ValueError(f"SPHConfig.probes: pressure probe {p.name!r} z = {p.z} m outside [0, {self.top:g}]")

    # --- derived quantities --------------------------------------------------
    @property
    def h(self) -> float:
        """Smoothing length, 2-D convention of the paper's solver: coefh*sqrt(2)*dp."""
        return self.coefh * math.sqrt(2.0) * self.dp

    @property
    def c0(self) -> float:
        return self.coefsound * math.sqrt(self.gravity * self.depth)

    @property
    def B(self) -> float:
        return self.c0 ** 2 * self.rho0 / self.gamma

    @property
    def top(self) -> float:
        """Height of the side walls (and the domain's ceiling)."""
        return self.wall_height if self.wall_height is not None else 1.5 * self.depth + 4 * self.dp

    def settle_phases(self) -> list[tuple[float, float]]:
        """(duration s, velocity relaxation rate 1/s) of the settle's three phases."""
        free = self.settle_free_fraction * self.settle_time
        relaxed = 0.5 * (self.settle_time - free)
        return [(relaxed, self.settle_beta), (free, 0.0), (relaxed, self.settle_beta)]

    def to_dict(self) -> dict:
        d = asdict(self)
        d["probes"] = [p.as_dict() for p in self.probes]
        return d
