"""The observed rung: the least scale along a ray at which the group synchronizes in simulation.

Every scale is run from `members` initial states at once in the sweep kernels
(`sweep.kernels.integrate_batch`, RK4 at dt): member 0 starts at the network's x0, the others
uniformly at random in the box (seeded).  Three criteria, each asked of every member:

* `eta`: bounded disagreement, as in the paper's theorems: max eta(t) over the second half of
  the run (eq. gbseqdef) is at most ETA_LEVEL (5 %) of the largest |x(t)| there;
* `rho`: the time mean of rho_g (eqs. r2, r3) over the run is at least RHO_LEVEL (0.9);
* `lock`: frequency locking, no node slips against another: over the tail (from half to
  TAIL_END of the run, clear of the analytic signal's end effects) the unwrapped phase
  difference of every pair of nodes (of every node and the group phase above PAIRS_MAX nodes)
  stays within an arc shorter than pi (a slip moves it by 2 pi).

For each criterion the threshold is the least scale from which on every larger scale of the
grid passes: bracketed on a log grid of scales, then narrowed by rounds of REFINE_POINTS
scales inside the bracket (a bisection that uses the batch's width), to a relative width
below RTOL.  A criterion that passes at a scale and fails again above it is reported
(`relapses`, and `first`, the least passing scale, narrowed the same way: a window of
synchrony that closes again, as HKB coupling's on paper-6).  Scales from the first at which a
run diverges on are left out (`diverged_from`): the fixed-step RK4 is unstable there for stiff
couplings (HKB's gain grows with the squared mismatch), so nothing is concluded from them.
Everything here is an estimate.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.fft
import scipy.sparse as sp

from hkbproof.model.couplings import Coupling
from hkbproof.model.network import PARAMETER_NAMES, Box, Network
from hkbproof.sweep import kernels
from hkbproof.sweep.metrics_batch import batch_metrics

CRITERIA = ("eta", "rho", "lock")
NOTIONS = {"eta": "bounded disagreement (eta)", "rho": "phase synchrony (mean rho_g)", "lock": "frequency locking"}
ETA_LEVEL = 0.05
RHO_LEVEL = 0.9
TAIL_END = 0.95
PAIRS_MAX = 32
GRID = np.geomspace(1e-3, 10.0, 25)
REFINE_POINTS = 7
RTOL = 0.01
SAMPLE_EVERY = 5
# samples per chunk of `_phase_arc`: at most 64 MiB of complex temporaries (measured: 100 runs of 6 nodes
# at once cost 1.7 s when their 115 MB were freshly mapped pages, 0.3 s in two chunks)
ARC_CHUNK = 1 << 22


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Runs:
    """Per scale (S,) and member (K): eta tail over the state scale, mean rho_g, the widest
    pair's phase arc over the tail (rad), divergence."""

    scales: np.ndarray
    eta_ratio: np.ndarray
    rho_g: np.ndarray
    arc: np.ndarray
    diverged: np.ndarray

    @property
    def diverged_from(self) -> float | None:
        """The least scale at which some run diverged (None: none did)."""
        bad = np.flatnonzero(self.diverged.any(axis=1))
        return float(self.scales[bad[0]]) if bad.size else None

    def judged(self) -> Runs:
        """The scales below `diverged_from`."""
        keep = self.scales < (self.diverged_from or np.inf)
        return Runs(**{f.name: getattr(self, f.name)[keep] for f in dataclasses.fields(self)})

    def passes(self, criterion: str) -> np.ndarray:
        """(S,) does every member pass `criterion` at each scale?"""
        ok = {"eta": self.eta_ratio <= ETA_LEVEL, "rho": self.rho_g >= RHO_LEVEL, "lock": self.arc < np.pi}[criterion]
        return np.all(ok & ~self.diverged, axis=1)

    def join(self, other: Runs) -> Runs:
        order = np.argsort(np.concatenate([self.scales, other.scales]), kind="stable")
        return Runs(**{f.name: np.concatenate([getattr(self, f.name), getattr(other, f.name)])[order]
                       for f in dataclasses.fields(self)})


@dataclasses.dataclass(frozen=True, kw_only=True)
class Observed:
    """The thresholds by criterion (None: not reached on the grid; 0.0: passes at every scale
    of the grid), each with its bracket, the relapses, and the runs for the figure."""

    thresholds: dict[str, float | None]
    brackets: dict[str, tuple[float, float] | None]
    relapses: dict[str, tuple[float, ...]]
    first: dict[str, float | None]
    members: int
    T: float
    dt: float
    seed: int
    box: Box
    runs: Runs


def initial_states(network: Network, box: Box, members: int, seed: int) -> np.ndarray:
    """(N, 2, members): x0, then uniform draws in the box."""
    rng = np.random.default_rng(seed)
    draws = rng.uniform(-1.0, 1.0, size=(network.N, 2, members)) * np.array([box.x1_max, box.x2_max])[None, :, None]
    draws[:, :, 0] = network.x0
    return draws


