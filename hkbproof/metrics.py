"""Synchronization metrics of Richardson et al. as used by the paper (pure numpy/scipy).

Conventions (the paper leaves them unstated; reports repeat them):

* the phase theta_k(t) of node k is the angle of the analytic signal (the Hilbert transform, as scipy.signal.hilbert)
  of its mean-removed position, over the whole record [0, T];
* q(t) = arg((1/N) sum_k e^{j theta_k}) (cluster phase), phi_k = theta_k - q;
* rho_k = |<e^{j phi_k}>_t| (eq. r1); rho_g(t) = |(1/N) sum_k e^{j (phi_k - phibar_k)}| (eq. r2),
  its mean and population standard deviation over all samples (eq. r3);
* rho_d[k, k'] = |<e^{j (theta_k - theta_k')}>_t| (eq. r4);
* rho_E_k = |<e^{j (theta_k - theta_zeta)}>_t|, rho_E their mean (eq. entrIndexHKB), with
  theta_zeta the exact phase w t - pi/2 of zeta = A sin(w t).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import numpy as np


def analytic_signal(x: np.ndarray) -> np.ndarray:
    """x + j H[x] along axis 0 by the FFT (the algorithm of scipy.signal.hilbert: keep DC and
    Nyquist, double positive frequencies, drop negative ones), without importing scipy.signal."""
    m = x.shape[0]
    h = np.zeros(m)
    h[0] = 1.0
    if m % 2 == 0:
        h[m // 2] = 1.0
        h[1:m // 2] = 2.0
    else:
        h[1:(m + 1) // 2] = 2.0
    return np.fft.ifft(np.fft.fft(x, axis=0) * h[:, None], axis=0)


def phases(positions: np.ndarray, discard: int = 0) -> np.ndarray:
    """theta_k(t) in (-pi, pi], shape (M - discard, N), from positions of shape (M, N).

    The Hilbert transform is taken over the whole record and the first `discard` samples
    are dropped afterwards (so a transient cut does not add a new edge effect)."""
    x = np.asarray(positions, dtype=float)
    if x.ndim != 2 or x.shape[0] < 4:
        raise ValueError(f"positions: expected shape (M, N) with M >= 4, got {x.shape}")
    theta = np.angle(analytic_signal(x - x.mean(axis=0)))
    return theta[discard:]


def cluster_phase(theta: np.ndarray) -> np.ndarray:
    """q(t) = atan2(Im q', Re q') with q' = (1/N) sum_k exp(j theta_k), shape (M,)."""
    return np.angle(np.exp(1j * theta).mean(axis=1))


def rho_k(theta: np.ndarray) -> np.ndarray:
    """Degree of synchronization of each node with the group, eq. r1, shape (N,)."""
    phi = theta - cluster_phase(theta)[:, None]
    return np.abs(np.exp(1j * phi).mean(axis=0))


def rho_g(theta: np.ndarray) -> np.ndarray:
    """Group synchronization rho_g(t), eq. r2, shape (M,)."""
    phi = theta - cluster_phase(theta)[:, None]
    phibar = np.angle(np.exp(1j * phi).mean(axis=0))
    return np.abs(np.exp(1j * (phi - phibar[None, :])).mean(axis=1))


def rho_dyadic(theta: np.ndarray) -> np.ndarray:
    """Dyadic synchronization matrix, eq. r4, shape (N, N), symmetric with unit diagonal."""
    z = np.exp(1j * theta)
    d = np.abs(z.T @ z.conj()) / theta.shape[0]
    np.fill_diagonal(d, 1.0)
    return d


def rho_entrainment(theta: np.ndarray, theta_zeta: np.ndarray) -> np.ndarray:
    """rho_E_k of eq. entrIndexHKB, shape (N,); rho_E is its mean."""
    return np.abs(np.exp(1j * (theta - theta_zeta[:, None])).mean(axis=0))


def rho_g_chance(theta: np.ndarray, n_surrogates: int, seed: int) -> tuple[float, float]:
    """Chance level of the mean of rho_g: each node's phase series is circularly shifted by
    an independent random lag (seeded), which keeps every node's own rhythm and destroys
    their alignment.  Returns (mean, 95th percentile) over the surrogates."""
    if n_surrogates < 1:
        raise ValueError("n_surrogates must be at least 1")
    rng = np.random.default_rng(seed)
    m, n = theta.shape
    values = np.empty(n_surrogates)
    rows = np.arange(m)[:, None]
    for s in range(n_surrogates):
        lags = rng.integers(0, m, size=n)
        values[s] = rho_g(theta[(rows + lags[None, :]) % m, np.arange(n)[None, :]]).mean()
    return float(values.mean()), float(np.quantile(values, 0.95))


@functools.lru_cache(maxsize=64)
def rho_g_independent(n: int, samples: int = 200_000, seed: int = 0) -> float:
    """Expected rho_g(t) when the N phases are independent and uniform: then
    rho_g(t) = |(1/N) sum_k e^{j u_k}| with u_k iid uniform (Monte Carlo, seeded; about
    sqrt(pi / (4N)) for large N, 0.36 for N = 6).  The floor an uncoupled group sits on."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-np.pi, np.pi, size=(samples, n))
    return float(np.abs(np.exp(1j * u).mean(axis=1)).mean())


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class SyncMetrics:
    """All phase metrics of one record; arrays are (N,), (M,) or (N, N)."""

    rho_k: np.ndarray
    rho_g_t: np.ndarray
    rho_dyadic: np.ndarray
    rho_E_k: np.ndarray | None = None
    rho_g_chance: float | None = None
    rho_g_chance_p95: float | None = None
    rho_g_independent: float | None = None

    @property
    def rho_g_mean(self) -> float:
        return float(self.rho_g_t.mean())

    @property
    def rho_g_std(self) -> float:
        return float(self.rho_g_t.std())

    @property
    def rho_E(self) -> float | None:
        return None if self.rho_E_k is None else float(self.rho_E_k.mean())

    def to_dict(self) -> dict[str, Any]:
        return {
            "rho_k": self.rho_k.tolist(),
            "rho_g_mean": self.rho_g_mean,
            "rho_g_std": self.rho_g_std,
            "rho_g_chance": self.rho_g_chance,
            "rho_g_chance_p95": self.rho_g_chance_p95,
            "rho_g_independent": self.rho_g_independent,
            "rho_dyadic": self.rho_dyadic.tolist(),
            "rho_E": self.rho_E,
            "rho_E_k": None if self.rho_E_k is None else self.rho_E_k.tolist(),
        }


def sync_metrics(
    positions: np.ndarray,
    *,
    theta_zeta: np.ndarray | None = None,
    discard: int = 0,
    n_surrogates: int = 0,
    seed: int = 0,
) -> SyncMetrics:
    """Every metric of the module from positions (M, N); `theta_zeta` (M,) adds rho_E;
    `n_surrogates` > 0 adds the chance level of rho_g."""
    theta = phases(positions, discard)
    chance: tuple[float | None, float | None] = (None, None)
    if n_surrogates:
        chance = rho_g_chance(theta, n_surrogates, seed)
    rho_e = None if theta_zeta is None else rho_entrainment(theta, np.asarray(theta_zeta)[discard:])
    return SyncMetrics(rho_k=rho_k(theta), rho_g_t=rho_g(theta), rho_dyadic=rho_dyadic(theta),
                       rho_E_k=rho_e, rho_g_chance=chance[0], rho_g_chance_p95=chance[1],
                       rho_g_independent=rho_g_independent(theta.shape[1]))
