"""Graphs: adjacency checks, the Laplacian L, the normalised L_N = diag(1/N_i) L, lambda_2.

N_i is the number of neighbours of node i (an unweighted count, also in weighted graphs),
as in the paper's definition of L_N (Theorem qvflcthm).  L_N is not symmetric for weighted
graphs, but it is similar to the symmetric D^{-1/2} L D^{-1/2} (D = diag(N_i)), so its
spectrum is real; we always compute it from that symmetric form.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeAlias

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla

from .errors import InputError

Adjacency: TypeAlias = np.ndarray | sp.spmatrix | sp.sparray


def check_adjacency(adjacency: Adjacency, ids: Sequence[object] | None = None) -> None:
    """Raise InputError unless `adjacency` is a weighted undirected simple graph
    with positive finite weights and no isolated node; nodes are named by `ids` (default
    1..N, the paper's numbering) in the message."""
    def node(k: int) -> str:
        return repr(ids[k]) if ids is not None else str(k + 1)

    a = sp.csr_array(adjacency) if sp.issparse(adjacency) else None
    if a is None:
        m = np.asarray(adjacency, dtype=float)
        if m.ndim != 2 or m.shape[0] != m.shape[1] or m.shape[0] < 2:
            raise InputError(f"adjacency: expected a square N x N matrix with N >= 2, got shape {m.shape}")
        if not np.all(np.isfinite(m)):
            i, j = np.argwhere(~np.isfinite(m))[0]
            raise InputError(f"edge {node(i)}-{node(j)}: weight must be finite, got {m[i, j]}")
        if np.any(m < 0):
            i, j = np.argwhere(m < 0)[0]
            raise InputError(f"edge {node(i)}-{node(j)}: weights must be non-negative, got {m[i, j]}")
        diag = np.flatnonzero(np.diag(m))
        if diag.size:
            raise InputError(f"node {node(diag[0])}: self-loop (weight {m[diag[0], diag[0]]})")
        asym = np.argwhere(np.abs(m - m.T) > 1e-12 * max(1.0, float(np.abs(m).max())))
        if asym.size:
            i, j = asym[0]
            raise InputError(f"edge {node(i)}-{node(j)} has weight {m[i, j]} one way and {m[j, i]} the other: "
                             "the graph must be undirected (symmetric)")
        isolated = np.flatnonzero((m > 0).sum(axis=1) == 0)
    else:
        if a.shape[0] != a.shape[1] or a.shape[0] < 2:
            raise InputError(f"adjacency: expected a square N x N matrix with N >= 2, got shape {a.shape}")
        if not np.all(np.isfinite(a.data)) or np.any(a.data < 0):
            raise InputError("adjacency: weights must be finite and non-negative")
        if a.diagonal().any():
            raise InputError(f"node {node(int(np.flatnonzero(a.diagonal())[0]))}: self-loop")
        if abs(a - a.T).max() > 1e-12 * max(1.0, float(abs(a).max())):
            raise InputError("adjacency: the graph must be undirected (symmetric)")
        isolated = np.flatnonzero(neighbour_counts(a) == 0)
    if isolated.size:
        raise InputError(f"node {node(int(isolated[0]))}: isolated (no neighbours); N_i must be positive")


def neighbour_counts(adjacency: Adjacency) -> np.ndarray:
    """N_i, the number of neighbours of each node (unweighted count)."""
    if sp.issparse(adjacency):
        return np.asarray((sp.csr_array(adjacency) > 0).sum(axis=1)).ravel()
    return (np.asarray(adjacency) > 0).sum(axis=1)


def laplacian(adjacency: Adjacency) -> np.ndarray:
    """L = diag(sum_k a_ik) - A (dense)."""
    a = np.asarray(adjacency.todense() if sp.issparse(adjacency) else adjacency, dtype=float)
    return np.diag(a.sum(axis=1)) - a


def normalised_laplacian(adjacency: Adjacency) -> np.ndarray:
    """L_N = diag(1/N_i) L, the paper's matrix in Theorem qvflcthm (dense)."""
    return laplacian(adjacency) / neighbour_counts(adjacency)[:, None]


def _symmetric_form(adjacency: Adjacency) -> np.ndarray | sp.csr_array:
    """D^{-1/2} L D^{-1/2}: symmetric and similar to L_N, so it has L_N's eigenvalues."""
    s = 1.0 / np.sqrt(neighbour_counts(adjacency).astype(float))
    if sp.issparse(adjacency):
        a = sp.csr_array(adjacency, dtype=float)
        lap = sp.diags_array(np.asarray(a.sum(axis=1)).ravel()) - a
        d = sp.diags_array(s)
        return sp.csr_array(d @ lap @ d)
    return laplacian(adjacency) * s[:, None] * s[None, :]


def spectrum_normalised(adjacency: Adjacency) -> np.ndarray:
    """All eigenvalues of L_N in ascending order (real, via the symmetric form)."""
    sym = _symmetric_form(adjacency)
    dense = sym.toarray() if sp.issparse(sym) else sym
    return np.linalg.eigvalsh(dense)


def lambda2(adjacency: Adjacency) -> float:
    """lambda_2(L_N), the second smallest eigenvalue (0 iff the graph is disconnected).

    Sparse input with more than 2000 nodes uses ARPACK (shift-invert near zero is unsafe
    because L_N is singular, so we ask for the smallest algebraic eigenvalues of the
    shifted matrix 2I - S, whose largest ones are what we want)."""
    n = adjacency.shape[0]
    if sp.issparse(adjacency) and n > 2000:
        if not is_connected(adjacency):
            return 0.0
        sym = _symmetric_form(adjacency)
        # eigenvalues of S lie in [0, 2]; the two smallest of S are the two largest of 2I - S
        shifted = sp.identity(n, format="csr") * 2.0 - sym
        vals = spla.eigsh(shifted, k=2, which="LA", tol=1e-10, return_eigenvectors=False)
        return float(2.0 - np.min(vals))
    vals = spectrum_normalised(adjacency)
    return float(max(vals[1], 0.0)) if vals[1] > 1e-12 else 0.0


def is_connected(adjacency: Adjacency) -> bool:
    """True iff the graph has a single connected component."""
    m = sp.csr_array(adjacency) if sp.issparse(adjacency) else sp.csr_array(np.asarray(adjacency) > 0)
    n_comp, _ = csgraph.connected_components(m, directed=False)
    return bool(n_comp == 1)


def complete_graph(n: int) -> np.ndarray:
    """Adjacency of the unweighted complete graph on n nodes."""
    return np.ones((n, n)) - np.eye(n)


def random_weighted_graph(n: int, p: float, w_max: float, seed: int) -> np.ndarray:
    """Erdos-Renyi graph G(n, p) with weights uniform in (0, w_max], reproducible by seed
    (the paper's 5-node example: p = 0.6, weights in (0, 2))."""
    rng = np.random.default_rng(seed)
    upper = np.triu(rng.random((n, n)) < p, k=1)
    w = np.triu(w_max * (1.0 - rng.random((n, n))), k=1) * upper
    return w + w.T


def random_sparse_graph(n: int, mean_degree: float, seed: int) -> sp.csr_array:
    """Sparse unweighted random graph with about n * mean_degree / 2 edges (CSR), reproducible
    by seed.  Every node gets at least one neighbour (an isolated node has no N_i): each node
    that the random edges miss is joined to one uniformly chosen other node."""
    rng = np.random.default_rng(seed)
    m = round(n * mean_degree / 2)
    i = rng.integers(0, n, size=2 * m)
    j = rng.integers(0, n, size=2 * m)
    keep = i != j
    i, j = i[keep][:m], j[keep][:m]
    lonely = np.setdiff1d(np.arange(n), np.r_[i, j])
    partner = (lonely + rng.integers(1, n, size=lonely.size)) % n
    i, j = np.r_[i, lonely], np.r_[j, partner]
    a = sp.coo_array((np.ones(i.size), (i, j)), shape=(n, n)).tocsr()
    return sp.csr_array(((a + a.T) > 0).astype(float))
