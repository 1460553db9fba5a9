"""Scenes: what is physically in the tank, read from TOML and validated.

A scene says what is there (tank, piston, probes, an optional box obstacle),
which waves to make and, optionally, numerics the SPH tier should use.  It
does not say how to model it: that is the planner's job (:mod:`wavegym.plan`).
The schema is documented in ``docs/scenes.md``.

Every key is checked when the file is loaded; an error names the file and the
key (``configs/x.toml: [piston].stroke_limit must be > 0, got -1``).  Unknown
keys and tables are errors, not ignored, so a typo never silently falls back
to a default.

``load_scene()`` with no argument gives the embedded default scene, which
exists in every install; ``load_scene("training")`` resolves a scene shipped
in the project's ``configs/`` folder; anything that looks like a path is read
as a file.
"""
from __future__ import annotations

import dataclasses
import difflib
import importlib.resources
import math
import os
import re
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Optional, Union

from . import numerics as schema
from .bodies import Obstacle
from .errors import SceneError
from .motion import DEFAULT_RAMP_PERIODS, RegularMotion, SpectrumMotion, StillPiston
from .probes import KINDS, PRESSURE, Probe
from .records import read_record

WAVE_TYPES = ("regular", "spectrum", "record", "none")
SPECTRA = ("jonswap", "pm", "pierson-moskowitz")
RECORD_UNITS = ("m", "mm")

DEFAULT_OUTPUT_DT = 0.02
DEFAULT_STEADY_CYCLES = 10
#: how long a scene without waves runs when [output].duration is not given (s)
DEFAULT_STILL_DURATION = 2.0

EMBEDDED_NAME = "default"

#: The scene ``wavegym run`` uses when no scene is named: the shipped training scene
#: (configs/training.toml, package data of every install) under this name and description.  It is
#: sized to run end to end with SPH in minutes on 2 CPU cores (about 4,500 particles at dp = 2 cm,
#: about 11 s of waves); what it measures at its gauge is in the README.
DEFAULT_SOURCE_SCENE = "training"
EMBEDDED_DESCRIPTION = "Compact demo tank: 0.3 m deep, 1 s waves, gauge two wavelengths from the piston"


# --- the scene's parts -------------------------------------------------------------
@dataclass(frozen=True)
class Tank:
    """A flume of ``length`` (m, from the piston's rest face) with still water ``depth`` (m).

    ``far_wall_reflections``: the scene asks for the wave reflected by the far
    wall, so the planner must simulate the whole tank instead of cutting it
    behind the last probe and absorbing the rest.
    """

    length: float
    depth: float
    far_wall_reflections: bool = False


@dataclass(frozen=True)
class Piston:
    """What the wave maker can do.

    ``stroke_limit`` is the largest displacement from the rest position either
    way (m), i.e. half the full stroke; ``velocity_limit`` (m/s) and
    ``acceleration_limit`` (m/s^2) bound the actuator.
    """

    stroke_limit: float
    velocity_limit: float
    acceleration_limit: float


@dataclass(frozen=True)
class RegularWaves:
    """Sinusoidal piston motion of ``amplitude`` (m, half stroke) and ``period`` (s),
    faded in over ``ramp_time`` (s)."""

    period: float
    amplitude: float
    ramp_time: float
    phase: float = 0.0
    type: str = field(default="regular", init=False)


@dataclass(frozen=True)
class SpectrumWaves:
    """Irregular waves of a target significant height ``hs`` (m) and peak period ``tp`` (s)."""

    spectrum: str
    hs: float
    tp: float
    gamma: float
    seed: int
    ramp_time: float
    type: str = field(default="spectrum", init=False)


@dataclass(frozen=True)
class RecordWaves:
    """A measured piston record: columns of time (s) and position (``units``) in a text file."""

    file: Path
    units: str = "m"
    time_column: int = 0
    position_column: int = 1
    type: str = field(default="record", init=False)


