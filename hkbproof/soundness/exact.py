"""Constructions whose solution is known exactly, for certificates that float runs cannot test.

Linear nodes (alpha = beta = 0) under fsc coupling make the network linear, x' = K x with K
exact from the network's floats, so eta(t) follows from a matrix exponential in 50-digit
arithmetic.  With omega_i one ulp apart and a synchronised x0 every disagreement is a few
times 1e-17, far below any float integration's error: only the exact solution can test a
certificate there (issue 28: a float M_i of 0 made eps too small by 1.6x).
"""

from __future__ import annotations

from collections.abc import Sequence

import mpmath as mp
import numpy as np

from hkbproof.model import graphs
from hkbproof.model.couplings import FullState
from hkbproof.model.network import Network

DIGITS = 50


def ulp_network(gamma: float, *, steps: tuple[int, ...] = (0, 2, 0, 1, 0, 0), omega: float = 0.3,
                c: float = 1.0) -> Network:
    """A complete graph of linear nodes whose omega are `omega` moved up by `steps` ulps, from a
    synchronised x0 = (1, 0), under fsc at strength c."""
    n = len(steps)
    om = np.full(n, omega)
    for k, s in enumerate(steps):
        for _ in range(s):
            om[k] = np.nextafter(om[k], np.inf)
    return Network(adjacency=graphs.complete_graph(n), alpha=np.zeros(n), beta=np.zeros(n),
                   gamma=np.full(n, gamma), omega=om, x0=np.tile([1.0, 0.0], (n, 1)), coupling=FullState(c=c),
                   name=f"linear nodes, omega one ulp apart, gamma = {gamma:g}")


def linear_eta(network: Network, times: Sequence[float] | np.ndarray) -> list[float]:
    """eta(t) of a network of linear nodes (alpha = beta = 0) under fsc, exactly (50 digits):
    x' = K x with K = diag(A_i) - c (L_N (x) I)."""
    if np.any(network.alpha) or np.any(network.beta) or not isinstance(network.coupling, FullState):
        raise ValueError("linear_eta: needs alpha = beta = 0 and fsc")
    n = network.N
    adj = np.asarray(network.adjacency.toarray() if graphs.is_sparse(network.adjacency) else network.adjacency)
    lap = np.diag(adj.sum(axis=1)) - adj
    counts = [int(k) for k in network.neighbour_counts]
    gam = network.coupling.Gamma
    with mp.workdps(DIGITS):
        K = mp.zeros(2 * n, 2 * n)
        for i in range(n):
            K[2 * i, 2 * i + 1] = 1
            K[2 * i + 1, 2 * i] = -mp.mpf(float(network.omega[i])) ** 2
            K[2 * i + 1, 2 * i + 1] = mp.mpf(float(network.gamma[i]))
            for j in range(n):
                for k in range(2):
                    K[2 * i + k, 2 * j + k] -= (mp.mpf(network.coupling.c) * mp.mpf(float(gam[k]))
                                                * mp.mpf(float(lap[i, j])) / counts[i])
        x0 = mp.matrix([mp.mpf(float(v)) for v in network.x0.ravel()])
        out = []
        for t in times:
            x = mp.expm(K * mp.mpf(float(t))) * x0
            mean = [sum(x[2 * i + k] for i in range(n)) / n for k in range(2)]
            out.append(float(mp.sqrt(sum((x[2 * i + k] - mean[k]) ** 2 for i in range(n) for k in range(2)))))
    return out
