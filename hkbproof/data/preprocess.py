"""Preparing measured positions for the metrics and the fit: resampling, detrending,
zero-phase band-pass filtering, and derivatives by Savitzky-Golay filters.

Defaults (and why): nothing is changed unless asked.  The paper removes only each
position's mean before the Hilbert transform (metrics.phases does that), so detrending is
off; a band-pass is off too, and when asked for it is a Butterworth filter run forwards and
backwards (scipy.signal.sosfiltfilt: zero phase, so phases are not shifted; the stated
order is per pass, the amplitude response is squared).  `suggest_band` proposes [f/2, 2f]
around the people's movement frequencies.

Velocity and acceleration, which the fit needs (eq. hkbInternalDynamics is a second-order
equation in the position), are local polynomial fits: a Savitzky-Golay filter of order 4
over a window of a quarter of the shortest movement period (`savgol_window`).  The filter
passes polynomials of degree <= 4 exactly; on a sinusoid of period P it attenuates the
velocity by 7e-4 and the acceleration by 5e-4 for a window P / 4, and the third harmonic
(period P / 3, where the HKB damping terms show) by 5 % and 3 % (`savgol_gain`: the bias the
fit inherits).  White noise of variance s^2 reaches the velocity with variance 75 s^2 /
(n^3 dt^2) and the acceleration with 9e3 s^2 / (n^5 dt^4) for a window of n samples.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from hkbproof.errors import InputError

# scipy.signal and scipy.interpolate are imported where used: `import hkbproof` stays fast

if TYPE_CHECKING:
    from hkbproof.data.recordings import Recording

SG_ORDER = 4
SG_PERIOD_FRACTION = 0.25  # window = this fraction of the shortest movement period
BAND_ORDER = 2


def resample(t: np.ndarray, x: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Positions x (M, N) sampled at times t, evaluated on `grid` by a not-a-knot cubic spline
    through the samples (exact for cubics; for a movement of period P sampled every h the
    error is about (2 pi h / P)^4 / 384 of the amplitude)."""
    from scipy.interpolate import CubicSpline

    return np.asarray(CubicSpline(t, x, axis=0, bc_type="not-a-knot")(grid))