@dataclass(frozen=True)
class NoWaves:
    """Piston at rest: still water (hydrostatic checks)."""

    type: str = field(default="none", init=False)


Waves = Union[RegularWaves, SpectrumWaves, RecordWaves, NoWaves]


@dataclass(frozen=True)
class Output:
    """Probe sampling interval ``dt`` (s), how many steady wave cycles to record,
    and an optional fixed ``duration`` (s) that replaces the planner's rule."""

    dt: float = DEFAULT_OUTPUT_DT
    steady_cycles: int = DEFAULT_STEADY_CYCLES
    duration: Optional[float] = None


def _preset_name(self) -> str:
    """The preset the scene's numerics start from (the default preset when it names none)."""
    return self.preset if self.preset is not None else schema.DEFAULT_PRESET


def _value(self, name: str):
    """The value of a numerics key the solver takes as it is: the scene's, else its preset's."""
    pinned = getattr(self, name)
    if pinned is not None:
        return pinned
    value = schema.preset_value(self.preset_name, name)
    if name == "settle_coefh" and value > self.value("coefh"):
        return 0.0  # a preset's settle at a smaller smoothing length than the scene's own coefh: the run's
    return value


def _pinned(self) -> dict:
    """The keys the scene sets itself on top of its preset."""
    return {f.name: getattr(self, f.name) for f in schema.FIELDS if getattr(self, f.name) is not None}


def _sph_overrides(self) -> dict:
    """Every key SPHConfig takes as it is, as the scene's preset and own keys give it (dp and
    damping_length go through the planner)."""
    return {f.name: self.value(f.name) for f in schema.FIELDS if not f.planned}


def _numerics_dict(self) -> dict:
    """What a record says of the numerics: the preset, the keys set on top of it, every value that ran."""
    return {"preset": self.preset_name, "pinned": self.pinned(), "values": self.sph_overrides()}


#: SPH numerics the scene asks for, one field per key of :data:`wavegym.numerics.FIELDS` plus the preset
#: they start from; ``None`` leaves a key to the preset (or, for dp and damping_length, to the planner)
Numerics = dataclasses.make_dataclass(
    "Numerics", [("preset", Optional[str], None)]
    + [(f.name, Optional[str if f.choices else float], None) for f in schema.FIELDS],
    frozen=True, namespace={"sph_overrides": _sph_overrides, "value": _value, "pinned": _pinned,
                            "preset_name": property(_preset_name), "as_record": _numerics_dict,
                            "__module__": __name__,
                            "__doc__": "The SPH numerics a scene asks for: a preset (wavegym.numerics.PRESETS) "
                                       "and keys on top of it (wavegym.numerics.FIELDS); None leaves a key to "
                                       "the preset, or dp and damping_length to the planner."})


@dataclass(frozen=True)
class WaveCharacter:
    """The one wave the planner sizes the model for: period T (s) and height H (m)."""

    period: float
    height: float
    note: str


