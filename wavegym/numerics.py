"""The SPH numerics a scene may pin, declared once: name, bounds or choices, default, meaning,
and the named presets a scene starts from.

The scene reader (``[numerics]``, :mod:`wavegym.scene`), the planner and
:class:`~wavegym.sph.config.SPHConfig` all take their keys, ranges, defaults
and error wording from :data:`FIELDS`, so a range changed here changes
everywhere.  A scene's values are its :data:`PRESETS` entry (``DEFAULT_PRESET``
unless it names one) with its own keys on top; ``SPHConfig`` built without a
scene takes the fields' defaults (the ``plain`` preset).  The module imports
nothing of wavegym: it sits below the scene and the solver alike.
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Any, Optional

DIFFUSION_VARIANTS = ("molteni", "fourtakas", "none")

#: the fewest particles over the still-water depth the SPH tank accepts
MIN_DEPTH_PER_DP = 10.0


def max_dp(depth: float) -> float:
    """The coarsest particle spacing the SPH tank accepts for water ``depth`` deep (m)."""
    return depth / MIN_DEPTH_PER_DP


def dp_problem(dp: float, depth: float) -> Optional[str]:
    """Why ``dp`` is too coarse for ``depth`` (the rest of a sentence naming dp), or None."""
    if dp > max_dp(depth):
        return (f"must be at most depth/{MIN_DEPTH_PER_DP:g} = {max_dp(depth):g} m "
                f"({MIN_DEPTH_PER_DP:g} particles over the depth), got {dp:g}")
    return None


def number_problem(value, gt=None, ge=None, lt=None, le=None) -> Optional[str]:
    """What keeps ``value`` from being a finite number within the bounds, worded for an error
    after the key's name (``must be >= 0.5, got 0.1``), or None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"must be a number, got {type(value).__name__} {value!r}"
    v = float(value)
    if not math.isfinite(v):
        return f"must be finite, got {v!r}"
    for bound, ok, word in ((gt, lambda: v > gt, ">"), (ge, lambda: v >= ge, ">="),
                            (lt, lambda: v < lt, "<"), (le, lambda: v <= le, "<=")):
        if bound is not None and not ok():
            return f"must be {word} {bound:g}, got {v:g}"
    return None


