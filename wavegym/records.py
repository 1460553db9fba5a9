"""Piston record files: reading, writing, and paper-like Kobe records.

Records are the two-column time-position text files laboratory wave makers
and SPH solvers use: :func:`read_record` reads one (every problem named by
file, line and column) into a :class:`~wavegym.motion.RecordMotion`,
:func:`write_record` writes one back, and :func:`kobe_record` /
:func:`write_kobe_records` make records like the reference paper's.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import SceneError
from .motion import DEFAULT_RAMP_PERIODS, MIN_RECORD_SAMPLES, RecordMotion, RegularMotion, _finite, _hermite_max_speed


@dataclass(frozen=True)
class ClipReport:
    """What ``read_record(..., clip=True)`` clipped: sample count, largest excess (m), lines."""

    n_clipped: int
    max_excess: float
    stroke_limit: float
    lines: tuple[int, ...]

    def __str__(self) -> str:
        if not self.n_clipped:
            return "nothing clipped"
        return (
            f"clipped {self.n_clipped} samples to +/-{self.stroke_limit:g} m "
            f"(largest excess {self.max_excess * 1e3:.3f} mm, first at line {self.lines[0]})"
        )


_UNITS = {"m": 1.0, "mm": 1e-3}
_DELIMITERS = {None: None, "auto": None, "whitespace": " ", " ": " ", "\t": "\t", "tab": "\t", ";": ";", ",": ","}


def _detect_delimiter(line: str) -> str:
    for d in (";", "\t", ","):
        if d in line:
            return d
    return " "


def _split(line: str, delimiter: str) -> list[str]:
    if delimiter == " ":
        return line.split()
    return [f.strip() for f in line.split(delimiter)]


def _is_number(field: str) -> bool:
    try:
        float(field)
    except ValueError:
        return False
    return True


def number_field(text: str, where: str) -> float:
    """The finite number a text file's field holds; else a SceneError naming ``where`` (file, line, column)."""
    try:
        v = float(text)
    except ValueError:
        raise SceneError(f"{where}: non-numeric value {text!r}") from None
    if not math.isfinite(v):
        raise SceneError(f"{where}: value {text!r} is not finite")
    return v


def _unquote(field: str) -> str:
    return field.strip().strip("\"'").strip()


def read_record(
    path,
    time_col: int | str = 0,
    position_col: int | str = 1,
    *,
    units: str | None = None,
    delimiter: str | None = None,
    stroke_limit: float | None = None,
    velocity_limit: float | None = None,
    clip: bool = False,
    name: str | None = None,
) -> RecordMotion:
    """Read a time-position piston record from a text file.

    Format: one sample per line, fields separated by whitespace, a tab, ';' or
    ',' (``delimiter=None`` detects it from the first non-comment line, in that
    order of preference: ';', tab, ',', whitespace).  Everything after '#' is a
    comment; blank lines are skipped.  An optional header line (the first
    non-comment line when none of its fields is a number) names the columns.

    Columns are chosen by 0-based index or by header name (exact, then
    case-insensitive).  Time is in seconds; ``units`` is the position unit and
    must be given explicitly, "m" or "mm" - it is never guessed.

    ``stroke_limit`` is the largest |position| the piston can reach (m, half its
    full stroke), ``velocity_limit`` the actuator's largest |velocity| (m/s),
    checked on the interpolated motion that will be replayed.  A record that
    breaks a limit is refused; with ``clip=True`` positions beyond the stroke are
    clipped to +/-stroke_limit instead, a warning says how much, and the returned
    motion carries the :class:`ClipReport` as ``clip_report``.  Velocities are
    never clipped.

    Every problem raises :class:`~wavegym.errors.SceneError` naming the file,
    the line (1-based, as an editor shows it) and the column (0-based index as
    given to this function, plus its header name): non-numeric or empty
    fields, NaN or inf, time not strictly increasing, fewer than 4 samples, a
    position beyond the stroke limit, a velocity beyond the velocity limit.
    """
    path = Path(path)
    if units is None:
        raise SceneError(
            f"{path}: the position unit must be given explicitly: read_record(..., units='m') or units='mm'"
        )
    if units not in _UNITS:
        raise SceneError(f"{path}: units must be 'm' or 'mm', got {units!r}")
    if delimiter not in _DELIMITERS:
        raise SceneError(f"{path}: delimiter must be None (auto), whitespace, tab, ';' or ',', got {delimiter!r}")
    table = _RecordTable.parse(path, _DELIMITERS[delimiter])
    tcol = table.column(time_col, "time_col")
    pcol = table.column(position_col, "position_col")
    t, x, line_of = table.samples(tcol, pcol, _UNITS[units])

    report = None
    if stroke_limit is not None:
        x, report = _limit_stroke(table, pcol, x, line_of, stroke_limit, clip)
    elif clip:
        raise SceneError(f"{path}: clip=True needs a stroke_limit to clip to")

    motion = RecordMotion(t, x, name=name or path.stem)
    motion.source_path = path
    motion.clip_report = report
    if velocity_limit is not None:
        _check_speed(table, pcol, motion, line_of, velocity_limit)
    return motion