@dataclass(frozen=True)
class Scene:
    name: str
    description: str
    tank: Tank
    piston: Piston
    probes: tuple[Probe, ...]
    waves: Waves
    obstacle: Optional[Obstacle] = None
    output: Output = Output()
    numerics: Numerics = Numerics()
    #: where it was read from ("<embedded default>" for the built-in scene)
    source: str = ""

    @property
    def depth(self) -> float:
        return self.tank.depth

    @property
    def ramp_time(self) -> float:
        """Time the piston takes to reach full amplitude (s); 0 for records and still water."""
        return float(getattr(self.waves, "ramp_time", 0.0))

    def motion(self):
        """Build the piston's motion source (anything with position(t) and velocity(t))."""
        w = self.waves
        if isinstance(w, NoWaves):
            return StillPiston()
        if isinstance(w, RegularWaves):
            return RegularMotion(w.period, w.amplitude, ramp_time=w.ramp_time, phase=w.phase)
        if isinstance(w, SpectrumWaves):
            return SpectrumMotion(hs=w.hs, tp=w.tp, depth=self.tank.depth, spectrum=w.spectrum, gamma=w.gamma,
                                  seed=w.seed, ramp_time=w.ramp_time)
        if isinstance(w, RecordWaves):
            try:
                return read_record(
                    w.file, time_col=w.time_column, position_col=w.position_column, units=w.units,
                    stroke_limit=self.piston.stroke_limit, velocity_limit=self.piston.velocity_limit,
                    clip=False)
            except SceneError as e:
                raise SceneError(f"{self.source}: [waves].file: {e}") from e
        raise AssertionError(f"unhandled wave type {w!r}")

    def wave_character(self) -> Optional[WaveCharacter]:
        """Period and height of the wave the scene makes, or None for still water.

        Regular waves: H from first-order wave-maker theory (Biesel) for the
        piston amplitude; spectra: Hs at Tp; records: the record's dominant
        period (from its mean zero-crossing period) and its largest half-swing
        put through Biesel.
        """
        from . import theory

        w = self.waves
        h = self.tank.depth
        if isinstance(w, RegularWaves):
            H = 2.0 * w.amplitude * theory.biesel_piston(w.period, h)
            return WaveCharacter(w.period, H, f"Biesel height of the {w.amplitude * 1e3:g} mm piston amplitude")
        if isinstance(w, SpectrumWaves):
            return WaveCharacter(w.tp, w.hs, "significant height Hs at the peak period Tp")
        if isinstance(w, RecordWaves):
            return _record_character(self.motion(), h)
        return None

    def to_dict(self) -> dict:
        """A JSON-able summary (paths as strings)."""
        waves = asdict(self.waves)
        if isinstance(self.waves, RecordWaves):
            waves["file"] = str(self.waves.file)
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "tank": asdict(self.tank),
            "depth": self.tank.depth,
            "piston": asdict(self.piston),
            "probes": [p.as_dict() for p in self.probes],
            "obstacle": None if self.obstacle is None else asdict(self.obstacle),
            "waves": waves,
            "output": asdict(self.output),
            "numerics": self.numerics.as_record(),
        }


def _check_spectrum_limits(source: str, motion, piston: Piston, tp: float) -> None:
    """Refuse a sea state the piston cannot make: sample one repeat period of the motion."""
    import numpy as np

    span = float(getattr(motion, "repeat_period", 60.0 * tp))
    dt = tp / 40.0
    t = np.arange(0.0, span + dt, dt)
    x = np.asarray(motion.position(t))
    v = np.asarray(motion.velocity(t))
    a = np.gradient(v, dt)
    for what, peak, limit, unit in (("stroke", np.abs(x).max(), piston.stroke_limit, "m"),
                                    ("velocity", np.abs(v).max(), piston.velocity_limit, "m/s"),
                                    ("acceleration", np.abs(a).max(), piston.acceleration_limit, "m/s^2")):
        if peak > limit:
            raise SceneError(f"{source}: [waves].hs = {motion.hs:g} m needs a piston {what} of {peak:.3g} {unit}, "
                             f"above [piston].{what}_limit = {limit:g} {unit}")


def _record_character(motion, depth: float) -> WaveCharacter:
    import numpy as np

    from . import theory

    t0, t1 = _record_span(motion)
    t = np.linspace(t0, t1, max(int((t1 - t0) / 0.005), 16))
    x = np.asarray(motion.position(t), dtype=float)
    x = x - x.mean()
    ups = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    if len(ups) < 2:
        raise SceneError("the piston record has fewer than two oscillations: no period to size the model for")
    period = float((t[ups[-1]] - t[ups[0]]) / (len(ups) - 1))
    amplitude = 0.5 * float(x.max() - x.min())
    H = 2.0 * amplitude * theory.biesel_piston(period, depth)
    return WaveCharacter(period, H, f"record: mean zero-crossing period, Biesel height of its "
                                    f"{amplitude * 1e3:.1f} mm largest half-swing")