def string_problem(value, choices: Optional[tuple[str, ...]] = None) -> Optional[str]:
    """What keeps ``value`` from being one of ``choices`` (any string when None), or None."""
    if not isinstance(value, str):
        return f"must be a string, got {type(value).__name__} {value!r}"
    if choices is not None and value not in choices:
        close = difflib.get_close_matches(value, choices, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return f"must be one of {', '.join(map(repr, choices))}, got {value!r}{hint}"
    return None


@dataclass(frozen=True)
class Field:
    """One numerics key: a number within bounds, or one of ``choices``."""

    name: str
    #: SPHConfig's value when the scene leaves the key out (None: the planner chooses)
    default: Any
    doc: str
    gt: Optional[float] = None
    ge: Optional[float] = None
    lt: Optional[float] = None
    le: Optional[float] = None
    choices: Optional[tuple[str, ...]] = None
    #: the planner reads it and sets SPHConfig's value itself (dp, damping_length)
    planned: bool = False

    @property
    def bounds(self) -> dict:
        return {k: getattr(self, k) for k in ("gt", "ge", "lt", "le") if getattr(self, k) is not None}

    def problem(self, value) -> Optional[str]:
        """What is wrong with ``value`` for this key (``must be >= 0.5, got 0.1``), or None."""
        if self.choices is not None:
            return string_problem(value, self.choices)
        return number_problem(value, **self.bounds)


FIELDS: tuple[Field, ...] = (
    Field("dp", None, "particle spacing (m); None: the planner's, from the wave height, depth and distance",
          gt=0, planned=True),
    Field("coefh", 1.2, "smoothing length h = coefh sqrt(2) dp (2-D convention of the reference solver)",
          ge=0.5, le=3.0),
    Field("coefsound", 20.0, "speed of sound c0 = coefsound sqrt(g depth)", ge=1.0),
    Field("cfl", 0.25, "time step dt = cfl h / c0 (the solver adapts it)", gt=0, le=1.0),
    # Monaghan's viscosity damps a wave like nu = alpha h c0 / 8 (a T = 0.9 s wave at dp 1 cm
    # loses 15 % of its Biesel height by 2 L at 0.01, 7.5 % at 0.002), but at 0.002 still
    # water keeps moving more (0.15 dp in the last second, 0.096 at 0.01) and the crest over
    # a box sharpens less: scenes whose waves travel far set it lower
    Field("alpha", 0.01, "Monaghan artificial viscosity", ge=0),
    Field("delta", 0.1, "density diffusion coefficient (0 switches it off)", ge=0),
    Field("diffusion", "fourtakas", "density diffusion term", choices=DIFFUSION_VARIANTS),
    Field("damping_length", 0.0, "length (m) of the damping zone at the far end; None: the planner's "
          "(one local wavelength)", ge=0, planned=True),
    Field("damping_beta", 10.0, "damping zone strength (1/s): velocities scaled by 1 - dt beta ((x - x0)/L)^2",
          ge=0),
    # the free middle phase settles the packing: the relaxation slows the particles'
    # rearrangement as much as their noise (creep speed ~ force / beta), so a settle
    # relaxed throughout ends mid-rearrangement and the motion goes on after it; the
    # last phase takes out the kinetic energy the rearrangement left.  Measured mean
    # displacement over the second after the settle (docs/sph-physics.md): 0.6 x 0.2 m
    # tank 0.096 dp with 2 s relaxed throughout, 0.041 dp with 1 + 3 + 1 s; 2 x 0.4 m
    # tank 0.41 dp, 0.087 dp and 0.061 dp with 1 + 6 + 1 s (deeper water rearranges longer)
    Field("settle_time", 8.0, "still water relaxes this long (s) before t = 0, the piston at rest: "
          "relaxed, free, relaxed", ge=0),
    Field("settle_free_fraction", 0.75, "fraction of the settle without velocity relaxation (the middle phase)",
          ge=0, lt=1),
    # the settle seeks the packing, not the acoustics: the sound speed only sets how fast
    # pressure evens out (h / c, hundredths of a second), so the first two phases run at a
    # lower sound speed with time steps as many times longer; the densities are then mapped
    # onto c0's equation of state at equal pressure and the last phase settles at c0.  The
    # packing keeps the settle's compression (gh / c^2): coefsound 20 settled at 10 leaves
    # the 0.6 x 0.2 m tank 0.029 dp of motion (0.024 at 20), bottom +0.89 % (+0.87 %), the
    # 2 x 0.4 m tank 0.047 dp (0.048-0.061); settled at 6.7 the bottom reads +1.46 % with
    # four times the noise, at 5 (coefsound 10 halved) +3.1 % (docs/notes/settle.md)
    Field("settle_coefsound", 10.0, "sound speed of the settle's first two phases, c = settle_coefsound "
          "sqrt(g depth), at most the run's c0 (fewer steps where coefsound is higher)", ge=1.0),
    # a square lattice under load is an unstable equilibrium that round-off tips over
    # 0.5-1 s into a run, from the bottom up, later in deeper water; the jitter tips it
    # at once, at the start of the settle
    Field("lattice_jitter", 0.1, "fluid particles start this fraction of dp off the lattice (seeded)",
          ge=0, le=0.25),
    # a wave under a viscosity nu loses ~4 pi nu k / cg of its amplitude per wavelength: water's
    # 1e-6 m^2/s costs a T = 1.15 s, h = 0.4 m wave 0.04 %, alpha = 0.01's nu = alpha h c0 / 8 ~ 9 %
    Field("laminar_nu", 0.0, "laminar kinematic viscosity (m^2/s) of the momentum equation (Lo & Shao), "
          "beside or instead of alpha; 0 switches it off", ge=0),
    # a viscosity damps a mode at nu k^2, so what takes the particle-scale motion down takes the wave's
    # (kh)^2 of it; the filter's R(R(v)) goes as (kh)^4, (kh)^3 where the surface or the bed cuts the
    # support (docs/notes/velocity-filter.md, velocity-filter-surface.md)
    Field("velocity_filter", 0.0, "rate (1/s) at which a fourth-order velocity filter takes out the finest "
          "mode of the packing: v -= rate dt R(R(v)) each step, R(v) a particle's least-squares fit of its "
          "fluid neighbours' velocities by 1, x, z, x^2 - z^2, x z less its own (exact for linear fields and "
          "harmonic ones to second order: a wave's flow); 0 switches it off", ge=0),
    # still water settled at coefh 1.5 keeps moving 0.2 dp a second and more after the settle; settled
    # at 1.2 and run at 1.5 it moves 0.12-0.15 dp, and its pressures are within 2 % of hydrostatic
    # (docs/notes/training-numerics.md)
    Field("settle_coefh", 0.0, "smoothing length coefficient of the settle, at most coefh (0: the run's coefh)",
          ge=0),
)

BY_NAME: dict[str, Field] = {f.name: f for f in FIELDS}

# --- presets ----------------------------------------------------------------------------
#: named sets of numerics: a scene's ``[numerics] preset`` picks one (DEFAULT_PRESET when it names
#: none), its own keys go on top, and a key the preset leaves out takes the field's default above
PRESETS: dict[str, dict] = {
    # the numerics the project validates waves with (docs/notes/velocity-filter.md, docs/validation.md):
    # the paper's Table 3 kernel, Symplectic scheme (the solver's only one), CFL, sound speed and
    # delta-SPH, with coefh 1.5 settled at 1.2, the fourth-order velocity filter at 30/s, water's
    # laminar viscosity instead of the artificial one, and Fourtakas diffusion.  A Kobe wave (A = 33 mm,
    # dp 20 mm) loses 0.53 % of its height per wavelength with them, 5.5 % with coefh 1.2 and alpha 1e-4;
    # still water's bottom within 0.5 %
    "wave": dict(coefh=1.5, settle_coefh=1.2, velocity_filter=30.0, coefsound=20.0, cfl=0.3, alpha=0.0,
                 laminar_nu=1e-6, delta=0.1, diffusion="fourtakas"),
    # the reference paper's DualSPHysics 4.0 set (its Table 3): Wendland, symplectic, alpha 1e-4,
    # coefsound 20, coefh 2, CFL 0.3, delta-SPH 0.1 (Molteni-Colagrossi's, the only one 4.0 had)
    "paper": dict(coefh=2.0, settle_coefh=0.0, velocity_filter=0.0, coefsound=20.0, cfl=0.3, alpha=1e-4,
                  laminar_nu=0.0, delta=0.1, diffusion="molteni"),
    # the solver's field defaults alone: the fewest neighbours (coefh 1.2) and alpha 0.01, which costs
    # a wave several per cent of its height per wavelength; cheap tanks for tests and still water
    "plain": {},
}
DEFAULT_PRESET = "wave"
PRESET_NAMES: tuple[str, ...] = tuple(PRESETS)

for _name, _values in PRESETS.items():  # a preset is checked like a scene's table when the module loads
    for _key, _v in _values.items():
        assert _key in BY_NAME and not BY_NAME[_key].planned and BY_NAME[_key].problem(_v) is None, (_name, _key)


def preset_problem(name) -> Optional[str]:
    """What keeps ``name`` from naming a preset (with a did-you-mean), or None."""
    return string_problem(name, PRESET_NAMES)


def preset_value(preset: str, name: str):
    """The value of numerics key ``name`` under ``preset`` (the field's default where it sets none)."""
    return PRESETS[preset].get(name, BY_NAME[name].default)


#: the keys of a scene's [numerics] table: the preset, then the fields in schema order
KEYS: tuple[str, ...] = ("preset", *BY_NAME)


def default(name: str):
    """SPHConfig's value of numerics key ``name`` when it is built without a scene (the field's default:
    a scene's value comes from its preset, :func:`preset_value`)."""
    return BY_NAME[name].default


def parse_numerics(text: str) -> tuple:
    """``"coefh=1.2,diffusion=fourtakas"`` -> sorted ((key, value), ...); numbers as floats.

    The form of ``--numerics`` and of a validation case's numerics.  Keys and ranges are checked
    by the scene reader when the scene is built (``scene.with_numerics``); here only the shape
    ``key=value`` is.
    """
    out = {}
    for item in (t.strip() for t in text.split(",")):
        if not item:
            continue
        key, eq, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or not key or not value:
            raise ValueError(f"expected key=value, got {item!r}")
        if key in out:
            raise ValueError(f"{key!r} given twice")
        try:
            out[key] = float(value)
        except ValueError:
            out[key] = value
    if not out:
        raise ValueError(f"expected key=value[,key=value...], got {text!r}")
    return tuple(sorted(out.items()))
