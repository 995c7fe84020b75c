"""Simulation checks of the QUAD certificate: how does the proven epsilon compare with eta?

`quad_study` is what `hkbproof quad` runs: c-bar, the certificate at c (default 1.02 c-bar),
trajectory bounds (given, or read off a simulation at c: an estimate, not a proof), the tail
of eta at c and at other couplings of interest, the other splits for comparison, and a scan of
the measured eta tail against c beside the epsilon(c) curve.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np

from . import graphs
from .certificate import QuadResult, certify_epsilon, certify_quad
from .couplings import FullState
from .model import Network
from .quad import Bounds, Split, averaged_linear_split, coupling_gamma, paper_split, zero_split
from .simulate import eta_tail_max, simulate, trajectory_bounds


def with_coupling(network: Network, c: float) -> Network:
    """The network under the linear coupling of eq. qvflc with strength c and its Gamma."""
    return network.replace(coupling=FullState(c=c, Gamma=coupling_gamma(network)))


@functools.lru_cache(maxsize=64)
def _measure(network: Network, c: float, T: float) -> tuple[float, float, float]:
    """(p_M, v_M, eta tail) of one run at coupling c.  A study asks for the bounds, the eta
    tail and a scan point at the same c; one run serves all three (Network hashes by
    identity, and only the three numbers are kept)."""
    traj = simulate(with_coupling(network, c), T=T)
    p, v = trajectory_bounds(traj)
    return p, v, eta_tail_max(traj)


def simulated_bounds(network: Network, c: float, *, T: float) -> Bounds:
    """(p_M, v_M) of a run at coupling c: sup over the record, so an estimate of hypothesis 4."""
    p, v, _ = _measure(network, float(c), float(T))
    return Bounds(p_M=p, v_M=v, source="simulated")


def eta_tail(network: Network, c: float, *, T: float) -> float:
    """max eta(t) over the last half of a run at coupling c (the measured lim eta)."""
    return _measure(network, float(c), float(T))[2]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Scan:
    """Measured eta tail on a grid of c, and the proven epsilon(c) on a finer grid."""

    c: tuple[float, ...]
    eta_tail: tuple[float, ...]
    c_eps: tuple[float, ...]
    epsilon: tuple[float | None, ...]
    epsilon_sound: tuple[float | None, ...]
    T: float

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SplitRow:
    label: str
    A: tuple[tuple[float, float], tuple[float, float]]
    c_bar: float | None
    m_bar: float | None
    epsilon: float | None
    reason: str | None

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class QuadStudy:
    result: QuadResult
    simulation: dict[str, float] | None
    extra: tuple[tuple[float, float], ...]
    splits: tuple[SplitRow, ...]
    scan: Scan | None
    findings: dict[str, Any]
    T: float

    def to_dict(self) -> dict[str, Any]:
        return {**self.result.to_dict(), "simulation": self.simulation,
                "simulations": [{"c": c, "eta_tail_max": e} for c, e in self.extra],
                "splits": [s.to_dict() for s in self.splits], "scan": self.scan and self.scan.to_dict(),
                "findings": self.findings, "T": self.T}


def scan_c(network: Network, result: QuadResult, c_grid: np.ndarray, c_eps: np.ndarray, *, T: float) -> Scan:
    """eta tail at every c of `c_grid`; epsilon and sound epsilon (re-checked certificates, with
    the study's bounds) at every c of `c_eps` above c-bar."""
    tails = tuple(eta_tail(network, float(c), T=T) for c in c_grid)
    eps, sound = [], []
    for c in c_eps:
        if result.c_bar is None or result.bounds is None or c <= result.c_bar:
            eps.append(None)
            sound.append(None)
            continue
        for kind, store in (("theorem", eps), ("sound", sound)):
            store.append(certify_epsilon(network, split=result.split, lam2=result.lambda2, c=float(c),
                                         bounds=result.bounds, kind=kind)[0])
    return Scan(c=tuple(float(c) for c in c_grid), eta_tail=tails, c_eps=tuple(float(c) for c in c_eps),
                epsilon=tuple(eps), epsilon_sound=tuple(sound), T=T)


def findings(network: Network, result: QuadResult) -> dict[str, Any]:
    """Numbers behind the points where the paper is loose (small graphs only: dense algebra).

    * `lambda2_literal`: the second smallest eigenvalue of L_N (x) P Gamma taken literally
      (0 for n = 2: L_N's zero eigenvalue appears once per state component);
    * `mu2_unweighted`: min of e^T sym(L_N) e / e^T e over e perpendicular to 1, the rate that
      the paper's V = sum e_i^T P e_i actually gets (L_N is not symmetric for weighted graphs);
    * `c_bar_unweighted`: c-bar with mu2 in place of lambda_2 (what the unweighted argument proves);
    * `count_factor`: sqrt(sum N_i / (N min N_i)), the price of going back from the N_i-weighted
      proof to the paper's eta."""
    if network.N > 400:
        return {}
    a = network.adjacency.toarray() if hasattr(network.adjacency, "toarray") else np.asarray(network.adjacency)
    ln = graphs.normalised_laplacian(a)
    out: dict[str, Any] = {"L_N": ln.tolist() if network.N <= 12 else None,
                           "spectrum": graphs.spectrum_normalised(a).tolist(),
                           "L_N_symmetric": bool(np.allclose(ln, ln.T))}
    sol = result.c_bar_solution
    if sol.P is not None:
        pg = np.asarray(sol.P) * np.asarray(result.Gamma)
        vals = np.sort(np.linalg.eigvals(np.kron(ln, np.diag(pg))).real)
        out["lambda2_literal"] = float(vals[1])
    q, _ = np.linalg.qr(np.c_[np.ones(network.N), np.eye(network.N)[:, :-1]])
    basis = q[:, 1:]  # orthonormal basis of the complement of 1
    mu2 = float(np.linalg.eigvalsh(basis.T @ ((ln + ln.T) / 2) @ basis).min())
    out["mu2_unweighted"] = mu2
    if result.c_bar is not None and result.lambda2 > 0:
        out["c_bar_unweighted"] = result.c_bar * result.lambda2 / mu2 if mu2 > 0 else math.inf
    counts = network.neighbour_counts.astype(float)
    out["count_factor"] = math.sqrt(counts.sum() / (network.N * counts.min()))
    return out


def quad_study(network: Network, *, c: float | None = None, bounds: tuple[float, float] | None = None,
               split: Split | None = None, T: float = 200.0, extra_c: tuple[float, ...] = (),
               scan_points: int = 17, eps_points: int = 24, simulate_runs: bool = True) -> QuadStudy:
    """Everything `hkbproof quad` reports (see the module docstring).  `scan_points = 0` skips
    the scan; `simulate_runs = False` skips every simulation (then bounds must be given)."""
    split = split or paper_split(network)
    first = certify_quad(network, split=split, c=c)
    c_used = first.c if first.c is not None else 1.0
    if bounds is not None:
        b: Bounds | None = Bounds(p_M=bounds[0], v_M=bounds[1], source="given")
    elif simulate_runs:
        b = simulated_bounds(network, c_used, T=T)
    else:
        b = None
    result = certify_quad(network, split=split, c=c_used, bounds=b)
    simulation = {"c": c_used, "eta_tail_max": eta_tail(network, c_used, T=T)} if simulate_runs else None
    extra = tuple((float(x), eta_tail(network, float(x), T=T)) for x in extra_c) if simulate_runs else ()
    rows = []
    candidates = [paper_split(network), zero_split(), averaged_linear_split(network)]
    if split.A not in [s.A for s in candidates]:
        candidates.insert(0, split)
    for s in candidates:
        r = result if s.A == split.A else certify_quad(network, split=s, c=c_used, bounds=b)
        rows.append(SplitRow(label=s.label, A=s.A, c_bar=r.c_bar, m_bar=r.m_bar, epsilon=r.epsilon, reason=r.reason))
    scan = None
    if simulate_runs and scan_points > 0 and result.lambda2 > 0:
        top = max(1.5 * (result.c_bar or 1.0), 1.1 * c_used, 0.1)
        grid = np.unique(np.r_[np.linspace(0.0, top, scan_points), c_used, extra_c])
        lo = result.c_bar or 0.0
        c_eps = lo + (top - lo) * np.geomspace(1e-3, 1.0, eps_points)
        scan = scan_c(network, result, grid, c_eps, T=T)
    return QuadStudy(result=result, simulation=simulation, extra=extra, splits=tuple(rows), scan=scan,
                     findings=findings(network, result), T=T)