def _record_span(motion) -> tuple[float, float]:
    """(first, last) time of a record motion, whatever the record class calls them."""
    for a, b in (("t0", "t_end"), ("t_start", "t_end")):
        if hasattr(motion, a) and hasattr(motion, b):
            return float(getattr(motion, a)), float(getattr(motion, b))
    for name in ("t", "time", "times"):
        ts = getattr(motion, name, None)
        if ts is not None and not callable(ts):
            return float(ts[0]), float(ts[-1])
    if hasattr(motion, "duration"):
        return 0.0, float(motion.duration)
    raise SceneError("cannot tell the time span of the piston record")


def record_duration(motion) -> float:
    """Last time of a record motion (s): how long the recorded experiment lasts."""
    return _record_span(motion)[1]


# --- reading and checking ---------------------------------------------------------------
class _Table:
    """One TOML table being read: takes keys with checks, then refuses leftovers."""

    def __init__(self, source: str, where: str, data: Any, allowed: tuple[str, ...] = ()):
        self.source = source
        self.where = where
        self.allowed = allowed
        if not isinstance(data, dict):
            self.fail_table(f"must be a table, got {type(data).__name__} {data!r}")
        self.data = dict(data)
        # unknown keys first: a misspelt key must not surface as "x is required"
        for key in self.data:
            if allowed and key not in allowed:
                self.unknown(key)

    def unknown(self, key: str):
        close = difflib.get_close_matches(key, self.allowed, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        self.fail(key, f"is not a known key{hint}; known: {', '.join(self.allowed)}")

    def fail(self, key: str, msg: str):
        raise SceneError(f"{self.source}: {self.where}.{key} {msg}")

    def fail_table(self, msg: str):
        raise SceneError(f"{self.source}: {self.where} {msg}")

    def has(self, key: str) -> bool:
        return key in self.data

    def number(self, key: str, default: Any = ..., *, gt=None, ge=None, le=None, lt=None) -> Optional[float]:
        if key not in self.data:
            if default is ...:
                self.fail(key, "is required (a number)")
            return default
        v = self.data.pop(key)
        problem = schema.number_problem(v, gt=gt, ge=ge, lt=lt, le=le)
        if problem is not None:
            self.fail(key, problem)
        return float(v)

    def integer(self, key: str, default: Any = ..., *, ge=None) -> Optional[int]:
        if key not in self.data:
            if default is ...:
                self.fail(key, "is required (an integer)")
            return default
        v = self.data.pop(key)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(key, f"must be an integer, got {type(v).__name__} {v!r}")
        if ge is not None and v < ge:
            self.fail(key, f"must be >= {ge}, got {v}")
        return int(v)

    def string(self, key: str, default: Any = ..., *, choices=None) -> Optional[str]:
        if key not in self.data:
            if default is ...:
                self.fail(key, "is required (a string)")
            return default
        v = self.data.pop(key)
        problem = schema.string_problem(v, choices)
        if problem is not None:
            self.fail(key, problem)
        return v

    def boolean(self, key: str, default: Any = ...) -> bool:
        if key not in self.data:
            if default is ...:
                self.fail(key, "is required (true or false)")
            return default
        v = self.data.pop(key)
        if not isinstance(v, bool):
            self.fail(key, f"must be true or false, got {type(v).__name__} {v!r}")
        return v

    def done(self):
        if self.data:
            self.unknown(sorted(self.data)[0])


NUMERICS_KEYS = schema.KEYS
_TOP_TABLES = ("scene", "tank", "piston", "probes", "obstacle", "waves", "output", "numerics")
_WAVE_KEYS = {
    "regular": ("type", "period", "amplitude", "ramp_time", "ramp_periods", "phase"),
    "spectrum": ("type", "spectrum", "hs", "tp", "gamma", "seed", "ramp_time", "ramp_periods"),
    "record": ("type", "file", "units", "time_column", "position_column"),
    "none": ("type",),
}


#: a scene's name names its default output folder (runs/<name>): one path component
_NAME_CHARS = re.compile(r"[A-Za-z0-9_.-]+")


def scene_name_problem(name: str) -> Optional[str]:
    """Why ``name`` cannot be a scene's name (it must be one plain folder name), or None."""
    if not name.strip():
        return "must not be empty"
    if not _NAME_CHARS.fullmatch(name) or name.startswith("."):
        return (f"{name!r} must be letters, digits, '_', '-' and '.' (not first): it names the run's "
                "folder runs/<name>")
    return None


def path_safe_name(text: str) -> str:
    """``text`` made a valid scene name (a file's stem): other characters become '_'."""
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", text).lstrip(".")
    return name or "scene"


def parse_scene(text: str, source: str = "<string>", base_dir: Optional[Path] = None,
                default_name: str = "scene") -> Scene:
    """Parse and validate scene TOML ``text``; ``source`` names it in errors,
    ``base_dir`` resolves a record file's relative path."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{source}: not valid TOML: {e}") from e
    for key in doc:
        if key not in _TOP_TABLES:
            close = difflib.get_close_matches(key, _TOP_TABLES, n=1)
            hint = f" (did you mean [{close[0]}]?)" if close else ""
            raise SceneError(f"{source}: [{key}] is not a known table{hint}; "
                             f"known: {', '.join(_TOP_TABLES)}")
    for required in ("tank", "piston", "probes", "waves"):
        if required not in doc:
            raise SceneError(f"{source}: [{required}] is required")

    meta = _Table(source, "[scene]", doc.get("scene", {}), ("name", "description"))
    if meta.has("name"):
        name = meta.string("name")
        problem = scene_name_problem(name)
        if problem:
            meta.fail("name", problem)
    else:
        name = path_safe_name(default_name)
    description = meta.string("description", "")
    meta.done()

    tank = _read_tank(_Table(source, "[tank]", doc["tank"], ("length", "depth", "far_wall_reflections")))
    piston = _read_piston(_Table(source, "[piston]", doc["piston"],
                                    ("stroke_limit", "velocity_limit", "acceleration_limit")))
    obstacle = None
    if "obstacle" in doc:
        obstacle = _read_obstacle(_Table(source, "[obstacle]", doc["obstacle"], ("x0", "length", "height")), tank,
                                  piston)
    probes = _read_probes(source, doc["probes"], tank, obstacle)
    waves = _read_waves(_Table(source, "[waves]", doc["waves"]), piston, base_dir)
    output = _read_output(_Table(source, "[output]", doc.get("output", {}), ("dt", "steady_cycles", "duration")))
    numerics = read_numerics(source, doc.get("numerics", {}), tank)
    scene = Scene(name=name, description=description, tank=tank, piston=piston, probes=probes, waves=waves,
                  obstacle=obstacle, output=output, numerics=numerics, source=source)
    if isinstance(waves, SpectrumWaves):
        _check_spectrum_limits(source, scene.motion(), piston, waves.tp)
    return scene


def _read_tank(t: _Table) -> Tank:
    length = t.number("length", gt=0)
    depth = t.number("depth", gt=0)
    if depth >= length:
        t.fail("depth", f"must be smaller than the tank's length {length:g} m, got {depth:g}")
    tank = Tank(length=length, depth=depth, far_wall_reflections=t.boolean("far_wall_reflections", False))
    t.done()
    return tank


def _read_piston(t: _Table) -> Piston:
    piston = Piston(stroke_limit=t.number("stroke_limit", gt=0),
                    velocity_limit=t.number("velocity_limit", gt=0),
                    acceleration_limit=t.number("acceleration_limit", gt=0))
    t.done()
    return piston


def _read_obstacle(t: _Table, tank: Tank, piston: Piston) -> Obstacle:
    x0 = t.number("x0", gt=0)
    length = t.number("length", gt=0)
    height = t.number("height", gt=0)
    if x0 <= piston.stroke_limit:
        t.fail("x0", f"puts the box's front at {x0:g} m, within the piston's travel (up to the stroke limit "
                     f"{piston.stroke_limit:g} m from rest): it must stand beyond it")
    if x0 + length >= tank.length:
        t.fail("length", f"puts the box's end x0 + length = {x0 + length:g} m outside the "
                         f"{tank.length:g} m tank")
    if height >= tank.depth:
        t.fail("height", f"must be below the water depth {tank.depth:g} m (a submerged box), got {height:g}")
    t.done()
    return Obstacle(x0=x0, length=length, height=height)


def _read_probes(source: str, data: Any, tank: Tank, obstacle: Optional[Obstacle]) -> tuple[Probe, ...]:
    if not isinstance(data, list) or not all(isinstance(p, dict) for p in data):
        raise SceneError(f"{source}: [[probes]] must be an array of tables ([[probes]] blocks)")
    if not data:
        raise SceneError(f"{source}: [[probes]] needs at least one probe")
    probes = []
    for i, entry in enumerate(data):
        t = _Table(source, f"[[probes]][{i}]", entry, ("name", "kind", "x", "z"))
        name = t.string("name")
        kind = t.string("kind", choices=KINDS)
        x = t.number("x")
        if not 0 < x < tank.length:
            t.fail("x", f"must be inside the tank (0, {tank.length:g}) m, got {x:g}")
        z = 0.0
        if kind == PRESSURE:
            z = t.number("z", ge=0)
            floor = 0.0
            if obstacle is not None and obstacle.x0 <= x <= obstacle.x1:
                floor = obstacle.height
            if not floor <= z <= tank.depth:
                t.fail("z", f"must lie in the water [{floor:g}, {tank.depth:g}] m (up from the bottom), got {z:g}")
        elif t.has("z"):
            t.fail("z", "is only for pressure probes (an elevation probe reads the free surface at x)")
        t.done()
        try:
            probe = Probe(name=name, kind=kind, x=x, z=z)
        except ValueError as e:
            t.fail("name", str(e))
        if any(p.name == name for p in probes):
            t.fail("name", f"{name!r} is used by another probe; names must be unique")
        probes.append(probe)
    return tuple(probes)


def _read_ramp(t: _Table, period: float, default_periods: float) -> float:
    if t.has("ramp_time") and t.has("ramp_periods"):
        t.fail("ramp_periods", "cannot be given together with ramp_time; give one")
    if t.has("ramp_time"):
        return t.number("ramp_time", ge=0)
    return t.number("ramp_periods", default_periods, ge=0) * period


def _read_waves(t: _Table, piston: Piston, base_dir: Optional[Path]) -> Waves:
    kind = t.string("type", choices=WAVE_TYPES)
    for key in list(t.data):
        if key not in _WAVE_KEYS[kind]:
            owner = [k for k, keys in _WAVE_KEYS.items() if key in keys]
            hint = f"; it belongs to type = {owner[0]!r}" if owner else ""
            t.fail(key, f"is not a key of type = {kind!r} waves{hint}")
    if kind == "regular":
        period = t.number("period", gt=0)
        amplitude = t.number("amplitude", gt=0)
        ramp = _read_ramp(t, period, DEFAULT_RAMP_PERIODS)
        phase = t.number("phase", 0.0)
        omega = 2 * math.pi / period
        if amplitude > piston.stroke_limit:
            t.fail("amplitude", f"= {amplitude:g} m exceeds [piston].stroke_limit = {piston.stroke_limit:g} m")
        if omega * amplitude > piston.velocity_limit:
            t.fail("amplitude", f"needs a piston speed of {omega * amplitude:.3g} m/s at T = {period:g} s, "
                                f"above [piston].velocity_limit = {piston.velocity_limit:g} m/s")
        if omega ** 2 * amplitude > piston.acceleration_limit:
            t.fail("amplitude", f"needs a piston acceleration of {omega ** 2 * amplitude:.3g} m/s^2 at "
                                f"T = {period:g} s, above [piston].acceleration_limit = "
                                f"{piston.acceleration_limit:g} m/s^2")
        waves = RegularWaves(period=period, amplitude=amplitude, ramp_time=ramp, phase=phase)
    elif kind == "spectrum":
        spectrum = t.string("spectrum", "jonswap", choices=SPECTRA)
        hs = t.number("hs", gt=0)
        tp = t.number("tp", gt=0)
        gamma = t.number("gamma", 3.3 if spectrum == "jonswap" else 1.0, ge=1)
        if spectrum != "jonswap" and gamma != 1.0:
            t.fail("gamma", f"applies to the JONSWAP spectrum only (Pierson-Moskowitz is gamma = 1), got {gamma:g}")
        seed = t.integer("seed", 0, ge=0)
        ramp = _read_ramp(t, tp, 2.0)
        waves = SpectrumWaves(spectrum=spectrum, hs=hs, tp=tp, gamma=gamma, seed=seed, ramp_time=ramp)
    elif kind == "record":
        raw = t.string("file")
        path = Path(raw)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            t.fail("file", f"names a piston record that does not exist: {str(path)!r}")
        units = t.string("units", "m", choices=RECORD_UNITS)
        time_col = t.integer("time_column", 0, ge=0)
        pos_col = t.integer("position_column", 1, ge=0)
        if time_col == pos_col:
            t.fail("position_column", f"must differ from time_column = {time_col}")
        waves = RecordWaves(file=path, units=units, time_column=time_col, position_column=pos_col)
    else:
        waves = NoWaves()
    t.done()
    return waves


def _read_output(t: _Table) -> Output:
    out = Output(dt=t.number("dt", DEFAULT_OUTPUT_DT, gt=0, le=1.0),
                 steady_cycles=t.integer("steady_cycles", DEFAULT_STEADY_CYCLES, ge=1),
                 duration=t.number("duration", None, gt=0))
    t.done()
    return out


def read_numerics(source: str, data: Any, tank: Tank) -> Numerics:
    """A [numerics] table (``data``, from ``source``) checked against the schema and the tank."""
    t = _Table(source, "[numerics]", data, NUMERICS_KEYS)
    preset = t.string("preset", None, choices=schema.PRESET_NAMES)
    values = {}
    for f in schema.FIELDS:
        if f.choices is not None:
            values[f.name] = t.string(f.name, None, choices=f.choices)
        else:
            values[f.name] = t.number(f.name, None, **f.bounds)
    dp, damping_length = values["dp"], values["damping_length"]
    if dp is not None:
        problem = schema.dp_problem(dp, tank.depth)
        if problem is not None:
            t.fail("dp", problem)
    value = Numerics(preset=preset, **values).value

    settle_coefh, coefh = value("settle_coefh"), value("coefh")
    if settle_coefh and not 0.5 <= settle_coefh <= coefh:
        t.fail("settle_coefh", f"must be 0 (the run's coefh) or within [0.5, coefh = {coefh:g}], got {settle_coefh:g}")
    if values["settle_coefsound"] is not None and values["settle_coefsound"] > value("coefsound"):
        t.fail("settle_coefsound", f"must be at most coefsound = {value('coefsound'):g} (the settle's sound speed "
                                   f"is at most the run's), got {values['settle_coefsound']:g}")
    if damping_length is not None:
        # the planner places the zone behind the last probe; only its length is pinned here
        if damping_length >= tank.length:
            t.fail("damping_length", f"must be shorter than the tank ({tank.length:g} m), got {damping_length:g}")
        if tank.far_wall_reflections and damping_length > 0:
            t.fail("damping_length", "must be 0 when [tank].far_wall_reflections = true (the far wall reflects)")
    t.done()
    return Numerics(preset=preset, **values)


# --- finding scenes ------------------------------------------------------------------------
def _display(path: Path) -> str:
    """The path as the user would write it: relative to the working directory when inside it."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def shipped_scene_dir() -> Optional[Path]:
    """The folder holding the shipped scenes (configs/*.toml), or None if this install has none.

    A source checkout (an editable install, or the tree on PYTHONPATH) reads its
    own configs/ beside the package; an installed wheel carries the same files as
    the package data of ``wavegym.configs``.
    """
    root = Path(__file__).resolve().parent.parent
    if (root / "pyproject.toml").is_file() and (root / "configs").is_dir():
        return root / "configs"
    try:
        d = Path(str(importlib.resources.files("wavegym.configs")))
    except ModuleNotFoundError:
        return None
    return d if d.is_dir() and any(d.glob("*.toml")) else None


def list_scenes() -> list[str]:
    """Names of the shipped scenes (plus the embedded ``default``)."""
    names = {EMBEDDED_NAME}
    d = shipped_scene_dir()
    if d is not None:
        names.update(p.stem for p in d.glob("*.toml"))
    return sorted(names)


def _looks_like_path(s: str) -> bool:
    return s.endswith(".toml") or os.sep in s or (os.altsep is not None and os.altsep in s)


def load_scene(name_or_path: Union[str, Path, None] = None) -> Scene:
    """Load a scene: None or "default" for the embedded default scene, a shipped
    scene's name (``"kobe_T1.95_A33.0_h0.40"``, see :func:`list_scenes`), or a path."""
    if name_or_path is None or (isinstance(name_or_path, str) and name_or_path == EMBEDDED_NAME):
        d = shipped_scene_dir()
        if d is None or not (d / f"{DEFAULT_SOURCE_SCENE}.toml").is_file():
            raise SceneError(f"the default scene is the shipped {DEFAULT_SOURCE_SCENE}.toml, which this install "
                             "lacks: reinstall wavegym, or name a scene file")
        text = (d / f"{DEFAULT_SOURCE_SCENE}.toml").read_text(encoding="utf-8")
        scene = parse_scene(text, source="<embedded default scene>", base_dir=Path.cwd())
        return dataclasses.replace(scene, name=EMBEDDED_NAME, description=EMBEDDED_DESCRIPTION)
    if isinstance(name_or_path, Path) or _looks_like_path(str(name_or_path)) or Path(name_or_path).is_file():
        path = Path(name_or_path)
    else:
        d = shipped_scene_dir()
        path = None if d is None else d / f"{name_or_path}.toml"
        if path is None or not path.is_file():
            names = list_scenes()
            close = difflib.get_close_matches(str(name_or_path), names, n=3, cutoff=0.5)
            hint = f"; did you mean {', '.join(close)}?" if close else f"; shipped scenes: {', '.join(names)}"
            raise SceneError(f"no scene file or shipped scene named {str(name_or_path)!r}{hint}")
    source = _display(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"{source}: no such scene file") from None
    except UnicodeDecodeError as e:
        raise SceneError(f"{source}: not a text file (byte 0x{e.object[e.start]:02x} at offset {e.start} is not "
                         "UTF-8); a scene is a TOML text file") from None
    except OSError as e:
        raise SceneError(f"{source}: cannot read the scene file: {e.strerror or e}") from None
    return parse_scene(text, source=source, base_dir=path.resolve().parent, default_name=path.stem)


def with_numerics(scene, changes: dict):
    """The scene with keys of its [numerics] replaced, checked as the scene file's would be."""
    merged = {k: v for k, v in dataclasses.asdict(scene.numerics).items() if v is not None}
    merged.update(changes)
    return dataclasses.replace(scene, numerics=read_numerics(f"{scene.name} with --numerics", merged, scene.tank))