def _phase_arc(records: np.ndarray) -> np.ndarray:
    """(B,) the widest arc of a pairwise (or node-to-group) unwrapped phase difference over the
    tail, from positions `records` (B, N, M), a chunk of members at a time (ARC_CHUNK)."""
    step = max(1, ARC_CHUNK // max(1, records.shape[1] * records.shape[2]))
    return np.concatenate([_arcs(records[k:k + step]) for k in range(0, len(records), step)])


def _arcs(records: np.ndarray) -> np.ndarray:
    m = records.shape[-1]
    spectrum = scipy.fft.fft(records - records.mean(axis=-1, keepdims=True), axis=-1, workers=-1)
    spectrum[..., 1:(m + 1) // 2] *= 2  # the analytic signal (scipy.signal.hilbert's, with threads)
    spectrum[..., (m + 2) // 2:] = 0
    z = scipy.fft.ifft(spectrum, axis=-1, workers=-1)
    tail = slice(m // 2, int(TAIL_END * m))
    theta = np.unwrap(np.angle(z[..., tail]), axis=-1)
    b, n, _ = theta.shape
    if n > PAIRS_MAX:
        group = np.unwrap(np.angle(np.exp(1j * theta).mean(axis=1)), axis=-1)
        diff = theta - group[:, None, :]
    else:
        i, j = np.triu_indices(n, 1)
        diff = theta[:, i, :] - theta[:, j, :]
    return np.ptp(diff, axis=-1).max(axis=1) if diff.shape[1] else np.zeros(b)


def run_scales(network: Network, direction: Coupling, scales: np.ndarray, x0: np.ndarray, *,
               T: float, dt: float) -> Runs:
    """Every scale from every initial state, in one batch."""
    k = x0.shape[-1]
    couplings = [direction.with_scale(float(s)) for s in scales]
    coef = [c.kernel_coefficients() for c in couplings]
    s_count = len(scales)
    batch = kernels.Batch(
        adjacency=sp.csr_array(network.adjacency), kind=direction.kind,
        **{p: np.repeat(getattr(network, p)[:, None], s_count * k, axis=1) for p in PARAMETER_NAMES},
        x0=np.tile(x0, (1, 1, s_count)),
        coef1=np.repeat([float(c1[0]) for c1, _ in coef], k), coef2=np.repeat([float(c2[0]) for _, c2 in coef], k),
        amplitude=np.zeros(s_count * k), frequency=np.ones(s_count * k))
    traj = kernels.integrate_batch(batch, T=T, dt=dt, sample_every=SAMPLE_EVERY)
    rec = traj.records  # (B, N, 2, M)
    half = rec.shape[-1] // 2
    with np.errstate(invalid="ignore"):
        tail = rec[..., half:]
        e = np.sqrt(((tail - tail.mean(axis=1, keepdims=True)) ** 2).sum(axis=(1, 2))).max(axis=-1)
        size = np.sqrt((tail**2).sum(axis=(1, 2))).max(axis=-1)
        rho = batch_metrics(traj, batch.frequency, ("rho_g_mean",))["rho_g_mean"]
        arc = _phase_arc(rec[:, :, 0, :])
    diverged = traj.diverged | ~np.isfinite(e)
    shape = (s_count, k)
    return Runs(scales=np.asarray(scales, dtype=float), eta_ratio=(e / size).reshape(shape), rho_g=rho.reshape(shape),
                arc=np.where(diverged, np.inf, arc).reshape(shape), diverged=diverged.reshape(shape))


def _threshold(runs: Runs, criterion: str) -> tuple[float | None, tuple[float, float] | None, tuple[float, ...]]:
    runs = runs.judged()
    ok = runs.passes(criterion)
    relapses = tuple(float(s) for s in runs.scales[1:][ok[:-1] & ~ok[1:]]) if ok.size else ()
    if not ok.size or not ok[-1]:
        return None, None, relapses
    failing = np.flatnonzero(~ok)
    if failing.size == 0:
        return 0.0, None, relapses
    i = int(failing[-1])
    return float(runs.scales[i + 1]), (float(runs.scales[i]), float(runs.scales[i + 1])), relapses


def _first(runs: Runs, criterion: str) -> tuple[float | None, tuple[float, float] | None]:
    """The least passing scale and the bracket below it (None where it is the grid's first)."""
    runs = runs.judged()
    ok = np.flatnonzero(runs.passes(criterion))
    if not ok.size:
        return None, None
    i = int(ok[0])
    return float(runs.scales[i]), (None if i == 0 else (float(runs.scales[i - 1]), float(runs.scales[i])))


def _wide(bracket: tuple[float, float]) -> bool:
    return bracket[1] / bracket[0] - 1 >= RTOL


def observed_thresholds(network: Network, direction: Coupling, box: Box, *, members: int = 16, T: float = 600.0,
                        dt: float = 0.01, seed: int = 0, grid: np.ndarray = GRID) -> Observed:
    """The observed rung of the module docstring along the ray of `direction`."""
    x0 = initial_states(network, box, members, seed)
    runs = run_scales(network, direction, grid, x0, T=T, dt=dt)
    while True:  # every criterion's brackets (threshold and first pass) narrowed in the same batch
        brackets = [b for c in CRITERIA for b in (_threshold(runs, c)[1], _first(runs, c)[1])
                    if b is not None and _wide(b)]
        if not brackets:
            break
        inner = np.unique(np.concatenate([np.geomspace(*b, REFINE_POINTS + 2)[1:-1] for b in brackets]))
        runs = runs.join(run_scales(network, direction, inner, x0, T=T, dt=dt))
    found = {c: _threshold(runs, c) for c in CRITERIA}
    first = {c: _first(runs, c)[0] for c in CRITERIA}
    return Observed(thresholds={c: f[0] for c, f in found.items()}, brackets={c: f[1] for c, f in found.items()},
                    relapses={c: f[2] for c, f in found.items()}, first=first, members=members, T=T, dt=dt,
                    seed=seed, box=box, runs=runs)
