"""The time grid of a recording: the stamps checked (increasing, no gap), dejittered onto the
uniform grid t0 + k dt fitted to them by least squares when every stamp lies within
`step_tolerance` steps of it (as pyxdf does for streamed data), else refused with the place named
(a missing sample, a drifting clock); and the grid that resampling puts a record on.  Places are
a CSV file's lines, or a C3D file's frames (the time column FRAME)."""

from __future__ import annotations

import numpy as np

from hkbproof.errors import InputError

STEP_TOLERANCE = 0.25  # the largest distance of a stamp from the fitted uniform grid, in steps
MAX_GAP = 0.1  # s: the longest step that resampling may bridge
MIN_SAMPLES = 16
FRAME = "frame"  # the time column of a record read from frames (C3D): places are frame numbers


def _place(row: int, column: str) -> str:
    """'line 12, column 'time'' in a CSV file; 'frame 12' in a record of frames."""
    return f"frame {row}" if column == FRAME else f"line {row}, column {column!r}"


def check_times(t: np.ndarray, rows: np.ndarray, label: str, column: str) -> None:
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise InputError(f"{label}{_place(rows[k], column)}: t = {t[k]:g} does not come after "
                         f"t = {t[k - 1]:g} at {_place(rows[k - 1], column)} (times must increase)")
    if t.size < MIN_SAMPLES:
        raise InputError(f"{label}{t.size} samples; at least {MIN_SAMPLES} are needed")


def check_gaps(t: np.ndarray, rows: np.ndarray, label: str, column: str, max_gap: float) -> None:
    """A gap is a step longer than max_gap and than twice the median step."""
    steps = np.diff(t)
    long = np.flatnonzero(steps > max(max_gap, 2 * float(np.median(steps))))
    if long.size:
        k = int(long[0])
        raise InputError(f"{label}{_place(rows[k + 1], column)}: gap of {steps[k]:.4g} s "
                         f"(t = {t[k]:g} to {t[k + 1]:g}), longer than `max_gap` = {max_gap:g} s")


def _grid_fit(t: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, float]:
    """The least-squares line t ~ t0 + k dt at the sample numbers k: (the grid, dt)."""
    kc, tc = k - k.mean(), t - t.mean()
    dt = float(kc @ tc / (kc @ kc))
    return float(t.mean()) + kc * dt, dt


def regularise(t: np.ndarray, rows: np.ndarray, label: str, column: str, tolerance: float) -> tuple[np.ndarray, str]:
    """The uniform grid t0 + k dt fitted to the stamps by least squares (pyxdf's dejitter), when
    every stamp lies within `tolerance` steps of it, and what was done; else refused, naming a
    missing sample (a long step that, counted as two, puts every stamp on the grid) or the stamp
    farthest from the grid."""
    k = np.arange(t.size, dtype=float)
    grid, dt = _grid_fit(t, k)
    residual = np.abs(t - grid)
    worst = int(np.argmax(residual))
    off = float(residual[worst])
    if off <= tolerance * dt:
        return grid, (f"time stamps dejittered: the uniform grid t0 + k dt fitted by least squares, dt = {dt:.6g} s "
                      f"({1 / dt:.6g} Hz); largest residual {off:.2g} s ({100 * off / dt:.2g} % of a step, tolerance "
                      f"{100 * tolerance:g} %)")
    hint = f"resample onto a uniform grid with `resample_hz` = HZ (e.g. `resample_hz` = {float(f'{1 / dt:.3g}'):g})"
    steps = np.diff(t)
    long = np.flatnonzero(steps > 1.5 * dt)
    for j in long[:8]:
        lost = round(steps[j] / dt) - 1
        g, d = _grid_fit(t, k + lost * (k > j))
        if np.abs(t - g).max() <= tolerance * d:
            what = "a sample is missing" if lost == 1 else f"{lost} samples are missing"
            raise InputError(f"{label}{_place(rows[j + 1], column)}: {what} (step {steps[j]:.6g} s, "
                             f"{steps[j] / d:.3g} steps of the fitted grid dt = {d:.6g} s); {hint}")
    longs = "" if not long.size else (" (steps of more than 1.5 grid steps, samples missing?, at "
                                      + ", ".join(_place(rows[j + 1], column) for j in long[:3])
                                      + (f" and {long.size - 3} more" if long.size > 3 else "") + ")")
    raise InputError(
        f"{label}{_place(rows[worst], column)}: t = {t[worst]:.6g} is {off:.3g} s ({100 * off / dt:.3g} % of a "
        f"step) off the uniform grid fitted to the stamps (dt = {dt:.6g} s; tolerance {100 * tolerance:g} % of a step, "
        f"`step_tolerance`): the rate drifts or the stamps jitter more{longs}; {hint}")


def resampling_note(rate: float, steps: np.ndarray, max_gap: float) -> str:
    return (f"resampled onto a uniform grid at {rate:g} Hz by a cubic spline (not-a-knot) through each "
            f"person's samples (recorded steps {np.min(steps):.4g} to {np.max(steps):.4g} s; gaps up to "
            f"--max-gap {max_gap:g} s may be bridged)")


def uniform_grid(start: float, stop: float, rate: float) -> np.ndarray:
    """start + k / rate for every k with start + k / rate <= stop."""
    grid = start + np.arange(int(np.floor((stop - start) * rate * (1 + 1e-12))) + 1) / rate
    if grid.size < MIN_SAMPLES:
        raise InputError(f"`resample_hz` = {rate:g}: only {grid.size} samples on the new grid")
    return grid
