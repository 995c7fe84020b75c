"""Measured movement recordings: reading CSV files into a `Recording` on a uniform time grid.

Two layouts are read (the delimiter, comma, semicolon or tab, is taken from the header row):

* wide: a header row, a time column (the first, or the one named by `time_column`), then one
  position column per person, named by its header;
* long: a header row with the columns ``person,time,position`` (any order), one row per sample.

Times are in seconds (`time_unit="ms"` converts), positions in the unit stated (`units`).
The phase metrics and the fit need a uniform grid (`data.timegrid`).  Time stamps are dejittered as pyxdf does
for streamed data: the grid t_0 + k dt is fitted to them by least squares and used when every
stamp lies within `step_tolerance` steps of it (default a quarter step: a 100 Hz export with
+-1 ms jitter, or 120 Hz stamps written to 4 decimals, pass), the samples then being taken as
the device's uniform ones; the note says dt and the largest residual.  A missing sample (a step
of 1.5 grid steps or more) or a drifting rate is refused, the error naming the line and the
option that resamples (`resample=HZ`: a cubic spline through each person's samples, evaluated
on the grid t_0 + k / HZ; see `data.preprocess.resample`).  A gap, a step longer than
`max_gap` (default 0.1 s, a tenth of a second-long movement cycle) and than twice the median
step, is never bridged.  Every error is one line naming the row (line of the file) or column at fault.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from hkbproof.data.preprocess import resample
from hkbproof.data.timegrid import (
    MAX_GAP,
    MIN_SAMPLES,
    STEP_TOLERANCE,
    check_gaps,
    check_times,
    regularise,
    resampling_note,
    uniform_grid,
)
from hkbproof.errors import InputError

LONG_COLUMNS = ("person", "time", "position")
TIME_UNITS = {"s": 1.0, "ms": 1e-3}


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Recording:
    """Positions of N people on a uniform grid: t (M,) in s, positions (M, N) in `units`.

    `history` lists, in order, everything done to the data since it was read (regularised,
    resampled, detrended, filtered), for the reports."""

    t: np.ndarray
    positions: np.ndarray
    names: tuple[str, ...]
    units: str = ""
    source: str = ""
    history: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=float)
        x = np.array(self.positions, dtype=float)
        if t.ndim != 1 or x.ndim != 2 or x.shape[0] != t.size or x.shape[1] != len(self.names):
            raise ValueError(f"Recording: t {t.shape}, positions {x.shape} and {len(self.names)} names do not match")
        if t.size < MIN_SAMPLES or len(self.names) < 2:
            raise ValueError("Recording: needs at least two people and 16 samples")
        steps = np.diff(t)
        if not (np.all(np.isfinite(x)) and np.all(steps > 0) and np.ptp(steps) <= 1e-6 * steps.mean()):
            raise ValueError("Recording: times must increase on a uniform grid and positions be finite")
        for arr in (t, x):
            arr.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "positions", x)
        object.__setattr__(self, "names", tuple(self.names))

    @property
    def N(self) -> int:
        return len(self.names)

    @property
    def dt(self) -> float:
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def rate(self) -> float:
        """Samples per second."""
        return 1.0 / self.dt

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def unit_label(self) -> str:
        return self.units or "arbitrary units"

    def replace(self, **changes: Any) -> Recording:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """What the reports say about the record (not the samples)."""
        return {"source": self.source, "names": list(self.names), "units": self.units, "N": self.N,
                "samples": int(self.t.size), "T": self.duration, "dt": self.dt, "history": list(self.history)}


MAX_POSITION = 1e12  # |position| beyond this is refused: squares and fits of it overflow or lose every digit
DEAD_FACTOR = 0.5  # a column whose spread is below this fraction of the others' noise floor is a dead sensor


def noise_floor(column: np.ndarray) -> float:
    """The sample-to-sample noise of a position column: a robust sigma from its second
    differences (for white noise of sigma s they have spread sqrt(6) s; smooth movement adds
    (omega dt)^2 of its amplitude, negligible at a lab's sampling rates)."""
    d2 = np.diff(column, 2)
    return float(np.median(np.abs(d2 - np.median(d2))) / 0.6745 / np.sqrt(6.0))


def dead_columns(positions: np.ndarray) -> list[tuple[int, float, float]]:
    """(column, its spread, the others' noise floor) for every column whose standard deviation is
    below DEAD_FACTOR times the median noise floor of the other columns: a frozen or
    near-constant marker, whose Hilbert phase would be the phase of noise."""
    if positions.shape[0] < 8 or positions.shape[1] < 2:
        return []
    floors = np.array([noise_floor(positions[:, j]) for j in range(positions.shape[1])])
    spreads = positions.std(axis=0)
    out = []
    for j in range(positions.shape[1]):
        others = float(np.median(np.delete(floors, j)))
        if others > 0 and spreads[j] < DEAD_FACTOR * others:
            out.append((j, float(spreads[j]), others))
    return out


def _drop_dead(positions: np.ndarray, names: tuple[str, ...], label: str,
               drop: bool) -> tuple[np.ndarray, tuple[str, ...], list[str]]:
    """Refuse a dead sensor (one line naming the column), or with `drop` remove it and say so."""
    dead = dead_columns(positions)
    if not dead:
        return positions, names, []
    j, spread, floor = dead[0]
    what = (f"column {names[j]!r} varies by {spread:.3g} (standard deviation), below {DEAD_FACTOR:g} times the "
            f"other columns' noise floor {floor:.3g}")
    if not drop:
        raise InputError(f"{label}{what}: a frozen or dead sensor, whose phase would be noise; remove the "
                         "column or drop it with `drop_dead`")
    keep = [k for k in range(len(names)) if k not in {d[0] for d in dead}]
    notes = [f"dropped column {names[k]!r}: a dead sensor (standard deviation {sp:.3g} below {DEAD_FACTOR:g} x the "
             f"others' noise floor {fl:.3g})" for k, sp, fl in dead]
    return positions[:, keep], tuple(names[k] for k in keep), notes


def _check_people(positions: np.ndarray, names: tuple[str, ...], label: str) -> None:
    if len(names) < 2:
        raise InputError(f"{label}only one person (column {names[0]!r}); synchronization needs at least two"
                         if names else f"{label}no person columns")
    for j, name in enumerate(names):
        col = positions[:, j]
        big = float(np.abs(col).max())
        if big > MAX_POSITION:
            raise InputError(f"{label}column {name!r} holds values up to {big:.3g}, beyond {MAX_POSITION:g}: not a "
                             "position in any unit (rescale the column)")
        if np.ptp(col) <= 1e-12 * max(1.0, big):
            raise InputError(f"{label}column {name!r} is constant ({col[0]:g} throughout): a person who does not "
                             "move has no phase")


def from_samples(t: np.ndarray, positions: np.ndarray, names: tuple[str, ...], *, source: str = "",
                 units: str = "", lines: np.ndarray | None = None, resample_hz: float | None = None,
                 step_tolerance: float = STEP_TOLERANCE, max_gap: float = MAX_GAP,
                 time_column: str = "time", drop_dead: bool = False) -> Recording:
    """A Recording from samples at times t (M,) with positions (M, N), checked as the module
    docstring says; `lines` (M,) are the file's line numbers of the samples, for messages."""
    if not (0 < step_tolerance < 0.5):
        raise InputError(f"`step_tolerance` = {step_tolerance:g}: expected a fraction of a step in (0, 0.5) (at half "
                         "a step a missing sample could pass)")
    label = f"{source}: " if source else ""
    rows = np.arange(2, t.size + 2) if lines is None else lines
    _check_people(positions, names, label)
    check_times(t, rows, label, time_column)
    check_gaps(t, rows, label, time_column, max_gap)
    history = [f"read {t.size} samples of {len(names)} people" + (f" from {source}" if source else "")]
    positions, names, dropped = _drop_dead(positions, names, label, drop_dead)
    _check_people(positions, names, label)
    history += dropped
    if np.spacing(abs(float(t[0]))) > 1e-9 * float(np.median(np.diff(t))):
        # e.g. Unix epoch seconds: a grid t0 + k dt cannot be uniform to rounding at that magnitude
        history.append(f"times taken from the first sample (t0 = {float(t[0]):.10g} s): at that magnitude a float "
                       "grid is not uniform")
        t = t - t[0]
    if resample_hz is None:
        grid, note = regularise(t, rows, label, time_column, step_tolerance)
        x = positions
    else:
        grid = uniform_grid(t[0], t[-1], resample_hz)
        x = resample(t, positions, grid)
        note = resampling_note(resample_hz, np.diff(t), max_gap)
    return Recording(t=grid, positions=x, names=names, units=units, source=source, history=(*history, note))


# ---------------------------------------------------------------- CSV

def _rows(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """(header, [(line number, cells)]) of a CSV file; blank lines and lines starting with #
    are skipped; the delimiter is the first of , ; tab found in the header."""
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path.name}: cannot read as UTF-8 text ({exc.__class__.__name__})") from None
    numbered = [(k, ln) for k, ln in enumerate(text.splitlines(), start=1)
                if ln.strip() and not ln.lstrip().startswith("#")]
    if not numbered:
        raise InputError(f"{path.name}: empty (expected a header row and data rows)")
    first = numbered[0][1]
    delimiter = next((d for d in (",", ";", "\t") if d in first), ",")
    parsed = list(csv.reader((ln for _, ln in numbered), delimiter=delimiter))
    header = [h.strip() for h in parsed[0]]
    if all(_looks_numeric(h) for h in header):
        raise InputError(f"{path.name} line {numbered[0][0]}: the first row is all numbers, so the file has no header "
                         "row; add one (time, then one name per person)")
    for j, h in enumerate(header):
        if not h:
            raise InputError(f"{path.name} line {numbered[0][0]}: column {j + 1} has no name")
        if h in header[:j]:
            raise InputError(f"{path.name} line {numbered[0][0]}: duplicate column {h!r}")
    return header, [(numbered[k][0], cells) for k, cells in enumerate(parsed[1:], start=1)]


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _number(cell: str, where: str) -> float:
    text = cell.strip()
    if not text:
        raise InputError(f"{where}: empty cell (drop the row and use `resample_hz` = HZ to bridge it)")
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{where}: {text[:30]!r} is not a number") from None
    if not np.isfinite(v):
        raise InputError(f"{where}: {text!r} is not a finite number")
    return v


def _table(path: Path, header: list[str], rows: list[tuple[int, list[str]]],
           columns: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """(line numbers (M,), values (M, len(columns))) of the numeric cells in `columns`."""
    out = np.empty((len(rows), len(columns)))
    lines = np.empty(len(rows), dtype=int)
    for r, (line, cells) in enumerate(rows):
        if len(cells) != len(header):
            raise InputError(f"{path.name} line {line}: {len(cells)} cells, the header has {len(header)}")
        lines[r] = line
        for c, j in enumerate(columns):
            out[r, c] = _number(cells[j], f"{path.name} line {line}, column {header[j]!r}")
    return lines, out


def read_recording(path: str | Path, *, time_column: str | None = None, time_unit: str = "s", units: str = "",
                   resample_hz: float | None = None, step_tolerance: float = STEP_TOLERANCE,
                   max_gap: float = MAX_GAP, drop_dead: bool = False) -> Recording:
    """A Recording from a wide or long CSV file (see the module docstring).  A dead sensor (a
    column that varies less than the others' noise floor, `dead_columns`) is refused, or with
    `drop_dead` removed and noted in the history."""
    p = Path(path)
    if time_unit not in TIME_UNITS:
        raise InputError(f"`time_unit` {time_unit!r}: expected one of {', '.join(TIME_UNITS)}")
    if resample_hz is not None and not (np.isfinite(resample_hz) and resample_hz > 0):
        raise InputError(f"`resample_hz` = {resample_hz!r}: expected a positive rate in Hz")
    header, rows = _rows(p)
    if not rows:
        raise InputError(f"{p.name}: a header row but no data rows")
    scale = TIME_UNITS[time_unit]
    common: dict[str, Any] = {"source": p.name, "units": units, "resample_hz": resample_hz,
                              "step_tolerance": step_tolerance, "max_gap": max_gap, "drop_dead": drop_dead}
    if sorted(h.lower() for h in header) == sorted(LONG_COLUMNS) and time_column is None:
        return _long(p, header, rows, scale, common)
    tcol = 0 if time_column is None else _column(p, header, time_column)
    people = [j for j in range(len(header)) if j != tcol]
    lines, values = _table(p, header, rows, [tcol, *people])
    return from_samples(values[:, 0] * scale, values[:, 1:], tuple(header[j] for j in people), lines=lines,
                        time_column=header[tcol], **common)


def _column(path: Path, header: list[str], name: str) -> int:
    if name not in header:
        raise InputError(f"{path.name}: `time_column` {name!r} is not a column (columns: {', '.join(header)})")
    return header.index(name)


def _long(path: Path, header: list[str], rows: list[tuple[int, list[str]]], scale: float,
          common: dict[str, Any]) -> Recording:
    """The long layout person,time,position: one series per person, in order of first appearance."""
    col = {h.lower(): j for j, h in enumerate(header)}
    lines, values = _table(path, header, rows, [col["time"], col["position"]])
    people = [cells[col["person"]].strip() for _, cells in rows]
    for (line, _), who in zip(rows, people, strict=True):
        if not who:
            raise InputError(f"{path.name} line {line}, column {header[col['person']]!r}: empty person name")
    names = tuple(dict.fromkeys(people))
    series = {}
    for name in names:
        idx = np.array([k for k, who in enumerate(people) if who == name])
        series[name] = (values[idx, 0] * scale, values[idx, 1], lines[idx])
    t0, _, l0 = series[names[0]]

    def same_times(name: str) -> bool:
        tn = series[name][0]
        return tn.shape == t0.shape and bool(np.allclose(tn, t0, rtol=0, atol=1e-9 * max(1.0, abs(t0[-1]))))

    tname = header[col["time"]]
    if all(same_times(n) for n in names):
        return from_samples(t0, np.stack([series[n][1] for n in names], axis=1), names, lines=l0,
                            time_column=tname, **common)
    if common["resample_hz"] is None:
        other = next(n for n in names if not same_times(n))
        raise InputError(f"{path.name}: person {other!r} is sampled at other times than {names[0]!r} (line "
                         f"{series[other][2][0]}); put them on one grid with `resample_hz` = HZ")
    # each person checked alone, then every one resampled onto the span that all of them cover
    for n in names:
        tn, _, ln = series[n]
        check_times(tn, ln, f"{path.name}: person {n!r}: ", tname)
        check_gaps(tn, ln, f"{path.name}: person {n!r}: ", tname, common["max_gap"])
    start, stop = max(s[0][0] for s in series.values()), min(s[0][-1] for s in series.values())
    if stop <= start:
        raise InputError(f"{path.name}: the people's records do not overlap in time")
    rate = common["resample_hz"]
    grid = uniform_grid(start, stop, rate)
    x = np.stack([resample(series[n][0], series[n][1][:, None], grid)[:, 0] for n in names], axis=1)
    _check_people(x, names, f"{path.name}: ")
    steps = np.concatenate([np.diff(series[n][0]) for n in names])
    x, names, dropped = _drop_dead(x, names, f"{path.name}: ", common["drop_dead"])
    _check_people(x, names, f"{path.name}: ")
    history = (f"read {len(rows)} samples of {len(names)} people from {path.name} (long layout, own times "
               "per person)", resampling_note(rate, steps, common["max_gap"])
               + f", over [{start:g}, {grid[-1]:g}] s where every person is recorded", *dropped)
    return Recording(t=grid, positions=x, names=names, units=common["units"], source=path.name, history=history)
