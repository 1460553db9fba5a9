"""Record files: every format people have, and every bad record named by file, line and column."""
import math
import re

import numpy as np
import pytest

from wavegym.errors import SceneError
from wavegym.analysis import steady_amplitude
from wavegym.motion import RegularMotion
from wavegym.records import kobe_record, read_record, write_kobe_records, write_record
from wavegym.reference import KOBE

T_REF = [0.0, 0.01, 0.02, 0.03, 0.04, 0.05]
X_MM = [0.0, 1.5, 3.0, 2.5, -1.0, -2.25]


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def _check(motion, scale=1e-3):
    t, x = motion.samples()
    assert t.tolist() == pytest.approx(T_REF, abs=1e-15)
    assert x.tolist() == pytest.approx([v * scale for v in X_MM], abs=1e-15)


def _lines(sep):
    return "\n".join(f"{t}{sep}{x}" for t, x in zip(T_REF, X_MM)) + "\n"


def test_whitespace_columns(tmp_path):
    p = _write(tmp_path, "ws.txt", "\n".join(f"  {t}   {x} " for t, x in zip(T_REF, X_MM)))
    _check(read_record(p, units="mm"))


def test_tab_semicolon_comma(tmp_path):
    for name, sep in (("tab.txt", "\t"), ("semi.txt", ";"), ("comma.csv", ",")):
        _check(read_record(_write(tmp_path, name, _lines(sep)), units="mm"))
        _check(read_record(_write(tmp_path, name, _lines(sep)), units="mm", delimiter=sep))


def test_csv_with_header_by_name_and_index(tmp_path):
    body = "\n".join(f"{t},{99.0},{x}" for t, x in zip(T_REF, X_MM))
    p = _write(tmp_path, "h.csv", f'"time_s",force_N,"x_mm"\n{body}\n')
    _check(read_record(p, time_col="time_s", position_col="x_mm", units="mm"))
    _check(read_record(p, time_col=0, position_col=2, units="mm"))
    _check(read_record(p, time_col="TIME_S", position_col="X_MM", units="mm"))  # case-insensitive


def test_comments_blank_lines_and_metres(tmp_path):
    lines = ["# piston record, laser sensor", "", "t x  # header with a comment"]
    for t, x in zip(T_REF, X_MM):
        lines.append(f"{t} {x * 1e-3!r}   # sample")
        lines.append("   ")
    _check(read_record(_write(tmp_path, "c.txt", "\n".join(lines)), units="m"))


def test_units_must_be_explicit(tmp_path):
    p = _write(tmp_path, "u.txt", _lines(" "))
    with pytest.raises(SceneError, match="units") as e:
        read_record(p)
    assert str(p) in str(e.value)
    with pytest.raises(SceneError, match="'m' or 'mm'"):
        read_record(p, units="inch")


def test_round_trip_with_writer(tmp_path):
    m = RegularMotion(1.15, 0.0330, ramp_time=2.0)
    for units, sep in (("m", "\t"), ("mm", ";"), ("mm", ",")):
        p = write_record(tmp_path / f"rt_{units}.txt", m, dt=0.01, t_end=10.0, units=units, delimiter=sep,
                         comments=["round trip"])
        rec = read_record(p, time_col="time_s", position_col=f"position_{units}", units=units)
        t, x = rec.samples()
        assert t.size == 1001
        assert np.max(np.abs(x - m.position(t))) < 1e-9
        assert rec.name == f"rt_{units}"


def _expect(path, match_msg, line, column, **kwargs):
    with pytest.raises(SceneError) as e:
        read_record(path, **kwargs)
    msg = str(e.value)
    assert str(path) in msg
    assert f"line {line}," in msg, msg
    assert f"column {column}" in msg, msg
    assert re.search(match_msg, msg), msg
    return msg


def test_non_numeric_field_named(tmp_path):
    p = _write(tmp_path, "bad.txt", "t x\n0 0\n0.1 1\n0.2 abc\n0.3 2\n")
    msg = _expect(p, "non-numeric value 'abc'", 4, 1, units="mm")
    assert "'x'" in msg  # header name given too


def test_nan_and_inf_named(tmp_path):
    _expect(_write(tmp_path, "nan.txt", "0 0\n0.1 nan\n0.2 1\n0.3 2\n"), "not finite", 2, 1, units="mm")
    _expect(_write(tmp_path, "inf.txt", "0 0\n0.1 1\ninf 1\n0.3 2\n"), "not finite", 3, 0, units="mm")


def test_non_increasing_time_named(tmp_path):
    p = _write(tmp_path, "time.txt", "# c\n0 0\n0.1 1\n0.1 2\n0.3 2\n")
    _expect(p, "strictly increasing", 4, 0, units="mm")
    p = _write(tmp_path, "back.txt", "0 0\n0.1 1\n0.2 2\n0.15 2\n0.3 1\n")
    _expect(p, "not after", 4, 0, units="mm")


def test_too_few_samples_named(tmp_path):
    _expect(_write(tmp_path, "few.txt", "t x\n0 0\n0.1 1\n0.2 2\n"), "only 3 samples", 4, 0, units="mm")


def test_times_are_printed_as_numbers_and_an_empty_record_names_no_line(tmp_path):
    p = _write(tmp_path, "back.txt", "0 0\n1 1\n0.5 2\n2 1\n")
    with pytest.raises(SceneError, match=r"line 3, column 0: time 0\.5 s is not after the previous sample's 1 s "
                                         r"\(line 2\)") as e:
        read_record(p, units="mm")
    assert "np." not in str(e.value)
    for text in ("", "# only a comment\n\n"):
        with pytest.raises(SceneError, match=r"empty\.txt: no samples \(the file holds no line of numbers\)") as e:
            read_record(_write(tmp_path, "empty.txt", text), units="mm")
        assert "line 0" not in str(e.value)


