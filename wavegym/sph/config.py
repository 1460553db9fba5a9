"""Everything the SPH tank needs to know, validated before any particle exists."""
from __future__ import annotations

import math
from dataclasses import dataclass, asdict
from typing import Optional

from .. import numerics

#: the CPU keeps a neighbour list (``neighbour_skin``) only in tanks of fewer particles than this: measured
#: on 2 cores, the list made steps 20-35 % faster at 2.5-26 k particles and none faster at 52 k
#: (docs/notes/env-step-speed.md)
CPU_LIST_BELOW = 32768
from ..bodies import Obstacle
from ..numerics import DIFFUSION_VARIANTS, default
from ..probes import Probe
from ..theory import G, RHO_WATER

__all__ = ["DIFFUSION_VARIANTS", "Obstacle", "SPHConfig"]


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
    # the scene's [numerics] keys: defaults, bounds and meaning in wavegym.numerics.FIELDS
    coefh: float = default("coefh")
    coefsound: float = default("coefsound")
    cfl: float = default("cfl")
    alpha: float = default("alpha")
    delta: float = default("delta")
    diffusion: str = default("diffusion")
    damping_length: float = default("damping_length")
    damping_beta: float = default("damping_beta")
    wall_height: Optional[float] = None
    #: fluid fills 0 < x < fluid_length (default: the whole tank); a shorter
    #: column makes a dam break with the resting piston as the gate-side wall
    fluid_length: Optional[float] = None
    boundary_layers: int = 3
    output_dt: float = 0.02
    #: still water relaxes for settle_time before t = 0 with the piston at rest, in
    #: three phases (settle_phases): velocities relaxed at settle_beta, then free for
    #: settle_free_fraction of the time, then relaxed again
    settle_time: float = default("settle_time")
    settle_free_fraction: float = default("settle_free_fraction")
    settle_coefsound: float = default("settle_coefsound")
    #: velocity relaxation rate (1/s) of the relaxed phases: sound and sloshing die out
    #: (e^-5 over 1 s)
    settle_beta: float = 5.0
    lattice_jitter: float = default("lattice_jitter")
    gravity: float = G
    rho0: float = RHO_WATER
    gamma: float = 7.0
    #: |rho/rho0 - 1| beyond this is divergence
    max_density_ratio: float = 0.2
    #: dt below this fraction of the initial dt is divergence
    min_dt_fraction: float = 1e-3
    #: the piston may move this far (m) either way from rest; sizes the grid
    piston_travel: float = 0.25
    #: the CPU's pair loop lists each particle's neighbours out to (2 + neighbour_skin) h and keeps the
    #: list (and the sort) while no particle can have moved neighbour_skin h / 2: the same pairs, fewer
    #: searches.  0: no list.  Not used in tanks of CPU_LIST_BELOW particles or more
    neighbour_skin: float = 0.1
    #: a coupled window's generation zone [0, relaxation_length] behind the piston (0: none): fluid
    #: velocities relaxed toward targets the tank's ``relaxation_source`` gives, at up to
    #: relaxation_rate (1/s), refreshed every relaxation_refresh s (wavegym.models.coupled)
    relaxation_length: float = 0.0
    relaxation_rate: float = 0.0
    relaxation_refresh: float = 0.005
    laminar_nu: float = default("laminar_nu")
    velocity_filter: float = default("velocity_filter")
    settle_coefh: float = default("settle_coefh")

    def __post_init__(self):
        def need(cond, name, msg):
            if not cond:
                raise ValueError(f"SPHConfig.{name}: {msg} (got {getattr(self, name)!r})")

        for name in ("length", "depth"):
            v = getattr(self, name)
            need(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, name, "must be a positive finite number")
        for f in numerics.FIELDS:
            problem = f.problem(getattr(self, f.name))
            if problem is not None:
                raise ValueError(f"SPHConfig.{f.name}: {problem}")
        problem = numerics.dp_problem(self.dp, self.depth)
        if problem is not None:
            raise ValueError(f"SPHConfig.dp: {problem}")
        need(self.length >= 10 * self.dp, "length", "must be at least 10 dp")
        need(self.damping_length < self.length, "damping_length", f"must be shorter than length = {self.length:g}")
        need(self.boundary_layers >= 1, "boundary_layers", "must be >= 1")
        need(self.output_dt > 0, "output_dt", "must be > 0")
        need(self.settle_beta >= 0, "settle_beta", "must be >= 0")
        need(self.piston_travel > 0, "piston_travel", "must be > 0")
        need(0 <= self.neighbour_skin <= 1, "neighbour_skin", "must be in [0, 1] (a fraction of h)")
        need(self.relaxation_length >= 0 and self.relaxation_rate >= 0 and self.relaxation_refresh > 0,
             "relaxation_length", "relaxation_length and relaxation_rate must be >= 0, relaxation_refresh > 0")
        need(self.relaxation_length + self.damping_length < self.length, "relaxation_length",
             f"the generation zone and the damping zone ({self.damping_length:g} m) must leave water between "
             f"them in the {self.length:g} m tank")
        if self.laminar_nu > 0:
            # the time-step loop has no viscous limit (0.125 h^2 / nu): refuse a viscosity that would need one
            need(0.125 * self.h ** 2 / self.laminar_nu >= self.cfl * self.h / self.c0, "laminar_nu",
                 f"needs a time step below 0.125 h^2 / nu = {0.125 * self.h ** 2 / self.laminar_nu:.3g} s, shorter "
                 f"than cfl h / c0 = {self.cfl * self.h / self.c0:.3g} s; the solver's limits do not include it")
        need(self.settle_coefh == 0 or 0.5 <= self.settle_coefh <= self.coefh, "settle_coefh",
             f"must be 0 (the run's coefh) or in [0.5, coefh = {self.coefh:g}] (the neighbour grid is the run's)")
        if self.fluid_length is not None:
            need(10 * self.dp <= self.fluid_length <= self.length, "fluid_length", "must be in [10 dp, length]")
        if self.wall_height is not None:
            need(self.wall_height >= self.depth, "wall_height", "must be >= depth")
        if self.obstacle is not None:
            o = self.obstacle
            if not (o.length > 0 and 0 < o.height < self.depth):
                raise ValueError(f"SPHConfig.obstacle: length must be > 0 and 0 < height < depth, got {o}")
            if not (self.relaxation_length < o.x0 and 0 < o.x0 and o.x1 < self.length - self.damping_length):
                raise ValueError(
                    f"SPHConfig.obstacle: must lie inside the tank between the generation and damping zones "
                    f"({self.relaxation_length:g}, {self.length - self.damping_length:g}) m, got x0={o.x0}, x1={o.x1}")
        for p in self.probes:
            if p.x < self.relaxation_length:
                raise ValueError(f"SPHConfig.probes: probe {p.name!r} at x = {p.x} m is inside the generation zone "
                                 f"[0, {self.relaxation_length:g}] m")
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
    def settle_h(self) -> float:
        """Smoothing length of the settle (``settle_coefh``; the run's h where it is 0)."""
        return (self.settle_coefh or self.coefh) * math.sqrt(2.0) * self.dp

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

    @property
    def settle_c0(self) -> float:
        """Sound speed of the settle's first two phases (at most c0)."""
        return min(self.c0, self.settle_coefsound * math.sqrt(self.gravity * self.depth))

    @property
    def settle_run_time(self) -> float:
        """The settle as seconds of steps at c0: the first two phases, run at settle_c0, take
        steps settle_c0 / c0 times as many per second (the planner's cost)."""
        (t1, _), (t2, _), (t3, _) = self.settle_phases()
        return ((t1 + t2) * self.settle_c0 / self.c0 + t3) * self.h / self.settle_h

    def settle_phases(self) -> list[tuple[float, float]]:
        """(duration s, velocity relaxation rate 1/s) of the settle's three phases."""
        free = self.settle_free_fraction * self.settle_time
        relaxed = 0.5 * (self.settle_time - free)
        return [(relaxed, self.settle_beta), (free, 0.0), (relaxed, self.settle_beta)]

    def to_dict(self) -> dict:
        d = asdict(self)
        d["probes"] = [p.as_dict() for p in self.probes]
        return d
