"""Graphs: adjacency checks, the Laplacian L, the normalised L_N = diag(1/N_i) L, lambda_2.

N_i is the number of neighbours of node i (an unweighted count, also in weighted graphs),
as in the paper's definition of L_N (Theorem qvflcthm).  L_N is not symmetric for weighted
graphs, but it is similar to the symmetric D^{-1/2} L D^{-1/2} (D = diag(N_i)), so its
spectrum is real; we always compute it from that symmetric form.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeAlias, TypeGuard

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla

from hkbproof.errors import InputError

Adjacency: TypeAlias = np.ndarray | sp.spmatrix | sp.sparray


def is_sparse(x: object) -> TypeGuard[sp.spmatrix | sp.sparray]:
    """`scipy.sparse.issparse` as a type guard: narrows a dense-or-sparse matrix to the sparse kind."""
    return sp.issparse(x)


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


def csr_parts(adjacency: Adjacency) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The graph as the compiled loops take it: CSR indptr, indices (int64, sorted in each row),
    weights a_ij, the weighted degree sum_j a_ij and 1/N_i (N_i: the neighbour count)."""
    a = sp.csr_array(adjacency, dtype=float)
    a.eliminate_zeros()
    a.sort_indices()
    return (a.indptr.astype(np.int64), a.indices.astype(np.int64), a.data.astype(float),
            np.asarray(a.sum(axis=1)).ravel(), 1.0 / np.diff(a.indptr))


def laplacian(adjacency: Adjacency) -> np.ndarray:
    """L = diag(sum_k a_ik) - A (dense)."""
    a = np.asarray(adjacency.todense() if is_sparse(adjacency) else adjacency, dtype=float)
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
    dense = sym.toarray() if is_sparse(sym) else sym
    return np.linalg.eigvalsh(dense)


SPARSE_MIN_NODES = 2000  # sparse input from this size on goes to the iterative path
RESIDUAL_TOL = 1e-8  # accepted residual ||S v - lambda v|| of a unit eigenvector
# (Lanczos vectors, restarts) tried before shift-invert: an expander's spectrum is dense near its
# ends (gaps ~ n^-2/3), which takes ~10^3 Lanczos steps at 10^5 nodes (18 s), and a sparse LU of an
# expander fills in (shift-invert would not finish); the torus's four-fold lambda_2 needs shift-invert
LANCZOS_ATTEMPTS = ((32, 20), (64, 100))


def lambda2(adjacency: Adjacency) -> float:
    """lambda_2(L_N), the second smallest eigenvalue (0 iff the graph is disconnected).
    Large sparse graphs go through `lambda_extremes` (residual-checked)."""
    return lambda_extremes(adjacency)[0]


def lambda_extremes(adjacency: Adjacency) -> tuple[float, float]:
    """(lambda_2, lambda_N) of L_N: its second smallest and its largest eigenvalue.

    Dense input and sparse graphs under SPARSE_MIN_NODES nodes: all eigenvalues of the
    symmetric form S = D^{-1/2} L D^{-1/2} (D = diag(N_i)), which has L_N's spectrum.
    Larger sparse graphs: Lanczos (ARPACK) on S restricted to the complement of its known
    null vector u = D^{1/2} 1 / |D^{1/2} 1| (deflated, so the smallest eigenvalue found there
    is lambda_2, not the 0 of u), and on 2I - S for lambda_N; where Lanczos does not converge
    in a bounded number of restarts (eigenvalues clustered at the ends of the spectrum, as on
    a large torus), shift-invert with a sparse LU factor of S + delta I or (2 + delta) I - S.

    Every iterative result is checked by its residual: with v a unit vector and
    r = ||S v - lambda v||, the symmetric S has an eigenvalue in [lambda - r, lambda + r]
    (Weyl / Bauer-Fike for normal matrices), and v is orthogonal to u to the same accuracy.
    A residual above RESIDUAL_TOL raises ArithmeticError rather than return an unproven
    number.  The residual proves that an eigenvalue lies there; that it is the second
    smallest (and not a larger one the iteration converged to) rests on the deflation and
    on Lanczos or shift-invert finding the extreme eigenvalue of the deflated operator."""
    n = adjacency.shape[0]
    if not (sp.issparse(adjacency) and n >= SPARSE_MIN_NODES):
        vals = spectrum_normalised(adjacency)
        # 0 exactly when the graph is disconnected (decided on the graph, not on the rounding of
        # a tiny lambda_2: a connected graph with weights ~1e-13 keeps its positive lambda_2)
        return (float(max(vals[1], 0.0)) if is_connected(adjacency) else 0.0), float(vals[-1])
    sym = sp.csr_array(_symmetric_form(adjacency))
    lam_n = _extreme_eigenpair(sym, None, largest=True)
    if not is_connected(adjacency):
        return 0.0, lam_n
    u = np.sqrt(neighbour_counts(adjacency).astype(float))
    u /= np.linalg.norm(u)
    return _extreme_eigenpair(sym, u, largest=False), lam_n


