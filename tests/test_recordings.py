"""Reading recordings: wide and long CSV, the uniform-step tolerance, resampling, named errors."""

from __future__ import annotations

import numpy as np
import pytest

from hkbproof import InputError
from hkbproof.data.recordings import STEP_TOLERANCE, Recording, from_samples, read_recording


def _wide(path, t, x, names=("anna", "ben"), digits=6, sep=","):
    lines = [sep.join(["time", *names])]
    lines += [sep.join([f"{ti:.{digits}f}", *(f"{v:.6f}" for v in row)]) for ti, row in zip(t, x, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _signals(t):
    return np.column_stack([np.sin(2 * np.pi * 0.5 * t), np.cos(2 * np.pi * 0.7 * t)])


def test_wide_csv_with_units_and_milliseconds(tmp_path):
    t = np.arange(0, 20, 0.01)
    path = _wide(tmp_path / "r.csv", 1000 * t, _signals(t), digits=3)
    rec = read_recording(path, time_unit="ms", units="deg")
    assert rec.names == ("anna", "ben") and rec.units == "deg" and rec.source == "r.csv"
    assert rec.dt == pytest.approx(0.01) and rec.duration == pytest.approx(t[-1])
    np.testing.assert_allclose(rec.positions, _signals(t), atol=1e-6)
    assert not rec.positions.flags.writeable and not rec.t.flags.writeable


def test_120_hz_export_with_four_decimals_is_accepted(tmp_path):
    """Issue 10 item 11: times rounded to 4 decimals at 120 Hz used to be refused."""
    t = np.arange(0, 30, 1 / 120)
    rec = read_recording(_wide(tmp_path / "r.csv", t, _signals(t), digits=4))
    np.testing.assert_allclose(np.diff(rec.t), 1 / 120, rtol=1e-5)
    assert "dejittered" in rec.history[-1] and "tolerance 25 %" in rec.history[-1]


@pytest.mark.parametrize(("rate", "jitter", "digits"), [(120.0, 2e-4, 4), (100.0, 1e-3, 6)])
def test_ordinary_lab_jitter_is_dejittered_onto_the_fitted_grid(tmp_path, rate, jitter, digits):
    """Issue 31 item 7: 120 Hz with +-0.2 ms jitter written to 4 decimals, and 100 Hz with +-1 ms,
    were refused (each step judged alone); the least-squares grid takes them, saying dt and the
    largest residual."""
    rng = np.random.default_rng(7)
    true = np.arange(0, 60, 1 / rate)
    t = np.round(true + rng.uniform(-jitter, jitter, true.size), digits)
    rec = read_recording(_wide(tmp_path / "r.csv", t, _signals(true), digits=digits))
    assert rec.t.size == t.size and rec.dt == pytest.approx(1 / rate, rel=1e-5)
    np.testing.assert_allclose(rec.t, true, atol=jitter + 10.0 ** -digits)
    note = rec.history[-1]
    assert f"({rate:.6g} Hz)" in note and "largest residual" in note


def test_a_missing_sample_or_a_drifting_clock_is_refused_with_its_line(tmp_path):
    t = np.arange(0, 30, 0.01)
    with pytest.raises(InputError, match=r"line 1002, column 'time': a sample is missing .*`resample_hz` = 100"):
        from_samples(np.delete(t, 1000), _signals(np.delete(t, 1000)), ("anna", "ben"))
    drift = t * (1 + 2e-3 * t / 30)  # the clock runs 0.2 % fast by the end: 6 ms of 10 ms steps off the line
    with pytest.raises(InputError, match=r"off the uniform grid fitted to the stamps .*the rate drifts"):
        from_samples(drift, _signals(t), ("anna", "ben"))
    assert read_recording(_wide(tmp_path / "d.csv", drift, _signals(t)), resample_hz=100).t.size > 2900


def test_sub_millisecond_jitter_is_accepted_as_uniform(tmp_path):
    rng = np.random.default_rng(1)
    t = np.arange(0, 30, 1 / 120) + rng.uniform(-2e-4, 2e-4, 3600)
    rec = read_recording(_wide(tmp_path / "r.csv", t, _signals(t), digits=6))
    assert rec.t.size == t.size and np.ptp(np.diff(rec.t)) < 1e-9


def test_jitter_beyond_a_quarter_step_needs_resampling_and_the_error_says_so(tmp_path):
    rng = np.random.default_rng(2)
    t = np.arange(0, 30, 0.01) + rng.uniform(-4e-3, 4e-3, 3000)  # up to 40 % of a step: samples may swap slots
    path = _wide(tmp_path / "r.csv", t, _signals(t))
    with pytest.raises(InputError) as err:
        read_recording(path)
    ts = np.round(t, 6)
    k = np.arange(ts.size)
    fit = np.polyval(np.polyfit(k, ts, 1), k)
    worst = int(np.argmax(np.abs(ts - fit))) + 2  # header: line 1
    msg = str(err.value)
    assert f"line {worst}, column 'time'" in msg and "off the uniform grid fitted to the stamps" in msg
    assert "`resample_hz` = HZ" in msg and "`resample_hz` = 100" in msg
    rec = read_recording(path, resample_hz=100)
    assert np.ptp(np.diff(rec.t)) < 1e-9 and "cubic spline" in rec.history[-1]
    np.testing.assert_allclose(rec.positions, _signals(rec.t), atol=1e-4)  # the spline's error, not the jitter's


def test_semicolon_delimiter_and_time_column_by_name(tmp_path):
    t = np.arange(0, 10, 0.05)
    path = tmp_path / "r.csv"
    rows = ["anna;clock;ben"] + [f"{a:.6f};{ti:.2f};{b:.6f}" for ti, (a, b) in zip(t, _signals(t), strict=True)]
    path.write_text("\n".join(rows))
    rec = read_recording(path, time_column="clock")
    assert rec.names == ("anna", "ben")
    np.testing.assert_allclose(rec.positions, _signals(t), atol=1e-6)


def test_long_layout_equals_the_wide_one(tmp_path):
    t = np.arange(0, 10, 0.05)
    x = _signals(t)
    wide = read_recording(_wide(tmp_path / "w.csv", t, x))
    rows = ["time,person,position"] + [f"{ti:.6f},{n},{x[k, j]:.6f}" for k, ti in enumerate(t)
                                       for j, n in enumerate(("anna", "ben"))]
    (tmp_path / "l.csv").write_text("\n".join(rows))
    long = read_recording(tmp_path / "l.csv")
    assert long.names == wide.names
    np.testing.assert_array_equal(long.positions, wide.positions)


def test_long_layout_with_own_clocks_is_resampled_onto_the_common_span(tmp_path):
    ta, tb = np.arange(0, 10, 0.01), np.arange(0.003, 10.2, 0.008)
    rows = ["person,time,position"] + [f"a,{v:.6f},{np.sin(v):.8f}" for v in ta] + \
        [f"b,{v:.6f},{np.cos(v):.8f}" for v in tb]
    (tmp_path / "l.csv").write_text("\n".join(rows))
    with pytest.raises(InputError, match=r"person 'b' is sampled at other times than 'a'.*`resample_hz`"):
        read_recording(tmp_path / "l.csv")
    rec = read_recording(tmp_path / "l.csv", resample_hz=50)
    assert rec.t[0] == pytest.approx(0.003) and rec.t[-1] <= ta[-1]
    np.testing.assert_allclose(rec.positions, np.column_stack([np.sin(rec.t), np.cos(rec.t)]), atol=1e-7)


def _lines(n=40, step=0.05):
    return ["time,anna,ben"] + [f"{k * step:.3f},{np.sin(k / 5):.5f},{np.cos(k / 3):.5f}" for k in range(n)]


@pytest.mark.parametrize(("edit", "fragment"), [
    (lambda ls: [ln.rsplit(",", 1)[0] for ln in ls], "only one person (column 'anna')"),
    (lambda ls: [*ls[:9], "0.400,abc,0.1", *ls[10:]], "line 10, column 'anna': 'abc' is not a number"),
    (lambda ls: [*ls[:9], "0.400,,0.1", *ls[10:]], "line 10, column 'anna': empty cell"),
    (lambda ls: [*ls[:9], "0.400,nan,0.1", *ls[10:]], "line 10, column 'anna': 'nan' is not a finite number"),
    (lambda ls: [*ls[:9], *ls[15:]], "line 10, column 'time': gap of 0.35 s (t = 0.35 to 0.7)"),
    (lambda ls: [ls[0], *(f"{ln.split(',')[0]},0.5,{ln.split(',')[2]}" for ln in ls[1:])],
     "column 'anna' is constant"),
    (lambda ls: [*ls[:9], "0.300,0.1,0.1", *ls[10:]], "line 10, column 'time': t = 0.3 does not come after"),
    (lambda ls: [*ls[:9], "0.400,0.1", *ls[10:]], "line 10: 2 cells, the header has 3"),
    (lambda ls: ["time,anna,anna", *ls[1:]], "duplicate column 'anna'"),
    (lambda ls: ls[:5], "4 samples; at least 16"),
])
def test_bad_recordings_name_the_row_or_column(tmp_path, edit, fragment):
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(edit(_lines())))
    with pytest.raises(InputError) as err:
        read_recording(path)
    assert fragment in str(err.value)
    assert "\n" not in str(err.value)


def test_a_gap_is_refused_even_when_resampling(tmp_path):
    lines = _lines()
    (tmp_path / "gap.csv").write_text("\n".join([*lines[:9], *lines[15:]]))
    with pytest.raises(InputError, match=r"gap of 0\.35 s.*`max_gap` = 0\.1"):
        read_recording(tmp_path / "gap.csv", resample_hz=20)
    assert read_recording(tmp_path / "gap.csv", resample_hz=20, max_gap=0.5).t.size == 40


def test_tolerance_and_records_are_checked():
    assert STEP_TOLERANCE == 0.25
    t = np.arange(50) * 0.1
    x = np.column_stack([np.sin(t), np.cos(t)])
    alternating = t + 0.002 * (np.arange(50) % 2)  # stamps 1 % of a step off the line, alternately
    with pytest.raises(InputError, match=r"tolerance 0\.5 % of a step"):
        from_samples(alternating, x, ("a", "b"), step_tolerance=0.005)
    assert from_samples(alternating, x, ("a", "b"), step_tolerance=0.02).t.size == 50
    with pytest.raises(ValueError, match="uniform grid"):
        Recording(t=t**2, positions=x, names=("a", "b"))


def test_a_file_without_header_row_is_refused(tmp_path):
    """Issue 10, item 10: the first sample must not silently become the names."""
    from hkbproof.data.recordings import read_recording

    path = tmp_path / "noheader.csv"
    path.write_text("\n".join(f"{k * 0.01:.2f},{0.1 * k:.3f},{0.2 * k:.3f}" for k in range(50)))
    with pytest.raises(InputError, match="line 1: the first row is all numbers"):
        read_recording(path)


def test_times_in_unix_epoch_seconds_just_work(tmp_path) -> None:
    """Issue 28.8: a lab export timed in epoch seconds (t = 1.7e9 + k/100): a float grid at that
    magnitude is not uniform to rounding, so the times are taken from the first sample, and said."""
    t = 1.7e9 + np.arange(2000) / 100
    lines = ["time,a,b"] + [f"{ti:.2f},{np.sin(0.9 * k / 100):.5f},{np.cos(0.8 * k / 100):.5f}"
                            for k, ti in enumerate(t)]
    path = tmp_path / "epoch.csv"
    path.write_text("\n".join(lines) + "\n")
    for hz in (None, 100.0):
        rec = read_recording(path, resample_hz=hz)
        assert rec.t[0] == pytest.approx(0.0, abs=1e-6) and rec.t[-1] == pytest.approx(19.99, abs=1e-6)
        assert any("t0 = 1700000000" in h for h in rec.history)
    plain = tmp_path / "plain.csv"
    plain.write_text("\n".join(["time,a,b"] + [f"{5 + k / 100:.2f},{np.sin(k / 50):.4f},{np.cos(k / 40):.4f}"
                                                for k in range(500)]) + "\n")
    assert read_recording(plain).t[0] == pytest.approx(5.0)  # ordinary times keep their origin


def _with_frozen_marker(tmp_path, jitter: float):
    rng = np.random.default_rng(0)
    t = np.arange(0, 30, 0.01)
    cols = [np.sin(0.9 * t + k) + 0.02 * rng.standard_normal(t.size) for k in range(3)]
    cols.append(0.3 + jitter * rng.standard_normal(t.size))
    lines = ["time,a,b,c,frozen"] + [",".join([f"{ti:.2f}"] + [f"{c[i]:.6f}" for c in cols]) for i, ti in enumerate(t)]
    path = tmp_path / "frozen.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_dead_sensor_is_refused_by_name_or_dropped_when_asked(tmp_path) -> None:
    """Issue 28.7: a near-constant marker (jitter 1e-4 against the others' noise 0.02) yields a
    phase from noise; it is refused with one line naming it, or dropped with --drop-dead."""
    path = _with_frozen_marker(tmp_path, 1e-4)
    with pytest.raises(InputError, match=r"column 'frozen' varies by .* below 0.5 times the other columns' noise"):
        read_recording(path)
    rec = read_recording(path, drop_dead=True)
    assert rec.names == ("a", "b", "c") and any("dropped column 'frozen'" in h for h in rec.history)
    # a marker that moves, however noisily, is kept
    alive = _with_frozen_marker(tmp_path, 0.5)
    assert read_recording(alive).names == ("a", "b", "c", "frozen")


def test_the_cli_refuses_a_dead_sensor_with_one_line(run_cli, tmp_path) -> None:
    from conftest import assert_one_line_error

    path = _with_frozen_marker(tmp_path, 1e-4)
    assert_one_line_error(run_cli("metrics", str(path)), "column 'frozen'", "--drop-dead")
    res = run_cli("metrics", str(path), "--drop-dead", "--format", "json")
    assert res.returncode == 0 and res.json()["names"] == ["a", "b", "c"]
