"""What every SPH kernel reads and writes, declared once for both backends.

The kernels take their arrays and constants as the named tuples below rather
than as long positional lists; Numba types a named tuple of arrays and scalars
in CPU ``njit``/``prange`` code and in CUDA kernels alike, so both backends pass
the same tuples.  A new term of the numerics (a boundary condition, a filter)
adds its fields here and its lines in
:mod:`wavegym.sph.stages`.
"""
from __future__ import annotations

from typing import NamedTuple

#: particle kinds (the ``kind`` array, int8): fluid, fixed wall, piston
FLUID, WALL, PISTON = 0, 1, 2

#: density diffusion variants (``Constants.diffusion``)
NO_DIFFUSION, MOLTENI, FOURTAKAS = 0, 1, 2
DIFFUSION_CODES = {"none": NO_DIFFUSION, "molteni": MOLTENI, "fourtakas": FOURTAKAS}


class Particles(NamedTuple):
    """The particle state a pair loop reads, sorted by cell.

    p_rho = P/rho, csound and inv_rho = 1/rho are per-particle values of the
    equation of state, evaluated once per force evaluation rather than per pair.
    """

    x: object
    z: object
    u: object
    w: object
    rho: object
    p_rho: object
    csound: object
    inv_rho: object
    kind: object


class Rates(NamedTuple):
    """What a force evaluation writes: accelerations, density rate, the viscous rate bound for dt."""

    ax: object
    az: object
    drho: object
    visc_max: object


class Start(NamedTuple):
    """The state at the start of a Symplectic step, kept by the predictor for the corrector."""

    x: object
    z: object
    u: object
    w: object
    rho: object


class Grid(NamedTuple):
    """Square cells of side ``1/inv_cell``, ``ncx`` by ``ncz`` from (xmin, zmin); the
    particles of cell ``cx * ncz + cz`` are ``cell_start[c]:cell_start[c + 1]``.
    A particle's neighbours lie within ``reach`` cells either way."""

    cell_start: object
    xmin: float
    zmin: float
    inv_cell: float
    ncx: int
    ncz: int
    reach: int


class Constants(NamedTuple):
    """Particle mass, kernel and fluid constants, the Eq. (7) viscosity and the diffusion."""

    mass: float
    h: float
    alpha_d: float
    rho0: float
    c0: float
    B: float
    gamma: float
    alpha: float
    delta: float
    diffusion: int
    g: float
    #: laminar kinematic viscosity (m^2/s) of the momentum equation, 0: none
    nu: float = 0.0


class Step(NamedTuple):
    """One integration stage: its time increment, the piston's move and velocity over
    it, and the sponge (velocities scaled by 1 - dt beta s^2 on damp_x0 < x < damp_x1)."""

    dt: float
    piston_dx: float
    piston_u: float
    damp_x0: float
    damp_x1: float
    beta: float


class Relaxation(NamedTuple):
    """The generation zone of a coupled window (:class:`~wavegym.sph.config.SPHConfig`'s
    relaxation_length): fluid velocities on x < x1 relaxed toward the target u[pid], w[pid]
    (indexed by particle id, so the sort by cell leaves them in place) at the rate
    rate * beta(s), s = (x1 - x) / x1 (1 at the piston's rest face, 0 at the zone's inner edge)."""

    u: object
    w: object
    x1: float
    rate: float
    dt: float


class VelocityFilter(NamedTuple):
    """The velocity filter (``SPHConfig.velocity_filter``): per fluid particle the first column
    (c0 .. c4) of the inverse moment matrix of its least-squares fit over the fluid neighbours by
    1, x, z, x^2 - z^2, x z (positions in units of h), and the fit's residual (ru, rw) = fit - velocity;
    ``elapsed[0]`` the time since it last ran; it runs every few steps (stepping.filter_due) with
    ``eps`` = rate x that time, the fraction of the finest mode it takes out (rate 0: off)."""

    c0: object
    c1: object
    c2: object
    c3: object
    c4: object
    ru: object
    rw: object
    elapsed: object
    rate: float
    eps: float
