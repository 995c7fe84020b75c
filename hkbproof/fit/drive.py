"""The "entrained, uncoupled" protocol's pieces: a common drive zeta(t) = A sin(w t + phi),
added to every person's acceleration (eq. hkbExtSig, a metronome, music), and no coupling.

A shared rhythm is the classic confound of coupling: people who follow the same metronome
move together without seeing each other.  For a given w the drive is linear in
(a, b) = (A cos phi, A sin phi), a sin(w t) + b cos(w t), shared by every person, so the
protocol is NC plus two shared columns; w is profiled (`fit.protocols`).  The likelihood in
w has a narrow peak every 2 pi / T, so the search starts at the periodogram peak of the NC
residual (a drive is what the nodes' own dynamics leave unexplained, common to all):
`frequency_guess`, refined within `SEARCH_BINS` bins of the zero-padded periodogram.
"""

from __future__ import annotations

import numpy as np

from hkbproof.model.network import Entrainment

COEFFICIENTS = ("a sin", "b cos", "omega_zeta")  # zeta = a sin(w t) + b cos(w t), w = omega_zeta
PARAMETERS = ("amplitude", "frequency", "phase")
PAD = 8  # zero-padding of the periodogram: its bins are 2 pi / (PAD T)
SEARCH_BINS = 2  # the profile searches w within this many padded bins of the guess
LOWEST_PERIODS = 3  # the drive must repeat at least this often in the record


def features(t: np.ndarray, w: float, n: int) -> np.ndarray:
    """(M, N, 2): sin(w t) and cos(w t), the same for every person."""
    col = np.stack([np.sin(w * t), np.cos(w * t)], axis=-1)
    return np.broadcast_to(col[:, None, :], (t.size, n, 2))


def frequency_derivative(t: np.ndarray, w: float, a: float, b: float, n: int) -> np.ndarray:
    """(M, N, 1): d zeta / d w = a t cos(w t) - b t sin(w t), the profile's w as a regressor."""
    col = t * (a * np.cos(w * t) - b * np.sin(w * t))
    return np.broadcast_to(col[:, None, None], (t.size, n, 1))


def frequency_guess(t: np.ndarray, residuals: np.ndarray) -> float:
    """The angular frequency of the largest common component of the residuals (M, N) on
    the uniform times t: the peak of the zero-padded periodogram of their mean, each
    person's residual over its standard deviation, above LOWEST_PERIODS periods per record."""
    sd = residuals.std(axis=0)
    z = (residuals / np.where(sd > 0, sd, 1.0)).mean(axis=1)
    z = z - z.mean()
    dt = float(np.median(np.diff(t)))
    power = np.abs(np.fft.rfft(z * np.hanning(z.size), n=PAD * z.size)) ** 2
    w = 2 * np.pi * np.fft.rfftfreq(PAD * z.size, dt)
    power[w < LOWEST_PERIODS * 2 * np.pi / (t[-1] - t[0])] = 0.0
    return float(w[int(np.argmax(power))])


def search_interval(t: np.ndarray, w: float) -> tuple[float, float]:
    """The bracket of the profile search around a guess w."""
    step = 2 * np.pi / (PAD * (t[-1] - t[0]))
    return max(w - SEARCH_BINS * step, step), w + SEARCH_BINS * step


def parameters(theta: np.ndarray) -> dict[str, float]:
    """(a, b, w) -> amplitude A = |a + i b|, frequency w, phase phi = arg(a + i b)."""
    a, b, w = (float(v) for v in theta)
    return {"amplitude": float(np.hypot(a, b)), "frequency": w, "phase": float(np.arctan2(b, a))}


def entrainment(theta: np.ndarray) -> Entrainment:
    return Entrainment(**parameters(theta))