def _extreme_eigenpair(sym: sp.csr_array, null: np.ndarray | None, *, largest: bool) -> float:
    """The smallest eigenvalue of S on the complement of `null` (largest=False) or the largest
    of S (largest=True), residual-checked (see `lambda_extremes`)."""
    n = sym.shape[0]

    def matvec(x: np.ndarray) -> np.ndarray:
        if largest:
            return sym @ x
        assert null is not None  # the smallest eigenvalue is sought on the complement of a null vector
        # 2I - S with u deflated to the eigenvalue 0 (the bottom): its top is 2 - lambda_2,
        # near 2, where ARPACK's relative tolerance is an absolute one
        return 2.0 * x - sym @ x - 2.0 * null * (null @ x)

    op = spla.LinearOperator((n, n), matvec=matvec, dtype=float)
    v0 = np.ones(n) + np.linspace(0.0, 1.0, n)  # deterministic start with a component on every mode
    if null is not None:
        v0 -= null * (null @ v0)
    for ncv, restarts in LANCZOS_ATTEMPTS:
        try:
            vals, vecs = spla.eigsh(op, k=1, which="LA", tol=1e-11, ncv=ncv, maxiter=restarts, v0=v0)
        except spla.ArpackNoConvergence:
            continue
        lam = float(vals[0]) if largest else 2.0 - float(vals[0])
        return _checked(sym, null, lam, vecs[:, 0])
    lam, vec = _shift_invert(sym, null, largest=largest, v0=v0)
    return _checked(sym, null, lam, vec)


def _shift_invert(sym: sp.csr_array, null: np.ndarray | None, *, largest: bool,
                  v0: np.ndarray) -> tuple[float, np.ndarray]:
    """The eigenpair of S nearest 2 + delta (largest) or nearest -delta on the complement of
    `null`, by Lanczos on (S - sigma I)^{-1} with a sparse LU of S - sigma I (definite for
    these sigma, since the spectrum of S lies in [0, 2])."""
    n = sym.shape[0]
    delta = 1e-3
    sigma = 2.0 + delta if largest else -delta
    lu = spla.splu(sp.csc_array(sym - sigma * sp.identity(n, format="csc")))

    def solve(x: np.ndarray) -> np.ndarray:
        y = lu.solve(x)
        if null is not None:  # u's image is 1/(0 - sigma) = 1/delta, the largest: remove it
            y -= null * (null @ y)
        return y

    op = spla.LinearOperator((n, n), matvec=solve, dtype=float)
    vals, vecs = spla.eigsh(op, k=1, which="LM", tol=1e-12, v0=v0)
    return sigma + 1.0 / float(vals[0]), vecs[:, 0]


def _checked(sym: sp.csr_array, null: np.ndarray | None, lam: float, vec: np.ndarray) -> float:
    """lam, once ||S v - lam v|| <= RESIDUAL_TOL for the unit v (and v is orthogonal to the
    null vector): then S has an eigenvalue within that residual of lam."""
    v = vec / np.linalg.norm(vec)
    residual = float(np.linalg.norm(sym @ v - lam * v))
    off = 0.0 if null is None else abs(float(null @ v))
    if not (residual <= RESIDUAL_TOL and off <= RESIDUAL_TOL):
        raise ArithmeticError(f"eigenvalue {lam:.12g} of L_N not confirmed: residual {residual:.3g}, "
                              f"component on the null vector {off:.3g} (tolerance {RESIDUAL_TOL:g})")
    return max(lam, 0.0)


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


def torus_graph(k: int) -> sp.csr_array:
    """The k x k torus C_k x C_k (4-regular, unweighted, k >= 3): lambda_2(L_N) = (1 - cos(2 pi / k)) / 2,
    four-fold."""
    idx = np.arange(k * k).reshape(k, k)
    i = np.r_[idx.ravel(), idx.ravel()]
    j = np.r_[np.roll(idx, 1, axis=0).ravel(), np.roll(idx, 1, axis=1).ravel()]
    a = sp.coo_array((np.ones(i.size), (i, j)), shape=(k * k, k * k)).tocsr()
    return sp.csr_array(((a + a.T) > 0).astype(float))


def random_regular_graph(n: int, degree: int, seed: int) -> sp.csr_array:
    """A random simple `degree`-regular graph on n nodes (n * degree even), reproducible by seed:
    the pairing model (a random matching of n * degree stubs), its self-loops and repeated edges
    removed by degree-preserving switches with random edges (ab, cd -> ac, bd) until none is left."""
    if (n * degree) % 2 or degree >= n:
        raise InputError(f"no simple {degree}-regular graph on {n} nodes")
    rng = np.random.default_rng(seed)
    stubs = rng.permutation(np.repeat(np.arange(n), degree))
    u, v = stubs[0::2].copy(), stubs[1::2].copy()
    for _ in range(1000):
        lo, hi = np.minimum(u, v), np.maximum(u, v)
        key = lo.astype(np.int64) * n + hi
        order = np.argsort(key, kind="stable")
        repeated = np.zeros(key.size, dtype=bool)
        repeated[order[1:]] = key[order[1:]] == key[order[:-1]]
        bad = np.flatnonzero((u == v) | repeated)
        if bad.size == 0:
            break
        good = np.setdiff1d(np.arange(u.size), bad)
        if good.size < bad.size:
            raise InputError(f"no simple {degree}-regular graph found on {n} nodes (too dense for the switches)")
        other = rng.choice(good, size=bad.size, replace=False)  # distinct, and none of them bad
        # switch each bad edge (a, b) with its own random edge (c, d) into (a, c), (b, d): degrees stay
        a, b, c, d = u[bad], v[bad], u[other], v[other]
        u[bad], v[bad], u[other], v[other] = a, c, b, d
    else:  # pragma: no cover - the switches converge in a few rounds for any feasible n, degree
        raise ArithmeticError("the switches left repeated edges")
    m = sp.coo_array((np.ones(u.size), (u, v)), shape=(n, n)).tocsr()
    return sp.csr_array(((m + m.T) > 0).astype(float))
