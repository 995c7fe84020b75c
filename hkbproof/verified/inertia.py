"""Verified inertia of a large sparse symmetric matrix: a sparse LDL^T and a bound on its residual.

For a real symmetric A (known only up to a diagonal error), a float factorisation
A[p][:, p] ~ X D X^T (X unit lower triangular, D diagonal; QDLDL with its approximate minimum
degree ordering, no pivoting) proves:

* the matrix F = X D X^T, taken exactly (its float factors are exact numbers), has the inertia of
  D (Sylvester's law of inertia: X is nonsingular);
* every eigenvalue of A lies within r = ||A[p][:, p] - F||_2 of the eigenvalue of F of the same
  index (Weyl), so A has at most as many eigenvalues below -r as D has entries < 0, and at
  least as many eigenvalues above r as D has entries > 0.

r is bounded above rigorously (Rump's verified-inertia argument, here for the sparse case): with
G = fl(X D X^T) and H = fl(|X| |D| |X|^T) computed by sparse products whose entries are sums of
at most c terms (c the largest row count of X: entry (i, j) sums x_ik d_k x_jk over the k where
rows i and j both have an entry; `product_terms`), the classical dot-product bound (Higham,
Accuracy and Stability, section 3.1) gives |G - X D X^T| <= gamma_{c+1} |X||D||X|^T <= gamma_{c+1}
H / (1 - gamma_{c+1}); the residual R = A_p - F is then bounded entrywise by the diagonal error,
|fl(A_p - G)| / (1 - u) and that term, plus an absolute allowance for underflow.  For symmetric
R, ||R||_2 <= ||R||_inf, the largest row sum, and each float row sum of non-negative terms is
inflated by (1 - gamma_m)^-1 for its m terms.

The factor's fill decides the cost: graphs of small separators (grids, tori, geometric graphs)
factor in seconds at 10^5 nodes; expanders (random regular graphs) fill about a tenth of the
dense triangle, which at 10^5 nodes no longer fits (`verified.spectrum` runs this within a memory
and time budget and says so).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp

from hkbproof.verified.intervals import UNIT_ROUNDOFF

_SUBNORMAL = 2.0**-1074  # the spacing of the subnormal floats: an underflowing product errs by at most this


def gamma(k: int) -> float:
    """gamma_k = k u / (1 - k u), rounded up (Higham's constant for k roundings)."""
    ku = k * UNIT_ROUNDOFF
    if not ku < 0.5:
        return float("inf")
    return float(np.nextafter(np.nextafter(ku, np.inf) / np.nextafter(1.0 - ku, 0.0), np.inf))


def upper_row_sums(m: sp.csr_array) -> np.ndarray:
    """An upper bound on each exact row sum of the non-negative sparse m (the float sums of at most
    m terms, divided by 1 - gamma_m and rounded up)."""
    sums = np.asarray(m.sum(axis=1)).ravel()
    terms = int(np.diff(m.indptr).max(initial=0)) + 1
    return np.nextafter(sums * (1.0 + 2.0 * gamma(terms)), np.inf)


def product_terms(x: sp.csc_array | sp.csr_array) -> int:
    """The most terms an entry of X D X^T sums: the largest row count of X.  Not its column count:
    a hub that the ordering eliminates last has a full row of X and columns of two entries."""
    return int(np.diff(sp.csr_array(x).indptr).max(initial=0))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Inertia:
    """The signs of D in A[p][:, p] ~ X D X^T and the proven bound `residual` on ||A - F||_2.

    A has at most `negative` eigenvalues below -residual and at least `positive` above it;
    `fill` is the number of nonzeros below the diagonal of X."""

    negative: int
    positive: int
    residual: float
    fill: int


def ldl_inertia(matrix: sp.csc_array, diag_error: np.ndarray | float = 0.0) -> Inertia:
    """The verified inertia (see the module docstring) of the exact symmetric matrix A with
    |A - matrix| <= diag(diag_error) entrywise: `matrix` holds A's off-diagonal entries exactly
    and its diagonal up to diag_error.  Raises ArithmeticError if the factorisation breaks down
    (a zero or non-finite pivot)."""
    import qdldl  # the LDL^T of OSQP (Apache 2.0); imported here: only large proofs need it

    a = sp.csc_array(matrix, dtype=float)
    n = a.shape[0]
    if not np.all(np.isfinite(a.data)):
        raise ArithmeticError("the matrix has a non-finite entry")
    try:
        lower, d, perm = qdldl.Solver(a).factors()
    except (ValueError, RuntimeError) as err:  # qdldl signals a zero pivot so
        raise ArithmeticError(f"the LDLᵀ factorisation broke down: {err}") from err
    d = np.asarray(d, dtype=float)
    if not np.all(np.isfinite(d)) or np.any(d == 0):
        raise ArithmeticError("the LDLᵀ factorisation has a zero or non-finite pivot")
    x = sp.csc_array(lower) + sp.identity(n, format="csc")
    if not np.all(np.isfinite(x.data)):
        raise ArithmeticError("the LDLᵀ factor has a non-finite entry")
    terms = product_terms(x)
    g = gamma(terms + 1)
    perm = np.asarray(perm)
    ap = sp.csr_array(a[perm][:, perm])
    with np.errstate(over="ignore", invalid="ignore"):
        prod = sp.csr_array((x * d) @ x.T)
        size = sp.csr_array((abs(x) * np.abs(d)) @ abs(x).T)
        diff = sp.csr_array(abs(ap - prod))
    if not (np.all(np.isfinite(prod.data)) and np.all(np.isfinite(size.data))):
        raise ArithmeticError("the LDLᵀ product overflows")
    diag_err = np.broadcast_to(np.asarray(diag_error, dtype=float), (n,))[perm]
    rows = (upper_row_sums(diff) / (1.0 - UNIT_ROUNDOFF) + g / (1.0 - g) * upper_row_sums(size)
            + diag_err + (terms + 3) * _SUBNORMAL * (np.diff(size.indptr) + 1))
    # the few float additions and products forming `rows` (non-negative terms) err by less than 16 u
    residual = float(np.nextafter(np.max(rows) * (1.0 + 16.0 * UNIT_ROUNDOFF), np.inf))
    return Inertia(negative=int(np.sum(d < 0)), positive=int(np.sum(d > 0)), residual=residual,
                   fill=int(lower.nnz))
