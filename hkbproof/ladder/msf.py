"""The linear rung: the master stability function of the mean node (Pecora & Carroll 1998).

Linearised at synchrony x_i = s(t) on the limit cycle of one node, the network's coupling
u_i = -(1/N_i) sum_j a_ij psi(x_i - x_j) becomes -(L_N (x) Gamma) xi with Gamma = d psi/dD at 0
(`Coupling.linearisation`), and block-diagonalises along the eigenvectors of L_N: every mode
obeys xi' = (J(s(t)) - K Gamma) xi with K = lambda_k, the eigenvalues of L_N (real: L_N is similar
to D^-1/2 L D^-1/2).  The MSF Lambda(K) is that equation's largest Floquet exponent
(`cycles.floquet_exponents`); synchrony is locally stable when Lambda(lambda_k) < 0 for every
nonzero lambda_k, and along a ray of scale s the eigenvalues of the unit coupling's L_N
(x) Gamma_1 are scaled by s.

For identical nodes this is the exact local threshold.  The paper's nodes differ, so the rung
uses the mean node (the averaged parameters, as the virtual system does) and is an estimate;
with FSC, Lambda(K) = -K for every K > 0 (Gamma = I shifts both exponents by -K), so every
positive strength is locally stable and the observed threshold comes from the heterogeneity,
which the phase rung (`ladder.phase`) sees and this one cannot.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hkbproof.ladder.cycles import LimitCycle, Node, floquet_exponents, limit_cycle
from hkbproof.model import graphs
from hkbproof.model.couplings import Coupling
from hkbproof.model.network import Network

SCALES = np.geomspace(1e-3, 20.0, 41)  # the scales along the ray at which stability is read
K_POINTS = 25  # Lambda's grid (log-spaced, covering every mode at every scale), read by interpolation
STABLE_BELOW = -1e-7  # Lambda below this counts as negative (the integration's error is ~1e-10)
REFINE = 30  # bisection steps at the boundary between stable and unstable scales


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class MasterStability:
    """Lambda on a grid of K (the unit coupling's), the distinct nonzero eigenvalues of L_N, and
    the least scale from which on synchrony is locally stable (0: every scanned scale is; None:
    the largest is not), with `unstable`, the scanned scales where it is not."""

    cycle: LimitCycle
    K: np.ndarray
    Lambda: np.ndarray
    eigenvalues: np.ndarray
    scale: float | None
    unstable: tuple[float, ...]

    @property
    def every_scale(self) -> bool:
        return self.scale == 0.0


def msf(cycle: LimitCycle, gain: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Lambda(K) = the largest Floquet exponent of xi' = (J(s(t)) - K gain) xi, for an array of K
    (integrated together)."""
    return np.asarray(floquet_exponents(cycle, np.asarray(K, dtype=float)[:, None, None] * gain))[:, 0]


def master_stability(network: Network, coupling: Coupling) -> MasterStability:
    """The MSF of the network's mean node under `coupling` (its direction: the unit scale along
    its ray), and the least scale on `SCALES` from which on synchrony is locally stable (Lambda
    read off its grid by interpolation in log K), refined by bisection with every mode integrated (module docstring)."""
    gain = coupling.with_scale(1.0).linearisation()
    cycle = limit_cycle(Node.of(network))
    lam = graphs.spectrum_normalised(network.adjacency)
    lam = np.unique(np.round(lam[lam > 1e-9 * max(lam[-1], 1.0)], 12))
    k_grid = np.geomspace(SCALES[0] * lam[0], SCALES[-1] * lam[-1], K_POINTS)
    lam_grid = msf(cycle, gain, k_grid)

    def worst(s: float) -> float:  # every mode integrated at s (the boundary's refinement)
        return float(msf(cycle, gain, s * lam).max())

    read = np.array([np.interp(np.log(s * lam), np.log(k_grid), lam_grid).max() for s in SCALES])
    ok = read < STABLE_BELOW
    bad = tuple(float(s) for s, good in zip(SCALES, ok, strict=True) if not good)
    found: float | None
    if ok.all():
        found = 0.0
    elif not ok[-1]:
        found = None
    else:
        i = int(np.flatnonzero(~ok)[-1])
        lo, hi = float(SCALES[i]), float(SCALES[i + 1])
        for _ in range(REFINE):
            mid = float(np.sqrt(lo * hi))
            lo, hi = (lo, mid) if worst(mid) < STABLE_BELOW else (mid, hi)
        found = hi
    return MasterStability(cycle=cycle, K=k_grid, Lambda=lam_grid, eigenvalues=lam, scale=found, unstable=bad)