def test_missing_and_empty_fields_named(tmp_path):
    _expect(_write(tmp_path, "miss.txt", "0 0\n0.1 1\n0.2\n0.3 2\n"), "missing", 3, 1, units="mm")
    _expect(_write(tmp_path, "empty.csv", "0,0\n0.1,\n0.2,1\n0.3,2\n"), "empty field", 2, 1, units="mm")


def test_bad_column_selection_named(tmp_path):
    p = _write(tmp_path, "h.csv", "time,x\n0,0\n0.1,1\n0.2,2\n0.3,3\n")
    with pytest.raises(SceneError, match=r"line 1: no column named 'pos'.*\['time', 'x'\]") as e:
        read_record(p, position_col="pos", units="mm")
    assert str(p) in str(e.value)
    q = _write(tmp_path, "noheader.txt", _lines(" "))
    with pytest.raises(SceneError, match="no header line"):
        read_record(q, position_col="x", units="mm")


def test_stroke_limit_refused_then_clipped_explicitly(tmp_path):
    p = _write(tmp_path, "stroke.txt", "t x\n0 0\n0.1 120\n0.2 300\n0.3 40\n0.4 -260\n0.5 0\n")
    _expect(p, r"position 0.3 m is beyond the stroke limit \+/-0.25 m", 4, 1, units="mm", stroke_limit=0.25)
    with pytest.warns(UserWarning, match="clipped 2 samples"):
        rec = read_record(p, units="mm", stroke_limit=0.25, clip=True)
    rep = rec.clip_report
    assert rep.n_clipped == 2
    assert rep.max_excess == pytest.approx(0.05, abs=1e-12)
    assert rep.lines == (4, 6)
    assert rec.samples()[1].tolist() == pytest.approx([0, 0.12, 0.25, 0.04, -0.25, 0.0])
    with pytest.raises(SceneError, match="needs a stroke_limit"):
        read_record(p, units="mm", clip=True)
    ok = read_record(p, units="mm", stroke_limit=0.5)
    assert ok.clip_report.n_clipped == 0


def test_velocity_limit_on_the_replayed_motion(tmp_path):
    A, T = 0.05, 1.15
    omega = 2 * math.pi / T
    t = np.arange(0, 5.0 + 1e-9, 0.01)
    p = write_record(tmp_path / "fast.txt", (t, A * np.sin(omega * t)), units="mm")
    vmax = A * omega  # 0.273 m/s
    with pytest.raises(SceneError) as e:
        read_record(p, units="mm", velocity_limit=0.99 * vmax)
    msg = str(e.value)
    assert str(p) in msg and "column 1" in msg and "actuator's limit" in msg
    # the first offending segment is the first one, t = 0 .. 0.01 s, ending on line 4
    # (line 1 a comment, line 2 the header, line 3 the sample at t = 0)
    assert "line 4," in msg and "between t = 0 s and 0.01 s" in msg, msg
    rec = read_record(p, units="mm", velocity_limit=1.01 * vmax)
    assert rec.max_abs_velocity() == pytest.approx(vmax, rel=2e-3)


def test_kobe_record_is_the_paper_like_motion():
    rec = kobe_record(1.95, 0.033, 0.4, duration=50.0, ramp_periods=3.0)
    assert rec.name == "kobe_T1.95_A33.0_h0.40"
    t, x = rec.samples()
    assert t[0] == 0.0 and t[-1] == pytest.approx(50.0) and rec.sample_rate == pytest.approx(100.0)
    assert x[0] == 0.0
    # steady piston amplitude after the 3-period ramp is A
    s = steady_amplitude(t, x, 3 * 1.95, 50.0)
    assert s.amplitude == pytest.approx(0.033, rel=2e-4)
    assert s.period == pytest.approx(1.95, rel=1e-4)
    noisy = kobe_record(1.95, 0.033, 0.4, noise=0.2e-3, seed=5)
    again = kobe_record(1.95, 0.033, 0.4, noise=0.2e-3, seed=5)
    assert np.array_equal(noisy.x, again.x)
    assert np.std(noisy.x - x) == pytest.approx(0.2e-3, rel=0.05)


def test_write_kobe_records_writes_18_readable_files(tmp_path):
    paths = write_kobe_records(tmp_path, duration=10.0, dt=0.02)
    names = sorted(p.name for p in paths)
    assert len(names) == 18
    assert "kobe_T1.95_A33.0_h0.40.txt" in names
    assert "kobe_T1.15_A50.5_h1.10.txt" in names
    expected = {f"kobe_T{T:.2f}_A{A * 1e3:.1f}_h{h:.2f}.txt" for T, A, h in KOBE.cases()}
    assert set(names) == expected
    rec = read_record(tmp_path / "kobe_T1.15_A16.5_h0.75.txt", units="mm")
    ref = RegularMotion(1.15, 0.0165, ramp_time=3 * 1.15)
    t, x = rec.samples()
    assert np.max(np.abs(x - ref.position(t))) < 1e-9
    # read in metres by mistake the stroke is 1000x: a stroke limit catches it
    with pytest.raises(SceneError, match="stroke limit"):
        read_record(tmp_path / "kobe_T1.15_A16.5_h0.75.txt", units="m", stroke_limit=0.5)
