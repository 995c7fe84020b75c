"""Synchronization metrics of Richardson et al. as used by the paper (pure numpy/scipy).

Conventions (the paper leaves them unstated; reports repeat them):

* the phase theta_k(t) of node k is the angle of the analytic signal (the Hilbert transform, as scipy.signal.hilbert)
  of its mean-removed position, over the whole record: the paper's N_T samples x_k(t_i) with
  Delta T := T / N_T, which for a simulation are t_i = i Delta T on [0, T) (`simulation.integrate.record_times`;
  the sample at T would begin the next period of the record's DFT);
* q(t) = arg((1/N) sum_k e^{j theta_k}) (cluster phase), phi_k = theta_k - q;
* rho_k = |<e^{j phi_k}>_t| (eq. r1); rho_g(t) = |(1/N) sum_k e^{j (phi_k - phibar_k)}| (eq. r2),
  its mean and population standard deviation over all samples (eq. r3);
* rho_d[k, k'] = |<e^{j (theta_k - theta_k')}>_t| (eq. r4);
* rho_E_k = |<e^{j (theta_k - theta_zeta)}>_t|, rho_E their mean (eq. entrIndexHKB), with
  theta_zeta the exact phase w t - pi/2 of zeta = A sin(w t).

Beyond the paper (options, never the default): phases of the velocities instead of the
positions; a windowed rho_g(t) whose mean relative phases are taken over a sliding window
(so that a slow drift of a person's relative phase is not counted as desynchrony); and
significance by surrogates, seeded: each person's phase circularly shifted by a random lag
(keeps each rhythm exactly, breaks their alignment) and each person's position with its
Fourier phases randomised (keeps each power spectrum, makes the people independent).  The
p-value of a statistic is (1 + #{surrogates >= observed}) / (K + 1); the p-values reported
are the larger of the two kinds (synchronized means above chance under both nulls).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator
from typing import Any

import numpy as np

from hkbproof.simulation.relphase import PAIRS_UP_TO, RelativePhases, Windows, relative_phases, wrap_deg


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


CENTERS = ("mean", "linear", "none")  # what is removed from each signal before its analytic signal


def centred(signals: np.ndarray, center: str = "mean") -> np.ndarray:
    """Each column of signals (M, N) with its mean removed (the paper's convention), its
    least-squares line removed ('linear'), or as it is ('none': multiSyncPy's convention)."""
    x = np.asarray(signals, dtype=float)
    if center == "mean":
        return x - x.mean(axis=0)
    if center == "linear":
        t = np.linspace(-1.0, 1.0, x.shape[0])
        slope = (t @ (x - x.mean(axis=0))) / (t @ t)
        return x - x.mean(axis=0) - t[:, None] * slope[None, :]
    if center == "none":
        return x
    raise ValueError(f"center {center!r}: expected one of {', '.join(CENTERS)}")


def phases(positions: np.ndarray, discard: int = 0, center: str = "mean") -> np.ndarray:
    """theta_k(t) in (-pi, pi], shape (M - discard, N), from positions of shape (M, N)
    centred as `center` says (`centred`).

    The Hilbert transform is taken over the whole record and the first `discard` samples
    are dropped afterwards (so a transient cut does not add a new edge effect)."""
    x = np.asarray(positions, dtype=float)
    if x.ndim != 2 or x.shape[0] < 4:
        raise ValueError(f"positions: expected shape (M, N) with M >= 4, got {x.shape}")
    theta = np.angle(analytic_signal(centred(x, center)))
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


def _shifted(theta: np.ndarray, n_surrogates: int, seed: int) -> Iterator[np.ndarray]:
    """Circular-shift surrogates of the phases theta (M, N): node k's series rolled by an
    independent random lag in [0, M) (seeded)."""
    rng = np.random.default_rng(seed)
    m, n = theta.shape
    rows = np.arange(m)[:, None]
    for _ in range(n_surrogates):
        lags = np.asarray(rng.integers(0, m, size=n))
        yield theta[(rows + lags[None, :]) % m, np.arange(n)[None, :]]


def _phase_randomised(signals: np.ndarray, n_surrogates: int, seed: int, discard: int,
                      center: str = "mean") -> Iterator[np.ndarray]:
    """Phases of phase-randomised surrogates of signals (M, N), centred as the phases were:
    each column's Fourier phases replaced by independent uniform ones (seeded), amplitudes
    kept; the analytic signal is formed in the same pass (the algorithm of `analytic_signal`)."""
    rng = np.random.default_rng(seed)
    x = centred(signals, center)
    spec = np.fft.rfft(x, axis=0)
    m = x.shape[0]
    half = (m + 1) // 2  # positive frequencies 1 .. half - 1 (Nyquist at m // 2 when m is even)
    for _ in range(n_surrogates):
        full = np.zeros((m, x.shape[1]), dtype=complex)
        full[0] = spec[0]
        phase = np.exp(1j * rng.uniform(0, 2 * np.pi, size=(half - 1, x.shape[1])))
        full[1:half] = 2 * spec[1:half] * phase
        if m % 2 == 0:
            full[m // 2] = spec[m // 2]
        yield np.angle(np.fft.ifft(full, axis=0))[discard:]


def rho_g_chance(theta: np.ndarray, n_surrogates: int, seed: int) -> tuple[float, float]:
    """Chance level of the mean of rho_g: each node's phase series is circularly shifted by
    an independent random lag (seeded), which keeps every node's own rhythm and destroys
    their alignment.  Returns (mean, 95th percentile) over the surrogates."""
    if n_surrogates < 1:
        raise ValueError("n_surrogates must be at least 1")
    values = np.array([rho_g(s).mean() for s in _shifted(theta, n_surrogates, seed)])
    return float(values.mean()), float(np.quantile(values, 0.95))


def p_value(observed: float | np.ndarray, surrogates: np.ndarray) -> np.ndarray:
    """(1 + #{surrogates >= observed}) / (K + 1) along axis 0 of surrogates (K, ...)."""
    return (1 + (surrogates >= np.asarray(observed)[None]).sum(axis=0)) / (surrogates.shape[0] + 1)


SURROGATE_METHODS = ("shift", "phase")


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class SurrogateTest:
    """The distributions of mean rho_g (K,) and rho_k (K, N) over K surrogates of one kind."""

    method: str  # 'shift' (circular shifts of the phases) or 'phase' (phase randomisation)
    seed: int
    rho_g: np.ndarray
    rho_k: np.ndarray
    p_rho_g: float
    p_rho_k: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.method, "n": int(self.rho_g.size), "seed": self.seed,
                "rho_g_mean": float(self.rho_g.mean()), "rho_g_p95": float(np.quantile(self.rho_g, 0.95)),
                "rho_g_p_value": self.p_rho_g, "rho_k_p_value": self.p_rho_k.tolist()}


def surrogate_test(signals: np.ndarray, theta: np.ndarray, n_surrogates: int, seed: int, method: str,
                   discard: int = 0, center: str = "mean") -> SurrogateTest:
    """p-values of mean rho_g and every rho_k for the phases theta of `signals` (M, N)
    against K surrogates of `method` (seeded; 'shift' draws the lags `rho_g_chance` draws)."""
    if n_surrogates < 1:
        raise ValueError("n_surrogates must be at least 1")
    if method == "shift":
        gen = _shifted(theta, n_surrogates, seed)
    elif method == "phase":
        gen = _phase_randomised(signals, n_surrogates, seed, discard, center)
    else:
        raise ValueError(f"surrogate method {method!r}: expected one of {SURROGATE_METHODS}")
    g = np.empty(n_surrogates)
    k = np.empty((n_surrogates, theta.shape[1]))
    for s, th in enumerate(gen):
        g[s], k[s] = rho_g(th).mean(), rho_k(th)
    return SurrogateTest(method=method, seed=seed, rho_g=g, rho_k=k, p_rho_g=float(p_value(rho_g(theta).mean(), g)),
                         p_rho_k=p_value(rho_k(theta), k))


def rho_g_windowed(theta: np.ndarray, window: int) -> np.ndarray:
    """rho_g(t) of eq. r2 with each node's mean relative phase taken over the `window` samples
    centred on t (fewer at the ends) instead of the whole record, shape (M,)."""
    phi = theta - cluster_phase(theta)[:, None]
    z = np.exp(1j * phi)
    m = z.shape[0]
    csum = np.vstack([np.zeros((1, z.shape[1]), dtype=complex), np.cumsum(z, axis=0)])
    idx = np.arange(m)
    lo, hi = np.clip(idx - window // 2, 0, m), np.clip(idx + window // 2 + 1, 0, m)
    phibar = np.angle(csum[hi] - csum[lo])
    return np.abs(np.exp(1j * (phi - phibar)).mean(axis=1))


def windowed(theta: np.ndarray, width: int) -> Windows:
    """`Windows` of phases theta (M, N) cut into consecutive windows of `width` samples."""
    count, n = theta.shape[0] // width, theta.shape[1]
    starts = np.arange(count) * width
    g, k, phi = [], [], []
    for s in starts:
        th = theta[s:s + width]
        g.append(float(rho_g(th).mean()))
        k.append(rho_k(th))
        if n <= PAIRS_UP_TO:
            z = np.exp(1j * th)
            phi.append(wrap_deg(np.angle(z.T @ z.conj())))
    return Windows(start=starts, width=width, rho_g=np.array(g), rho_k=np.array(k).reshape(count, n),
                   phi_deg=np.array(phi).reshape(count, n, n) if n <= PAIRS_UP_TO else None)


DYADIC_UP_TO = 3000  # people: above, the N x N dyadic matrix is not computed (10^4: 1.6 GB, 7 GB with temporaries)
INDEPENDENT_MC_UP_TO = 1000  # above: the Rayleigh limit, within 2e-4 of Monte Carlo at N = 1000


@functools.lru_cache(maxsize=64)
def rho_g_independent(n: int, samples: int = 200_000, seed: int = 0) -> float:
    """Expected rho_g(t) when the N phases are independent and uniform: then
    rho_g(t) = |(1/N) sum_k e^{j u_k}| with u_k iid uniform (Monte Carlo, seeded, in blocks of
    10^6 phases; 0.36 for N = 6).  The floor an uncoupled group sits on.  Above
    INDEPENDENT_MC_UP_TO phases the sum is a complex Gaussian and |.| Rayleigh: sqrt(pi / (4N))
    (the Monte Carlo of 200,000 x N phases took 8 GB at N = 1000)."""
    if n > INDEPENDENT_MC_UP_TO:
        return float(np.sqrt(np.pi / (4 * n)))
    rng = np.random.default_rng(seed)
    block = max(1, 10**6 // n)
    total = 0.0
    for start in range(0, samples, block):
        u = rng.uniform(-np.pi, np.pi, size=(min(block, samples - start), n))
        total += float(np.abs(np.exp(1j * u).mean(axis=1)).sum())
    return total / samples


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
    phase_source: str = "position"
    center: str = "mean"
    relative: RelativePhases | None = None
    surrogates: tuple[SurrogateTest, ...] = ()
    rho_g_window: float | None = None  # s
    rho_g_windowed_t: np.ndarray | None = None
    windows: Windows | None = None  # consecutive windows of rho_g_window s

    @property
    def rho_g_p_value(self) -> float | None:
        """The larger p-value of mean rho_g over the surrogate kinds (None without surrogates)."""
        return max((s.p_rho_g for s in self.surrogates), default=None)

    @property
    def rho_k_p_value(self) -> np.ndarray | None:
        return np.max([s.p_rho_k for s in self.surrogates], axis=0) if self.surrogates else None

    @property
    def rho_g_mean(self) -> float:
        return float(self.rho_g_t.mean())

    @property
    def rho_g_std(self) -> float:
        return float(self.rho_g_t.std())

    @property
    def rho_dyadic_mean(self) -> float | None:
        """The mean of rho_d over the N (N - 1) / 2 pairs (None for one person, and above
        DYADIC_UP_TO people, where the matrix is not computed)."""
        n = self.rho_k.size
        return None if n < 2 or self.rho_dyadic.size == 0 else float(self.rho_dyadic[np.triu_indices(n, 1)].mean())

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
            # the N x N matrix up to PAIRS_UP_TO people (10^8 numbers at 10^4 nodes took 22 GB as JSON)
            "rho_dyadic": self.rho_dyadic.tolist() if self.rho_k.size <= PAIRS_UP_TO else None,
            "rho_dyadic_mean": self.rho_dyadic_mean,
            "rho_E": self.rho_E,
            "rho_E_k": None if self.rho_E_k is None else self.rho_E_k.tolist(),
            "phase": self.phase_source,
            "center": self.center,
            "rho_g_p_value": self.rho_g_p_value,
            "rho_k_p_value": None if self.rho_k_p_value is None else self.rho_k_p_value.tolist(),
            "surrogate_tests": [s.to_dict() for s in self.surrogates],
            "rho_g_window": self.rho_g_window,
            "rho_g_windowed_mean": None if self.rho_g_windowed_t is None else float(self.rho_g_windowed_t.mean()),
            "rho_g_windowed_std": None if self.rho_g_windowed_t is None else float(self.rho_g_windowed_t.std()),
        }


def sync_metrics(
    positions: np.ndarray,
    *,
    theta_zeta: np.ndarray | None = None,
    discard: int = 0,
    n_surrogates: int = 0,
    seed: int = 0,
    window: int = 0,
    dt: float | None = None,
    phase_source: str = "position",
    center: str = "mean",
    block: int = 0,
) -> SyncMetrics:
    """Every metric of the module from signals (M, N), the positions as the paper (or the
    velocities, `phase_source` says which); `theta_zeta` (M,) adds rho_E; `n_surrogates` > 0
    adds the chance level of rho_g and the p-values of both surrogate kinds; `window` > 0
    samples (of step dt) adds the windowed rho_g(t) and `block` > 0 samples the metrics of
    consecutive windows (`Windows`); `center` is what `centred` removes."""
    theta = phases(positions, discard, center)
    chance: tuple[float | None, float | None] = (None, None)
    tests: tuple[SurrogateTest, ...] = ()
    if n_surrogates:
        tests = tuple(surrogate_test(positions, theta, n_surrogates, seed, method, discard, center)
                      for method in SURROGATE_METHODS)
        chance = (float(tests[0].rho_g.mean()), float(np.quantile(tests[0].rho_g, 0.95)))  # = rho_g_chance
    rho_e = None if theta_zeta is None else rho_entrainment(theta, np.asarray(theta_zeta)[discard:])
    sliding = rho_g_windowed(theta, window) if window else None
    dyadic = rho_dyadic(theta) if theta.shape[1] <= DYADIC_UP_TO else np.empty((0, 0))
    return SyncMetrics(rho_k=rho_k(theta), rho_g_t=rho_g(theta), rho_dyadic=dyadic,
                       rho_E_k=rho_e, rho_g_chance=chance[0], rho_g_chance_p95=chance[1],
                       rho_g_independent=rho_g_independent(theta.shape[1]), phase_source=phase_source,
                       center=center, relative=relative_phases(theta),
                       surrogates=tests, rho_g_window=None if not window or dt is None else window * dt,
                       rho_g_windowed_t=sliding, windows=windowed(theta, block) if block else None)