def movement_frequencies(positions: np.ndarray, dt: float) -> np.ndarray:
    """Each person's mean movement frequency in Hz (N,): the slope of the unwrapped Hilbert
    phase of the mean-removed position, fitted over the middle 80 % of the record (the
    transform's edge effects left out)."""
    from hkbproof.simulation.metrics import phases

    theta = np.unwrap(phases(positions), axis=0)
    m = theta.shape[0]
    mid = slice(m // 10, m - m // 10)
    t = np.arange(m)[mid] * dt
    slope = np.polyfit(t, theta[mid], 1)[0]
    return np.abs(slope) / (2 * np.pi)


def suggest_band(frequencies: np.ndarray) -> tuple[float, float]:
    """[f_min / 2, 2 f_max] in Hz: wide enough for the people's own rhythms and their
    slowing or speeding up, narrow enough to drop drift and tremor."""
    return float(np.min(frequencies) / 2), float(2 * np.max(frequencies))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Preprocessing:
    """What is done to a record before the metrics or the fit: a linear detrend of each
    position, and a zero-phase Butterworth band-pass [lo, hi] Hz of `order` per pass."""

    detrend: bool = False
    band: tuple[float, float] | None = None
    order: int = BAND_ORDER

    def __post_init__(self) -> None:
        if self.band is not None:
            lo, hi = self.band
            if not (0 < lo < hi):
                raise InputError(f"`band` {lo:g},{hi:g}: expected 0 < LO < HI (Hz)")
        if not 1 <= self.order <= 8:
            raise InputError(f"band-pass order {self.order}: expected 1 to 8")

    def describe(self) -> str:
        parts = ["each position's mean removed (as the paper)"]
        parts.append("linear trend removed" if self.detrend else "no detrending")
        if self.band is None:
            parts.append("no band-pass")
        else:
            parts.append(f"zero-phase Butterworth band-pass {self.band[0]:g} to {self.band[1]:g} Hz, order "
                         f"{self.order} run forwards and backwards (scipy.signal.sosfiltfilt)")
        return "; ".join(parts)


def bandpass(x: np.ndarray, rate: float, band: tuple[float, float], order: int = BAND_ORDER) -> np.ndarray:
    """Zero-phase Butterworth band-pass of x (M, N) along time."""
    from scipy.signal import butter, sosfiltfilt

    lo, hi = band
    if hi >= rate / 2:
        raise InputError(f"`band` {lo:g},{hi:g}: HI must be below the Nyquist frequency {rate / 2:g} Hz")
    sos = butter(order, [lo, hi], btype="bandpass", fs=rate, output="sos")
    padlen = min(x.shape[0] - 1, int(3 * rate / lo))  # three periods of the lowest frequency kept
    return np.asarray(sosfiltfilt(sos, x, axis=0, padlen=padlen))


def preprocess(recording: Recording, settings: Preprocessing) -> Recording:
    """The record after `settings` (unchanged when nothing is asked), with its history extended."""
    from scipy.signal import detrend

    x = recording.positions
    notes = []
    if settings.detrend:
        x = detrend(x, axis=0, type="linear")
        notes.append("linear trend removed from each position (scipy.signal.detrend)")
    if settings.band is not None:
        x = bandpass(x, recording.rate, settings.band, settings.order)
        notes.append(f"band-pass {settings.band[0]:g} to {settings.band[1]:g} Hz (Butterworth, order "
                     f"{settings.order}, forwards and backwards: zero phase)")
    if not notes:
        return recording
    return recording.replace(positions=x, history=(*recording.history, *notes))


# ---------------------------------------------------------------- derivatives

def savgol_window(frequencies: np.ndarray, dt: float, order: int = SG_ORDER,
                  fraction: float = SG_PERIOD_FRACTION) -> float:
    """The default window in s: `fraction` (a quarter) of the shortest movement period, at
    least order + 3 samples."""
    period = 1.0 / float(np.max(frequencies))
    return max(fraction * period, (order + 3) * dt)


def window_samples(window: float, dt: float, order: int = SG_ORDER) -> int:
    """The odd number of samples closest to `window` s (at least order + 3, odd)."""
    n = max(round(window / dt), order + 2)
    return n if n % 2 else n + 1


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Derivatives:
    """Smoothed position, velocity and acceleration (M, N) by one Savitzky-Golay filter."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    window: float  # s
    samples: int
    order: int

    @property
    def half(self) -> int:
        """Samples at each end where the filter falls back on an edge polynomial."""
        return self.samples // 2


def derivatives(x: np.ndarray, dt: float, window: float, order: int = SG_ORDER) -> Derivatives:
    """Savitzky-Golay estimates of x, x' and x'' along axis 0 (window in s)."""
    from scipy.signal import savgol_filter

    n = window_samples(window, dt, order)
    if n > x.shape[0]:
        raise InputError(f"derivative window {window:g} s is longer than the record")
    kw = {"window_length": n, "polyorder": order, "axis": 0, "mode": "interp"}
    return Derivatives(position=savgol_filter(x, **kw), velocity=savgol_filter(x, deriv=1, delta=dt, **kw),
                       acceleration=savgol_filter(x, deriv=2, delta=dt, **kw), window=n * dt, samples=n,
                       order=order)


def savgol_gain(period: float, window: float, dt: float, deriv: int, order: int = SG_ORDER) -> float:
    """Measured gain of the Savitzky-Golay k-th derivative on a sinusoid of `period` s:
    the filter's output amplitude over the exact derivative's (1 is unbiased)."""
    from scipy.signal import savgol_coeffs

    n = window_samples(window, dt, order)
    coeffs = savgol_coeffs(n, order, deriv=deriv, delta=dt, use="dot")
    w = 2 * np.pi / period
    k = np.arange(n) - n // 2
    response = np.abs(np.sum(coeffs * np.exp(1j * w * k * dt)))
    return float(response / w**deriv)