@dataclass
class _RecordTable:
    """A record file split into fields: the optional header and the data rows with their line numbers."""

    path: Path
    header: list[str] | None
    header_line: int
    rows: list[tuple[int, list[str]]]
    n_lines: int

    @classmethod
    def parse(cls, path: Path, delimiter: str | None) -> "_RecordTable":
        try:
            text = path.read_text(encoding="utf-8-sig")
        except OSError as exc:
            raise SceneError(f"{path}: cannot read record: {exc}") from exc
        except UnicodeDecodeError as exc:
            raise SceneError(f"{path}: not a UTF-8 text file: {exc}") from exc
        header: list[str] | None = None
        header_line = 0
        rows: list[tuple[int, list[str]]] = []
        n_lines = 0
        for lineno, raw in enumerate(text.splitlines(), start=1):
            n_lines = lineno
            content = raw.split("#", 1)[0].strip()
            if not content:
                continue
            if delimiter is None:
                delimiter = _detect_delimiter(content)
            fields = _split(content, delimiter)
            if header is None and not rows and not any(_is_number(f) for f in fields):
                header = [_unquote(f) for f in fields]
                header_line = lineno
                continue
            rows.append((lineno, fields))
        return cls(path, header, header_line, rows, n_lines)

    def column(self, col, role: str) -> tuple[int, str]:
        """(0-based index, header name or "") of a column given by index or header name."""
        path, header = self.path, self.header
        if isinstance(col, (bool, np.bool_)) or not isinstance(col, (int, np.integer, str)):
            raise SceneError(f"{path}: {role} must be a column index or a header name, got {col!r}")
        if isinstance(col, str):
            if header is None:
                raise SceneError(f"{path}: {role} {col!r} is a column name but the file has no header line")
            if col in header:
                return header.index(col), col
            lowered = [h.lower() for h in header]
            if col.strip().lower() in lowered:
                i = lowered.index(col.strip().lower())
                return i, header[i]
            raise SceneError(f"{path}, line {self.header_line}: no column named {col!r} for {role}; "
                             f"the header has {header}")
        if col < 0:
            raise SceneError(f"{path}: {role} index must be >= 0, got {col}")
        label = header[col] if header is not None and col < len(header) else ""
        return int(col), label

    def where(self, lineno: int, column: tuple[int, str]) -> str:
        col, label = column
        named = f" ({label!r})" if label else ""
        return f"{self.path}, line {lineno}, column {col}{named}"

    def value(self, lineno: int, fields: list[str], column: tuple[int, str]) -> float:
        col = column[0]
        if col >= len(fields):
            raise SceneError(f"{self.where(lineno, column)}: missing (the line has {len(fields)} fields)")
        s = fields[col]
        if s == "":
            raise SceneError(f"{self.where(lineno, column)}: empty field")
        return number_field(s, self.where(lineno, column))

    def samples(self, tcol, pcol, scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, x in m, line of each sample), time checked to increase strictly."""
        n = len(self.rows)
        t = np.empty(n)
        x = np.empty(n)
        line_of = np.empty(n, dtype=int)
        for i, (lineno, fields) in enumerate(self.rows):
            t[i] = self.value(lineno, fields, tcol)
            x[i] = self.value(lineno, fields, pcol) * scale
            line_of[i] = lineno
            if i and t[i] <= t[i - 1]:
                raise SceneError(
                    f"{self.where(lineno, tcol)}: time {t[i]:.9g} s is not after the previous sample's "
                    f"{t[i - 1]:.9g} s (line {line_of[i - 1]}); time must be strictly increasing"
                )
        if n == 0:
            raise SceneError(f"{self.path}: no samples (the file holds no line of numbers); a record needs at "
                             f"least {MIN_RECORD_SAMPLES}")
        if n < MIN_RECORD_SAMPLES:
            raise SceneError(f"{self.where(int(line_of[-1]), tcol)}: only {n} samples, a record needs at least "
                             f"{MIN_RECORD_SAMPLES}")
        return t, x, line_of


def _limit_stroke(table: _RecordTable, pcol, x: np.ndarray, line_of: np.ndarray, stroke_limit: float,
                  clip: bool) -> tuple[np.ndarray, ClipReport]:
    """Refuse positions beyond the stroke, or clip them (``clip``) and say how much."""
    limit = _finite("stroke_limit", stroke_limit, positive=True)
    over = np.abs(x) > limit
    if not np.any(over):
        return x, ClipReport(0, 0.0, limit, ())
    if not clip:
        i = int(np.flatnonzero(over)[0])
        raise SceneError(
            f"{table.where(int(line_of[i]), pcol)}: position {x[i]:.6g} m is beyond the stroke limit "
            f"+/-{limit:g} m ({int(over.sum())} samples exceed it; clip=True clips them explicitly)"
        )
    excess = float(np.max(np.abs(x[over]) - limit))
    report = ClipReport(int(over.sum()), excess, limit, tuple(int(k) for k in line_of[over]))
    warnings.warn(f"{table.path}: {report}", stacklevel=3)
    return np.clip(x, -limit, limit), report


def _check_speed(table: _RecordTable, pcol, motion: RecordMotion, line_of: np.ndarray, velocity_limit: float):
    """Refuse a record whose interpolated piston is faster than the actuator anywhere."""
    vlim = _finite("velocity_limit", velocity_limit, positive=True)
    speed, _ = _hermite_max_speed(motion.t, motion.x, motion.slopes)
    if np.any(speed > vlim):
        j = int(np.flatnonzero(speed > vlim)[0])
        t = motion.t
        raise SceneError(
            f"{table.where(int(line_of[j + 1]), pcol)}: piston velocity {speed[j]:.6g} m/s between t = "
            f"{t[j]:.6g} s and {t[j + 1]:.6g} s is beyond the actuator's limit {vlim:g} m/s"
        )


def write_record(
    path,
    source,
    t=None,
    *,
    dt: float | None = None,
    t_end: float | None = None,
    units: str = "m",
    delimiter: str = "\t",
    header: bool = True,
    comments: Sequence[str] | str = (),
) -> Path:
    """Write a two-column time (s) - position text record that :func:`read_record` reads back.

    ``source`` is a :class:`RecordMotion` (its own samples unless t or dt is
    given), a (t, x) pair of arrays, or any motion with ``position(t)`` sampled at
    the times ``t`` or every ``dt`` from 0 to ``t_end``.  Positions are written in
    ``units`` ("m" or "mm"); the header line (``time_s``, ``position_<units>``)
    and '#' comment lines say so.
    """
    if units not in _UNITS:
        raise ValueError(f"units must be 'm' or 'mm', got {units!r}")
    if delimiter not in ("\t", " ", ";", ","):
        raise ValueError(f"delimiter must be tab, space, ';' or ',', got {delimiter!r}")
    if t is None and dt is not None:
        dt = _finite("dt", dt, positive=True)
        if t_end is None:
            t_end = getattr(source, "t_end", None)
        if t_end is None or not math.isfinite(t_end):
            raise ValueError("t_end must be given (finite) when sampling a motion every dt")
        t = np.arange(0.0, float(t_end) + 0.5 * dt, dt)
    if isinstance(source, RecordMotion) and t is None:
        tt, xx = source.samples()
    elif isinstance(source, (tuple, list)) and len(source) == 2:
        tt = np.asarray(source[0], dtype=float)
        xx = np.asarray(source[1], dtype=float)
        if tt.shape != xx.shape:
            raise ValueError(f"t and x must have the same shape, got {tt.shape} and {xx.shape}")
    elif hasattr(source, "position"):
        if t is None:
            raise ValueError("give t (sample times) or dt and t_end to write a motion")
        tt = np.asarray(t, dtype=float)
        xx = np.asarray(source.position(tt), dtype=float)
    else:
        raise ValueError(f"source must be a motion or a (t, x) pair, got {type(source).__name__}")
    if isinstance(comments, str):
        comments = [comments]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    scale = 1.0 / _UNITS[units]
    lines = [f"# {c}" for c in comments]
    lines.append(f"# time in s, piston position from rest in {units}")
    if header:
        lines.append(delimiter.join(("time_s", f"position_{units}")))
    lines.extend(f"{a:.6f}{delimiter}{b:.9g}" for a, b in zip(tt, xx * scale))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# --- Kobe-like records ------------------------------------------------------------
def kobe_record_name(T: float, A: float, h: float | None = None) -> str:
    """'kobe_T1.95_A33.0_h0.40' for T in s, A in m, h in m (h optional)."""
    base = f"kobe_T{T:.2f}_A{A * 1e3:.1f}"
    return base if h is None else f"{base}_h{h:.2f}"


def kobe_record(
    T: float,
    A: float,
    h: float | None = None,
    duration: float = 50.0,
    ramp_periods: float = DEFAULT_RAMP_PERIODS,
    noise: float = 0.0,
    seed: int | np.random.SeedSequence | None = None,
    dt: float = 0.01,
) -> RecordMotion:
    """A paper-like measured piston record: half-cosine ramp over ``ramp_periods`` periods, then a
    steady sinusoid of amplitude A (m) and period T (s), sampled every dt from 0 to ``duration``.

    ``noise`` (m) adds Gaussian sensor noise of that standard deviation (seedable), as a laser
    distance sensor would.  h only enters the record's name (the paper tuned the actuator gain
    so that A is the same at every depth).
    """
    T = _finite("T", T, positive=True)
    A = _finite("A", A)
    duration = _finite("duration", duration, positive=True)
    dt = _finite("dt", dt, positive=True)
    noise = _finite("noise", noise, nonnegative=True)
    ramp_periods = _finite("ramp_periods", ramp_periods, nonnegative=True)
    motion = RegularMotion(T, A, ramp_time=ramp_periods * T)
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    x = np.asarray(motion.position(t))
    if noise > 0:
        x = x + np.random.default_rng(seed).normal(0.0, noise, t.size)
    return RecordMotion(t, x, name=kobe_record_name(T, A, h))


def write_kobe_records(
    directory,
    duration: float = 50.0,
    ramp_periods: float = DEFAULT_RAMP_PERIODS,
    noise: float = 0.0,
    seed: int | None = None,
    dt: float = 0.01,
    units: str = "mm",
) -> list[Path]:
    """Write the 18 Kobe cases' records as ``kobe_T1.95_A33.0_h0.40.txt`` in ``directory``.

    Positions are written in ``units`` (mm by default, as a laboratory logs them:
    read them back with ``read_record(path, units="mm")``).  With noise, each case
    gets its own stream spawned from ``seed``.
    """
    from .reference import KOBE

    directory = Path(directory)
    cases = KOBE.cases()
    streams = np.random.SeedSequence(seed).spawn(len(cases))
    paths = []
    for (T, A, h), stream in zip(cases, streams):
        rec = kobe_record(T, A, h, duration=duration, ramp_periods=ramp_periods, noise=noise, seed=stream, dt=dt)
        comments = [
            f"wavegym synthetic Kobe piston record: T = {T} s, A = {A * 1e3:.1f} mm, h = {h} m",
            f"half-cosine ramp over {ramp_periods:g} periods, sensor noise std {noise * 1e3:g} mm",
        ]
        paths.append(write_record(directory / f"{rec.name}.txt", rec, units=units, comments=comments))
    return paths


